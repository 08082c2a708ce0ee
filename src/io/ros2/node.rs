//! The twin's ROS 2 node: one DDS participant on a domain, the `cmd_vel`
//! subscription and the state publishers. The caller polls
//! [`Bridge::take_commands`] once per control period (no event loop, no
//! spinner thread) and publishes the state it steps to.

use anyhow::{Context as _, anyhow};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
    qos::{Durability, History, Reliability, WhenFull},
};
use serde::Serialize;

use super::msg::{Clock, Odometry, PoseStamped, TFMessage, Time, Twist, TwistStamped};
use super::qos::{self, TopicQos};
use super::{Frames, ground_truth, odom_transform, odometry};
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
    /// `cmd_vel` is `geometry_msgs/TwistStamped` instead of `Twist`.
    pub stamped: bool,
}

/// The `cmd_vel` subscription, of either type.
enum CmdVel {
    Twist(Subscription<Twist>),
    Stamped(Subscription<TwistStamped>),
}

impl CmdVel {
    /// The next message's Twist, if one has arrived.
    fn take(&self) -> Result<Option<Twist>, String> {
        let r = match self {
            CmdVel::Twist(s) => s.take().map(|m| m.map(|(t, _)| t)),
            CmdVel::Stamped(s) => s.take().map(|m| m.map(|(t, _)| t.twist)),
        };
        r.map_err(|e| format!("an undecodable cmd_vel message: {e}"))
    }
}

/// The node, its subscription and publishers.
pub struct Bridge {
    // Dropped last: the node's entities belong to its participant.
    _context: Context,
    _node: Node,
    cmd_vel: CmdVel,
    odom: Publisher<Odometry>,
    tf: Publisher<TFMessage>,
    truth: Publisher<PoseStamped>,
    clock: Option<Publisher<Clock>>,
    frames: Frames,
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

impl Bridge {
    /// Join domain `cfg.domain` and create the node and its topics.
    pub fn new(cfg: &BridgeConfig) -> anyhow::Result<Self> {
        let context = Context::with_options(ContextOptions::new().domain_id(cfg.domain))
            .map_err(|e| anyhow!("cannot join DDS domain {}: {e}", cfg.domain))?;
        let ns = if cfg.namespace.is_empty() {
            "/"
        } else {
            &cfg.namespace
        };
        let name = NodeName::new(ns, NODE_NAME)
            .map_err(|e| anyhow!("`{ns}` is not a ROS 2 namespace: {e}"))?;
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let mut node = context
            .new_node(name, options)
            .map_err(|e| anyhow!("cannot create the ROS 2 node: {e}"))?;
        let ns = cfg.namespace.as_str();
        let topic = |t: &str, pkg: &str, ty: &str, q: TopicQos| {
            let name = topic_name(ns, t)?;
            let topic = node
                .create_topic(&name, MessageTypeName::new(pkg, ty), &profile(q))
                .map_err(|e| anyhow!("cannot create the topic {name}: {e}"))?;
            anyhow::Ok(topic)
        };
        let cmd_type = if cfg.stamped { "TwistStamped" } else { "Twist" };
        let t_cmd = topic("cmd_vel", "geometry_msgs", cmd_type, qos::DEFAULT)?;
        let t_odom = topic("odom", "nav_msgs", "Odometry", qos::DEFAULT)?;
        let t_tf = topic("tf", "tf2_msgs", "TFMessage", qos::TF)?;
        let t_truth = topic(
            "ground_truth/pose",
            "geometry_msgs",
            "PoseStamped",
            qos::DEFAULT,
        )?;
        let t_clock = topic("/clock", "rosgraph_msgs", "Clock", qos::CLOCK)?;
        let err = |what: &str| format!("cannot create the {what} endpoint");
        let cmd_vel = if cfg.stamped {
            CmdVel::Stamped(
                node.create_subscription(&t_cmd, None)
                    .with_context(|| err("cmd_vel"))?,
            )
        } else {
            CmdVel::Twist(
                node.create_subscription(&t_cmd, None)
                    .with_context(|| err("cmd_vel"))?,
            )
        };
        let odom = publisher(&mut node, &t_odom).with_context(|| err("odom"))?;
        let tf = publisher(&mut node, &t_tf).with_context(|| err("tf"))?;
        let truth = publisher(&mut node, &t_truth).with_context(|| err("ground_truth/pose"))?;
        let clock = match cfg.clock {
            true => Some(publisher(&mut node, &t_clock).with_context(|| err("/clock"))?),
            false => None,
        };
        Ok(Self {
            _context: context,
            _node: node,
            cmd_vel,
            odom,
            tf,
            truth,
            clock,
            frames: Frames {
                prefix: ns.trim_start_matches('/').to_string(),
            },
        })
    }

    /// The `cmd_vel` messages that arrived since the last call, at most
    /// `max` (a flood waits for the next call instead of starving the
    /// loop); a payload that does not decode as a Twist is an `Err` with
    /// the reason.
    pub fn take_commands(&self, max: usize) -> Vec<Result<Twist, String>> {
        let mut out = Vec::new();
        while out.len() < max {
            match self.cmd_vel.take() {
                Ok(Some(twist)) => out.push(Ok(twist)),
                Ok(None) => break,
                Err(e) => out.push(Err(e)),
            }
        }
        out
    }

    /// Publish `odom`, `tf` and `ground_truth/pose` of `s`, stamped `stamp`.
    pub fn publish_state(&self, s: &LiveState, stamp: Time) -> anyhow::Result<()> {
        let f = &self.frames;
        send(&self.odom, odometry(s, stamp, f), "odom")?;
        send(&self.tf, odom_transform(s, stamp, f), "tf")?;
        send(&self.truth, ground_truth(s, stamp), "ground_truth/pose")
    }

    /// Publish `/clock` at `t` (nothing without [`BridgeConfig::clock`]).
    pub fn publish_clock(&self, t: Time) -> anyhow::Result<()> {
        match &self.clock {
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
