//! `pure_pursuit`: steer along the arc through a goal point ahead on the path.
//!
//! Source: R. C. Coulter, "Implementation of the Pure Pursuit Path Tracking
//! Algorithm", Carnegie Mellon University, CMU-RI-TR-92-01, 1992. Each update:
//!
//! 1. the closest point of the path, searched from the last one (θ of this
//!    law; see `closest`), so that a figure eight's crossing does not make it
//!    jump lobes;
//! 2. the goal point: moving up the path from the closest point, the first
//!    point whose distance from the robot reaches the look-ahead L (Coulter's
//!    goal is at distance L *from the vehicle*, which is what makes the arc
//!    formula below exact). If the robot is farther than L from the path the
//!    goal is the closest point itself, at its distance D > L;
//! 3. the goal in the robot frame (x_g, y_g) and the curvature of the circle
//!    through the robot, tangent to its heading, and through the goal:
//!    κ = 2 y_g / D² with D = |goal − P| (= L once on the path);
//! 4. v = v_d, ω = v κ.
//!
//! `regulate = true` adds the curvature heuristic of Nav2's Regulated Pure
//! Pursuit (S. Macenski, S. Singh, F. Martín, J. Ginés, "Regulated Pure
//! Pursuit for Robot Path Tracking", Autonomous Robots 47, 2023;
//! `nav2_regulated_pure_pursuit_controller`, `curvatureConstraint` and
//! `applyConstraints`): with r = 1/|κ|, the speed is |v_d| r / r_min when
//! r < r_min, never below `min_speed` and never above |v_d|, with the sign of
//! v_d. Nav2's other heuristics (obstacle cost, approach to the goal, rotate
//! to heading, velocity-scaled look-ahead) have no counterpart here.
//!
//! Assumptions: the unicycle; a look-ahead smaller than the path (validated).
//! There is no Lyapunov function: `W` and `Ẇ` are NaN. Pure pursuit cuts
//! corners where the curvature changes: on the path its command is the
//! curvature of the chord to a point L ahead, not the curvature under the
//! robot (docs/controllers.md, "Baselines", derives the bound for the paper's path).
//!
//! Parameters (`[controller.pure_pursuit]`):
//!
//! | key | unit | default | meaning |
//! |---|---|---|---|
//! | `lookahead` | m | 0.16 | L, > 0 and below the path's extent (its largest chord) |
//! | `regulate` | | false | Nav2's curvature speed regulation |
//! | `min_radius` | m | 0.9 (Nav2's `regulated_linear_scaling_min_radius`) | r_min, > 0 |
//! | `min_speed` | m/s | 0.25 (Nav2's `regulated_linear_scaling_min_speed`) | floor of the regulated speed, ≥ 0 |
//!
//! The look-ahead is the project's "fair" tuning (docs/controllers.md, "Baselines").

use nalgebra::Vector2;
use serde::Deserialize;

use super::closest::{self, Frenet};
use super::{ControllerState, LawOutput};
use crate::error::{Checker, ConfigError};
use crate::model::geometry::Pose;
use crate::model::reference_path::Path;

/// Look-ahead and the regulated variant's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    pub lookahead: f64,
    pub regulate: bool,
    pub min_radius: f64,
    pub min_speed: f64,
}

impl Params {
    /// Tuned once on the continuous kinematic plant and the paper scenario
    /// (docs/controllers.md, "Baselines: fair defaults"); Nav2's defaults for the regulation.
    pub const DEFAULT: Params = Params {
        lookahead: 0.16,
        regulate: false,
        min_radius: 0.9,
        min_speed: 0.25,
    };
}

impl Default for Params {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl Params {
    /// The parameters against the registry's ranges
    /// (`controller.pure_pursuit.*`), and the look-ahead against `path`: a
    /// goal must exist, so L is shorter than the largest distance between
    /// two points of the path.
    pub fn validate(&self, c: &Checker<'_>, path: &dyn Path) -> Result<(), ConfigError> {
        let key = "controller.pure_pursuit.lookahead";
        c.param(key, self.lookahead)?;
        let extent = crate::model::reference_path::extent(path);
        if self.lookahead >= extent {
            return Err(c.err(
                key,
                format!(
                    "{} m is larger than the path: no two of its points are farther apart than {extent:.3} m",
                    self.lookahead
                ),
            ));
        }
        c.param("controller.pure_pursuit.min_radius", self.min_radius)?;
        c.param("controller.pure_pursuit.min_speed", self.min_speed)?;
        Ok(())
    }
}

/// The goal point: searched from θ_c in the direction of travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    pub theta: f64,
    pub point: Vector2<f64>,
    /// Distance from the robot \[m\].
    pub distance: f64,
}

/// The first point ahead of `theta_c` (in direction `dir` = ±1) at distance
/// `l` from `p`; the closest point itself if it is already farther than `l`.
/// Searched over at most one period of a closed path (`span` in θ); if no
/// point that far exists there, the farthest point seen.
pub fn goal(path: &dyn Path, p: Vector2<f64>, theta_c: f64, dir: f64, l: f64, span: f64) -> Goal {
    let dist = |th: f64| (path.eval(th).p - p).norm();
    let d0 = dist(theta_c);
    if d0 >= l {
        return Goal {
            theta: theta_c,
            point: path.eval(theta_c).p,
            distance: d0,
        };
    }
    // March in arc steps of L/16 until the distance reaches L, then bisect.
    let (mut a, mut best) = (theta_c, (theta_c, d0));
    loop {
        let step = dir * (l / 16.0) / path.eval(a).s();
        let b = a + step;
        let db = dist(b);
        if db >= l {
            let (mut lo, mut hi) = (a, b);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if dist(mid) >= l {
                    hi = mid;
                } else {
                    lo = mid;
                }
                if (hi - lo).abs() <= 1e-14 * (1.0 + hi.abs()) {
                    break;
                }
            }
            return Goal {
                theta: hi,
                point: path.eval(hi).p,
                distance: dist(hi),
            };
        }
        if db > best.1 {
            best = (b, db);
        }
        if (b - theta_c).abs() >= span {
            return Goal {
                theta: best.0,
                point: path.eval(best.0).p,
                distance: best.1,
            };
        }
        a = b;
    }
}

/// κ = 2 y_g / D² of the arc from `pose` through `goal` (Coulter's eq.).
pub fn curvature(pose: Pose, goal: Vector2<f64>) -> f64 {
    let (s, c) = pose.psi.sin_cos();
    let (dx, dy) = (goal.x - pose.x, goal.y - pose.y);
    let y_g = -s * dx + c * dy;
    let d2 = dx * dx + dy * dy;
    if d2 > 0.0 { 2.0 * y_g / d2 } else { 0.0 }
}

/// The regulated speed (Nav2's curvature heuristic).
pub fn regulated_speed(v_d: f64, kappa: f64, min_radius: f64, min_speed: f64) -> f64 {
    let desired = v_d.abs();
    let radius = 1.0 / kappa.abs();
    let v = if radius < min_radius {
        desired * radius / min_radius
    } else {
        desired
    };
    v_d.signum() * v.max(min_speed).clamp(0.0, desired)
}

/// Evaluate the law; `st.theta` is the last closest point. `span`: the θ
/// range a goal search may cover; `reach` \[m\]: see `closest::global`.
pub fn evaluate(
    path: &dyn Path,
    prm: &Params,
    st: ControllerState,
    pose: Pose,
    v_d: f64,
    span: f64,
    reach: f64,
) -> LawOutput {
    let p = Vector2::new(pose.x, pose.y);
    let (theta, _) = closest::track(path, p, st.theta, reach);
    let dir = if v_d < 0.0 { -1.0 } else { 1.0 };
    let g = goal(path, p, theta, dir, prm.lookahead, span);
    let kappa = curvature(pose, g.point);
    let v = if prm.regulate {
        regulated_speed(v_d, kappa, prm.min_radius, prm.min_speed)
    } else {
        v_d
    };
    let omega = v * kappa;
    let f = Frenet::at(path, theta, p);
    let theta_dot = if f.one_minus_kd > 0.0 {
        f.theta_rate(v, pose.psi)
    } else {
        0.0
    };
    LawOutput::against_reference(
        path,
        theta,
        pose,
        v,
        omega,
        theta_dot,
        f64::NAN,
        f64::NAN,
        v_d,
        None,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::reference_path::PathSpec;

    #[test]
    fn params_validate_against_the_registry_and_the_path() {
        let c = crate::error::Checker::new(std::path::Path::new("s.toml"));
        let small = crate::model::reference_path::PathSpec::Circle {
            radius: 0.05,
            center: [0.0, 0.0],
        }
        .build()
        .unwrap();
        let big = crate::model::reference_path::PathSpec::Circle {
            radius: 1.0,
            center: [0.0, 0.0],
        }
        .build()
        .unwrap();
        assert!(Params::DEFAULT.validate(&c, big.as_ref()).is_ok());
        // A circle of 5 cm radius is 10 cm across: no goal 16 cm away.
        assert_eq!(
            Params::DEFAULT
                .validate(&c, small.as_ref())
                .unwrap_err()
                .to_string(),
            "s.toml: `controller.pure_pursuit.lookahead`: 0.16 m is larger than the path: \
             no two of its points are farther apart than 0.100 m"
        );
        let slow = Params {
            min_speed: -0.1,
            ..Params::DEFAULT
        };
        assert_eq!(
            slow.validate(&c, big.as_ref()).unwrap_err().to_string(),
            "s.toml: `controller.pure_pursuit.min_speed`: must be >= 0, got -0.1"
        );
    }

    #[test]
    fn regulation_follows_nav2() {
        // r = 0.45 m < r_min = 0.9 m: half speed, but not below the floor.
        assert!((regulated_speed(0.6, 1.0 / 0.45, 0.9, 0.25) - 0.3).abs() < 1e-15);
        assert_eq!(regulated_speed(0.6, 1.0 / 0.2, 0.9, 0.25), 0.25);
        // Never above v_d (v_d below the floor), with v_d's sign.
        assert_eq!(regulated_speed(0.2, 0.0, 0.9, 0.25), 0.2);
        assert!((regulated_speed(-0.6, 1.0 / 0.45, 0.9, 0.0) + 0.3).abs() < 1e-15);
        assert_eq!(regulated_speed(0.0, 3.0, 0.9, 0.25), 0.0);
    }

    #[test]
    fn goal_is_at_the_lookahead_from_the_robot() {
        let path = PathSpec::Line {
            start: [0.0, 0.0],
            heading: 0.0,
        }
        .build()
        .unwrap();
        let p = Vector2::new(1.0, -0.06);
        let g = goal(path.as_ref(), p, 1.0, 1.0, 0.1, 100.0);
        assert!((g.distance - 0.1).abs() < 1e-12);
        assert!((g.point.x - (1.0 + 0.08)).abs() < 1e-12 && g.point.y.abs() < 1e-15);
        // Backwards for negative speeds.
        let g = goal(path.as_ref(), p, 1.0, -1.0, 0.1, 100.0);
        assert!((g.point.x - (1.0 - 0.08)).abs() < 1e-12);
        // Farther than L from the path: the closest point.
        let g = goal(path.as_ref(), Vector2::new(1.0, -0.5), 1.0, 1.0, 0.1, 100.0);
        assert!((g.point.x - 1.0).abs() < 1e-12 && (g.distance - 0.5).abs() < 1e-12);
    }
}
