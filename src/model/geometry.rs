//! Planar poses and angle arithmetic (REP 103: x forward, y left, z up, CCW positive).

use nalgebra::Vector2;

/// A planar pose: position of the axle midpoint P and heading ψ \[rad\].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub psi: f64,
}

impl Pose {
    pub const fn new(x: f64, y: f64, psi: f64) -> Self {
        Self { x, y, psi }
    }

    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.psi.is_finite()
    }
}

/// Wrap an angle into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut w = a.rem_euclid(TAU);
    if w > PI {
        w -= TAU;
    }
    w
}

/// Yaw (rotation about z, ZYX Euler) of a unit quaternion (x, y, z, w)
/// \[rad\], in (−π, π]: atan2(2(wz + xy), 1 − 2(y² + z²)).
pub fn quaternion_yaw(x: f64, y: f64, z: f64, w: f64) -> f64 {
    wrap_angle((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)))
}

/// `pose` in the frame whose origin is `origin` (origin⁻¹ ∘ pose).
pub fn relative_to(origin: Pose, pose: Pose) -> Pose {
    let (s, c) = origin.psi.sin_cos();
    let (dx, dy) = (pose.x - origin.x, pose.y - origin.y);
    Pose::new(
        c * dx + s * dy,
        -s * dx + c * dy,
        wrap_angle(pose.psi - origin.psi),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_is_half_open_at_minus_pi() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
        assert_eq!(wrap_angle(0.3), 0.3);
    }

    #[test]
    fn relative_to_inverts_a_known_transform() {
        let o = Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let p = relative_to(o, Pose::new(1.0, 3.0, std::f64::consts::FRAC_PI_2));
        assert!((p.x - 1.0).abs() < 1e-15 && p.y.abs() < 1e-15 && p.psi.abs() < 1e-15);
    }
}
