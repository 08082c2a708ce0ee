//! `garcia-twin ros2`: the twin on a ROS 2 network (docs/ros2.md).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

use super::output::{errln, outln};
use super::{flags, load_scenario};
use crate::interrupt;
use crate::io::ros2::control_node::ControlBridgeConfig;
use crate::io::ros2::node::MAX_DOMAIN_ID;
use crate::studies::ros2_control::{self, ControlOptions};
use crate::studies::ros2_sim::{self, RobotSpec, SimOptions};

mod shadow;
pub use shadow::Ros2ShadowArgs;

#[derive(Debug, Clone, Args)]
pub struct Ros2Args {
    #[command(subcommand)]
    pub command: Ros2Command,
}

/// The ROS 2 nodes.
#[derive(Debug, Clone, Subcommand)]
pub enum Ros2Command {
    /// Scenarios' twins as ROS 2 robots: take cmd_vel, publish odom, tf, joint_states, mocap/pose, ...
    Sim(Ros2SimArgs),
    /// A live twin beside a real robot: its commands drive the twin, its pose re-anchors it; twin/divergence alarms.
    Shadow(Ros2ShadowArgs),
    /// The scenario's controller as a ROS 2 node: takes the pose, publishes cmd_vel, its path and signals.
    Control(Ros2ControlArgs),
}

#[derive(Debug, Clone, Args)]
pub struct Ros2SimArgs {
    /// Scenario files, one robot each: the robot, floor, arena and pose sensor [default: scenarios/paper_table1.toml].
    pub scenarios: Vec<PathBuf>,
    /// Namespaces of the robots' topics, comma-separated, one per scenario (`robot1`: /robot1/cmd_vel; frames robot1/odom, robot1/base_link) [default: none for one robot, robot1,robot2,... for several].
    #[arg(long, value_name = "NS[,NS...]")]
    pub namespace: Option<String>,
    /// DDS domain id, 0 to 232 [default: ROS_DOMAIN_ID, else 0].
    #[arg(long, value_name = "ID")]
    pub domain: Option<String>,
    /// Keep DDS to the interface of this address (multicast and discovery announcements) [default: every interface].
    #[arg(long, value_name = "ADDR")]
    pub interface: Option<String>,
    /// Run as fast as possible on simulated time and publish /clock.
    #[arg(long)]
    pub sim_time: bool,
    /// Take cmd_vel as geometry_msgs/TwistStamped (Jazzy's Nav2 default) [default: the type of the first publisher discovered].
    #[arg(long)]
    pub stamped: bool,
    /// Stop after this much simulated time [s] [default: run until Ctrl-C or SIGTERM].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Control and publishing rate [Hz], on run's scheduler (each period ends at the first physics step at or after its instant) [default: 50, diff_drive_controller's publish_rate].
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
        Ros2Command::Shadow(s) => shadow::cmd_shadow(s),
        Ros2Command::Control(c) => cmd_control(c),
    }
}

fn cmd_sim(a: &Ros2SimArgs) -> anyhow::Result<ExitCode> {
    let f = flags();
    let duration = a
        .duration
        .map(|d| f.positive("--duration", d))
        .transpose()?;
    let domain = domain_arg(a.domain.as_deref())?;
    let paths: Vec<Option<&std::path::Path>> = match a.scenarios.is_empty() {
        true => vec![None],
        false => a.scenarios.iter().map(|p| Some(p.as_path())).collect(),
    };
    let namespaces = namespaces(a.namespace.as_deref(), paths.len())?;
    let scenarios = paths
        .iter()
        .map(|p| load_scenario(*p, None, None))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // The rate against the physics clock, before any banner or DDS.
    crate::model::clock::Ticker::new(scenarios[0].clock(), opts_rate(a)?)
        .map_err(|e| flags().err("--rate", e))?;
    let robots: Vec<RobotSpec> = scenarios
        .iter()
        .zip(&namespaces)
        .map(|(scenario, ns)| RobotSpec {
            scenario,
            namespace: ns,
        })
        .collect();
    let opts = SimOptions {
        domain,
        stamped: a.stamped.then_some(true),
        interface: a.interface.as_deref().map(interface).transpose()?,
        rate_hz: opts_rate(a)?,
        sim_time: a.sim_time,
        duration,
        lockstep: a.lockstep,
    };
    let pace = match (a.sim_time, a.lockstep) {
        (true, true) => "simulated time, /clock, lockstep with cmd_vel",
        (true, false) => "simulated time, /clock",
        _ => "real time",
    };
    for r in &robots {
        let ns = if r.namespace.is_empty() {
            "/"
        } else {
            r.namespace
        };
        errln!(
            "ros2 sim: {} on domain {domain}, namespace {ns}, {pace}",
            r.scenario.name
        );
    }
    let stop = interrupt::install();
    let rep = ros2_sim::run(&robots, &opts, stop, &mut |w| errln!("warning: {w}"))?;
    print_report(&rep);
    if a.lockstep {
        outln!(
            "ros2 sim: lockstep: {} periods stepped without a fresh cmd_vel",
            rep.lockstep_timeouts
        );
    }
    // Stopped by a signal on request: the normal end of a node without --duration.
    Ok(ExitCode::SUCCESS)
}

/// `--rate`, positive, else [`ros2_sim::RATE_HZ`].
fn opts_rate(a: &Ros2SimArgs) -> anyhow::Result<f64> {
    Ok(flags().positive("--rate", a.rate.unwrap_or(ros2_sim::RATE_HZ))?)
}

/// The closing lines: the run, then each robot's commands.
fn print_report(rep: &ros2_sim::SimReport) {
    outln!(
        "ros2 sim: {:.2} s simulated in {:.2} s, {} late periods",
        rep.sim_seconds,
        rep.wall_seconds,
        rep.late_periods
    );
    for r in &rep.robots {
        outln!(
            "ros2 sim {}: cmd_vel as {}, {} cmd_vel taken, {} ignored, {} flooded periods, \
             {} timeouts, {} mocap/pose",
            r.namespace,
            r.cmd_vel_type.as_deref().unwrap_or("(no publisher seen)"),
            r.commands,
            r.bad_commands,
            r.flooded_periods,
            r.timeouts,
            r.mocap
        );
    }
}

/// One absolute namespace per robot: `--namespace`'s comma-separated list
/// (as many as there are scenarios), else none for one robot and
/// `/robot1`, `/robot2`, ... for several; no two alike.
fn namespaces(arg: Option<&str>, robots: usize) -> anyhow::Result<Vec<String>> {
    let list: Vec<String> = match arg {
        Some(s) => s.split(',').map(namespace).collect::<anyhow::Result<_>>()?,
        None if robots == 1 => vec![String::new()],
        None => (1..=robots).map(|i| format!("/robot{i}")).collect(),
    };
    if list.len() != robots {
        return Err(flags()
            .err(
                "--namespace",
                format!(
                    "{} namespaces for {robots} scenarios: give one per scenario, comma-separated",
                    list.len()
                ),
            )
            .into());
    }
    for (i, ns) in list.iter().enumerate() {
        if list[..i].contains(ns) {
            let shown = if ns.is_empty() { "/" } else { ns };
            return Err(flags()
                .err(
                    "--namespace",
                    format!("`{shown}` is given twice: each robot needs a namespace of its own"),
                )
                .into());
        }
    }
    Ok(list)
}

/// An interface's IP address (`192.168.1.20`, `127.0.0.1`, `fe80::1`).
fn interface(s: &str) -> anyhow::Result<std::net::IpAddr> {
    s.trim().parse().map_err(|_| {
        flags()
            .err(
                "--interface",
                format!(
                    "`{}` is not an IP address: give the address of the one interface DDS should use, \
                     as `ip -br addr` shows it (192.168.1.20)",
                    s.escape_debug()
                ),
            )
            .into()
    })
}

/// The domain: `--domain`, else `ROS_DOMAIN_ID`, else 0.
fn domain_arg(flag: Option<&str>) -> anyhow::Result<u16> {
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
    let domain = domain_arg(a.domain.as_deref())?;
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
        assert_eq!(interface(" 127.0.0.1").unwrap().to_string(), "127.0.0.1");
        let e = interface("eth0").unwrap_err().to_string();
        assert!(
            e.contains("--interface") && e.contains("not an IP address"),
            "{e}"
        );
        assert_eq!(namespaces(None, 1).unwrap(), [""]);
        assert_eq!(namespaces(None, 2).unwrap(), ["/robot1", "/robot2"]);
        assert_eq!(namespaces(Some("a,/b"), 2).unwrap(), ["/a", "/b"]);
        for (arg, n, why) in [
            ("a,b", 3, "2 namespaces for 3 scenarios"),
            ("a,a", 2, "`/a` is given twice"),
            ("a,,", 3, "`/` is given twice"),
        ] {
            let e = namespaces(Some(arg), n).unwrap_err().to_string();
            assert!(e.contains("--namespace") && e.contains(why), "{e}");
        }
        for bad in ["1robot", "a//b", "a/", "a-b", "a__b"] {
            let e = namespace(bad).unwrap_err().to_string();
            assert!(
                e.contains("--namespace") && e.contains("not a ROS 2 namespace"),
                "{e}"
            );
        }
    }
}
