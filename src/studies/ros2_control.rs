//! `ros2 control`: a scenario's controller as a ROS 2 node. It takes the
//! pose (`mocap/pose` or `odom`), fires the law at the scenario's control
//! rate on its clock (the wall clock, or `/clock` with simulated time)
//! through [`LiveController`] (the sampled loop's controller code), and
//! publishes `cmd_vel`, the path and the controller's signals. A pose older
//! than the timeout stops the robot; at the end the rows of its updates give
//! the summary `run --json` prints.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::io::ros2::control_node::{ControlBridge, ControlBridgeConfig, PoseMsg};
use crate::io::ros2::msg::{Header, NavPath, Pose as RosPose, PoseStamped, Time};
use crate::io::ros2::{Frames, ODOM_FRAME, WORLD_FRAME};
use crate::model::geometry::{Pose, relative_to};
use crate::model::reference_path::{sample, span};
use crate::sim::Trace;
use crate::sim::experiment::RunReport;
use crate::sim::live_control::{Action, LiveController, compose};
use crate::sim::metrics;
use crate::sim::scenario::Scenario;
use crate::studies::ros2_sim::wall_stamp;

/// Points of the published path over its span (one period of a closed path).
pub const PATH_POINTS: usize = 512;

/// Most pose messages taken per poll; the rest wait for the next.
const MAX_POSES_PER_POLL: usize = 256;

/// The wait between polls of the topics \[s\].
const POLL_S: f64 = 2e-4;

/// With simulated time, a `/clock` that stands still this long of wall time
/// after a command makes the node send that command again \[s\]: a command
/// lost to a not yet matched reader must not stall a lockstep simulator.
const RESEND_AFTER_S: f64 = 0.05;

/// Bad messages warned about one by one; past these they are only counted.
const WARNINGS_SHOWN: u64 = 10;

/// The model name the summary gives the robot at the other end of the topics.
pub const SUMMARY_MODEL: &str = "ros2";

/// How a `ros2 control` runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlOptions {
    /// Domain, namespace, topics.
    pub bridge: ControlBridgeConfig,
    /// Stop after this much of the law's time \[s\] (from its first update).
    pub duration: f64,
    /// A pose older than this stops the robot \[s\].
    pub pose_timeout: f64,
    /// Settling tolerance of the summary \[m\].
    pub settle_tol: f64,
}

/// What the node did, besides the summary.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ControlStats {
    /// Poses taken.
    pub poses: u64,
    /// Poses ignored (non-finite, undecodable).
    pub bad_poses: u64,
    /// Commands sent by the law (its updates).
    pub updates: u64,
    /// Zero commands sent for want of a fresh pose.
    pub stops: u64,
    /// Commands sent again while `/clock` stood still.
    pub resent: u64,
    /// Outages: stretches without a fresh pose.
    pub outages: u64,
    /// Wall-clock time of the loop \[s\].
    pub wall_seconds: f64,
    /// Did a signal end the run?
    pub interrupted: bool,
}

/// The summary of a run (as `run`'s) and what the node did.
pub struct ControlOutcome {
    /// The summary and the rows, as `run` makes them.
    pub report: RunReport,
    /// What the node did.
    pub stats: ControlStats,
}

/// Between the pose topic's frame and the scenario's: odometry starts at
/// the scenario's initial pose (REP 105's `odom` origin, as `ros2 sim`'s);
/// a pose topic is in the scenario's frame.
#[derive(Debug, Clone, Copy)]
struct FrameMap {
    odom_origin: Option<Pose>,
}

impl FrameMap {
    fn into_world(self, p: Pose) -> Pose {
        self.odom_origin.map_or(p, |o| compose(o, p))
    }
    fn out_of_world(self, p: Pose) -> Pose {
        self.odom_origin.map_or(p, |o| relative_to(o, p))
    }
}

/// The scenario's path as a `nav_msgs/Path` in `frame` (with `map`): points
/// over its span with the heading ψ_r(θ) of the path's tangent.
fn path_message(sc: &Scenario, map: FrameMap, frame: &str, stamp: Time) -> NavPath {
    let path = sc.path.as_ref();
    let (lo, hi) = span(path);
    let header = Header {
        stamp,
        frame_id: frame.to_string(),
    };
    let poses = sample(path, lo, hi, PATH_POINTS)
        .into_iter()
        .map(|(th, p)| PoseStamped {
            header: header.clone(),
            pose: RosPose::from(map.out_of_world(Pose::new(p.x, p.y, path.eval(th).psi_r()))),
        })
        .collect();
    NavPath { header, poses }
}

/// The node's clock now \[s\]: the newest `/clock`, or the wall clock.
struct NodeClock {
    sim_time: bool,
    wall0: Instant,
    sim_now: Option<f64>,
}

impl NodeClock {
    /// Now, after taking the `/clock` messages; None before the first one.
    /// Also: did a `/clock` arrive?
    fn now(&mut self, bridge: &ControlBridge) -> (Option<f64>, bool) {
        if !self.sim_time {
            return (Some(self.wall0.elapsed().as_secs_f64()), false);
        }
        let (latest, n) = bridge.take_clock();
        if let Some(t) = latest {
            let t = t.seconds();
            self.sim_now = Some(self.sim_now.map_or(t, |s| s.max(t)));
        }
        (self.sim_now, n > 0)
    }

    fn stamp(&self, now: f64) -> Time {
        match self.sim_time {
            true => Time::from_seconds(now),
            false => wall_stamp(),
        }
    }
}

/// The last command sent: (v, ω), at which node time, at which instant.
type Sent = (f64, f64, f64, Instant);

/// Where the node's messages go, and in which frame.
struct Outputs<'a> {
    bridge: &'a ControlBridge,
    opts: &'a ControlOptions,
    clock: &'a NodeClock,
    map: FrameMap,
    frame: &'a str,
}

/// Run `scenario`'s controller on the network until `opts.duration` of the
/// law's time has passed or `stop` is set; `warn` gets the warnings.
pub fn run(
    sc: &Scenario,
    opts: &ControlOptions,
    stop: &AtomicBool,
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<ControlOutcome> {
    let bridge = ControlBridge::new(&opts.bridge)?;
    let mut live = LiveController::new(sc, opts.pose_timeout)?;
    let odometry = opts.bridge.odometry;
    let map = FrameMap {
        odom_origin: odometry.then_some(sc.initial_pose),
    };
    let prefix = opts.bridge.namespace.trim_start_matches('/').to_string();
    let mut frame = match odometry {
        true => Frames { prefix }.name(ODOM_FRAME),
        false => WORLD_FRAME.to_string(),
    };
    bridge.publish_path(path_message(sc, map, &frame, Time::default()))?;
    let mut clock = NodeClock {
        sim_time: opts.bridge.sim_time,
        wall0: Instant::now(),
        sim_now: None,
    };
    let mut st = ControlStats::default();
    let mut sent: Option<Sent> = None;
    let mut first_pose = true;
    // Bounded by the law's duration and by the stop flag.
    loop {
        if stop.load(Ordering::Relaxed) {
            st.interrupted = true;
            break;
        }
        if live.law_time().is_some_and(|t| t >= opts.duration - 1e-9) {
            break;
        }
        let (now, clock_came) = clock.now(&bridge);
        let Some(now) = now else {
            std::thread::sleep(Duration::from_secs_f64(POLL_S));
            continue;
        };
        let mut intake = Intake {
            sc,
            bridge: &bridge,
            map,
            frame: &mut frame,
            first_pose: &mut first_pose,
        };
        intake.poses(&mut live, now, clock.stamp(now), &mut st, warn);
        let action = match live.tick(now) {
            Ok(a) => a,
            Err(e) => {
                bridge.publish_cmd(0.0, 0.0, clock.stamp(now))?;
                return Err(anyhow::Error::new(e));
            }
        };
        let out = Outputs {
            bridge: &bridge,
            opts,
            clock: &clock,
            map,
            frame: &frame,
        };
        match action {
            Some(a) => sent = Some(act(&out, &live, a, now, &mut st, warn)?),
            None => {
                resend(&out, now, clock_came, &mut st, &mut sent)?;
                std::thread::sleep(Duration::from_secs_f64(POLL_S));
            }
        }
    }
    // Leaving, the node stops the robot rather than leave it to a timeout.
    bridge.publish_cmd(0.0, 0.0, clock.stamp(clock.sim_now.unwrap_or(0.0)))?;
    st.wall_seconds = clock.wall0.elapsed().as_secs_f64();
    Ok(ControlOutcome {
        report: report(sc, &live, opts.settle_tol, st.wall_seconds),
        stats: st,
    })
}

/// Where the pose messages go: into the controller, and the first one's
/// frame into the path (published again if it differs).
struct Intake<'a> {
    sc: &'a Scenario,
    bridge: &'a ControlBridge,
    map: FrameMap,
    frame: &'a mut String,
    first_pose: &'a mut bool,
}

impl Intake<'_> {
    /// Take the pose messages that arrived, counting and warning about the bad ones.
    fn poses(
        &mut self,
        live: &mut LiveController,
        now: f64,
        stamp: Time,
        st: &mut ControlStats,
        warn: &mut dyn FnMut(&str),
    ) {
        for m in self.bridge.take_poses(MAX_POSES_PER_POLL) {
            let taken = m.and_then(|p| {
                if *self.first_pose && p.frame_id != *self.frame && !p.frame_id.is_empty() {
                    *self.frame = p.frame_id.clone();
                    let path = path_message(self.sc, self.map, self.frame, stamp);
                    if let Err(e) = self.bridge.publish_path(path) {
                        warn(&format!("{e:#}"));
                    }
                }
                *self.first_pose = false;
                take_pose(live, self.map, now, &p)
            });
            match taken {
                Ok(()) => st.poses += 1,
                Err(e) => warn_bad(st, now, &e, warn),
            }
        }
    }
}

/// A pose message into the controller, in the scenario's frame; its world
/// velocity from an odometry's forward speed.
fn take_pose(
    live: &mut LiveController,
    map: FrameMap,
    now: f64,
    p: &PoseMsg,
) -> Result<(), String> {
    let world = map.into_world(p.pose);
    let velocity = p
        .forward_speed
        .map(|v| [v * world.psi.cos(), v * world.psi.sin()]);
    live.take_pose(now, p.stamp.seconds(), world, velocity)
        .map_err(|e| e.to_string())
}

fn warn_bad(st: &mut ControlStats, now: f64, e: &str, warn: &mut dyn FnMut(&str)) {
    st.bad_poses += 1;
    if st.bad_poses <= WARNINGS_SHOWN {
        warn(&format!("t = {now:.3} s: {e}"));
    }
    if st.bad_poses == WARNINGS_SHOWN {
        warn("further bad pose messages are only counted");
    }
}

/// Publish what a tick decided: the law's command and signals, or a stop.
fn act(
    out: &Outputs<'_>,
    live: &LiveController,
    action: Action,
    now: f64,
    st: &mut ControlStats,
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<Sent> {
    let stamp = out.clock.stamp(now);
    let (v, omega) = match action {
        Action::Drive(u) => {
            st.updates += 1;
            (u.command.v, u.command.omega)
        }
        Action::Stop { first, waiting } => {
            st.stops += 1;
            let topic = &out.opts.bridge.pose_topic;
            if first && waiting {
                warn(&format!(
                    "t = {now:.3} s: no pose on {topic} yet: cmd_vel is zero until one comes"
                ));
            } else if first {
                st.outages += 1;
                warn(&format!(
                    "t = {now:.3} s: no pose on {topic} for {} s: cmd_vel set to zero",
                    out.opts.pose_timeout
                ));
            }
            (0.0, 0.0)
        }
    };
    out.bridge.publish_cmd(v, omega, stamp)?;
    if let (Action::Drive(u), Some(row)) = (action, live.samples().last()) {
        let c = &u.control;
        let err = metrics::reference_error(row);
        let r = c.reference;
        let reference = PoseStamped {
            header: Header {
                stamp,
                frame_id: out.frame.to_string(),
            },
            pose: RosPose::from(out.map.out_of_world(Pose::new(r.x, r.y, r.psi))),
        };
        out.bridge.publish_signals(
            [c.theta, c.x_e, c.y_e, c.psi_e, err],
            err <= out.opts.settle_tol,
            reference,
        )?;
    }
    Ok((v, omega, now, Instant::now()))
}

/// With simulated time: send the last command again when a `/clock` came
/// that did not move past it for [`RESEND_AFTER_S`] of wall time.
fn resend(
    out: &Outputs<'_>,
    now: f64,
    clock_came: bool,
    st: &mut ControlStats,
    sent: &mut Option<Sent>,
) -> anyhow::Result<()> {
    let Some((v, omega, at, wall)) = *sent else {
        return Ok(());
    };
    if out.clock.sim_time
        && clock_came
        && now <= at
        && wall.elapsed().as_secs_f64() >= RESEND_AFTER_S
    {
        out.bridge.publish_cmd(v, omega, out.clock.stamp(now))?;
        st.resent += 1;
        *sent = Some((v, omega, at, Instant::now()));
    }
    Ok(())
}

/// The summary of the updates' rows, as `run` makes it (the measured pose
/// stands for the true one: the node knows no other).
fn report(sc: &Scenario, live: &LiveController, settle_tol: f64, wall: f64) -> RunReport {
    let trace = Trace {
        samples: live.samples().to_vec(),
        events: Vec::new(),
    };
    let summary = metrics::summarize(
        SUMMARY_MODEL,
        sc.path.as_ref(),
        &sc.speed,
        &trace.samples,
        settle_tol,
        None,
    );
    let simulated = live.law_time().unwrap_or(0.0);
    RunReport::new(summary, simulated, wall, trace)
}
