//! The desired path speed v_d(t) [m/s] and its derivative v̇_d.

use serde::Deserialize;

/// v_d(t): a constant, or a piecewise-linear schedule of (t, v) points.
///
/// Before the first point the schedule holds its first speed, after the last
/// its last. 0 stops the robot on the path; negative drives it backwards.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(
    untagged,
    expecting = "expected a speed in m/s or a list of [t, v] points"
)]
pub enum SpeedProfile {
    Constant(f64),
    Schedule(Vec<[f64; 2]>),
}

impl SpeedProfile {
    /// Check the profile; the error is a reason for the `speed` key.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            SpeedProfile::Constant(v) if !v.is_finite() => Err(format!("must be finite, got {v}")),
            SpeedProfile::Constant(_) => Ok(()),
            SpeedProfile::Schedule(pts) => {
                if pts.is_empty() {
                    return Err("a schedule needs at least one [t, v] point".into());
                }
                for (i, [t, v]) in pts.iter().enumerate() {
                    if !(t.is_finite() && v.is_finite()) {
                        return Err(format!("point {i} = [{t}, {v}] is not finite"));
                    }
                    if i > 0 && *t <= pts[i - 1][0] {
                        return Err(format!(
                            "times must increase strictly: point {i} at t = {t} s follows t = {} s",
                            pts[i - 1][0]
                        ));
                    }
                }
                Ok(())
            }
        }
    }

    /// The largest |v_d| of the profile [m/s].
    pub fn max_abs(&self) -> f64 {
        match self {
            SpeedProfile::Constant(v) => v.abs(),
            SpeedProfile::Schedule(pts) => pts.iter().map(|p| p[1].abs()).fold(0.0, f64::max),
        }
    }

    /// (v_d(t), v̇_d(t)). On a breakpoint the derivative of the segment that starts there.
    pub fn at(&self, t: f64) -> (f64, f64) {
        match self {
            SpeedProfile::Constant(v) => (*v, 0.0),
            SpeedProfile::Schedule(pts) => {
                let i = pts.partition_point(|p| p[0] <= t);
                if i == 0 {
                    (pts[0][1], 0.0)
                } else if i == pts.len() {
                    (pts[pts.len() - 1][1], 0.0)
                } else {
                    let ([t0, v0], [t1, v1]) = (pts[i - 1], pts[i]);
                    let slope = (v1 - v0) / (t1 - t0);
                    (v0 + slope * (t - t0), slope)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_interpolates_and_holds() {
        let p = SpeedProfile::Schedule(vec![[1.0, 0.2], [3.0, 0.0], [4.0, -0.1]]);
        p.validate().unwrap();
        assert_eq!(p.at(0.0), (0.2, 0.0));
        let (v, dv) = p.at(2.0);
        assert!((v - 0.1).abs() < 1e-15 && (dv + 0.1).abs() < 1e-15);
        assert_eq!(p.at(10.0), (-0.1, 0.0));
        // v̇_d is the derivative of v_d.
        let h = 1e-6;
        let fd = (p.at(3.5 + h).0 - p.at(3.5 - h).0) / (2.0 * h);
        assert!((fd - p.at(3.5).1).abs() < 1e-8);
    }

    #[test]
    fn bad_schedules_are_rejected() {
        assert!(SpeedProfile::Schedule(vec![]).validate().is_err());
        assert!(
            SpeedProfile::Schedule(vec![[1.0, 0.2], [1.0, 0.3]])
                .validate()
                .is_err()
        );
        assert!(SpeedProfile::Constant(f64::NAN).validate().is_err());
    }
}
