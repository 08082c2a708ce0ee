//! A live shadow of a real robot: the twin ([`LiveTwin`]) driven by the
//! robot's own commands as they arrive, compared with the robot's measured
//! pose and re-anchored at it every window, as `replay`'s windows are
//! (`studies::replay::predict_restart`): the twin is never reset (its wheels
//! and motors keep their state); its motion since the window's start is moved
//! rigidly onto the measured pose there,
//!
//!   prediction(t) = a ∘ p₀⁻¹ ∘ p(t),
//!
//! with a the measured pose and p₀ the twin's pose at the window's start. At
//! the end of a window (the horizon) the position and heading error of the
//! prediction against the measurement is the divergence; past a threshold
//! it is an alarm. A slipping wheel, a small wheel or a weak motor makes
//! the robot drift from the nominal twin within each window.
//!
//! Times: the measured poses carry the robot's stamps; the twin runs on its
//! own clock. The first measured pose fixes the offset between the two, so a
//! pose stamped s is compared with the twin at s + offset (interpolated in
//! the twin's recent poses).

use std::collections::VecDeque;

use crate::model::geometry::{Pose, relative_to, wrap_angle};
use crate::sim::closed_loop::{PlantKind, SimError};
use crate::sim::live::{BadCommand, LiveState, LiveTwin};
use crate::sim::scenario::Scenario;

/// Twin poses kept for the comparison with late measurements \[s\].
pub const HISTORY_S: f64 = 2.0;

/// How a shadow compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowConfig {
    /// Length of each window, the horizon of the divergence \[s\].
    pub window: f64,
    /// Position divergence that raises the alarm \[m\].
    pub threshold_m: f64,
    /// Heading divergence that raises the alarm \[rad\].
    pub threshold_rad: f64,
}

/// The divergence at the end of one window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// The measured pose's stamp at the horizon \[s\], on the robot's clock.
    pub stamp: f64,
    /// Time since the window's anchor \[s\] (the window, to within a pose period).
    pub horizon: f64,
    /// Distance of the prediction from the measured position \[m\].
    pub position: f64,
    /// Measured minus predicted heading, wrapped \[rad\].
    pub heading: f64,
    /// Past either threshold?
    pub alarm: bool,
}

/// Where the current window started.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Anchor {
    stamp: f64,
    measured: Pose,
    twin: Pose,
}

/// The twin beside the robot, its clock offset and its current window.
pub struct Shadow {
    live: LiveTwin,
    cfg: ShadowConfig,
    /// (twin time \[s\], true twin pose), oldest first, at most [`HISTORY_S`].
    history: VecDeque<(f64, Pose)>,
    /// Twin time minus robot stamp, fixed by the first measured pose.
    offset: Option<f64>,
    anchor: Option<Anchor>,
    /// The last measured pose, with its stamp.
    last_measured: Option<(f64, Pose)>,
}

impl Shadow {
    /// The scenario's twin at rest, waiting for commands and poses.
    pub fn new(scenario: &Scenario, cfg: ShadowConfig) -> Result<Self, SimError> {
        let live = LiveTwin::new(scenario, PlantKind::Twin)?;
        let mut history = VecDeque::new();
        history.push_back((0.0, live.state().truth));
        Ok(Self {
            live,
            cfg,
            history,
            offset: None,
            anchor: None,
            last_measured: None,
        })
    }

    /// The twin being driven.
    pub fn live(&self) -> &LiveTwin {
        &self.live
    }

    /// Take the robot's command (v, ω), as [`LiveTwin::command`].
    pub fn command(&mut self, v: f64, omega: f64) -> Result<(), BadCommand> {
        self.live.command(v, omega)
    }

    /// Advance the twin `n` physics steps, keeping its pose for the comparisons.
    pub fn step(&mut self, n: u64) {
        self.live.step(n);
        let s = self.live.state();
        self.history.push_back((s.t, s.truth));
        // Bounded: the history holds at most HISTORY_S of periods.
        while self
            .history
            .front()
            .is_some_and(|(t, _)| s.t - t > HISTORY_S)
        {
            self.history.pop_front();
        }
    }

    /// The twin's true pose at twin time `t`, linear between kept poses;
    /// `None` before the oldest one kept.
    fn twin_at(&self, t: f64) -> Option<Pose> {
        let (&(t_last, p_last), &(t_first, _)) = (self.history.back()?, self.history.front()?);
        if t >= t_last {
            return Some(p_last);
        }
        if t < t_first {
            return None;
        }
        let i = self.history.partition_point(|(ti, _)| *ti <= t);
        let ((t0, a), (t1, b)) = (self.history[i - 1], self.history[i]);
        let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        Some(Pose::new(
            a.x + f * (b.x - a.x),
            a.y + f * (b.y - a.y),
            a.psi + f * wrap_angle(b.psi - a.psi),
        ))
    }

    /// The window's prediction from the twin's pose `p`: a ∘ p₀⁻¹ ∘ p.
    fn predicted(a: &Anchor, p: Pose) -> Pose {
        let rel = relative_to(a.twin, p);
        let (s, c) = a.measured.psi.sin_cos();
        Pose::new(
            a.measured.x + c * rel.x - s * rel.y,
            a.measured.y + s * rel.x + c * rel.y,
            wrap_angle(a.measured.psi + rel.psi),
        )
    }

    /// The twin now, re-anchored in the current window (in the measured
    /// poses' frame), with its state; the twin's own pose before the first
    /// measurement.
    pub fn prediction_now(&self) -> (Pose, LiveState) {
        let s = self.live.state();
        let p = self
            .anchor
            .map_or(s.truth, |a| Self::predicted(&a, s.truth));
        (p, s)
    }

    /// The twin's time on the robot's clock \[s\] (None before the first measured pose).
    pub fn robot_time(&self) -> Option<f64> {
        self.offset.map(|o| self.live.t() - o)
    }

    /// The last measured pose and its stamp.
    pub fn last_measured(&self) -> Option<(f64, Pose)> {
        self.last_measured
    }

    /// A measured pose stamped `stamp` \[s\] (robot clock): the divergence
    /// if it ends a window (which then restarts at it). Poses not after
    /// the last one, or older than the twin's kept history, are skipped.
    pub fn measured(&mut self, stamp: f64, pose: Pose) -> Option<Divergence> {
        if !(stamp.is_finite() && pose.is_finite())
            || self.last_measured.is_some_and(|(s, _)| stamp <= s)
        {
            return None;
        }
        self.last_measured = Some((stamp, pose));
        let offset = *self.offset.get_or_insert(self.live.t() - stamp);
        let twin = self.twin_at(stamp + offset)?;
        let here = Anchor {
            stamp,
            measured: pose,
            twin,
        };
        let Some(a) = self.anchor else {
            self.anchor = Some(here);
            return None;
        };
        let horizon = stamp - a.stamp;
        if horizon < self.cfg.window - 1e-9 {
            return None;
        }
        let p = Self::predicted(&a, twin);
        let position = (pose.x - p.x).hypot(pose.y - p.y);
        let heading = wrap_angle(pose.psi - p.psi);
        self.anchor = Some(here);
        Some(Divergence {
            stamp,
            horizon,
            position,
            heading,
            alarm: position > self.cfg.threshold_m || heading.abs() > self.cfg.threshold_rad,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::default_scenario_path;

    fn shadow(window: f64) -> Shadow {
        let sc = Scenario::load(&default_scenario_path()).unwrap();
        let cfg = ShadowConfig {
            window,
            threshold_m: 0.01,
            threshold_rad: 0.03,
        };
        Shadow::new(&sc, cfg).unwrap()
    }

    /// A robot that is the twin's own motion, seen in another frame and
    /// on another clock, never diverges; one that turns less does, by the
    /// closed form of a unicycle.
    #[test]
    fn own_motion_does_not_diverge_and_a_turn_deficit_does() {
        let mut own = shadow(1.0);
        let mut reference = shadow(1.0);
        let per = (0.02 / own.live().dt()).round() as u64;
        let frame = Pose::new(5.0, -3.0, 1.0);
        let (mut divs, mut fake) = (Vec::new(), Vec::new());
        let mut robot = Pose::new(0.0, 0.0, 0.0);
        for k in 0..250u32 {
            for s in [&mut own, &mut reference] {
                s.command(0.2, 0.5).unwrap();
                s.step(per);
            }
            let truth = reference.live().state().truth;
            // The same motion in a frame turned by 1 rad, stamped 1000 s later.
            let seen = Shadow::predicted(
                &Anchor {
                    stamp: 0.0,
                    measured: frame,
                    twin: Pose::default(),
                },
                truth,
            );
            let stamp = 1000.0 + f64::from(k) * 0.02;
            divs.extend(own.measured(stamp, seen));
            // A unicycle at (0.2, 0.45): a 0.05 rad/s deficit.
            robot = Pose::new(
                robot.x + 0.2 * robot.psi.cos() * 0.02,
                robot.y + 0.2 * robot.psi.sin() * 0.02,
                robot.psi + 0.45 * 0.02,
            );
            fake.push((stamp, robot));
        }
        assert_eq!(divs.len(), 4, "{divs:?}");
        for d in &divs {
            assert!(
                d.position < 1e-9 && d.heading.abs() < 1e-9 && !d.alarm,
                "{d:?}"
            );
        }
        let mut s = shadow(1.0);
        let mut last = None;
        for (stamp, p) in fake {
            s.command(0.2, 0.5).unwrap();
            s.step(per);
            last = s.measured(stamp, p).or(last);
        }
        // Past the spin-up, each window's heading error is the deficit × 1 s.
        let d = last.unwrap();
        assert!((d.heading + 0.05).abs() < 0.01 && d.alarm, "{d:?}");
    }
}
