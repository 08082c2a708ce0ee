//! The robot's own firmware between a (v, ω) command and its wheels: the
//! `[firmware]` table of an asset. A robot such as the iRobot Create takes
//! (v, ω) (or wheel rim speeds) over its serial interface and turns them into
//! wheel-speed set-points itself, with the wheel radius and separation its
//! firmware (and driver) were written for: its NOMINAL r and B, which a
//! calibration of the physical `[geometry]` does not change. It clamps each
//! wheel to its speed limit and, where it has one, ramps the set-points at an
//! acceleration limit. The speed loop that then follows the set-points is the
//! asset's `[wheel_speed_loop]`.
//!
//! Everything here is a pure function of the table's constants: the state
//! of the ramp (the set-points in force) is the caller's.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::error::{Checker, ConfigError};

/// `[firmware]` of an asset: the robot's own command conversion and limits,
/// in its nominal terms (rim speeds at `wheel_radius`).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Firmware {
    /// The wheel radius r the firmware converts rim speeds with \[m\]
    /// (ros2_controllers `wheel_radius`).
    pub wheel_radius: f64,
    /// The wheel separation B the (v, ω) command is split with \[m\]
    /// (ros2_controllers `wheel_separation`).
    pub wheel_separation: f64,
    /// Per-wheel rim-speed limit, in the firmware's terms \[m/s\]: each
    /// wheel's set-point is clamped to ± this (the other wheel is not rescaled).
    pub max_wheel_speed: f64,
    /// Rim acceleration limit of each wheel's set-point \[m/s²\]; absent: the
    /// set-points step to each new command.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_acceleration: Option<f64>,
    #[serde(default)]
    pub provenance: BTreeMap<String, String>,
}

/// The `[firmware]` keys, in the order of the table (for provenance checks).
pub const FIELDS: [&str; 4] = [
    "wheel_radius",
    "wheel_separation",
    "max_wheel_speed",
    "max_acceleration",
];

impl Firmware {
    /// Check the values; errors name `firmware.…` keys of `c`'s file.
    pub fn validate(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        c.positive("firmware.wheel_radius", self.wheel_radius)?;
        c.positive("firmware.wheel_separation", self.wheel_separation)?;
        c.positive("firmware.max_wheel_speed", self.max_wheel_speed)?;
        if let Some(a) = self.max_acceleration {
            c.positive("firmware.max_acceleration", a)?;
        }
        Ok(())
    }

    /// The field of `leaf` (`wheel_radius`), `None` for an unset limit.
    pub(crate) fn field_mut(&mut self, leaf: &str) -> Option<&mut f64> {
        Some(match leaf {
            "wheel_radius" => &mut self.wheel_radius,
            "wheel_separation" => &mut self.wheel_separation,
            "max_wheel_speed" => &mut self.max_wheel_speed,
            "max_acceleration" => self.max_acceleration.as_mut()?,
            _ => return None,
        })
    }

    /// Every numeric value under its registry key; optional ones only when given.
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        let mut out = vec![
            ("firmware.wheel_radius", self.wheel_radius),
            ("firmware.wheel_separation", self.wheel_separation),
            ("firmware.max_wheel_speed", self.max_wheel_speed),
        ];
        if let Some(a) = self.max_acceleration {
            out.push(("firmware.max_acceleration", a));
        }
        out
    }

    /// Wheel set-points `[left, right]` [rad/s] of a (v, ω) command: the rim
    /// speeds v ∓ ω B/2 (eq. 39 with the nominal B), each clamped to
    /// ±`max_wheel_speed`, over the nominal r. A non-finite command is a stop.
    pub fn wheel_setpoints(&self, v: f64, omega: f64) -> [f64; 2] {
        let half = 0.5 * self.wheel_separation * omega;
        [v - half, v + half].map(|rim| self.clamp_rim(rim) / self.wheel_radius)
    }

    /// Wheel set-points given directly [rad/s], clamped to the rim-speed limit.
    pub fn clamp_setpoints(&self, wheels: [f64; 2]) -> [f64; 2] {
        wheels.map(|w| self.clamp_rim(w * self.wheel_radius) / self.wheel_radius)
    }

    fn clamp_rim(&self, rim: f64) -> f64 {
        if rim.is_finite() {
            rim.clamp(-self.max_wheel_speed, self.max_wheel_speed)
        } else {
            0.0
        }
    }

    /// The set-points in force `dt` seconds after `current`, moving toward
    /// `target` [rad/s] at most `max_acceleration / r` per second each (the
    /// rim's acceleration limit), or at once without a limit.
    pub fn ramp(&self, current: [f64; 2], target: [f64; 2], dt: f64) -> [f64; 2] {
        let Some(a) = self.max_acceleration else {
            return target;
        };
        let step = a / self.wheel_radius * dt;
        std::array::from_fn(|i| {
            let d = target[i] - current[i];
            current[i] + d.clamp(-step, step)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn create() -> Firmware {
        Firmware {
            wheel_radius: 0.04,
            wheel_separation: 0.25,
            max_wheel_speed: 0.5,
            max_acceleration: Some(1.0),
            provenance: BTreeMap::new(),
        }
    }

    #[test]
    fn a_turn_splits_into_rim_speeds_with_the_nominal_b() {
        let f = create();
        // v = 0.1, ω = 0.4: rims 0.1 ∓ 0.05 m/s, over r = 0.04.
        let [l, r] = f.wheel_setpoints(0.1, 0.4);
        assert!((l - 0.05 / 0.04).abs() < 1e-12 && (r - 0.15 / 0.04).abs() < 1e-12);
    }

    #[test]
    fn each_wheel_is_clamped_on_its_own() {
        let f = create();
        // Rims 0.7 ∓ 0.125: the right one (0.825) clamps to 0.5, the left (0.575) too.
        let [l, r] = f.wheel_setpoints(0.7, 1.0);
        assert_eq!([l, r], [0.5 / 0.04, 0.5 / 0.04]);
        let [l, r] = f.wheel_setpoints(0.3, 2.0);
        // Rims 0.05 and 0.55: only the right clamps.
        assert!((l - 0.05 / 0.04).abs() < 1e-12 && r == 0.5 / 0.04);
        assert_eq!(f.wheel_setpoints(f64::NAN, 0.0), [0.0, 0.0]);
    }

    #[test]
    fn the_ramp_moves_at_the_rim_acceleration_and_stops_on_the_target() {
        let f = create();
        // 1 m/s² at r = 0.04 is 25 rad/s²: 0.25 rad/s in 10 ms.
        let next = f.ramp([0.0, 1.0], [10.0, 1.1], 0.01);
        assert!((next[0] - 0.25).abs() < 1e-12);
        assert!((next[1] - 1.1).abs() < 1e-12);
        let mut no_limit = create();
        no_limit.max_acceleration = None;
        assert_eq!(no_limit.ramp([0.0, 0.0], [3.0, -3.0], 1e-3), [3.0, -3.0]);
    }
}
