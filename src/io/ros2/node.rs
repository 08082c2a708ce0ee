//! The twin's ROS 2 node: one DDS participant on a domain, the `cmd_vel`
//! subscription and the state publishers. The caller polls
//! [`Bridge::take_commands`] once per control period (no event loop, no
//! spinner thread) and publishes the state it steps to.

use std::collections::HashMap;

use anyhow::{Context as _, anyhow};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
    gid::Gid,
    message_info::MessageInfo,
    qos::{Durability, History, Reliability, WhenFull},
};
use serde::Serialize;

use super::msg::{
    Clock, JointState, Odometry, PoseStamped, StringMsg, TFMessage, Time, Twist, TwistStamped,
};
use super::qos::TopicQos;
use super::robot::{joint_state, mocap_pose, static_transforms, urdf, wheel_transforms};
use super::topics;
use super::{Frames, ground_truth, odom_transform, odometry};
use crate::model::geometry::Pose as PlanarPose;
use crate::model::robot::Robot;
use crate::sim::live::LiveState;

/// The node's name on the graph.
pub const NODE_NAME: &str = "garcia_twin";

/// The highest domain id ROS 2 allows on Linux (the RTPS port formula's limit).
pub const MAX_DOMAIN_ID: u16 = 232;

/// Where the node lives on the network.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeConfig {
    /// DDS domain id (`ROS_DOMAIN_ID`).
    pub domain: u16,
    /// Absolute namespace, "" for none (`/robot1`).
    pub namespace: String,
    /// Publish `/clock` (the node's stamps are then simulated time).
    pub clock: bool,
    /// `cmd_vel` is `geometry_msgs/TwistStamped` (true) or `Twist` (false);
    /// None: the type of the first publisher discovered on it.
    pub stamped: Option<bool>,
    /// Use only the interface of this address for multicast and announce
    /// only it in discovery (RustDDS's `with_only_networks`); None: every
    /// multicast-capable interface.
    pub interface: Option<std::net::IpAddr>,
}

/// Join DDS domain `domain` (only on `interface` when given: RustDDS's
/// `with_only_networks`) and create the node `name` in `namespace` ("" for
/// none), with neither rosout nor parameter services: the nodes of this
/// bridge have no parameters to serve.
pub(super) fn open_node(
    domain: u16,
    interface: Option<std::net::IpAddr>,
    namespace: &str,
    name: &str,
) -> anyhow::Result<(Context, Node)> {
    let err = |e: &dyn std::fmt::Display| anyhow!("cannot join DDS domain {domain}: {e}");
    let context = match interface {
        None => {
            Context::with_options(ContextOptions::new().domain_id(domain)).map_err(|e| err(&e))?
        }
        Some(ip) => {
            let dp = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain)
                .with_only_networks([ip])
                .build()
                .map_err(|e| err(&e))?;
            Context::from_domain_participant(dp).map_err(|e| err(&e))?
        }
    };
    let ns = if namespace.is_empty() { "/" } else { namespace };
    let node_name =
        NodeName::new(ns, name).map_err(|e| anyhow!("`{ns}` is not a ROS 2 namespace: {e}"))?;
    let options = NodeOptions::new()
        .enable_rosout(false)
        .start_parameter_services(false);
    let node = context
        .new_node(node_name, options)
        .map_err(|e| anyhow!("cannot create the ROS 2 node: {e}"))?;
    Ok((context, node))
}

/// The DDS type name of `geometry_msgs/TwistStamped` (what discovery reports).
const TWIST_STAMPED_DDS: &str = "geometry_msgs::msg::dds_::TwistStamped_";
/// The DDS type name of `geometry_msgs/Twist`.
const TWIST_DDS: &str = "geometry_msgs::msg::dds_::Twist_";

/// The `cmd_vel` subscription, of either type, or none yet while the type
/// waits for a publisher to be discovered.
enum CmdVel {
    Detecting,
    Twist(Subscription<Twist>),
    Stamped(Subscription<TwistStamped>),
}

/// One `cmd_vel` message: its Twist, its stamp (a TwistStamped's), and who
/// sent it with which sequence number.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The command.
    pub twist: Twist,
    /// The header's stamp of a TwistStamped (None for a Twist).
    pub stamp: Option<Time>,
}

/// What arrived on `cmd_vel` since the last call.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Commands {
    /// The messages taken, in order; an undecodable payload is an `Err`
    /// with the reason.
    pub messages: Vec<Result<Received, String>>,
    /// Messages the publishers sent since the last call, by their sequence
    /// numbers (more than were taken when the reader's queue overflowed).
    pub sent: u64,
    /// Something about `cmd_vel`'s publishers worth a warning (a publisher
    /// of the other type).
    pub warning: Option<String>,
}

impl CmdVel {
    /// The next message, if one has arrived.
    fn take(&self) -> Result<Option<(Received, MessageInfo)>, String> {
        let r = match self {
            CmdVel::Detecting => Ok(None),
            CmdVel::Twist(s) => s
                .take()
                .map(|m| m.map(|(twist, i)| (Received { twist, stamp: None }, i))),
            CmdVel::Stamped(s) => s.take().map(|m| {
                m.map(|(t, i)| {
                    let r = Received {
                        twist: t.twist,
                        stamp: Some(t.header.stamp),
                    };
                    (r, i)
                })
            }),
        };
        r.map_err(|e| format!("an undecodable cmd_vel message: {e}"))
    }
}

/// The node, its subscription and publishers.
pub struct Bridge {
    // Dropped last: the node's entities belong to its participant.
    context: Context,
    node: Node,
    cmd_vel: CmdVel,
    cmd_topic: Name,
    pubs: Publishers,
    frames: Frames,
    /// Last sequence number seen of each `cmd_vel` publisher (bounded: a
    /// few publishers, cleared past [`MAX_TRACKED_PUBLISHERS`]).
    last_seq: HashMap<Gid, i64>,
    /// Calls of [`Bridge::take_commands`] so far.
    calls: u64,
}

/// Every this many calls [`Bridge::take_commands`] looks for publishers of
/// the other `cmd_vel` type.
const GRAPH_CHECK_CALLS: u64 = 50;

/// Publishers whose sequence numbers [`Bridge`] tracks at most.
const MAX_TRACKED_PUBLISHERS: usize = 64;

/// The node's publishers.
struct Publishers {
    odom: Publisher<Odometry>,
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    truth: Publisher<PoseStamped>,
    mocap: Publisher<PoseStamped>,
    joints: Publisher<JointState>,
    description: Publisher<StringMsg>,
    clock: Option<Publisher<Clock>>,
}

/// The ros2-client profile of a [`TopicQos`]. A reliable writer waits at
/// most 10 ms for a full send window, so a stalled reader cannot stall the
/// real-time loop.
pub(super) fn profile(q: TopicQos) -> QosProfile {
    let base = QosProfile::publisher_default();
    QosProfile {
        reliability: if q.reliable {
            Reliability::Reliable {
                when_full: WhenFull::Wait(std::time::Duration::from_millis(10)),
            }
        } else {
            Reliability::BestEffort
        },
        durability: if q.transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        history: History::KeepLast { depth: q.depth },
        ..base
    }
}

/// A topic of the node under its namespace (`/robot1/cmd_vel`), or
/// absolute (`/clock`).
pub(super) fn topic_name(namespace: &str, topic: &str) -> anyhow::Result<Name> {
    let full = if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("{namespace}/{topic}")
    };
    Name::parse(&full).map_err(|e| anyhow!("`{full}` is not a ROS 2 topic name: {e}"))
}

/// Topic `topic` under namespace `ns`, of type `package/msg/type_name`, with QoS `q`.
pub(super) fn create_topic(
    node: &mut Node,
    ns: &str,
    topic: &str,
    package: &str,
    type_name: &str,
    q: TopicQos,
) -> anyhow::Result<ros2_client::dds::rustdds::Topic> {
    let name = topic_name(ns, topic)?;
    node.create_topic(&name, MessageTypeName::new(package, type_name), &profile(q))
        .map_err(|e| anyhow!("cannot create the topic {name}: {e}"))
}

/// A publisher of topic `t` under `ns`, with its type and QoS.
fn make_publisher<M: Serialize>(
    node: &mut Node,
    ns: &str,
    t: &topics::Topic,
) -> anyhow::Result<Publisher<M>> {
    let topic = create_topic(node, ns, t.name, t.package, t.type_name, t.qos)?;
    publisher(node, &topic).with_context(|| format!("cannot create the {} endpoint", t.name))
}

impl Publishers {
    fn new(node: &mut Node, ns: &str, clock: bool) -> anyhow::Result<Self> {
        Ok(Self {
            odom: make_publisher(node, ns, &topics::ODOM)?,
            tf: make_publisher(node, ns, &topics::TF)?,
            tf_static: make_publisher(node, ns, &topics::TF_STATIC)?,
            truth: make_publisher(node, ns, &topics::GROUND_TRUTH)?,
            mocap: make_publisher(node, ns, &topics::MOCAP)?,
            joints: make_publisher(node, ns, &topics::JOINT_STATES)?,
            description: make_publisher(node, ns, &topics::ROBOT_DESCRIPTION)?,
            clock: match clock {
                true => Some(make_publisher(node, ns, &topics::CLOCK)?),
                false => None,
            },
        })
    }
}

impl Bridge {
    /// Join domain `cfg.domain` and create the node and its topics for
    /// `robot` (whose URDF and fixed transforms are published at once, latched).
    pub fn new(cfg: &BridgeConfig, robot: &Robot) -> anyhow::Result<Self> {
        let (context, mut node) = open_node(cfg.domain, cfg.interface, &cfg.namespace, NODE_NAME)?;
        let ns = cfg.namespace.as_str();
        let pubs = Publishers::new(&mut node, ns, cfg.clock)?;
        let mut bridge = Self {
            context,
            node,
            cmd_vel: CmdVel::Detecting,
            cmd_topic: topic_name(ns, topics::CMD_VEL.name)?,
            pubs,
            frames: Frames {
                prefix: ns.trim_start_matches('/').to_string(),
            },
            last_seq: HashMap::new(),
            calls: 0,
        };
        if let Some(stamped) = cfg.stamped {
            bridge.subscribe(stamped)?;
        }
        let f = &bridge.frames;
        let p = &bridge.pubs;
        send(
            &p.description,
            StringMsg {
                data: urdf(robot, f),
            },
            "robot_description",
        )?;
        let fixed = static_transforms(robot, Time::default(), f);
        send(&p.tf_static, fixed, "tf_static")?;
        Ok(bridge)
    }

    /// Subscribe to `cmd_vel` as a TwistStamped (`stamped`) or a Twist.
    fn subscribe(&mut self, stamped: bool) -> anyhow::Result<()> {
        let c = topics::CMD_VEL;
        let ty = if stamped { "TwistStamped" } else { c.type_name };
        let q = profile(c.qos);
        let t = self
            .node
            .create_topic(&self.cmd_topic, MessageTypeName::new(c.package, ty), &q)
            .map_err(|e| anyhow!("cannot create the topic {}: {e}", self.cmd_topic))?;
        let err = "cannot create the cmd_vel endpoint";
        self.cmd_vel = if stamped {
            CmdVel::Stamped(self.node.create_subscription(&t, None).context(err)?)
        } else {
            CmdVel::Twist(self.node.create_subscription(&t, None).context(err)?)
        };
        Ok(())
    }

    /// The DDS type names of the publishers discovered on `cmd_vel`.
    fn publisher_types(&self) -> Vec<String> {
        let dds_name = format!("rt{}", self.cmd_topic);
        let writers = self.context.domain_participant().discovered_writers();
        writers
            .into_iter()
            .map(|w| w.publication_topic_data)
            .filter(|d| d.topic_name == dds_name)
            .map(|d| d.type_name)
            .collect()
    }

    /// While `cmd_vel`'s type is unknown: the type of the first publisher of
    /// a Twist or TwistStamped discovered on it (Some(true) for
    /// TwistStamped); an `Err` names a publisher of another type.
    fn discovered_type(&self) -> Result<Option<bool>, String> {
        let types = self.publisher_types();
        for t in &types {
            match t.as_str() {
                TWIST_STAMPED_DDS => return Ok(Some(true)),
                TWIST_DDS => return Ok(Some(false)),
                _ => {}
            }
        }
        match types.first() {
            None => Ok(None),
            Some(other) => Err(format!(
                "a publisher of {other} on {}: cmd_vel takes geometry_msgs/Twist or TwistStamped",
                self.cmd_topic
            )),
        }
    }

    /// Once subscribed: a publisher on `cmd_vel` of another type than the
    /// one taken (its messages do not reach the node), if there is one.
    fn mismatched_publisher(&self) -> Result<(), String> {
        let ours = match self.cmd_vel {
            CmdVel::Detecting => return Ok(()),
            CmdVel::Twist(_) => TWIST_DDS,
            CmdVel::Stamped(_) => TWIST_STAMPED_DDS,
        };
        match self.publisher_types().into_iter().find(|t| t != ours) {
            None => Ok(()),
            Some(other) => Err(format!(
                "a publisher of {other} on {}, which is taken as {ours} (the first publisher's \
                 type, or --stamped): its messages do not reach the twin",
                self.cmd_topic
            )),
        }
    }

    /// Which type `cmd_vel` is taken as: "Twist", "TwistStamped", or None
    /// while waiting for a publisher to tell.
    pub fn cmd_vel_type(&self) -> Option<&'static str> {
        match self.cmd_vel {
            CmdVel::Detecting => None,
            CmdVel::Twist(_) => Some("geometry_msgs/Twist"),
            CmdVel::Stamped(_) => Some("geometry_msgs/TwistStamped"),
        }
    }

    /// The `cmd_vel` messages that arrived since the last call, at most
    /// `max` (a flood waits for the next call instead of starving the
    /// loop). While the type is being detected, looks at the discovered
    /// publishers first; `Err` is a publisher of a wrong type or a failed
    /// subscription, both worth a warning, never a stop.
    pub fn take_commands(&mut self, max: usize) -> Result<Commands, String> {
        if let CmdVel::Detecting = self.cmd_vel {
            match self.discovered_type()? {
                Some(stamped) => self.subscribe(stamped).map_err(|e| format!("{e:#}"))?,
                None => return Ok(Commands::default()),
            }
        }
        // The graph once a second at 50 Hz: a publisher that joined later with the other type.
        self.calls += 1;
        let mut out = Commands::default();
        if self.calls.is_multiple_of(GRAPH_CHECK_CALLS) {
            out.warning = self.mismatched_publisher().err();
        }
        while out.messages.len() < max {
            match self.cmd_vel.take() {
                Ok(Some((m, info))) => {
                    out.sent += self.count_sent(&info);
                    out.messages.push(Ok(m));
                }
                Ok(None) => break,
                Err(e) => {
                    out.sent += 1;
                    out.messages.push(Err(e));
                }
            }
        }
        Ok(out)
    }

    /// How many messages its publisher sent up to this one since the last
    /// one taken from it (1 when none was lost).
    fn count_sent(&mut self, info: &MessageInfo) -> u64 {
        let seq = info.sequence_number();
        if self.last_seq.len() >= MAX_TRACKED_PUBLISHERS {
            self.last_seq.clear();
        }
        let before = self.last_seq.insert(info.publisher_gid(), seq);
        match before {
            Some(b) if seq > b => (seq - b) as u64,
            _ => 1,
        }
    }

    /// Publish `odom`, `tf` (odom → base_link and the wheels),
    /// `joint_states` and `ground_truth/pose` of `s`, stamped `stamp`.
    pub fn publish_state(&self, robot: &Robot, s: &LiveState, stamp: Time) -> anyhow::Result<()> {
        let (f, p) = (&self.frames, &self.pubs);
        send(&p.odom, odometry(s, stamp, f), "odom")?;
        let mut tf = odom_transform(s, stamp, f);
        tf.transforms.extend(wheel_transforms(robot, s, stamp, f));
        send(&p.tf, tf, "tf")?;
        send(&p.joints, joint_state(s, stamp), "joint_states")?;
        send(&p.truth, ground_truth(s, stamp), "ground_truth/pose")
    }

    /// Publish a pose sensor's measurement on `mocap/pose`, stamped with
    /// the instant it was taken.
    pub fn publish_mocap(&self, measured: PlanarPose, taken: Time) -> anyhow::Result<()> {
        send(&self.pubs.mocap, mocap_pose(measured, taken), "mocap/pose")
    }

    /// Publish `/clock` at `t` (nothing without [`BridgeConfig::clock`]).
    pub fn publish_clock(&self, t: Time) -> anyhow::Result<()> {
        match &self.pubs.clock {
            Some(p) => send(p, Clock { clock: t }, "/clock"),
            None => Ok(()),
        }
    }
}

pub(super) fn publisher<M: Serialize>(
    node: &mut Node,
    topic: &ros2_client::dds::rustdds::Topic,
) -> anyhow::Result<Publisher<M>> {
    node.create_publisher(topic, None)
        .map_err(|e| anyhow!("{e}"))
}

pub(super) fn send<M: Serialize>(p: &Publisher<M>, m: M, topic: &str) -> anyhow::Result<()> {
    p.publish(m)
        .map_err(|e| anyhow!("cannot publish on {topic}: {e}"))
}
