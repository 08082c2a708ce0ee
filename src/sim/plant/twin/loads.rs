//! Normal loads of the three floor contacts (two wheels, the caster) from the
//! statics of the robot under gravity and its own inertial load.
//!
//! Contacts at (0, ±B/2) and (x_c, 0) on the floor, the centre of mass at
//! (c_x, c_y, h). With the chassis accelerating at a = (a_x, a_y) (body
//! frame), the weight m g and the inertial load −m a at the centre of mass
//! act on the floor like the weight alone at the centre of pressure
//!
//!   p = (c_x − a_x h / g, c_y − a_y h / g)
//!
//! (moments about the floor: m g c_x − m a_x h = m g p_x, and likewise in
//! roll), so the loads are m g times the barycentric coordinates of p in the
//! support triangle: the caster carries N_c = m g p_x / x_c, the wheels split
//! the rest with N_L − N_R = 2 m g p_y / B. Braking (a_x < 0) moves p forward
//! (onto the wheels if the caster trails, onto the caster if it leads); a
//! left turn (a_y > 0 towards the centre) moves p right, onto the outer wheel.
//!
//! When p leaves the triangle a real robot tips. The twin is planar and
//! cannot: it clamps the load that would go negative at zero by moving p to
//! the nearest point of the triangle (loads still sum to m g), and reports
//! the contact that lifts.

use anyhow::{Result, bail};

use crate::model::robot::Robot;

/// Normal loads of the three floor contacts \[N\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalLoads {
    /// `[left, right]` wheel loads.
    pub wheel: [f64; 2],
    pub caster: f64,
}

/// Which contacts carry no load: `[left, right, caster]`.
pub type Lifted = [bool; 3];

/// The load statics of one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadModel {
    /// m g [N].
    weight: f64,
    gravity: f64,
    /// The loads at rest, and m g / x_c and 2 m g / B for the moving ones.
    at_rest: NormalLoads,
    caster_per_m: f64,
    wheel_per_m: f64,
    /// Centre of mass: body x, y and height above the floor [m].
    com: [f64; 3],
    caster_x: f64,
    separation: f64,
}

impl LoadModel {
    /// The model of `robot`; an error if it would tip over at rest.
    pub fn from_robot(robot: &Robot, gravity: f64) -> Result<Self> {
        let m = &robot.inertia;
        let weight = m.mass * gravity;
        let mut model = Self {
            weight,
            gravity,
            at_rest: NormalLoads {
                wheel: [0.0; 2],
                caster: 0.0,
            },
            caster_per_m: weight / robot.wheels.caster_x,
            wheel_per_m: weight / robot.geometry.wheel_separation,
            com: [m.com_x, m.com_y, m.com_z],
            caster_x: robot.wheels.caster_x,
            separation: robot.geometry.wheel_separation,
        };
        let l = model.inside([m.com_x, m.com_y]);
        model.at_rest = l;
        if l.caster < 0.0 || l.wheel[0] < 0.0 || l.wheel[1] < 0.0 {
            bail!(
                "the centre of mass ({}, {}) lies outside the support triangle of the wheels \
                 (0, ±{}) and the caster ({}, 0): the robot would tip (loads L {:.3} N, \
                 R {:.3} N, caster {:.3} N)",
                m.com_x,
                m.com_y,
                model.separation / 2.0,
                model.caster_x,
                l.wheel[0],
                l.wheel[1],
                l.caster
            );
        }
        Ok(model)
    }

    /// The loads at rest.
    pub fn static_loads(&self) -> NormalLoads {
        self.at_rest
    }

    /// The loads while the centre of mass accelerates at `accel` (body frame
    /// x forward, y left [m/s²]), with the contacts that lifted.
    pub fn loads(&self, accel: [f64; 2]) -> (NormalLoads, Lifted) {
        let h = self.com[2];
        if h == 0.0 {
            // The centre of pressure is the centre of mass: the loads at rest, exactly.
            return (self.at_rest, [false; 3]);
        }
        // The centre of pressure, and the loads at it (multiplications only:
        // this runs every physics step).
        let lever = h / self.gravity;
        let p = [
            self.com[0] - accel[0] * lever,
            self.com[1] - accel[1] * lever,
        ];
        let caster = self.caster_per_m * p[0];
        let half = 0.5 * (self.weight - caster);
        let diff = self.wheel_per_m * p[1];
        let l = NormalLoads {
            wheel: [half + diff, half - diff],
            caster,
        };
        if l.caster >= 0.0 && l.wheel[0] >= 0.0 && l.wheel[1] >= 0.0 {
            return (l, [false; 3]);
        }
        // The nearest point of the triangle, as weights of its corners
        // [left, right, caster]: on an edge, the opposite contact lifts.
        let w = self.nearest_in_triangle(p).map(|x| x * self.weight);
        let l = NormalLoads {
            wheel: [w[0], w[1]],
            caster: w[2],
        };
        (l, w.map(|x| x == 0.0))
    }

    /// m g at barycentric coordinates of `p` (negative outside the triangle).
    fn inside(&self, p: [f64; 2]) -> NormalLoads {
        let w = self.weight;
        let b = self.separation;
        // Moments about the axle: N_c x_c = W p_x. About the centre line: (N_L − N_R) B/2 = W p_y.
        let caster = w * p[0] / self.caster_x;
        let half = 0.5 * (w - caster);
        NormalLoads {
            wheel: [half + w * p[1] / b, half - w * p[1] / b],
            caster,
        }
    }

    /// Barycentric weights `[left, right, caster]` of the point of the support
    /// triangle nearest to `p` (outside it: a point of an edge, one weight 0,
    /// or a corner, two).
    fn nearest_in_triangle(&self, p: [f64; 2]) -> [f64; 3] {
        let half = 0.5 * self.separation;
        let verts = [[0.0, half], [0.0, -half], [self.caster_x, 0.0]];
        let mut best = [1.0, 0.0, 0.0];
        let mut best_d = f64::INFINITY;
        for k in 0..3 {
            let (ia, ib) = (k, (k + 1) % 3);
            let (a, b) = (verts[ia], verts[ib]);
            let ab = [b[0] - a[0], b[1] - a[1]];
            let t = (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1])
                / (ab[0] * ab[0] + ab[1] * ab[1]))
                .clamp(0.0, 1.0);
            let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d < best_d {
                best_d = d;
                best = [0.0; 3];
                best[ia] = 1.0 - t;
                best[ib] = t;
            }
        }
        best
    }
}

/// The static loads of `robot` (at rest), or an error if it would tip over.
pub fn normal_loads(robot: &Robot, gravity: f64) -> Result<NormalLoads> {
    Ok(LoadModel::from_robot(robot, gravity)?.static_loads())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garcia_loads_balance_the_weight() {
        let robot = Robot::garcia();
        let l = normal_loads(&robot, 9.81).unwrap();
        let w = robot.inertia.mass * 9.81;
        assert!((l.wheel[0] + l.wheel[1] + l.caster - w).abs() < 1e-12);
        assert!((l.caster * robot.wheels.caster_x - w * robot.inertia.com_x).abs() < 1e-12);
        assert_eq!(l.wheel[0], l.wheel[1]);
    }

    #[test]
    fn off_centre_com_loads_the_near_wheel() {
        let mut robot = Robot::garcia();
        robot.inertia.com_y = 0.02;
        let l = normal_loads(&robot, 9.81).unwrap();
        assert!(l.wheel[0] > l.wheel[1]);
        let b = robot.geometry.wheel_separation;
        let w = robot.inertia.mass * 9.81;
        assert!(((l.wheel[0] - l.wheel[1]) * b / 2.0 - w * 0.02).abs() < 1e-12);
        robot.inertia.com_x = 0.05; // ahead of the axle, caster behind: tips forward
        assert!(normal_loads(&robot, 9.81).is_err());
    }

    /// Hand statics of the rigid robot with the inertial load at the centre
    /// of mass, written out as three balance equations and solved by
    /// elimination (independent of the centre-of-pressure form above).
    fn hand_statics(robot: &Robot, g: f64, a: [f64; 2]) -> [f64; 3] {
        let (m, i) = (robot.inertia.mass, &robot.inertia);
        let (xc, b2) = (robot.wheels.caster_x, robot.geometry.wheel_separation / 2.0);
        // Σ M_y about the axle line: −x_c N_c + m g c_x − m a_x h = 0.
        let nc = (m * g * i.com_x - m * a[0] * i.com_z) / xc;
        // Σ M_x about the centre line: b (N_L − N_R) − m g c_y + m a_y h = 0.
        let diff = (m * g * i.com_y - m * a[1] * i.com_z) / b2;
        // Σ F_z: N_L + N_R + N_c = m g.
        let sum = m * g - nc;
        [(sum + diff) / 2.0, (sum - diff) / 2.0, nc]
    }

    #[test]
    fn loads_follow_the_acceleration_like_the_hand_statics() {
        let mut robot = Robot::garcia();
        robot.inertia.com_z = 0.06;
        robot.inertia.com_y = 0.004;
        let model = LoadModel::from_robot(&robot, 9.81).unwrap();
        let w = robot.inertia.mass * 9.81;
        for a in [
            [1.5, 0.0],
            [-2.0, 0.0],
            [0.0, 2.5],
            [0.7, -1.9],
            [-1.0, 3.0],
        ] {
            let (l, lifted) = model.loads(a);
            assert_eq!(lifted, [false; 3], "{a:?}");
            let hand = hand_statics(&robot, 9.81, a);
            for (got, want) in [l.wheel[0], l.wheel[1], l.caster].iter().zip(hand) {
                assert!((got - want).abs() < 1e-12 * w, "{a:?}: {l:?} vs {hand:?}");
            }
            assert!((l.wheel[0] + l.wheel[1] + l.caster - w).abs() < 1e-12 * w);
        }
        // The caster trails: accelerating loads it, braking unloads it; a
        // left turn loads the right (outer) wheel.
        let st = model.static_loads();
        assert!(model.loads([1.0, 0.0]).0.caster > st.caster);
        assert!(model.loads([-1.0, 0.0]).0.caster < st.caster);
        let turn = model.loads([0.0, 1.0]).0;
        assert!(turn.wheel[1] > turn.wheel[0]);
    }

    #[test]
    fn a_load_that_would_go_negative_is_clamped_and_named() {
        let mut robot = Robot::garcia();
        robot.inertia.com_z = 0.1;
        let model = LoadModel::from_robot(&robot, 9.81).unwrap();
        let w = robot.inertia.mass * 9.81;
        // Hard braking: p moves ahead of the axle, the trailing caster lifts.
        let (l, lifted) = model.loads([-6.0, 0.0]);
        assert_eq!(lifted, [false, false, true]);
        assert_eq!(l.caster, 0.0);
        assert!((l.wheel[0] + l.wheel[1] - w).abs() < 1e-12 * w);
        // A fast left turn: the inner (left) wheel lifts.
        let (l, lifted) = model.loads([0.0, 12.0]);
        assert_eq!(lifted, [true, false, false], "{l:?}");
        assert_eq!(l.wheel[0], 0.0);
        assert!((l.wheel[1] + l.caster - w).abs() < 1e-12 * w);
        assert!(l.caster > 0.0);
        // Both at once: only the far right wheel's vertex is left.
        let (l, lifted) = model.loads([-40.0, -40.0]);
        assert_eq!(lifted, [false, true, true], "{l:?}");
        assert!((l.wheel[0] - w).abs() < 1e-12 * w);
    }

    /// Where a load reaches zero, found by bisection on [`LoadModel::loads`]
    /// over the acceleration a·`dir`, a from 0 to `hi` (that load positive at
    /// 0 and lifted at `hi`).
    fn lift_off(model: &LoadModel, dir: [f64; 2], hi: f64, which: usize) -> f64 {
        let load = |a: f64| {
            let (l, _) = model.loads([a * dir[0], a * dir[1]]);
            [l.wheel[0], l.wheel[1], l.caster][which]
        };
        let (mut lo, mut hi) = (0.0, hi);
        assert!(load(lo) > 0.0 && load(hi) == 0.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if load(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi)
    }

    /// The tip limits docs/physics.md quotes, from the geometry of the support
    /// triangle. A left turn (a_y > 0) moves the centre of pressure right by
    /// a_y h/g along y at the centre of mass's x = c_x; the inner (left)
    /// wheel lifts when it reaches the edge from the right wheel (0, −B/2) to
    /// the caster (x_c, 0), which crosses x = c_x at y = −B/2 (1 − c_x/x_c):
    /// a_y = g (c_y + B/2 (1 − c_x/x_c))/h, not g B/(2h) (the edge is not the
    /// line through the wheels). Braking (a_x < 0) moves it forward: the
    /// trailing caster lifts when it reaches the axle, a_x = g c_x/h.
    #[test]
    fn a_wheel_lifts_in_a_turn_where_the_centre_of_pressure_meets_the_wheel_caster_edge() {
        let g = 9.81;
        let garcia = Robot::garcia();
        let mut offset = garcia.clone();
        offset.inertia.com_y = 0.01;
        offset.inertia.com_z = 0.07;
        for robot in [garcia, offset] {
            let model = LoadModel::from_robot(&robot, g).unwrap();
            let (cx, cy, h) = (
                robot.inertia.com_x,
                robot.inertia.com_y,
                robot.inertia.com_z,
            );
            let (xc, half) = (robot.wheels.caster_x, robot.geometry.wheel_separation / 2.0);
            let lateral = g * (cy + half * (1.0 - cx / xc)) / h;
            let found = lift_off(&model, [0.0, 1.0], 1e3, 0);
            assert!(
                (found - lateral).abs() < 1e-9 * lateral,
                "{found} vs {lateral}"
            );
            let braking = g * cx / h;
            let found = lift_off(&model, [1.0, 0.0], -1e3, 2);
            assert!(
                (found - braking).abs() < 1e-9 * braking.abs(),
                "{found} vs {braking}"
            );
        }
        // docs/physics.md's figures for the Garcia (h = 0.045 m).
        let model = LoadModel::from_robot(&Robot::garcia(), g).unwrap();
        let lateral = lift_off(&model, [0.0, 1.0], 1e3, 0);
        assert!((lateral - 15.2).abs() < 0.05, "{lateral}");
        let braking = lift_off(&model, [1.0, 0.0], -1e3, 2);
        assert!((braking + 6.5).abs() < 0.05, "{braking}");
    }

    #[test]
    fn without_height_the_loads_are_the_static_ones_bit_for_bit() {
        let robot = Robot::garcia();
        let mut flat = robot.clone();
        flat.inertia.com_z = 0.0;
        let model = LoadModel::from_robot(&flat, 9.81).unwrap();
        let st = model.static_loads();
        for a in [[3.0, 0.0], [-5.0, 2.0], [0.0, -7.5], [1e3, 1e3]] {
            assert_eq!(model.loads(a), (st, [false; 3]));
        }
        // The static loads are the original closed form.
        let w = flat.inertia.mass * 9.81;
        let caster = w * flat.inertia.com_x / flat.wheels.caster_x;
        let half = 0.5 * (w - caster);
        let b = flat.geometry.wheel_separation;
        assert_eq!(st.caster, caster);
        assert_eq!(
            st.wheel,
            [
                half + w * flat.inertia.com_y / b,
                half - w * flat.inertia.com_y / b
            ]
        );
    }
}
