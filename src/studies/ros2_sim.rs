//! `ros2 sim`: a scenario's twin as a ROS 2 robot. Each control period it
//! takes the `cmd_vel` messages that arrived, steps the plant
//! ([`LiveTwin`]: the command in force, its timeout) and publishes `odom`,
//! `tf` and `ground_truth/pose` (and `/clock` with simulated time). Paced to
//! the wall clock, or as fast as it can with simulated time.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::io::ros2::msg::Time;
use crate::io::ros2::node::{Bridge, BridgeConfig};
use crate::model::clock::Ticker;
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

/// In lockstep, the longest wall-clock wait for the controller's `cmd_vel`
/// before a period is stepped without one (the command in force held) \[s\].
pub const LOCKSTEP_TIMEOUT_S: f64 = 0.5;

/// In lockstep, before the first `cmd_vel`: how often the state and
/// `/clock` at time 0 are published again for late joiners \[s\].
const LOCKSTEP_REPUBLISH_S: f64 = 0.1;

/// How often a lockstep wait polls for `cmd_vel` \[s\].
const LOCKSTEP_POLL_S: f64 = 1e-4;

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
    /// The control and publishing rate \[Hz\] ([`RATE_HZ`] by default).
    pub rate_hz: f64,
    /// With simulated time: step one period per `cmd_vel` received (waiting
    /// at most [`LOCKSTEP_TIMEOUT_S`] of wall time), so that a controller
    /// on `/clock` at the same rate closes the loop as `run` does.
    pub lockstep: bool,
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
    /// Lockstep periods stepped without a fresh `cmd_vel` (the wait timed out).
    pub lockstep_timeouts: u64,
    /// Did a signal end the run?
    pub interrupted: bool,
}

/// Nanoseconds since the Unix epoch now (ROS time without `use_sim_time`).
pub(crate) fn wall_stamp() -> Time {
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
    let ticker = Ticker::new(clock, opts.rate_hz).map_err(|e| anyhow::anyhow!("the rate {e}"))?;
    let last_step = opts.duration.map_or(u64::MAX, |d| clock.steps_in(d));
    let bridge = Bridge::new(&opts.bridge)?;
    let mut rep = SimReport::default();
    let wall0 = Instant::now();
    let stamp_of = |t: f64| match opts.sim_time {
        true => Time::from_seconds(t),
        false => wall_stamp(),
    };
    if opts.lockstep {
        publish(&bridge, &live, stamp_of, true)?;
    }
    let mut k = 0;
    // Bounded by the duration's steps and by the stop flag.
    while k < last_step {
        if stop.load(Ordering::Relaxed) {
            rep.interrupted = true;
            break;
        }
        if opts.lockstep {
            lockstep_wait(&bridge, &mut live, &mut rep, stop, warn)?;
        } else {
            take_commands(&bridge, &mut live, &mut rep, warn);
        }
        let next = ticker.next_after(k).min(last_step);
        live.step(next - k);
        k = next;
        publish(&bridge, &live, stamp_of, opts.lockstep)?;
        rep.periods += 1;
        if !opts.sim_time {
            let due = wall0 + Duration::from_secs_f64(live.t());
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

/// Publish the state now and `/clock`: the clock first (a node's tf buffer
/// then never sees a stamp ahead of its clock), or, in lockstep, last (a
/// controller woken by the clock has the pose of that instant in hand).
fn publish(
    bridge: &Bridge,
    live: &LiveTwin,
    stamp_of: impl Fn(f64) -> Time,
    state_first: bool,
) -> anyhow::Result<()> {
    let s = live.state();
    let stamp = stamp_of(s.t);
    if !state_first {
        bridge.publish_clock(stamp)?;
    }
    bridge.publish_state(&s, stamp)?;
    if state_first {
        bridge.publish_clock(stamp)?;
    }
    Ok(())
}

/// Lockstep: wait for the controller's `cmd_vel` (any message, good or
/// bad) and apply it. Before the first one the state at time 0 is published
/// again every [`LOCKSTEP_REPUBLISH_S`] and the wait ends only with one (or
/// the stop flag); after it, a wait ends at [`LOCKSTEP_TIMEOUT_S`], counted.
fn lockstep_wait(
    bridge: &Bridge,
    live: &mut LiveTwin,
    rep: &mut SimReport,
    stop: &AtomicBool,
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<()> {
    let waiting_first = rep.commands + rep.bad_commands == 0;
    let mut since = Instant::now();
    let poll = Duration::from_secs_f64(LOCKSTEP_POLL_S);
    // Bounded by the timeout (after the first command) and by the stop flag.
    while !stop.load(Ordering::Relaxed) {
        if take_commands(bridge, live, rep, warn) > 0 {
            return Ok(());
        }
        let waited = since.elapsed().as_secs_f64();
        if waiting_first && waited >= LOCKSTEP_REPUBLISH_S {
            publish(bridge, live, Time::from_seconds, true)?;
            since = Instant::now();
        } else if !waiting_first && waited >= LOCKSTEP_TIMEOUT_S {
            rep.lockstep_timeouts += 1;
            return Ok(());
        }
        std::thread::sleep(poll);
    }
    Ok(())
}

/// Apply the `cmd_vel` messages that arrived, in order (the last one wins),
/// counting and warning about the bad ones; how many arrived.
fn take_commands(
    bridge: &Bridge,
    live: &mut LiveTwin,
    rep: &mut SimReport,
    warn: &mut dyn FnMut(&str),
) -> usize {
    let msgs = bridge.take_commands(MAX_COMMANDS_PER_PERIOD);
    let n = msgs.len();
    for m in msgs {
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
    n
}
