//! Standard deviations that carry the model's misfit: the delete-one-segment
//! jackknife of the least-squares fit.
//!
//! s² (JᵀJ)⁻¹ is the covariance of a fit whose model is right and whose
//! residuals are noise. A real robot never matches its model: what is left
//! after the fit is mostly model error, the same in every pose of a segment
//! (a drift that grows along the open-loop run), and it differs from segment
//! to segment (a turn pulls the separation one way, an acceleration the
//! resistance another). The fitted value is then the compromise of the
//! segments, and how much it moves when one segment is left out is what it
//! is worth. The jackknife measures that, with no model of the residuals'
//! correlation within a segment (the segments restart from a measured pose,
//! so they are nearly independent of one another: the clusters of the
//! cluster-robust covariance).
//!
//! Leaving segment g out, the warm-started refit is one Gauss–Newton step from
//! the full fit θ̂ on the other segments (exact for a linear model, and the
//! fit moves little for one segment of many):
//!
//!   θ₍₋g₎ − θ̂ = −(A − A_g)⁻¹ (b − b_g) + A⁻¹ b,   A = JᵀJ, b = Jᵀr,
//!
//! A_g, b_g segment g's share (the A⁻¹ b term removes what is left of the full
//! fit's own step, zero at an exact optimum). The covariance is
//!
//!   V = (G − 1)/G Σ_g (θ₍₋g₎ − θ̂)(θ₍₋g₎ − θ̂)ᵀ
//!
//! over G segments, the CV₃ estimator of MacKinnon, Nielsen & Webb, "Cluster-
//! robust inference: a guide to empirical practice", J. Econometrics 232
//! (2023): it equals the cluster-robust sandwich A⁻¹ (Σ_g J_gᵀ ũ_g ũ_gᵀ J_g)
//! A⁻¹ with the residuals ũ_g = (I − H_gg)⁻¹ r_g of segment g predicted
//! without it, which is why it is not too small with few segments. It costs
//! no replay: it reuses the Jacobian the noise-only covariance needs.
//!
//! With G segments the jackknife's variance has about G − 1 degrees of
//! freedom, and the 95 % interval is θ̂ ± t₍G−1₎(0.975) σ (the same guide):
//! calibrate reports σ · t₍G−1₎(0.975) / 1.96 as the standard deviation, so
//! that ± 1.96 std is that interval ([`t_975`]).

use std::ops::Range;

use nalgebra::{DMatrix, DVector};

/// The delete-one-cluster jackknife covariance of a least-squares fit.
///
/// `jac` (m × n) is ∂r/∂θ at the fit, `r` (m) the residuals there, and
/// `clusters` the rows of each cluster (segment), disjoint. `None` when there
/// are fewer than two clusters, or the fit without one of them is singular
/// (that segment alone sees a direction: its spread is unknown).
pub fn jackknife(jac: &DMatrix<f64>, r: &[f64], clusters: &[Range<usize>]) -> Option<DMatrix<f64>> {
    let (m, n) = jac.shape();
    let g = clusters.len();
    if g < 2 || r.len() != m || clusters.iter().any(|c| c.end > m || c.start > c.end) {
        return None;
    }
    let rv = DVector::from_column_slice(r);
    let a = jac.transpose() * jac;
    let b = jac.transpose() * &rv;
    let full_step = a.clone().cholesky()?.solve(&b);
    let mut v = DMatrix::<f64>::zeros(n, n);
    for c in clusters {
        let jg = jac.rows(c.start, c.len());
        let rg = rv.rows(c.start, c.len());
        let a_rest = &a - jg.transpose() * jg;
        let b_rest = &b - jg.transpose() * rg;
        // θ₍₋g₎ − θ̂ = −(A − A_g)⁻¹ (b − b_g) + A⁻¹ b.
        let d = full_step.clone() - a_rest.cholesky()?.solve(&b_rest);
        v += &d * d.transpose();
    }
    v *= (g as f64 - 1.0) / g as f64;
    v.iter().all(|x| x.is_finite()).then_some(v)
}

/// The covariance that considered parameters add to a least-squares fit
/// (Tapley, Schutz & Born, *Statistical Orbit Determination*, 2004, §6.3).
///
/// `jac` (m × n) is ∂r/∂θ at the fit and each of `considered` a pair (c, σ):
/// c (m) = ∂r/∂φ for a parameter φ held at its assumed value, σ its standard
/// deviation. Linearised, r(θ̂ + δθ, φ + δφ) = r + J δθ + c δφ, so the fit's
/// optimum moves by δθ = −(JᵀJ)⁻¹ Jᵀ c δφ, and an uncertain φ adds
///
///   V_c = Σ_φ S_φ σ_φ² S_φᵀ,   S_φ = −(JᵀJ)⁻¹ Jᵀ c_φ.
///
/// Why: a bias that every segment shares, where a fitted key absorbs an
/// unmodelled effect the same way everywhere, moves no segment against
/// another, so no spread between segments (the jackknife) shows it. A
/// winding resistance fitted with the gearbox efficiency held at an
/// estimate is one: the wheel's torque goes as η/R (through the motor's
/// voltage and its back-EMF alike), so R absorbs any error of η in full.
/// `None` if JᵀJ is singular.
pub fn consider(jac: &DMatrix<f64>, considered: &[(DVector<f64>, f64)]) -> Option<DMatrix<f64>> {
    let n = jac.ncols();
    let chol = (jac.transpose() * jac).cholesky()?;
    let mut v = DMatrix::<f64>::zeros(n, n);
    for (c, sigma) in considered {
        if c.len() != jac.nrows() {
            return None;
        }
        let s = chol.solve(&(jac.transpose() * c)) * *sigma;
        v += &s * s.transpose();
    }
    v.iter().all(|x| x.is_finite()).then_some(v)
}

/// The part of a replay error `after` (RMS position error over the segments
/// after the fit) that the noise floor `floor` does not explain: independent
/// noise and model error add in quadrature, √(after² − floor²), 0 below the floor.
pub fn model_error(after: f64, floor: f64) -> f64 {
    (after * after - floor * floor).max(0.0).sqrt()
}

/// The 0.975 quantile of Student's t with `dof` degrees of freedom (≥ 1).
///
/// Exact to 3 decimals from a table up to 5 degrees of freedom, then the
/// Cornish–Fisher expansion about the normal quantile z = 1.95996 to the
/// third order in 1/ν (Abramowitz & Stegun 26.7.5), within 1.3e-3 at ν = 6
/// and closer above.
pub fn t_975(dof: usize) -> f64 {
    const TABLE: [f64; 5] = [12.706, 4.303, 3.182, 2.776, 2.571];
    if dof == 0 {
        return f64::INFINITY;
    }
    if dof <= TABLE.len() {
        return TABLE[dof - 1];
    }
    let z: f64 = 1.959_963_985;
    let v = dof as f64;
    let g1 = (z.powi(3) + z) / 4.0;
    let g2 = (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0;
    let g3 = (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0;
    z + g1 / v + g2 / (v * v) + g3 / (v * v * v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A straight line y = 1 + 2 t fitted to G clusters of k points, the
    /// residual convention of calibrate (r = y − ŷ, J = ∂r/∂θ = −X).
    fn line(g: usize, k: usize) -> (DMatrix<f64>, Vec<Range<usize>>) {
        let x = DMatrix::from_fn(g * k, 2, |i, j| {
            let t = i as f64 / (g * k) as f64 + 0.3 * ((i * 7919) % 13) as f64 / 13.0;
            if j == 0 { 1.0 } else { t }
        });
        let clusters = (0..g).map(|c| c * k..(c + 1) * k).collect();
        (x, clusters)
    }

    fn lstsq(x: &DMatrix<f64>, y: &DVector<f64>) -> DVector<f64> {
        (x.transpose() * x)
            .cholesky()
            .unwrap()
            .solve(&(x.transpose() * y))
    }

    #[test]
    fn jackknife_of_a_linear_fit_is_the_refits_spread_in_closed_form() {
        // The one-step formula against G explicit refits without each cluster.
        let (x, clusters) = line(7, 9);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.1).unwrap();
        let y = DVector::from_fn(x.nrows(), |i, _| {
            1.0 + 2.0 * x[(i, 1)] + noise.sample(&mut rng)
        });
        let theta = lstsq(&x, &y);
        let r: Vec<f64> = (&y - &x * &theta).iter().copied().collect();
        let got = jackknife(&(-&x), &r, &clusters).unwrap();
        let g = clusters.len() as f64;
        let mut want = DMatrix::<f64>::zeros(2, 2);
        for c in &clusters {
            let keep: Vec<usize> = (0..x.nrows()).filter(|i| !c.contains(i)).collect();
            let xs = x.select_rows(&keep);
            let ys = y.select_rows(&keep);
            let d = lstsq(&xs, &ys) - &theta;
            want += &d * d.transpose();
        }
        want *= (g - 1.0) / g;
        assert!(
            (&got - &want).norm() < 1e-12 * want.norm(),
            "{got} vs {want}"
        );
        // Away from the optimum (a fit one step short) the same spread.
        let theta_off = &theta + DVector::from_column_slice(&[0.05, -0.1]);
        let r_off: Vec<f64> = (&y - &x * &theta_off).iter().copied().collect();
        let off = jackknife(&(-&x), &r_off, &clusters).unwrap();
        assert!((&off - &want).norm() < 1e-12 * want.norm());
    }

    #[test]
    fn jackknife_covers_a_misfit_the_noise_only_covariance_misses() {
        // Each cluster's line is tilted by its own unmodelled slope (a model
        // error shared by its points, different between clusters) on top of
        // white noise: the 95 % interval from s² (XᵀX)⁻¹ is far too narrow,
        // the jackknife's (with the t quantile of its 11 degrees of freedom)
        // covers the truth about 95 % of the time.
        let (x, clusters) = line(12, 40);
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let noise = Normal::new(0.0, 0.01).unwrap();
        let tilt = Normal::new(0.0, 0.3).unwrap();
        let trials = 400;
        let (mut jack, mut naive) = (0, 0);
        for _ in 0..trials {
            let slopes: Vec<f64> = clusters.iter().map(|_| tilt.sample(&mut rng)).collect();
            let y = DVector::from_fn(x.nrows(), |i, _| {
                let c = i / 40;
                let t = x[(i, 1)];
                1.0 + 2.0 * t + slopes[c] * (t - 0.5) + noise.sample(&mut rng)
            });
            let theta = lstsq(&x, &y);
            let res = &y - &x * &theta;
            let r: Vec<f64> = res.iter().copied().collect();
            let v = jackknife(&(-&x), &r, &clusters).unwrap() * (t_975(11) / 1.96).powi(2);
            let s2 = res.norm_squared() / (x.nrows() - 2) as f64;
            let v0 = (x.transpose() * &x).try_inverse().unwrap() * s2;
            let err = (theta[1] - 2.0).abs();
            jack += usize::from(err <= 1.96 * v[(1, 1)].sqrt());
            naive += usize::from(err <= 1.96 * v0[(1, 1)].sqrt());
        }
        let (jack, naive) = (jack as f64 / trials as f64, naive as f64 / trials as f64);
        assert!(jack >= 0.90, "jackknife coverage {jack}");
        assert!(naive < 0.6, "noise-only coverage {naive}");
    }

    #[test]
    fn consider_covariance_is_the_shift_a_wrong_assumed_value_gives() {
        // y = a + b t + φ g(t), fitted for (a, b) with φ assumed 0 while the
        // truth is φ = δ: the refit moves by exactly the sensitivity times δ
        // (noise-free and linear), which the considered std of σ = |δ| is.
        let (x, _) = line(5, 20);
        let g = DVector::from_fn(x.nrows(), |i, _| (3.0 * x[(i, 1)]).sin());
        let truth = DVector::from_column_slice(&[1.0, 2.0]);
        for delta in [0.3, -0.7] {
            let y = &x * &truth + &g * delta;
            let shift = lstsq(&x, &y) - &truth;
            // r = y − X θ − φ g: J = −X, ∂r/∂φ = −g.
            let v = consider(&(-&x), &[(-&g, delta.abs())]).unwrap();
            for i in 0..2 {
                assert!(
                    (v[(i, i)].sqrt() - shift[i].abs()).abs() < 1e-12,
                    "{i}: {} vs {}",
                    v[(i, i)].sqrt(),
                    shift[i]
                );
            }
            // And the sign: the correlation of the two shifts.
            assert!((v[(0, 1)] - shift[0] * shift[1]).abs() < 1e-12);
        }
        // Two considered parameters add their covariances.
        let h = DVector::from_fn(x.nrows(), |i, _| x[(i, 1)].powi(2));
        let both = consider(&(-&x), &[(-&g, 0.3), (-&h, 0.2)]).unwrap();
        let sum =
            consider(&(-&x), &[(-&g, 0.3)]).unwrap() + consider(&(-&x), &[(-&h, 0.2)]).unwrap();
        assert!((both - sum).norm() < 1e-12);
        // A column of the wrong length, or a singular Jacobian: none.
        assert!(consider(&x, &[(DVector::zeros(3), 1.0)]).is_none());
        assert!(consider(&DMatrix::zeros(10, 2), &[(DVector::zeros(10), 1.0)]).is_none());
    }

    #[test]
    fn consider_and_jackknife_cover_a_shared_bias_the_jackknife_misses() {
        // Every cluster shares the same unmodelled term φ g(t), φ drawn from
        // N(0, σ²) per trial, that a fitted parameter absorbs in full: g = t
        // moves the slope by φ in every cluster alike, as a gearbox off its
        // estimate moves the winding resistance (the wheel torque goes as
        // η/R). On top of white noise, the jackknife alone sees no spread of
        // it; with φ considered at σ it covers.
        let (x, clusters) = line(10, 30);
        let g = DVector::from_fn(x.nrows(), |i, _| x[(i, 1)]);
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let noise = Normal::new(0.0, 0.01).unwrap();
        let sigma = 0.2;
        let phi = Normal::new(0.0, sigma).unwrap();
        let trials = 400;
        let (mut with, mut without) = (0, 0);
        let t = t_975(clusters.len() - 1) / 1.96;
        for _ in 0..trials {
            let f = phi.sample(&mut rng);
            let y = DVector::from_fn(x.nrows(), |i, _| {
                1.0 + 2.0 * x[(i, 1)] + f * g[i] + noise.sample(&mut rng)
            });
            let theta = lstsq(&x, &y);
            let r: Vec<f64> = (&y - &x * &theta).iter().copied().collect();
            let jk = jackknife(&(-&x), &r, &clusters).unwrap() * (t * t);
            let vc = consider(&(-&x), &[(-&g, sigma)]).unwrap();
            let err = (theta[1] - 2.0).abs();
            with += usize::from(err <= 1.96 * (jk[(1, 1)] + vc[(1, 1)]).sqrt());
            without += usize::from(err <= 1.96 * jk[(1, 1)].sqrt());
        }
        let (with, without) = (with as f64 / trials as f64, without as f64 / trials as f64);
        assert!(with >= 0.92, "coverage with the considered term {with}");
        assert!(without < 0.5, "coverage of the jackknife alone {without}");
    }

    #[test]
    fn model_error_is_what_the_noise_leaves_and_is_flagged_above_the_floor() {
        assert_eq!(model_error(0.9e-3, 1e-3), 0.0);
        assert!((model_error(2e-3, 1e-3) - 3f64.sqrt() * 1e-3).abs() < 1e-15);
        // The report: flagged when the model error exceeds the floor, √2 floor of replay error.
        let err = |rms: f64| super::super::SegmentError {
            rms_position_m: rms,
            rms_heading_rad: 0.0,
        };
        let report = |after: f64| {
            let floor = 1e-3;
            let e = model_error(after, floor);
            super::super::Calibration {
                logs: vec!["a.csv".into()],
                horizon_s: 3.0,
                segments: 4,
                samples: 100,
                evaluations: 10,
                noise_floor_m: Some(floor),
                before: err(5e-3),
                after: err(after),
                model_error_m: Some(e),
                model_error_dominates: e > floor,
                std_method: "jackknife over 4 segments".into(),
                parameters: vec![],
                considered: vec![],
                correlation: vec![],
                not_identifiable: vec![],
                search: String::new(),
                wall_time_s: 1.0,
            }
            .human()
        };
        assert!(report(1.5e-3).contains("MODEL ERROR ABOVE THE NOISE FLOOR: 1.12 mm"));
        assert!(!report(1.3e-3).contains("MODEL ERROR"));
        assert!(report(1.3e-3).contains("model error √(after² − floor²) 0.83 mm"));
    }

    #[test]
    fn t_quantiles_match_the_table() {
        // Student's t, 0.975 quantile (any statistics table).
        for (dof, want) in [
            (1, 12.706),
            (4, 2.776),
            (5, 2.571),
            (6, 2.447),
            (10, 2.228),
            (20, 2.086),
            (60, 2.000),
        ] {
            assert!(
                (t_975(dof) - want).abs() < 2e-3,
                "{dof}: {} vs {want}",
                t_975(dof)
            );
        }
        assert!((t_975(100_000) - 1.96).abs() < 1e-3);
    }

    #[test]
    fn jackknife_needs_two_clusters_and_every_fit_without_one() {
        let (x, _) = line(1, 10);
        let r = vec![0.0; 10];
        let all = 0..10;
        assert!(jackknife(&x, &r, std::slice::from_ref(&all)).is_none());
        // The second cluster alone sees the slope: without it, singular.
        let mut x2 = x.clone();
        for i in 0..5 {
            x2[(i, 1)] = 0.0;
        }
        assert!(jackknife(&x2, &r, &[0..5, 5..10]).is_none());
        assert!(jackknife(&x, &r, &[0..5, 5..10]).is_some());
    }
}
