//! Commands sent to a robot over time: a scenario's open-loop `[commands]`
//! schedule, a value stamped with its time, and the wheel radius and
//! separation that turn (v, ω) into wheel set-points. Scenarios hold the
//! schedule, logs hold timed commands; the open loop (`crate::sim::open_loop`)
//! sends them to a plant.

use serde::Deserialize;

use crate::error::{Checker, ConfigError};
use crate::model::clock::{Clock, Ticker};

/// `[commands]` in a scenario: an open-loop schedule, piecewise linear in time.
///
/// Exactly one of `wheels` (`[t, left, right]`, rad/s) or `twist`
/// (`[t, v, ω]`, m/s and rad/s). Before the first point its value holds, after
/// the last point the last value; two points at the same time make a step.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CommandSchedule {
    /// How often the command is sent to the plant \[Hz\] (the log's row rate).
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Wheel-speed set-points `[t, left, right]` [s, rad/s, rad/s].
    pub wheels: Option<Vec<[f64; 3]>>,
    /// Unicycle commands `[t, v, ω]` [s, m/s, rad/s], turned into set-points with the
    /// asset's nominal r and B (eq. 39), as a robot's driver does.
    pub twist: Option<Vec<[f64; 3]>>,
}

fn default_rate() -> f64 {
    100.0
}

impl CommandSchedule {
    /// The points and which kind they are.
    pub(crate) fn points(&self) -> (&[[f64; 3]], bool) {
        match (&self.wheels, &self.twist) {
            (Some(w), _) => (w, true),
            (None, Some(t)) => (t, false),
            (None, None) => (&[], true),
        }
    }

    /// Check the table; errors name `commands.…` keys of `c`'s file.
    pub fn validate(&self, c: &Checker<'_>, clock: Clock) -> Result<(), ConfigError> {
        Ticker::new(clock, self.rate_hz).map_err(|r| c.err("commands.rate_hz", r))?;
        let key = match (&self.wheels, &self.twist) {
            (Some(_), Some(_)) => {
                return Err(c.err("commands", "give `wheels` or `twist`, not both"));
            }
            (None, None) => {
                return Err(c.err(
                    "commands",
                    "needs `wheels = [[t, left, right], …]` or `twist = [[t, v, omega], …]`",
                ));
            }
            (Some(_), None) => "commands.wheels",
            (None, Some(_)) => "commands.twist",
        };
        let (pts, _) = self.points();
        if pts.is_empty() {
            return Err(c.err(key, "needs at least one point"));
        }
        for (i, p) in pts.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(c.err(&format!("{key}[{i}]"), format!("{p:?} is not finite")));
            }
            if i > 0 && p[0] < pts[i - 1][0] {
                return Err(c.err(
                    &format!("{key}[{i}]"),
                    format!(
                        "times must not decrease: t = {} s follows t = {} s",
                        p[0],
                        pts[i - 1][0]
                    ),
                ));
            }
            if i > 1 && p[0] == pts[i - 1][0] && p[0] == pts[i - 2][0] {
                return Err(c.err(
                    &format!("{key}[{i}]"),
                    format!("three points at t = {} s: a step takes two", p[0]),
                ));
            }
        }
        Ok(())
    }

    /// The schedule's value at `t`: `[left, right]` or `[v, ω]`. At a step the later point wins.
    pub fn value_at(&self, t: f64) -> [f64; 2] {
        let (pts, _) = self.points();
        let i = pts.partition_point(|p| p[0] <= t);
        if i == 0 {
            return [pts[0][1], pts[0][2]];
        }
        if i == pts.len() {
            let p = pts[pts.len() - 1];
            return [p[1], p[2]];
        }
        let (a, b) = (pts[i - 1], pts[i]);
        let s = (t - a[0]) / (b[0] - a[0]);
        [a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2])]
    }

    /// Time of the last point \[s\].
    pub fn end(&self) -> f64 {
        self.points().0.last().map_or(0.0, |p| p[0])
    }
}

/// The r and B that turn (v, ω) into wheel set-points (eq. 39), and that turn
/// wheel set-points back into (v, ω) for the kinematic plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandConversion {
    pub wheel_radius: f64,
    pub wheel_separation: f64,
}

/// A value at a time \[s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timed<T> {
    pub t: f64,
    pub value: T,
}
