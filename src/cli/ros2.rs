//! `garcia-twin ros2`: the twin on a ROS 2 network (docs/ros2.md).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

use super::output::{errln, outln};
use super::{flags, load_scenario};
use crate::interrupt;
use crate::io::ros2::control_node::ControlBridgeConfig;
use crate::io::ros2::node::{BridgeConfig, MAX_DOMAIN_ID};
use crate::studies::ros2_control::{self, ControlOptions};
use crate::studies::ros2_sim::{self, SimOptions};

#[derive(Debug, Clone, Args)]
pub struct Ros2Args {
    #[command(subcommand)]
    pub command: Ros2Command,
}

/// The ROS 2 nodes.
#[derive(Debug, Clone, Subcommand)]
pub enum Ros2Command {
    /// The scenario's twin as a ROS 2 robot: takes cmd_vel, publishes odom, tf, ground_truth/pose.
    Sim(Ros2SimArgs),
    /// The scenario's controller as a ROS 2 node: takes the pose, publishes cmd_vel, its path and signals.
    Control(Ros2ControlArgs),
}

#[derive(Debug, Clone, Args)]
pub struct Ros2SimArgs {
    /// Scenario file: the robot, floor and arena [default: scenarios/paper_table1.toml].
    pub scenario: Option<PathBuf>,
    /// Namespace of the topics (`robot1`: /robot1/cmd_vel; frames robot1/odom, robot1/base_link).
    #[arg(long, value_name = "NS")]
    pub namespace: Option<String>,
    /// DDS domain id, 0 to 232 [default: ROS_DOMAIN_ID, else 0].
    #[arg(long, value_name = "ID")]
    pub domain: Option<String>,
    /// Run as fast as possible on simulated time and publish /clock.
    #[arg(long)]
    pub sim_time: bool,
    /// Take cmd_vel as geometry_msgs/TwistStamped (Jazzy's Nav2 default) instead of Twist.
    #[arg(long)]
    pub stamped: bool,
    /// Stop after this much simulated time [s] [default: run until Ctrl-C or SIGTERM].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Control and publishing rate [Hz] [default: 50, diff_drive_controller's publish_rate].
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// With --sim-time: step one period per cmd_vel received (at most 0.5 s of wall time each).
    #[arg(long, requires = "sim_time")]
    pub lockstep: bool,
}

#[derive(Debug, Clone, Args)]
pub struct Ros2ControlArgs {
    /// Scenario file: the path, v_d, the law and its rate [default: scenarios/paper_table1.toml].
    pub scenario: Option<PathBuf>,
    /// Namespace of the topics (`robot1`: /robot1/cmd_vel, /robot1/mocap/pose).
    #[arg(long, value_name = "NS")]
    pub namespace: Option<String>,
    /// DDS domain id, 0 to 232 [default: ROS_DOMAIN_ID, else 0].
    #[arg(long, value_name = "ID")]
    pub domain: Option<String>,
    /// Pose topic: `odom` (nav_msgs/Odometry) or any other name (geometry_msgs/PoseStamped).
    #[arg(long, value_name = "TOPIC", default_value = "mocap/pose")]
    pub pose_topic: String,
    /// Publish cmd_vel as geometry_msgs/TwistStamped instead of Twist.
    #[arg(long)]
    pub stamped: bool,
    /// Follow /clock (use_sim_time) instead of the wall clock.
    #[arg(long)]
    pub sim_time: bool,
    /// Stop after this much of the law's time, from its first update [s] [default: the scenario's].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// A pose older than this stops the robot (zero cmd_vel) [s].
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.5,
        allow_negative_numbers = true
    )]
    pub pose_timeout: f64,
    #[command(flatten)]
    pub settle: super::common::SettleArgs,
}

pub(super) fn cmd_ros2(a: &Ros2Args) -> anyhow::Result<ExitCode> {
    match &a.command {
        Ros2Command::Sim(s) => cmd_sim(s),
        Ros2Command::Control(c) => cmd_control(c),
    }
}

fn cmd_sim(a: &Ros2SimArgs) -> anyhow::Result<ExitCode> {
    let f = flags();
    let duration = a
        .duration
        .map(|d| f.positive("--duration", d))
        .transpose()?;
    let rate_hz = f.positive("--rate", a.rate.unwrap_or(ros2_sim::RATE_HZ))?;
    let domain = domain_of(a.domain.as_deref())?;
    let namespace = namespace(a.namespace.as_deref().unwrap_or(""))?;
    let sc = load_scenario(a.scenario.as_deref(), None, None)?;
    let opts = SimOptions {
        bridge: BridgeConfig {
            domain,
            namespace: namespace.clone(),
            clock: a.sim_time,
            stamped: a.stamped,
        },
        sim_time: a.sim_time,
        duration,
        rate_hz,
        lockstep: a.lockstep,
    };
    let ns = if namespace.is_empty() {
        "/"
    } else {
        &namespace
    };
    let pace = match (a.sim_time, a.lockstep) {
        (true, true) => "simulated time, /clock, lockstep with cmd_vel",
        (true, false) => "simulated time, /clock",
        _ => "real time",
    };
    errln!(
        "ros2 sim: {} on domain {domain}, namespace {ns}, {pace}",
        sc.name
    );
    let stop = interrupt::install();
    let rep = ros2_sim::run(&sc, &opts, stop, &mut |w| errln!("warning: {w}"))?;
    outln!(
        "ros2 sim: {:.2} s simulated in {:.2} s, {} cmd_vel taken, {} ignored, {} timeouts, {} late periods",
        rep.sim_seconds,
        rep.wall_seconds,
        rep.commands,
        rep.bad_commands,
        rep.timeouts,
        rep.late_periods
    );
    if a.lockstep {
        outln!(
            "ros2 sim: lockstep: {} periods stepped without a fresh cmd_vel",
            rep.lockstep_timeouts
        );
    }
    // Stopped by a signal on request: the normal end of a node without --duration.
    Ok(ExitCode::SUCCESS)
}

/// The domain: `--domain`, else `ROS_DOMAIN_ID`, else 0.
fn domain_of(flag: Option<&str>) -> anyhow::Result<u16> {
    let env = std::env::var("ROS_DOMAIN_ID").ok();
    Ok(match (flag, env.as_deref()) {
        (Some(d), _) => domain_id("--domain", d)?,
        (None, Some(d)) if !d.trim().is_empty() => domain_id("ROS_DOMAIN_ID", d)?,
        _ => 0,
    })
}

fn cmd_control(a: &Ros2ControlArgs) -> anyhow::Result<ExitCode> {
    let f = flags();
    let settle_tol = a.settle.checked()?;
    let pose_timeout = f.positive("--pose-timeout", a.pose_timeout)?;
    let domain = domain_of(a.domain.as_deref())?;
    let namespace = namespace(a.namespace.as_deref().unwrap_or(""))?;
    let pose_topic = pose_topic(&a.pose_topic)?;
    let sc = load_scenario(a.scenario.as_deref(), None, None)?;
    let duration = f.positive("--duration", a.duration.unwrap_or(sc.duration))?;
    let odometry = pose_topic.rsplit('/').next() == Some("odom");
    let opts = ControlOptions {
        bridge: ControlBridgeConfig {
            domain,
            namespace: namespace.clone(),
            pose_topic: pose_topic.clone(),
            odometry,
            stamped: a.stamped,
            sim_time: a.sim_time,
        },
        duration,
        pose_timeout,
        settle_tol,
    };
    let ns = if namespace.is_empty() {
        "/"
    } else {
        &namespace
    };
    let kind = if odometry { "Odometry" } else { "PoseStamped" };
    let pace = if a.sim_time {
        "/clock"
    } else {
        "the wall clock"
    };
    errln!(
        "ros2 control: {} ({}) on domain {domain}, namespace {ns}, pose from {pose_topic} ({kind}), on {pace}",
        sc.name,
        sc.law.kind()
    );
    let stop = interrupt::install();
    let out = ros2_control::run(&sc, &opts, stop, &mut |w| errln!("warning: {w}"))?;
    let st = &out.stats;
    errln!(
        "ros2 control: {} updates, {} zero commands in {} outages, {} poses taken, {} ignored, {} resent, {:.2} s",
        st.updates,
        st.stops,
        st.outages,
        st.poses,
        st.bad_poses,
        st.resent,
        st.wall_seconds
    );
    let v = crate::sim::experiment::summary_json(&sc, &out.report, None);
    outln!("{}", serde_json::to_string(&v)?);
    Ok(ExitCode::SUCCESS)
}

/// A topic name: tokens of letters, digits and `_` separated by `/`
/// (relative to the namespace, or absolute with a leading `/`).
fn pose_topic(s: &str) -> anyhow::Result<String> {
    let body = s.trim().strip_prefix('/').unwrap_or(s.trim());
    let ok = |t: &str| {
        t.chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if !body.is_empty() && body.split('/').all(ok) {
        Ok(s.trim().to_string())
    } else {
        Err(flags()
            .err(
                "--pose-topic",
                format!(
                    "`{}` is not a ROS 2 topic name: names of letters, digits and _ \
                     (not starting with a digit) separated by /",
                    s.escape_debug()
                ),
            )
            .into())
    }
}

/// A DDS domain id: a whole number from 0 to 232.
fn domain_id(key: &str, s: &str) -> anyhow::Result<u16> {
    match s.trim().parse::<u16>() {
        Ok(d) if d <= MAX_DOMAIN_ID => Ok(d),
        _ => Err(flags()
            .err(
                key,
                format!(
                    "`{}` is not a DDS domain id: a whole number from 0 to {MAX_DOMAIN_ID}",
                    s.escape_debug()
                ),
            )
            .into()),
    }
}

/// A ROS 2 namespace made absolute (`robot1` → `/robot1`; "" or `/` → none):
/// tokens of letters, digits and `_`, not starting with a digit, no `__`.
fn namespace(s: &str) -> anyhow::Result<String> {
    let body = s.trim().trim_start_matches('/');
    if body.is_empty() {
        return Ok(String::new());
    }
    let ok = |t: &str| {
        t.chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && !t.contains("__")
    };
    if body.split('/').all(ok) {
        Ok(format!("/{body}"))
    } else {
        Err(flags()
            .err(
                "--namespace",
                format!(
                    "`{}` is not a ROS 2 namespace: names of letters, digits and _ \
                     (not starting with a digit) separated by /",
                    s.escape_debug()
                ),
            )
            .into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_and_namespace_are_checked_in_words() {
        assert_eq!(domain_id("--domain", " 42 ").unwrap(), 42);
        for bad in ["233", "-1", "x", "1.5"] {
            let e = domain_id("--domain", bad).unwrap_err().to_string();
            assert!(e.contains("--domain") && e.contains("0 to 232"), "{e}");
        }
        assert_eq!(namespace("robot1").unwrap(), "/robot1");
        assert_eq!(namespace("/a/b_2").unwrap(), "/a/b_2");
        assert_eq!(namespace("/").unwrap(), "");
        for bad in ["1robot", "a//b", "a/", "a-b", "a__b"] {
            let e = namespace(bad).unwrap_err().to_string();
            assert!(
                e.contains("--namespace") && e.contains("not a ROS 2 namespace"),
                "{e}"
            );
        }
    }
}
