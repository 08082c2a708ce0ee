//! `ros2 sim`: a scenario's twin as a ROS 2 robot. Each control period it
//! takes the `cmd_vel` messages that arrived, steps the plant
//! ([`LiveTwin`]: the command in force, its timeout) and publishes `odom`,
//! `tf` and `ground_truth/pose` (and `/clock` with simulated time). Paced to
//! the wall clock, or as fast as it can with simulated time.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::io::ros2::msg::Time;
use crate::io::ros2::node::{Bridge, BridgeConfig};
use crate::sim::PlantKind;
use crate::sim::live::LiveTwin;
use crate::sim::scenario::Scenario;

/// `diff_drive_controller`'s default `publish_rate` \[Hz\]: the control and
/// publishing period of the bridge.
pub const RATE_HZ: f64 = 50.0;

/// Most `cmd_vel` messages taken in one period; the rest wait for the next
/// (a 10 kHz flood cannot starve the loop).
pub const MAX_COMMANDS_PER_PERIOD: usize = 256;

/// Bad messages warned about one by one; past these they are only counted.
const WARNINGS_SHOWN: u64 = 10;

/// How a `ros2 sim` runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Domain, namespace, and whether `/clock` is published.
    pub bridge: BridgeConfig,
    /// Run as fast as possible on simulated time (stamps and `/clock`)
    /// instead of paced to the wall clock, stamped with the system time.
    pub sim_time: bool,
    /// Stop after this much simulated time \[s\] (None: until stopped).
    pub duration: Option<f64>,
}

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SimReport {
    /// Simulated time at the end \[s\].
    pub sim_seconds: f64,
    /// Wall-clock time of the loop \[s\].
    pub wall_seconds: f64,
    /// `cmd_vel` messages taken.
    pub commands: u64,
    /// `cmd_vel` messages ignored (non-finite, undecodable).
    pub bad_commands: u64,
    /// Stops of the wheels for want of a fresh command.
    pub timeouts: u64,
    /// Control periods published.
    pub periods: u64,
    /// Periods that ended behind the wall clock (real time only).
    pub late_periods: u64,
    /// Did a signal end the run?
    pub interrupted: bool,
}

/// Nanoseconds since the Unix epoch now (ROS time without `use_sim_time`).
fn wall_stamp() -> Time {
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    Time::from_nanos(i64::try_from(ns).unwrap_or(i64::MAX))
}

/// Run `scenario`'s twin on the network until `opts.duration` of simulated
/// time has passed or `stop` is set; `warn` gets each bad message's warning
/// (the first few) and the count goes into the report.
pub fn run(
    scenario: &Scenario,
    opts: &SimOptions,
    stop: &AtomicBool,
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<SimReport> {
    let mut live = LiveTwin::new(scenario, PlantKind::Twin)?;
    let clock = scenario.clock();
    let per_period = clock.steps_in(1.0 / RATE_HZ).max(1);
    let period = per_period as f64 * clock.dt();
    let periods = opts
        .duration
        .map_or(u64::MAX, |d| (d / period).ceil().max(0.0) as u64);
    let bridge = Bridge::new(&opts.bridge)?;
    let mut rep = SimReport::default();
    let wall0 = Instant::now();
    // Bounded by `periods` (with a duration) and by the stop flag.
    for _ in 0..periods {
        if stop.load(Ordering::Relaxed) {
            rep.interrupted = true;
            break;
        }
        take_commands(&bridge, &mut live, &mut rep, warn);
        live.step(per_period);
        let s = live.state();
        let stamp = if opts.sim_time {
            Time::from_seconds(s.t)
        } else {
            wall_stamp()
        };
        bridge.publish_clock(stamp)?;
        bridge.publish_state(&s, stamp)?;
        rep.periods += 1;
        if !opts.sim_time {
            let due = wall0 + Duration::from_secs_f64(s.t);
            match due.checked_duration_since(Instant::now()) {
                Some(wait) => std::thread::sleep(wait),
                None => rep.late_periods += 1,
            }
        }
    }
    rep.sim_seconds = live.t();
    rep.wall_seconds = wall0.elapsed().as_secs_f64();
    rep.timeouts = live.timeouts();
    Ok(rep)
}

/// Apply the `cmd_vel` messages that arrived, in order (the last one wins),
/// counting and warning about the bad ones.
fn take_commands(
    bridge: &Bridge,
    live: &mut LiveTwin,
    rep: &mut SimReport,
    warn: &mut dyn FnMut(&str),
) {
    for m in bridge.take_commands(MAX_COMMANDS_PER_PERIOD) {
        let taken = m.and_then(|tw| {
            live.command(tw.linear.x, tw.angular.z)
                .map_err(|e| e.to_string())
        });
        match taken {
            Ok(()) => rep.commands += 1,
            Err(e) => {
                rep.bad_commands += 1;
                if rep.bad_commands <= WARNINGS_SHOWN {
                    warn(&format!("t = {:.3} s: {e}", live.t()));
                }
                if rep.bad_commands == WARNINGS_SHOWN {
                    warn("further bad cmd_vel messages are only counted");
                }
            }
        }
    }
}
