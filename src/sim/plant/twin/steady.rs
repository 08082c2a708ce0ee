//! The floor forces that hold a steady motion: what the wheels must push with
//! to keep the chassis at forward speed v and yaw rate ω against the caster's
//! rolling resistance, so that a twin started moving can start its motors
//! (and their speed loops' integrators) at the voltages that hold it.
//!
//! Body frame, P (the axle midpoint) at the origin, x forward, y left; the
//! wheels at (0, ±B/2), the caster at (x_c, 0), the centre of mass at
//! (c_x, c_y). Steady motion (v and ω constant) accelerates the centre of mass
//! centripetally, a = ω ẑ × v_com with v_com = (v − ω c_y, ω c_x), and turns it
//! without angular acceleration. With F_L, F_R the wheels' forces along x,
//! S their lateral force (both at x = 0) and f the caster's force:
//!
//!   F_L + F_R + f_x = m a_x = −m ω² c_x
//!   S + f_y         = m a_y = m (ω v − ω² c_y)
//!   −(B/2 − c_y) F_L + (B/2 + c_y) F_R − c_x S + (x_c − c_x) f_y + c_y f_x = 0
//!
//! (moments about the centre of mass). Straight ahead with the centre of mass
//! on the centre line, each wheel carries half the caster's drag.

/// The chassis of a steady motion, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyMotion {
    /// Forward speed of P [m/s] and yaw rate [rad/s].
    pub v: f64,
    pub omega: f64,
    pub mass: f64,
    /// Centre of mass (c_x, c_y) [m].
    pub com: [f64; 2],
    pub separation: f64,
}

impl SteadyMotion {
    /// Velocity of the body point `p` [m/s].
    pub fn velocity_at(&self, p: [f64; 2]) -> [f64; 2] {
        [self.v - self.omega * p[1], self.omega * p[0]]
    }

    /// Acceleration of the centre of mass [m/s²].
    pub fn com_acceleration(&self) -> [f64; 2] {
        let u = self.velocity_at(self.com);
        [-self.omega * u[1], self.omega * u[0]]
    }

    /// The wheels' forces on the chassis along x, `[left, right]` [N], and
    /// their lateral force [N], that hold the motion against the force
    /// `caster` [N] (body frame) acting at the caster's contact (x_c, 0).
    pub fn wheel_forces(&self, caster: [f64; 2], caster_x: f64) -> ([f64; 2], f64) {
        let [cx, cy] = self.com;
        let a = self.com_acceleration();
        let along = self.mass * a[0] - caster[0];
        let lateral = self.mass * a[1] - caster[1];
        let half = 0.5 * self.separation;
        // (B/2 + c_y) F_R − (B/2 − c_y) F_L = m, with F_L = along − F_R.
        let m = cx * lateral - (caster_x - cx) * caster[1] - cy * caster[0];
        let right = (m + (half - cy) * along) / self.separation;
        ([along - right, right], lateral)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The forces of every contact balance the inertial load (Newton) and
    /// have no moment about the centre of mass (Euler), summed here point by
    /// point with cross products, on arbitrary motions and chassis.
    #[test]
    fn wheel_forces_balance_the_chassis() {
        let cases = [
            (0.3, 1.2, [-0.03, 0.004], 0.2, [-0.8, 0.1], -0.15),
            (-0.2, 0.5, [0.01, -0.02], 0.3, [0.4, -0.6], 0.12),
            (0.0, -2.0, [-0.05, 0.0], 0.25, [0.0, 0.7], -0.2),
            (0.4, 0.0, [0.0, 0.01], 0.18, [-1.1, 0.0], -0.1),
        ];
        for (v, omega, com, separation, caster, caster_x) in cases {
            let s = SteadyMotion {
                v,
                omega,
                mass: 1.7,
                com,
                separation,
            };
            let ([fl, fr], lat) = s.wheel_forces(caster, caster_x);
            // Lateral split between the wheels is irrelevant: both at x = 0.
            let forces = [
                ([0.0, 0.5 * separation], [fl, 0.5 * lat]),
                ([0.0, -0.5 * separation], [fr, 0.5 * lat]),
                ([caster_x, 0.0], caster),
            ];
            let a = s.com_acceleration();
            let (mut sum, mut moment) = ([0.0, 0.0], 0.0);
            for (p, f) in forces {
                sum = [sum[0] + f[0], sum[1] + f[1]];
                moment += (p[0] - com[0]) * f[1] - (p[1] - com[1]) * f[0];
            }
            assert!(
                (sum[0] - s.mass * a[0]).abs() < 1e-12,
                "{sum:?} vs m a {a:?}"
            );
            assert!(
                (sum[1] - s.mass * a[1]).abs() < 1e-12,
                "{sum:?} vs m a {a:?}"
            );
            assert!(moment.abs() < 1e-12, "moment {moment}");
        }
    }

    #[test]
    fn straight_ahead_each_wheel_carries_half_the_drag() {
        let s = SteadyMotion {
            v: 0.25,
            omega: 0.0,
            mass: 1.7,
            com: [-0.03, 0.0],
            separation: 0.2,
        };
        let ([fl, fr], lat) = s.wheel_forces([-0.4, 0.0], -0.15);
        assert!(
            (fl - 0.2).abs() < 1e-15 && (fr - 0.2).abs() < 1e-15,
            "{fl} {fr}"
        );
        assert_eq!(lat, 0.0);
    }
}
