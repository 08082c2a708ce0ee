//! The shadow's ROS 2 node (`ros2 shadow`): it subscribes to a robot's
//! commands (`geometry_msgs/Twist`, or `TwistStamped` as Jazzy's Nav2 sends
//! them) and measured pose (`geometry_msgs/PoseStamped`, or
//! `nav_msgs/Odometry`), and publishes the twin beside it,
//! `twin/odom` (`nav_msgs/Odometry`), and `twin/divergence`
//! (`geometry_msgs/Vector3Stamped`: x the position error \[m\], y the heading
//! error \[rad\], z the horizon \[s\], stamped with the measured pose's stamp
//! at the horizon). Polled like [`super::node::Bridge`]: no spinner thread.

use anyhow::Context as _;
use ros2_client::{Context, Node, Publisher, Subscription};
use serde::{Deserialize, Serialize};

use super::msg::{Header, Odometry, PoseStamped, Twist, TwistStamped, Vector3};
use super::node::{create_topic, open_node, publisher, send};
use super::qos::{self, TopicQos};

/// The shadow node's name on the graph.
pub const SHADOW_NODE_NAME: &str = "garcia_twin_shadow";

/// The measured pose's QoS: best effort, keep last 10. A best-effort reader
/// matches both a reliable publisher and a best-effort one (motion-capture
/// drivers publish sensor data best effort).
pub const POSE_QOS: TopicQos = TopicQos {
    reliable: false,
    transient_local: false,
    depth: 10,
};

/// `geometry_msgs/Vector3Stamped`: what `twin/divergence` carries.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3Stamped {
    pub header: Header,
    pub vector: Vector3,
}

/// Where the shadow listens and publishes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShadowBridgeConfig {
    /// DDS domain id (`ROS_DOMAIN_ID`).
    pub domain: u16,
    /// Absolute namespace, "" for none (`/robot1`).
    pub namespace: String,
    /// The robot's command topic (relative to the namespace unless it starts with `/`).
    pub cmd_topic: String,
    /// The robot's measured pose topic (the same rule).
    pub pose_topic: String,
    /// The commands are `TwistStamped` (else `Twist`).
    pub stamped: bool,
    /// The measured pose is `nav_msgs/Odometry` (else `PoseStamped`).
    pub odometry: bool,
}

enum CmdSub {
    Twist(Subscription<Twist>),
    Stamped(Subscription<TwistStamped>),
}

enum PoseSub {
    Stamped(Subscription<PoseStamped>),
    Odometry(Subscription<Odometry>),
}

/// One measured pose: a `PoseStamped`'s, or an `Odometry`'s header and
/// pose with its body twist `[v, ω]`.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredPose {
    pub pose: PoseStamped,
    /// `[twist.linear.x, twist.angular.z]` of an Odometry (None for a PoseStamped).
    pub twist: Option<[f64; 2]>,
}

/// The node, its two subscriptions and two publishers.
pub struct ShadowBridge {
    // Dropped last: the node's entities belong to its participant.
    _context: Context,
    _node: Node,
    cmd: CmdSub,
    pose: PoseSub,
    odom: Publisher<Odometry>,
    divergence: Publisher<Vector3Stamped>,
}

/// The messages that arrived on `sub`, at most `max`; an undecodable one is
/// an `Err` naming `what`.
fn take_all<M: 'static + serde::de::DeserializeOwned>(
    sub: &Subscription<M>,
    max: usize,
    what: &str,
) -> Vec<Result<M, String>> {
    let mut out = Vec::new();
    while out.len() < max {
        match sub.take() {
            Ok(Some((m, _))) => out.push(Ok(m)),
            Ok(None) => break,
            Err(e) => out.push(Err(format!("an undecodable {what} message: {e}"))),
        }
    }
    out
}

impl ShadowBridge {
    /// Join domain `cfg.domain` and create the node and its topics.
    pub fn new(cfg: &ShadowBridgeConfig) -> anyhow::Result<Self> {
        let (context, mut node) = open_node(cfg.domain, None, &cfg.namespace, SHADOW_NODE_NAME)?;
        let ns = cfg.namespace.as_str();
        let mut topic =
            |t: &str, pkg: &str, ty: &str, q: TopicQos| create_topic(&mut node, ns, t, pkg, ty, q);
        let cmd_ty = if cfg.stamped { "TwistStamped" } else { "Twist" };
        let t_cmd = topic(&cfg.cmd_topic, "geometry_msgs", cmd_ty, qos::DEFAULT)?;
        let t_pose = match cfg.odometry {
            true => topic(&cfg.pose_topic, "nav_msgs", "Odometry", POSE_QOS)?,
            false => topic(&cfg.pose_topic, "geometry_msgs", "PoseStamped", POSE_QOS)?,
        };
        let t_odom = topic("twin/odom", "nav_msgs", "Odometry", qos::DEFAULT)?;
        let t_div = topic(
            "twin/divergence",
            "geometry_msgs",
            "Vector3Stamped",
            qos::DEFAULT,
        )?;
        let err = |what: &str| format!("cannot create the {what} endpoint");
        let cmd_err = || err(&cfg.cmd_topic);
        let cmd = match cfg.stamped {
            true => CmdSub::Stamped(
                node.create_subscription(&t_cmd, None)
                    .with_context(cmd_err)?,
            ),
            false => CmdSub::Twist(
                node.create_subscription(&t_cmd, None)
                    .with_context(cmd_err)?,
            ),
        };
        let pose_err = || err(&cfg.pose_topic);
        let pose = match cfg.odometry {
            true => PoseSub::Odometry(
                node.create_subscription(&t_pose, None)
                    .with_context(pose_err)?,
            ),
            false => PoseSub::Stamped(
                node.create_subscription(&t_pose, None)
                    .with_context(pose_err)?,
            ),
        };
        let odom = publisher(&mut node, &t_odom).with_context(|| err("twin/odom"))?;
        let divergence = publisher(&mut node, &t_div).with_context(|| err("twin/divergence"))?;
        Ok(Self {
            _context: context,
            _node: node,
            cmd,
            pose,
            odom,
            divergence,
        })
    }

    /// The commands that arrived since the last call, at most `max` (a
    /// TwistStamped's twist: its stamp is not used, as `diff_drive_controller`
    /// takes a command when it arrives).
    pub fn take_commands(&self, max: usize) -> Vec<Result<Twist, String>> {
        match &self.cmd {
            CmdSub::Twist(s) => take_all(s, max, "command"),
            CmdSub::Stamped(s) => take_all(s, max, "command")
                .into_iter()
                .map(|m| m.map(|t: TwistStamped| t.twist))
                .collect(),
        }
    }

    /// The measured poses that arrived since the last call, at most `max`.
    pub fn take_poses(&self, max: usize) -> Vec<Result<MeasuredPose, String>> {
        match &self.pose {
            PoseSub::Stamped(s) => take_all(s, max, "pose")
                .into_iter()
                .map(|m| m.map(|pose| MeasuredPose { pose, twist: None }))
                .collect(),
            PoseSub::Odometry(s) => take_all(s, max, "pose")
                .into_iter()
                .map(|m| {
                    m.map(|o: Odometry| MeasuredPose {
                        twist: Some([o.twist.twist.linear.x, o.twist.twist.angular.z]),
                        pose: PoseStamped {
                            header: o.header,
                            pose: o.pose.pose,
                        },
                    })
                })
                .collect(),
        }
    }

    /// Publish the twin's odometry.
    pub fn publish_odom(&self, o: Odometry) -> anyhow::Result<()> {
        send(&self.odom, o, "twin/odom")
    }

    /// Publish one window's divergence.
    pub fn publish_divergence(&self, d: Vector3Stamped) -> anyhow::Result<()> {
        send(&self.divergence, d, "twin/divergence")
    }
}
