//! A scenario's controller driven live: poses arrive as they come (from a
//! ROS 2 `mocap/pose` or `odom`, a socket, a test) and the controller fires
//! on its own schedule, the scenario's `[controller] rate_hz` on the node's
//! clock (wall or simulated time), on the latest pose. It is the sampled
//! loop's controller ([`crate::sim::closed_loop::run_driven`]) without the
//! plant: the same [`Controller`] (the scenario's law runner), the same
//! input ([`control_input`]), the same command and signals
//! ([`CommandShaper`]) and the same holds (one per physics step between
//! updates, so the law's states integrate exactly as in `run`).
//!
//! A pose older than a timeout (or none at all) stops the robot: the update
//! becomes [`Action::Stop`] and the law's state is frozen until a pose comes
//! back. No transport here: `studies::ros2_control` feeds it.

use crate::model::clock::{Clock, Ticker};
use crate::model::geometry::{Pose, wrap_angle};
use crate::sim::closed_loop::{CommandShaper, SimError, Update, control_error, control_input};
use crate::sim::controller::{Controller, LawRunner};
use crate::sim::metrics::reference_error;
use crate::sim::scenario::{ControlRate, Scenario};
use crate::sim::trace::Sample;

/// Slack on "the tick is due" \[s\]: a stamp in whole nanoseconds may fall a
/// hair short of the tick's exact time.
const DUE_SLACK_S: f64 = 1e-6;

/// Why a pose was not taken.
#[derive(Debug, Clone, PartialEq)]
pub enum BadPose {
    /// A coordinate or the heading is NaN or infinite.
    NotFinite(Pose),
}

impl std::fmt::Display for BadPose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BadPose::NotFinite(p) => write!(
                f,
                "a pose with a value that is not a finite number \
                 (x = {}, y = {}, yaw = {}) was ignored",
                p.x, p.y, p.psi
            ),
        }
    }
}

/// What the node does at a controller tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Send the law's command; the update's row is in [`LiveController::samples`].
    Drive(Update),
    /// No fresh pose: send a zero command. `first`: the first stop of this
    /// outage (worth a warning); `waiting`: no pose has come yet at all.
    Stop { first: bool, waiting: bool },
}

/// The latest pose taken: when it arrived (node time), where, how fast.
#[derive(Debug, Clone, Copy)]
struct Received {
    at: f64,
    stamp: f64,
    pose: Pose,
    velocity: [f64; 2],
}

/// The scenario's controller, its schedule and the rows of its updates.
pub struct LiveController<'s> {
    scenario: &'s Scenario,
    runner: LawRunner<'s>,
    shaper: CommandShaper,
    clock: Clock,
    ticker: Ticker,
    timeout: f64,
    /// Node time of the first tick call: the origin of the tick grid.
    origin: Option<f64>,
    /// The tick step of the first update (the law's t = 0) and of the last.
    start: Option<u64>,
    last: Option<u64>,
    /// Where the holds before the next update start (None after an outage:
    /// the law's state is frozen over it), and the tick of the last stop.
    hold_from: Option<u64>,
    stop_tick: Option<u64>,
    pose: Option<Received>,
    stopped: bool,
    samples: Vec<Sample>,
}

/// `pose` given in the frame whose origin is `origin` (origin ∘ pose), the
/// inverse of [`crate::model::geometry::relative_to`].
pub fn compose(origin: Pose, pose: Pose) -> Pose {
    let (s, c) = origin.psi.sin_cos();
    Pose::new(
        origin.x + c * pose.x - s * pose.y,
        origin.y + s * pose.x + c * pose.y,
        wrap_angle(origin.psi + pose.psi),
    )
}

impl<'s> LiveController<'s> {
    /// The scenario's law at its start; a pose older than `timeout` \[s\]
    /// stops the robot. The scenario must have a control rate in Hz.
    pub fn new(scenario: &'s Scenario, timeout: f64) -> Result<Self, SimError> {
        let ControlRate::Hz(hz) = scenario.control_rate else {
            return Err(SimError::Setup(
                "a live controller runs at a rate: give [controller] rate_hz in Hz".into(),
            ));
        };
        if scenario.commands.is_some() {
            return Err(SimError::Setup(
                "an open-loop scenario ([commands]) has no controller to run".into(),
            ));
        }
        let clock = scenario.clock();
        Ok(Self {
            scenario,
            runner: scenario.law_runner(),
            shaper: CommandShaper::new(scenario),
            clock,
            ticker: Ticker::new(clock, hz).map_err(SimError::Setup)?,
            timeout,
            origin: None,
            start: None,
            last: None,
            hold_from: None,
            stop_tick: None,
            pose: None,
            stopped: false,
            samples: Vec::new(),
        })
    }

    /// Take a pose in the scenario's frame that arrived at node time `now`,
    /// stamped `stamp` \[s\]; `velocity` is its world velocity if the message
    /// carries one (odometry), else it is estimated from the previous pose.
    pub fn take_pose(
        &mut self,
        now: f64,
        stamp: f64,
        pose: Pose,
        velocity: Option<[f64; 2]>,
    ) -> Result<(), BadPose> {
        if !pose.is_finite() || velocity.is_some_and(|v| !(v[0].is_finite() && v[1].is_finite())) {
            return Err(BadPose::NotFinite(pose));
        }
        let velocity = velocity.unwrap_or_else(|| match self.pose {
            Some(p) if stamp > p.stamp => {
                let h = stamp - p.stamp;
                [(pose.x - p.pose.x) / h, (pose.y - p.pose.y) / h]
            }
            Some(p) => p.velocity,
            None => [0.0, 0.0],
        });
        self.pose = Some(Received {
            at: now,
            stamp,
            pose,
            velocity,
        });
        Ok(())
    }

    /// The law's time since its first update \[s\] (None before it).
    pub fn law_time(&self) -> Option<f64> {
        let (s, l) = (self.start?, self.last?);
        Some(self.clock.t_ns(l - s) as f64 * 1e-9)
    }

    /// The rows of the updates so far (the measured pose as `pose`).
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The tick grid's latest firing at or before node time `now`.
    fn latest_due(&self, rel: f64) -> Option<u64> {
        let k = ((rel + DUE_SLACK_S) / self.clock.dt()).floor().max(0.0) as u64;
        // A firing lies within one controller period of physics steps back.
        let back = (self.ticker.period() / self.clock.dt()).ceil() as u64 + 1;
        (k.saturating_sub(back)..=k)
            .rev()
            .find(|&j| self.ticker.fires(j))
    }

    /// At node time `now`: the action of a controller tick if one is due
    /// (None otherwise). Before the first pose the node waits one timeout
    /// before it sends zero commands.
    pub fn tick(&mut self, now: f64) -> Result<Option<Action>, SimError> {
        let origin = *self.origin.get_or_insert(now);
        let rel = now - origin;
        let Some(k) = self.latest_due(rel) else {
            return Ok(None);
        };
        let served = self.last.into_iter().chain(self.stop_tick).max();
        if served.is_some_and(|s| k <= s) {
            return Ok(None);
        }
        let fresh = self.pose.filter(|p| now - p.at <= self.timeout);
        let Some(received) = fresh else {
            if self.pose.is_none() && self.start.is_none() && rel <= self.timeout {
                return Ok(None);
            }
            let first = !self.stopped;
            self.stopped = true;
            // Frozen: no holds over the outage.
            self.hold_from = None;
            self.stop_tick = Some(k);
            let waiting = self.pose.is_none();
            return Ok(Some(Action::Stop { first, waiting }));
        };
        self.stopped = false;
        let start = *self.start.get_or_insert(k);
        if let Some(from) = self.hold_from {
            for _ in from..k {
                self.runner.hold(self.clock.dt());
            }
        }
        self.last = Some(k);
        self.hold_from = Some(k);
        let t_ns = self.clock.t_ns(k - start);
        let t = t_ns as f64 * 1e-9;
        let measured = received.pose;
        let input = control_input(self.scenario, t, measured);
        let out = self
            .runner
            .update(&input)
            .map_err(|e| control_error(t, e))?;
        let u = self.shaper.shape(self.scenario, t, measured, out)?;
        self.samples.push(Sample {
            step: self.samples.len() as u64,
            t_ns,
            pose: measured,
            velocity: received.velocity,
            measured,
            odometry: None,
            control: u.control,
            wheels: None,
        });
        Ok(Some(Action::Drive(u)))
    }

    /// |Y_r(θ) − P| of the latest update \[m\].
    pub fn reference_error(&self) -> Option<f64> {
        self.samples.last().map(reference_error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::closed_loop::PlantKind;
    use crate::sim::live::LiveTwin;
    use crate::sim::scenario::default_scenario_path;
    use crate::sim::{RunOptions, Trace};

    fn paper(duration: f64) -> Scenario {
        let mut sc = Scenario::load(&default_scenario_path()).unwrap();
        sc.duration = duration;
        sc
    }

    /// The live controller in lockstep with a live plant: each tick the
    /// plant's pose in, the command out, the plant stepped to the next tick.
    fn lockstep(sc: &Scenario, kind: PlantKind) -> Vec<Sample> {
        let mut ctl = LiveController::new(sc, 0.5).unwrap();
        let mut plant = LiveTwin::new(sc, kind).unwrap();
        let ticker = Ticker::new(sc.clock(), 120.0).unwrap();
        let n = sc.clock().steps_in(sc.duration);
        let mut k = 0;
        while k <= n {
            let s = plant.state();
            ctl.take_pose(s.t, s.t, s.truth, None).unwrap();
            match ctl.tick(s.t).unwrap() {
                Some(Action::Drive(u)) => plant.command(u.command.v, u.command.omega).unwrap(),
                other => panic!("at {} s: {other:?}", s.t),
            }
            let next = ticker.next_after(k);
            plant.step(next - k);
            k = next;
        }
        ctl.samples().to_vec()
    }

    #[test]
    fn in_lockstep_with_the_plant_it_is_runs_closed_loop_row_for_row() {
        // Independent of the transport: the same law, input and holds as
        // `run`'s sampled loop must give `run`'s rows (the kinematic plant,
        // whose pose depends on nothing but the commands).
        let sc = paper(10.0);
        let mut trace = Trace::default();
        crate::sim::run(&sc, PlantKind::Kinematic, RunOptions::default(), &mut trace).unwrap();
        let live = lockstep(&sc, PlantKind::Kinematic);
        assert_eq!(live.len(), trace.samples.len());
        for (a, b) in live.iter().zip(&trace.samples) {
            assert_eq!(a.t_ns, b.t_ns);
            assert_eq!(a.control.theta, b.control.theta, "at {} s", a.t());
            assert_eq!(
                (a.control.v, a.control.omega),
                (b.control.v, b.control.omega)
            );
            assert_eq!(a.pose, b.pose);
        }
    }

    #[test]
    fn on_the_twin_it_settles_when_run_does() {
        let sc = paper(10.0);
        let mut trace = Trace::default();
        crate::sim::run(&sc, PlantKind::Twin, RunOptions::default(), &mut trace).unwrap();
        let live = lockstep(&sc, PlantKind::Twin);
        let tol = crate::sim::metrics::DEFAULT_SETTLE_TOL;
        let run_t = crate::sim::metrics::settling_time(&trace.samples, tol).unwrap();
        let live_t = crate::sim::metrics::settling_time(&live, tol).unwrap();
        assert!(
            (run_t - live_t).abs() < 1e-9,
            "run {run_t} s, live {live_t} s"
        );
    }

    #[test]
    fn a_stale_pose_stops_the_robot_and_a_bad_one_is_refused() {
        let sc = paper(10.0);
        let mut c = LiveController::new(&sc, 0.5).unwrap();
        let stop = |first, waiting| Some(Action::Stop { first, waiting });
        // No pose: silence for one timeout, then zeros, flagged as waiting.
        assert_eq!(c.tick(0.0).unwrap(), None);
        assert_eq!(c.tick(0.6).unwrap(), stop(true, true));
        c.take_pose(0.7, 0.7, sc.initial_pose, None).unwrap();
        assert!(matches!(c.tick(0.71).unwrap(), Some(Action::Drive(_))));
        assert_eq!(c.law_time(), Some(0.0));
        let nan = Pose::new(f64::NAN, 0.0, 0.0);
        let e = c.take_pose(0.72, 0.72, nan, None).unwrap_err();
        assert!(e.to_string().contains("not a finite number"), "{e}");
        // The last good pose drives until it is 0.5 s old, then one outage.
        assert!(matches!(c.tick(1.0).unwrap(), Some(Action::Drive(_))));
        assert_eq!(c.tick(1.25).unwrap(), stop(true, false));
        assert_eq!(c.tick(1.27).unwrap(), stop(false, false));
        // A tick is served once.
        assert_eq!(c.tick(1.27).unwrap(), None);
        // The law's state is frozen over the outage: its θ moves on by no
        // more than one update's worth when the pose comes back.
        let theta = c.samples().last().unwrap().control.theta;
        c.take_pose(5.0, 5.0, sc.initial_pose, None).unwrap();
        assert!(matches!(c.tick(5.0).unwrap(), Some(Action::Drive(_))));
        let after = c.samples().last().unwrap().control.theta;
        assert!((after - theta).abs() < 0.01, "θ {theta} → {after}");
        assert_eq!(c.samples().len(), 3);
    }
}
