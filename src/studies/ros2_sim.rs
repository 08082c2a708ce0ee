//! `ros2 sim`: scenarios' twins as ROS 2 robots, one node (namespace) each,
//! in one process. Each control period every robot takes the `cmd_vel`
//! messages that arrived, steps its plant ([`LiveTwin`]: the command in
//! force, its timeout) physics step by physics step, feeding its pose
//! sensor, and publishes `odom`, `tf`, `joint_states`, `ground_truth/pose`
//! and the sensor's `mocap/pose` (and the first robot `/clock` with
//! simulated time). Paced to the wall clock, or as fast as it can with
//! simulated time.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::io::ros2::msg::Time;
use crate::io::ros2::node::{Bridge, BridgeConfig, Commands};
use crate::model::clock::Ticker;
use crate::model::robot::Robot as Asset;
use crate::sim::PlantKind;
use crate::sim::live::{CMD_VEL_TIMEOUT_S, LiveTwin};
use crate::sim::scenario::Scenario;
use crate::sim::sensor::PoseSensor;

/// `diff_drive_controller`'s default `publish_rate` \[Hz\]: the control and
/// publishing period of the bridge unless `--rate` says otherwise.
pub const RATE_HZ: f64 = 50.0;

/// Most `cmd_vel` messages taken in one period; the rest wait for the next
/// (a 10 kHz flood cannot starve the loop).
pub const MAX_COMMANDS_PER_PERIOD: usize = 256;

/// A TwistStamped stamped further ahead of the node's clock than this is
/// from the future and ignored \[s\] (clocks of one host or of NTP-synced
/// hosts agree far better; a larger skew is a fault to see).
pub const STAMP_FUTURE_TOLERANCE_S: f64 = 0.1;

/// `cmd_vel` faster than this is a flood \[Hz\]: a counted warning (Nav2's
/// controller server and teleop send 10 to 50 Hz).
pub const FLOOD_RATE_HZ: f64 = 1000.0;

/// Bad messages warned about one by one per robot; past these they are only counted.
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
    /// DDS domain id.
    pub domain: u16,
    /// `cmd_vel` as TwistStamped (true), Twist (false), or detected (None).
    pub stamped: Option<bool>,
    /// Control and publishing rate \[Hz\] ([`RATE_HZ`] by default), on
    /// `run`'s scheduler: each period ends at the first physics step at or
    /// after its nominal instant.
    pub rate_hz: f64,
    /// The one interface DDS uses (None: all).
    pub interface: Option<std::net::IpAddr>,
    /// Run as fast as possible on simulated time (stamps and `/clock`)
    /// instead of paced to the wall clock, stamped with the system time.
    pub sim_time: bool,
    /// Stop after this much simulated time \[s\] (None: until stopped).
    pub duration: Option<f64>,
    /// With simulated time: step one period per `cmd_vel` received (waiting
    /// at most [`LOCKSTEP_TIMEOUT_S`] of wall time), so that a controller
    /// on `/clock` at the same rate closes the loop as `run` does.
    pub lockstep: bool,
}

/// One robot of a run: its scenario and absolute namespace ("" for none).
#[derive(Debug, Clone, Copy)]
pub struct RobotSpec<'a> {
    /// The robot, floor, arena and pose sensor.
    pub scenario: &'a Scenario,
    /// Absolute namespace (`/robot1`), "" for none.
    pub namespace: &'a str,
}

/// What a run did with one robot's `cmd_vel`.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct RobotReport {
    /// The robot's namespace ("/" for none).
    pub namespace: String,
    /// The type `cmd_vel` was taken as (None: no publisher was seen).
    pub cmd_vel_type: Option<String>,
    /// `cmd_vel` messages taken.
    pub commands: u64,
    /// `cmd_vel` messages ignored (non-finite, undecodable, stamped in the
    /// future or too long ago).
    pub bad_commands: u64,
    /// Periods in which `cmd_vel` came faster than [`FLOOD_RATE_HZ`].
    pub flooded_periods: u64,
    /// Stops of the wheels for want of a fresh command.
    pub timeouts: u64,
    /// `mocap/pose` messages published.
    pub mocap: u64,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct SimReport {
    /// Simulated time at the end \[s\].
    pub sim_seconds: f64,
    /// Wall-clock time of the loop \[s\].
    pub wall_seconds: f64,
    /// Control periods published.
    pub periods: u64,
    /// Periods that ended behind the wall clock (real time only).
    pub late_periods: u64,
    /// Lockstep periods stepped without a fresh `cmd_vel` (the wait timed out).
    pub lockstep_timeouts: u64,
    /// Did a signal end the run?
    pub interrupted: bool,
    /// Each robot's commands, in the order given.
    pub robots: Vec<RobotReport>,
}

/// Nanoseconds since the Unix epoch now (ROS time without `use_sim_time`).
pub(crate) fn wall_stamp() -> Time {
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    Time::from_nanos(i64::try_from(ns).unwrap_or(i64::MAX))
}

fn nanos(t: Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

/// One robot on the network: its twin, node, sensor and counters.
struct Live {
    twin: LiveTwin,
    bridge: Bridge,
    sensor: PoseSensor,
    asset: Asset,
    rep: RobotReport,
    /// Was the last period flooded (one warning per run of flooded periods)?
    flooding: bool,
    /// The last discovery warning (each shown once).
    graph_warning: Option<String>,
}

impl Live {
    fn new(spec: &RobotSpec, opts: &SimOptions, clock: bool) -> anyhow::Result<Self> {
        let sc = spec.scenario;
        let cfg = BridgeConfig {
            domain: opts.domain,
            namespace: spec.namespace.to_string(),
            clock,
            stamped: opts.stamped,
            interface: opts.interface,
        };
        let twin = LiveTwin::new(sc, PlantKind::Twin)?;
        let mut sensor = PoseSensor::new(&sc.sensor, sc.clock(), sc.seed)
            .map_err(|e| anyhow::anyhow!("{}: `sensor.rate_hz`: {e}", sc.source.display()))?;
        // Step 0: the sensor sees the robot at rest where it starts.
        let _ = sensor.on_step(0, twin.truth());
        let namespace = if spec.namespace.is_empty() {
            "/"
        } else {
            spec.namespace
        };
        Ok(Self {
            bridge: Bridge::new(&cfg, &sc.robot)?,
            twin,
            sensor,
            asset: sc.robot.clone(),
            rep: RobotReport {
                namespace: namespace.to_string(),
                ..RobotReport::default()
            },
            flooding: false,
            graph_warning: None,
        })
    }

    /// Advance `n` physics steps, feeding the sensor; its measurements as
    /// (the simulated time each was taken \[s\], pose).
    fn step(&mut self, n: u64) -> Vec<(f64, crate::model::geometry::Pose)> {
        let dt = self.twin.dt();
        let delay = self.sensor.model().delay_steps() as u64;
        let mut out = Vec::new();
        for _ in 0..n {
            self.twin.step(1);
            let k = self.twin.steps();
            if let Some(m) = self.sensor.on_step(k, self.twin.truth()) {
                out.push((k.saturating_sub(delay) as f64 * dt, m));
            }
        }
        out
    }

    /// Step `n` physics steps and publish what they produced, stamped
    /// `stamp(t)`: `/clock` first (a node's tf buffer then never sees a
    /// stamp ahead of its clock), or, in lockstep, last (a controller woken
    /// by the clock has the pose of that instant in hand).
    fn period(
        &mut self,
        n: u64,
        stamp: &dyn Fn(f64) -> Time,
        lockstep: bool,
    ) -> anyhow::Result<()> {
        let measured = self.step(n);
        let s = self.twin.state();
        let now = stamp(s.t);
        if !lockstep {
            self.bridge.publish_clock(now)?;
        }
        self.bridge.publish_state(&self.asset, &s, now)?;
        for (taken, pose) in measured {
            // The stamp of the instant taken, on the same clock as `now`.
            let lag = ((s.t - taken) * 1e9).round() as i64;
            let at = Time::from_nanos(nanos(now) - lag);
            self.bridge.publish_mocap(pose, at)?;
            self.rep.mocap += 1;
        }
        if lockstep {
            self.bridge.publish_clock(now)?;
        }
        Ok(())
    }
}

/// Run the robots' twins on the network until `opts.duration` of simulated
/// time has passed or `stop` is set; `warn` gets each bad message's warning
/// (the first few per robot) and the counts go into the report.
pub fn run(
    robots: &[RobotSpec],
    opts: &SimOptions,
    stop: &AtomicBool,
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<SimReport> {
    let clock = shared_clock(robots)?;
    let ticker = Ticker::new(clock, opts.rate_hz).map_err(|e| anyhow::anyhow!("`--rate`: {e}"))?;
    let mut live = Vec::with_capacity(robots.len());
    for (i, spec) in robots.iter().enumerate() {
        live.push(Live::new(spec, opts, opts.sim_time && i == 0)?);
    }
    let last_step = opts.duration.map_or(u64::MAX, |d| clock.steps_in(d));
    let several = robots.len() > 1;
    let mut rep = SimReport::default();
    let wall0 = Instant::now();
    let stamp = |t: f64| match opts.sim_time {
        true => Time::from_seconds(t),
        false => wall_stamp(),
    };
    if opts.lockstep {
        for r in live.iter_mut() {
            r.period(0, &stamp, true)?;
        }
    }
    let mut k = 0;
    // Bounded by the duration's steps and by the stop flag.
    while k < last_step {
        if stop.load(Ordering::Relaxed) {
            rep.interrupted = true;
            break;
        }
        let next = ticker.next_after(k).min(last_step);
        let period = (next - k) as f64 * clock.dt();
        for r in live.iter_mut() {
            let now = stamp(r.twin.t());
            let ns = r.rep.namespace.clone();
            let mut w = |m: &str| match several {
                true => warn(&format!("{ns}: {m}")),
                false => warn(m),
            };
            match opts.lockstep {
                true => rep.lockstep_timeouts += lockstep_wait(r, now, period, stop, &mut w)?,
                false => drop(take_commands(r, now, period, &mut w)),
            }
            r.period(next - k, &stamp, opts.lockstep)?;
        }
        k = next;
        rep.periods += 1;
        if !opts.sim_time {
            let due = wall0 + Duration::from_secs_f64(k as f64 * clock.dt());
            match due.checked_duration_since(Instant::now()) {
                Some(wait) => std::thread::sleep(wait),
                None => rep.late_periods += 1,
            }
        }
    }
    rep.sim_seconds = live[0].twin.t();
    rep.wall_seconds = wall0.elapsed().as_secs_f64();
    for r in live {
        let mut rr = r.rep;
        rr.timeouts = r.twin.timeouts();
        rr.cmd_vel_type = r.bridge.cmd_vel_type().map(str::to_string);
        rep.robots.push(rr);
    }
    Ok(rep)
}

/// The physics clock every robot shares (one `/clock`, one stepping loop).
fn shared_clock(robots: &[RobotSpec]) -> anyhow::Result<crate::model::clock::Clock> {
    let first = robots
        .first()
        .ok_or_else(|| anyhow::anyhow!("ros2 sim needs at least one scenario"))?;
    let c0 = first.scenario.clock();
    for r in &robots[1..] {
        let c = r.scenario.clock();
        if (c.dt() - c0.dt()).abs() > 1e-15 {
            anyhow::bail!(
                "{}: `physics.dt` = {} s differs from {}'s {} s: robots in one \
                 `ros2 sim` share one physics clock",
                r.scenario.source.display(),
                c.dt(),
                first.scenario.source.display(),
                c0.dt()
            );
        }
    }
    Ok(c0)
}

/// Why a TwistStamped's stamp makes it unusable at `now`, if it does: from
/// the future beyond [`STAMP_FUTURE_TOLERANCE_S`], or older than the
/// command timeout (as `diff_drive_controller` ignores it). A zero stamp
/// means "now", as `diff_drive_controller` reads it.
pub fn stamp_problem(stamp: Time, now: Time) -> Option<String> {
    if stamp == Time::default() {
        return None;
    }
    let age = (nanos(now) - nanos(stamp)) as f64 * 1e-9;
    if age < -STAMP_FUTURE_TOLERANCE_S {
        Some(format!(
            "a TwistStamped stamped {:.3} s in the future (more than {STAMP_FUTURE_TOLERANCE_S} s \
             ahead of this node's clock) was ignored",
            -age
        ))
    } else if age > CMD_VEL_TIMEOUT_S {
        Some(format!(
            "a TwistStamped stamped {age:.3} s ago (older than cmd_vel_timeout, \
             {CMD_VEL_TIMEOUT_S} s) was ignored"
        ))
    } else {
        None
    }
}

/// Apply the `cmd_vel` messages that arrived, in order (the last one wins),
/// counting and warning about the bad ones and about a flood; how many arrived.
fn take_commands(r: &mut Live, now: Time, period: f64, warn: &mut dyn FnMut(&str)) -> usize {
    let t = r.twin.t();
    let (cmds, graph) = match r.bridge.take_commands(MAX_COMMANDS_PER_PERIOD) {
        Ok(mut c) => {
            let w = c.warning.take();
            (c, w)
        }
        Err(e) => (Commands::default(), Some(e)),
    };
    if let Some(e) = graph
        && r.graph_warning.as_deref() != Some(e.as_str())
    {
        warn(&format!("t = {t:.3} s: {e}"));
        r.graph_warning = Some(e);
    }
    let hz = cmds.sent as f64 / period;
    let flooded = hz > FLOOD_RATE_HZ;
    if flooded {
        r.rep.flooded_periods += 1;
        if !r.flooding {
            warn(&format!(
                "t = {t:.3} s: a cmd_vel flood, about {hz:.0} messages/s (more than \
                 {FLOOD_RATE_HZ} Hz): the latest of each period is used, the rest are dropped"
            ));
        }
    }
    r.flooding = flooded;
    let arrived = cmds.messages.len();
    for m in cmds.messages {
        let taken = m.and_then(|m| {
            if let Some(p) = m.stamp.and_then(|s| stamp_problem(s, now)) {
                return Err(p);
            }
            r.twin
                .command(m.twist.linear.x, m.twist.angular.z)
                .map_err(|e| e.to_string())
        });
        match taken {
            Ok(()) => r.rep.commands += 1,
            Err(e) => {
                r.rep.bad_commands += 1;
                if r.rep.bad_commands <= WARNINGS_SHOWN {
                    warn(&format!("t = {t:.3} s: {e}"));
                }
                if r.rep.bad_commands == WARNINGS_SHOWN {
                    warn("further bad cmd_vel messages are only counted");
                }
            }
        }
    }
    arrived
}

/// Lockstep: wait for the controller's `cmd_vel` (any message, good or bad)
/// and apply it. Before the first one the state at its instant is published
/// again every [`LOCKSTEP_REPUBLISH_S`] and the wait ends only with one (or
/// the stop flag); after it, a wait ends at [`LOCKSTEP_TIMEOUT_S`]. Returns
/// 1 for a wait that timed out, else 0.
fn lockstep_wait(
    r: &mut Live,
    now: Time,
    period: f64,
    stop: &AtomicBool,
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<u64> {
    let waiting_first = r.rep.commands + r.rep.bad_commands == 0;
    let mut since = Instant::now();
    let poll = Duration::from_secs_f64(LOCKSTEP_POLL_S);
    // Bounded by the timeout (after the first command) and by the stop flag.
    while !stop.load(Ordering::Relaxed) {
        if take_commands(r, now, period, warn) > 0 {
            return Ok(0);
        }
        let waited = since.elapsed().as_secs_f64();
        if waiting_first && waited >= LOCKSTEP_REPUBLISH_S {
            r.period(0, &|_| now, true)?;
            since = Instant::now();
        } else if !waiting_first && waited >= LOCKSTEP_TIMEOUT_S {
            return Ok(1);
        }
        std::thread::sleep(poll);
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_from_the_future_or_past_the_timeout_are_refused() {
        let now = Time::from_seconds(100.0);
        assert_eq!(stamp_problem(Time::from_seconds(99.9), now), None);
        assert_eq!(stamp_problem(Time::from_seconds(100.05), now), None);
        assert_eq!(stamp_problem(Time::default(), now), None);
        let e = stamp_problem(Time::from_seconds(101.0), now).unwrap();
        assert!(e.contains("1.000 s in the future"), "{e}");
        let e = stamp_problem(Time::from_seconds(99.0), now).unwrap();
        assert!(
            e.contains("1.000 s ago") && e.contains("cmd_vel_timeout"),
            "{e}"
        );
    }
}
