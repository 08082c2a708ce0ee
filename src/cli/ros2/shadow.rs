//! `garcia-twin ros2 shadow`: the live twin beside a real robot (docs/ros2.md).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;

use super::super::output::{errln, outln};
use super::super::{check_writable, flags, load_scenario};
use super::{domain_arg, namespace};
use crate::interrupt;
use crate::io::ros2::shadow_node::ShadowBridgeConfig;
use crate::sim::shadow::ShadowConfig;
use crate::studies::ros2_shadow::{self, ShadowOptions, ShadowReport, quantile};

#[derive(Debug, Clone, Args)]
pub struct Ros2ShadowArgs {
    /// Scenario file: the robot, floor and arena of the twin [default: scenarios/paper_table1.toml].
    pub scenario: Option<PathBuf>,
    /// Namespace of the topics (`robot1`: /robot1/cmd_vel, /robot1/twin/odom).
    #[arg(long, value_name = "NS")]
    pub namespace: Option<String>,
    /// DDS domain id, 0 to 232 [default: ROS_DOMAIN_ID, else 0].
    #[arg(long, value_name = "ID")]
    pub domain: Option<String>,
    /// The robot's command topic (geometry_msgs/Twist, or TwistStamped with --stamped).
    #[arg(long, value_name = "TOPIC", default_value = "cmd_vel")]
    pub cmd_topic: String,
    /// The robot's commands are geometry_msgs/TwistStamped (Jazzy's Nav2 default).
    #[arg(long)]
    pub stamped: bool,
    /// The robot's measured pose topic: `odom` (nav_msgs/Odometry) or any other name (geometry_msgs/PoseStamped).
    #[arg(long, value_name = "TOPIC", default_value = "mocap/pose")]
    pub pose_topic: String,
    /// Re-anchor at the measured pose every this many seconds: the divergence's horizon [s].
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub window: f64,
    /// Position divergence that raises the alarm [m].
    #[arg(long, value_name = "M", default_value_t = 0.015)]
    pub threshold_m: f64,
    /// Heading divergence that raises the alarm [rad].
    #[arg(long, value_name = "R", default_value_t = 0.06)]
    pub threshold_rad: f64,
    /// Record the session to this .rrd as it runs (readable after a kill).
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Write the session as a ROS 2 bag in MCAP (for replay and calibrate).
    #[arg(long, value_name = "FILE.mcap")]
    pub bag: Option<PathBuf>,
    /// Stop after this many seconds [default: run until Ctrl-C or SIGTERM].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Print the report as one JSON object on stdout (with every window's divergence).
    #[arg(long)]
    pub json: bool,
}

fn options(a: &Ros2ShadowArgs) -> anyhow::Result<ShadowOptions> {
    let f = flags();
    let duration = a
        .duration
        .map(|d| f.positive("--duration", d))
        .transpose()?;
    for (k, p) in [("--rrd", &a.rrd), ("--bag", &a.bag)] {
        if let Some(p) = p {
            check_writable(p).with_context(|| format!("`{k}` {}", p.display()))?;
        }
    }
    Ok(ShadowOptions {
        bridge: ShadowBridgeConfig {
            domain: domain_arg(a.domain.as_deref())?,
            namespace: namespace(a.namespace.as_deref().unwrap_or(""))?,
            cmd_topic: a.cmd_topic.clone(),
            pose_topic: a.pose_topic.clone(),
            stamped: a.stamped,
            // The rule of `ros2 control`: a topic named `odom` is odometry.
            odometry: a.pose_topic.rsplit('/').next() == Some("odom"),
        },
        shadow: ShadowConfig {
            window: f.positive("--window", a.window)?,
            threshold_m: f.positive("--threshold-m", a.threshold_m)?,
            threshold_rad: f.positive("--threshold-rad", a.threshold_rad)?,
        },
        duration,
        rrd: a.rrd.clone(),
        bag: a.bag.clone(),
    })
}

pub(super) fn cmd_shadow(a: &Ros2ShadowArgs) -> anyhow::Result<ExitCode> {
    let opts = options(a)?;
    let sc = load_scenario(a.scenario.as_deref(), None, None)?;
    let b = &opts.bridge;
    errln!(
        "ros2 shadow: {} on domain {}, commands {}, poses {}, {} s windows",
        sc.name,
        b.domain,
        b.cmd_topic,
        b.pose_topic,
        opts.shadow.window
    );
    let stop = interrupt::install();
    let rep = ros2_shadow::run(&sc, &opts, stop, &mut |w| errln!("warning: {w}"))?;
    if a.json {
        outln!("{}", serde_json::to_string(&rep)?);
    } else {
        outln!("{}", human(&rep));
    }
    Ok(ExitCode::SUCCESS)
}

/// The report for a person: counts and the divergence's distribution.
fn human(r: &ShadowReport) -> String {
    let col = |i: usize| r.divergences.iter().map(|d| d[i].abs()).collect::<Vec<_>>();
    let (pos, head) = (col(1), col(2));
    let q = |v: &[f64], k: f64, s: f64| format!("{:.1}", quantile(v, k) * s);
    format!(
        "ros2 shadow: {:.1} s, {} commands ({} ignored), {} poses ({} ignored), {} windows, {} alarms\n  \
         divergence p50 / p95 / max: position {} / {} / {} mm, heading {} / {} / {} mrad",
        r.wall_seconds,
        r.commands,
        r.bad_commands,
        r.poses,
        r.bad_poses,
        r.windows,
        r.alarms,
        q(&pos, 0.5, 1e3),
        q(&pos, 0.95, 1e3),
        q(&pos, 1.0, 1e3),
        q(&head, 0.5, 1e3),
        q(&head, 0.95, 1e3),
        q(&head, 1.0, 1e3)
    )
}
