//! argmin's Gauss–Newton solver on the calibration residuals.
//!
//! argmin-math's `Vec` backend has no matrix inverse, so the Jacobian is a
//! small nalgebra matrix behind a newtype implementing the four operations
//! the solver needs. The "inverse" of JᵀJ is the Moore–Penrose pseudo-inverse:
//! along a flat direction (a parameter the logs cannot see) the step is zero,
//! so such a parameter stays where it was instead of the solve failing.

use argmin::core::{Error, Jacobian, Operator};
use argmin_math::{ArgminDot, ArgminInv, ArgminTranspose};
use nalgebra::{DMatrix, DVector};

/// A dense matrix for argmin.
#[derive(Debug, Clone, PartialEq)]
pub struct Mat(pub DMatrix<f64>);

impl ArgminTranspose<Mat> for Mat {
    fn t(self) -> Mat {
        Mat(self.0.transpose())
    }
}

impl ArgminDot<Mat, Mat> for Mat {
    fn dot(&self, other: &Mat) -> Mat {
        Mat(&self.0 * &other.0)
    }
}

impl ArgminDot<Vec<f64>, Vec<f64>> for Mat {
    fn dot(&self, other: &Vec<f64>) -> Vec<f64> {
        (&self.0 * DVector::from_column_slice(other))
            .iter()
            .copied()
            .collect()
    }
}

impl ArgminInv<Mat> for Mat {
    fn inv(&self) -> Result<Mat, Error> {
        let smax = self.0.clone().svd(false, false).singular_values.max();
        self.0
            .clone()
            .pseudo_inverse(1e-10 * smax.max(f64::MIN_POSITIVE))
            .map(Mat)
            .map_err(|e| Error::msg(format!("pseudo-inverse of JᵀJ: {e}")))
    }
}

/// Residuals r(z) and their Jacobian for argmin.
pub struct Residuals<'f> {
    /// r(z); `None` when the model cannot run (the solver then stops).
    pub apply: &'f (dyn Fn(&[f64]) -> Option<Vec<f64>> + Sync),
    /// Central-difference step in z.
    pub step: f64,
}

impl Operator for Residuals<'_> {
    type Param = Vec<f64>;
    type Output = Vec<f64>;

    fn apply(&self, z: &Vec<f64>) -> Result<Vec<f64>, Error> {
        (self.apply)(z).ok_or_else(|| Error::msg("the model does not run at this point"))
    }
}

impl Jacobian for Residuals<'_> {
    type Param = Vec<f64>;
    type Jacobian = Mat;

    fn jacobian(&self, z: &Vec<f64>) -> Result<Mat, Error> {
        let cols: Vec<Vec<f64>> = (0..z.len())
            .map(|j| {
                let at = |d: f64| {
                    let mut q = z.clone();
                    q[j] += d;
                    self.apply(&q)
                };
                let (a, b) = (at(-self.step)?, at(self.step)?);
                if a.len() != b.len() {
                    return Err(Error::msg("residual count changed"));
                }
                Ok(a.iter()
                    .zip(&b)
                    .map(|(a, b)| (b - a) / (2.0 * self.step))
                    .collect())
            })
            .collect::<Result<_, Error>>()?;
        let m = cols.first().map_or(0, Vec::len);
        Ok(Mat(DMatrix::from_fn(m, z.len(), |i, j| cols[j][i])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use argmin::core::{Executor, State};
    use argmin::solver::gaussnewton::GaussNewton;

    #[test]
    fn fits_a_line_and_leaves_a_flat_parameter_alone() {
        // r(z) = z0 + z1 t − y(t) with y = 2 + 3 t; z2 does not enter.
        let f = |z: &[f64]| -> Option<Vec<f64>> {
            Some(
                (0..20)
                    .map(|i| {
                        let t = i as f64 * 0.1;
                        z[0] + z[1] * t - (2.0 + 3.0 * t)
                    })
                    .collect(),
            )
        };
        let op = Residuals {
            apply: &f,
            step: 0.1,
        };
        let res = Executor::new(op, GaussNewton::new())
            .configure(|s| s.param(vec![0.0, 0.0, 0.7]).max_iters(5))
            .run()
            .unwrap();
        let z = res.state().get_best_param().unwrap();
        assert!(
            (z[0] - 2.0).abs() < 1e-9 && (z[1] - 3.0).abs() < 1e-9,
            "{z:?}"
        );
        assert_eq!(z[2], 0.7);
    }
}
