//! The controller's ROS 2 node (`ros2 control`): the pose subscription
//! (`geometry_msgs/PoseStamped` or `nav_msgs/Odometry`), `/clock` with
//! simulated time, and the publishers of `cmd_vel`, the path and the
//! controller's signals. Polled like [`super::node::Bridge`]: no spinner.

use anyhow::Context as _;
use ros2_client::{Context, Node, Publisher, Subscription};

use super::msg::{
    Bool, Clock, Float64, Header, NavPath, Odometry, PoseStamped, Time, Twist, TwistStamped,
    Vector3,
};
use super::node::{create_topic, open_node, publisher, send};
use super::qos::{self, TopicQos};
use crate::model::geometry::{Pose as PlanarPose, quaternion_yaw};

/// The controller node's name on the graph.
pub const CONTROL_NODE_NAME: &str = "garcia_twin_control";

/// The pose subscription's QoS: best effort, so that it matches a reliable
/// publisher (`ros2 sim`, `diff_drive_controller`) and a best-effort one
/// (motion-capture drivers publish with the sensor-data profile) alike.
pub const POSE_QOS: TopicQos = TopicQos {
    reliable: false,
    transient_local: false,
    depth: 10,
};

/// The path's QoS: reliable and transient local (keep last 1), so that a
/// plotter or rviz started later still gets the path, as a latched topic.
pub const PATH_QOS: TopicQos = TopicQos {
    reliable: true,
    transient_local: true,
    depth: 1,
};

/// The signals published at every update, under `controller/`: one
/// `std_msgs/Float64` each (θ, x_e, y_e, ψ_e, |Y_r(θ) − P|).
pub const SIGNAL_TOPICS: [&str; 5] = [
    "controller/theta",
    "controller/x_e",
    "controller/y_e",
    "controller/psi_e",
    "controller/reference_error",
];

/// Where the controller node lives and what it reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControlBridgeConfig {
    /// DDS domain id.
    pub domain: u16,
    /// Absolute namespace, "" for none.
    pub namespace: String,
    /// The pose topic, relative to the namespace (or absolute).
    pub pose_topic: String,
    /// The pose topic carries `nav_msgs/Odometry` (else `PoseStamped`).
    pub odometry: bool,
    /// Publish `cmd_vel` as `TwistStamped`.
    pub stamped: bool,
    /// Follow `/clock` (use_sim_time).
    pub sim_time: bool,
}

/// One pose message: its stamp and frame, the planar pose in that frame
/// and, for odometry, the body's forward speed.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseMsg {
    /// The header's stamp.
    pub stamp: Time,
    /// The header's frame.
    pub frame_id: String,
    /// x, y and the yaw of the orientation.
    pub pose: PlanarPose,
    /// `twist.linear.x` of an odometry message \[m/s\].
    pub forward_speed: Option<f64>,
}

enum PoseSub {
    Stamped(Subscription<PoseStamped>),
    Odometry(Subscription<Odometry>),
}

enum CmdPub {
    Twist(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>),
}

/// The node, its subscriptions and publishers.
pub struct ControlBridge {
    _context: Context,
    _node: Node,
    pose: PoseSub,
    clock: Option<Subscription<Clock>>,
    cmd: CmdPub,
    path: Publisher<NavPath>,
    signals: Vec<Publisher<Float64>>,
    settled: Publisher<Bool>,
    reference: Publisher<PoseStamped>,
    base_frame: String,
}

fn planar(p: &super::msg::Pose) -> PlanarPose {
    let q = &p.orientation;
    PlanarPose::new(
        p.position.x,
        p.position.y,
        quaternion_yaw(q.x, q.y, q.z, q.w),
    )
}

impl ControlBridge {
    /// Join the domain and create the node and its topics.
    pub fn new(cfg: &ControlBridgeConfig) -> anyhow::Result<Self> {
        let (context, mut node) = open_node(cfg.domain, None, &cfg.namespace, CONTROL_NODE_NAME)?;
        let ns = cfg.namespace.as_str();
        let mut topic =
            |t: &str, pkg: &str, ty: &str, q: TopicQos| create_topic(&mut node, ns, t, pkg, ty, q);
        let pose_t = match cfg.odometry {
            true => topic(&cfg.pose_topic, "nav_msgs", "Odometry", POSE_QOS)?,
            false => topic(&cfg.pose_topic, "geometry_msgs", "PoseStamped", POSE_QOS)?,
        };
        let cmd_ty = if cfg.stamped { "TwistStamped" } else { "Twist" };
        let cmd_t = topic("cmd_vel", "geometry_msgs", cmd_ty, qos::DEFAULT)?;
        let path_t = topic("controller/path", "nav_msgs", "Path", PATH_QOS)?;
        let sig_t = SIGNAL_TOPICS
            .iter()
            .map(|s| topic(s, "std_msgs", "Float64", qos::DEFAULT))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let settled_t = topic("controller/settled", "std_msgs", "Bool", qos::DEFAULT)?;
        let ref_t = topic(
            "controller/reference",
            "geometry_msgs",
            "PoseStamped",
            qos::DEFAULT,
        )?;
        let clock_t = match cfg.sim_time {
            true => Some(topic("/clock", "rosgraph_msgs", "Clock", qos::CLOCK)?),
            false => None,
        };
        let err = |what: &str| format!("cannot create the {what} endpoint");
        let pose = match cfg.odometry {
            true => PoseSub::Odometry(
                node.create_subscription(&pose_t, None)
                    .with_context(|| err(&cfg.pose_topic))?,
            ),
            false => PoseSub::Stamped(
                node.create_subscription(&pose_t, None)
                    .with_context(|| err(&cfg.pose_topic))?,
            ),
        };
        let clock = match &clock_t {
            Some(t) => Some(
                node.create_subscription(t, None)
                    .with_context(|| err("/clock"))?,
            ),
            None => None,
        };
        let cmd = match cfg.stamped {
            true => CmdPub::Stamped(publisher(&mut node, &cmd_t).with_context(|| err("cmd_vel"))?),
            false => CmdPub::Twist(publisher(&mut node, &cmd_t).with_context(|| err("cmd_vel"))?),
        };
        let path = publisher(&mut node, &path_t).with_context(|| err("controller/path"))?;
        let mut signals = Vec::new();
        for (t, name) in sig_t.iter().zip(SIGNAL_TOPICS) {
            signals.push(publisher(&mut node, t).with_context(|| err(name))?);
        }
        let settled = publisher(&mut node, &settled_t).with_context(|| err("settled"))?;
        let reference = publisher(&mut node, &ref_t).with_context(|| err("reference"))?;
        let prefix = ns.trim_start_matches('/');
        Ok(Self {
            _context: context,
            _node: node,
            pose,
            clock,
            cmd,
            path,
            signals,
            settled,
            reference,
            base_frame: super::Frames {
                prefix: prefix.to_string(),
            }
            .name(super::BASE_FRAME),
        })
    }

    /// The pose messages that arrived, at most `max`; an undecodable
    /// payload is an `Err` with the reason.
    pub fn take_poses(&self, max: usize) -> Vec<Result<PoseMsg, String>> {
        let mut out = Vec::new();
        while out.len() < max {
            let r = match &self.pose {
                PoseSub::Stamped(s) => s.take().map(|m| {
                    m.map(|(p, _)| PoseMsg {
                        pose: planar(&p.pose),
                        stamp: p.header.stamp,
                        frame_id: p.header.frame_id,
                        forward_speed: None,
                    })
                }),
                PoseSub::Odometry(s) => s.take().map(|m| {
                    m.map(|(o, _)| PoseMsg {
                        pose: planar(&o.pose.pose),
                        stamp: o.header.stamp,
                        frame_id: o.header.frame_id,
                        forward_speed: Some(o.twist.twist.linear.x),
                    })
                }),
            };
            match r {
                Ok(Some(p)) => out.push(Ok(p)),
                Ok(None) => break,
                Err(e) => out.push(Err(format!("an undecodable pose message: {e}"))),
            }
        }
        out
    }

    /// The newest `/clock` that arrived since the last call (None without
    /// `sim_time` or when none came), and how many arrived.
    pub fn take_clock(&self) -> (Option<Time>, usize) {
        let Some(s) = &self.clock else {
            return (None, 0);
        };
        let (mut latest, mut n) = (None, 0);
        // Bounded: a depth-1 reader holds at most a few samples.
        for _ in 0..1024 {
            match s.take() {
                Ok(Some((c, _))) => {
                    latest = Some(latest.map_or(c.clock, |l: Time| l.max(c.clock)));
                    n += 1;
                }
                Ok(None) => break,
                Err(_) => n += 1,
            }
        }
        (latest, n)
    }

    /// Publish (v, ω) on `cmd_vel`, stamped `stamp` if it is a TwistStamped.
    pub fn publish_cmd(&self, v: f64, omega: f64, stamp: Time) -> anyhow::Result<()> {
        let twist = Twist {
            linear: Vector3 {
                x: v,
                ..Vector3::default()
            },
            angular: Vector3 {
                z: omega,
                ..Vector3::default()
            },
        };
        match &self.cmd {
            CmdPub::Twist(p) => send(p, twist, "cmd_vel"),
            CmdPub::Stamped(p) => {
                let header = Header {
                    stamp,
                    frame_id: self.base_frame.clone(),
                };
                send(p, TwistStamped { header, twist }, "cmd_vel")
            }
        }
    }

    /// Publish the path (transient local).
    pub fn publish_path(&self, path: NavPath) -> anyhow::Result<()> {
        send(&self.path, path, "controller/path")
    }

    /// Publish an update's signals in [`SIGNAL_TOPICS`]' order, whether it
    /// is settled, and its reference point Y_r(θ) with heading ψ_r(θ).
    pub fn publish_signals(
        &self,
        values: [f64; 5],
        settled: bool,
        reference: PoseStamped,
    ) -> anyhow::Result<()> {
        for ((p, v), name) in self.signals.iter().zip(values).zip(SIGNAL_TOPICS) {
            send(p, Float64 { data: v }, name)?;
        }
        send(&self.settled, Bool { data: settled }, "controller/settled")?;
        send(&self.reference, reference, "controller/reference")
    }
}
