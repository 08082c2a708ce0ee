//! The fast path of a calibration (`calibrate --fast`): near the exhaustive
//! path's optimum in a fraction of the twin's replays.
//!
//! The exhaustive path replays every segment at every evaluation (600 s of
//! MRCLAM log, 190 segments, 4 keys: 130 evaluations, each 2 s of CPU,
//! 85 % of it rapier's step). The fast path
//!
//! 1. runs the exhaustive path's search (Nelder–Mead, then Gauss–Newton) on a
//!    **warm-start subset** of the segments: every k-th, at most
//!    [`WARM_START_SEGMENTS`] of them (on a short log, all). Its optimum is
//!    the full fit's to within the subset's statistical error;
//! 2. **refines** on every segment by Gauss–Newton, shortening a step that
//!    raises the cost (Levenberg–Marquardt damping): with forward differences
//!    (n replays for n parameters, each the plus side of the central
//!    difference) while the step is large, then with the analysis's own
//!    central-difference Jacobian ([`super::jacobian`]: n more replays, the
//!    plus sides from the cache), until its step is below [`REFINE_TOL`] of
//!    every parameter's size or [`SIGNIFICANT`] of its noise-only standard
//!    deviation, or no damping lowers the cost;
//! 3. **caches** every replay of the full problem by the exact model it ran
//!    ([`Cache`]): the analysis's residuals and Jacobian at the optimum are
//!    the refinement's last ones, the report's "after" residuals too, so they
//!    cost nothing;
//! 4. forms the **considered keys' columns** (one replay each) on every k-th
//!    segment, at most [`CONSIDER_SEGMENTS`], when there are more: their
//!    share of the ± is the fit's sensitivity −(JᵀJ)⁻¹Jᵀc to each key, a
//!    ratio of sums over the segments that a fifth of an hour's segments
//!    estimates (on a shorter log: every segment, as the exhaustive path).
//!
//! What it gives up: the printed digits. The cost is rough below a fraction
//! of a noise-only standard deviation (the encoders' ticks, the 1 ms physics
//! step): on a twin-made 15 s log no damped Gauss–Newton step lowers it at
//! either path's optimum, 0.26 of a ± apart (B 0.181356 m exhaustive,
//! 0.18113 m fast, ± 0.87 mm), whatever the stop; a tighter stop
//! (10⁻³ of a standard deviation) moved the fast path's B by 10 µm, not
//! towards the other. A test bounds the gap. So it is opt-in
//! (`calibrate --fast`).

use std::collections::VecDeque;
use std::sync::Mutex;

use anyhow::Result;
use nalgebra::DMatrix;

use super::{Problem, parameter_scale};
use crate::studies::replay::ReplaySpec;

/// Most segments the warm start searches on.
pub const WARM_START_SEGMENTS: usize = 48;
/// The refinement has converged when no parameter steps by more than this
/// fraction of its size ([`super::parameter_scale`]: its value, or 50 ms).
pub const REFINE_TOL: f64 = 1e-6;
/// Most refinement iterations (each one 2n + 1 replays for n parameters).
pub const MAX_REFINE_ITERS: u64 = 20;
/// Or when no parameter steps by more than this fraction of its noise-only
/// standard deviation (a direction the logs barely see does not hold the
/// refinement up; the printed digits of a well-seen one are far finer).
pub const SIGNIFICANT: f64 = 0.1;
/// The damping of the refinement's tries at each iteration (relative to
/// JᵀJ's diagonal): Gauss–Newton first, then ever shorter steps.
const DAMPING: [f64; 4] = [0.0, 0.1, 1.0, 10.0];
/// Above this many segments the fast path forms the considered keys'
/// columns on every k-th segment, at most this many.
pub const CONSIDER_SEGMENTS: usize = 240;
/// Replays the cache keeps (each is the residuals of every segment: on an
/// hour of 60 Hz log, 5 MB).
pub const CACHE_ENTRIES: usize = 24;

/// Residuals of replays already run, keyed by the whole model they ran on
/// (its `Debug` text: every field, every number to its last bit), so that a
/// model differing in anything misses.
#[derive(Debug, Default)]
pub struct Cache {
    entries: Mutex<VecDeque<(String, Option<Vec<f64>>)>>,
    hits: std::sync::atomic::AtomicUsize,
}

impl Cache {
    /// The key of a model.
    pub fn key(m: &ReplaySpec) -> String {
        format!("{m:?}")
    }

    /// The residuals stored for `key`, if any (`Some(None)`: the model failed).
    pub fn get(&self, key: &str) -> Option<Option<Vec<f64>>> {
        let e = self.entries.lock().ok()?;
        let hit = e.iter().find(|(k, _)| k == key).map(|(_, r)| r.clone());
        if hit.is_some() {
            self.hits.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        hit
    }

    /// Store `r` for `key`, forgetting the oldest entry beyond [`CACHE_ENTRIES`].
    pub fn put(&self, key: String, r: Option<Vec<f64>>) {
        if let Ok(mut e) = self.entries.lock() {
            if e.len() >= CACHE_ENTRIES {
                e.pop_front();
            }
            e.push_back((key, r));
        }
    }

    /// Replays answered from the cache.
    pub fn hits(&self) -> usize {
        self.hits.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Every `k`-th segment's index such that at most [`WARM_START_SEGMENTS`]
/// remain (all of them on a short log).
pub fn warm_start_subset(segments: usize) -> Vec<usize> {
    let k = segments.div_ceil(WARM_START_SEGMENTS).max(1);
    (0..segments).step_by(k).collect()
}

/// The Levenberg–Marquardt step at `p` (residuals `r`, Jacobian `jac`) in
/// units of each parameter's size `scale`, damped by `lambda` (0: the
/// Gauss–Newton step, −(JsᵀJs)⁺ Jsᵀ r, with the exhaustive path's
/// pseudo-inverse cut-off, so that a flat direction does not move), and the
/// noise-only standard deviations in the same units.
fn step(jac: &DMatrix<f64>, r: &[f64], scale: &[f64], lambda: f64) -> Option<(Vec<f64>, Vec<f64>)> {
    let (m, n) = jac.shape();
    let js = DMatrix::from_fn(m, n, |i, j| jac[(i, j)] * scale[j]);
    let mut a = js.transpose() * &js;
    let smax = a.clone().svd(false, false).singular_values.max();
    let pinv0 = a
        .clone()
        .pseudo_inverse(1e-10 * smax.max(f64::MIN_POSITIVE))
        .ok()?;
    let s2 = r.iter().map(|x| x * x).sum::<f64>() / m.saturating_sub(n).max(1) as f64;
    let sigma = (0..n)
        .map(|j| (s2 * pinv0[(j, j)].max(0.0)).sqrt())
        .collect();
    for j in 0..n {
        a[(j, j)] *= 1.0 + lambda;
    }
    let pinv = if lambda > 0.0 {
        a.pseudo_inverse(1e-10 * smax.max(f64::MIN_POSITIVE)).ok()?
    } else {
        pinv0
    };
    let du = -(pinv * (js.transpose() * nalgebra::DVector::from_column_slice(r)));
    du.iter()
        .all(|x| x.is_finite())
        .then(|| (du.iter().copied().collect(), sigma))
}

impl Problem<'_> {
    /// `p` moved by `du` (in units of `scale`), clamped to the bounds.
    fn moved(&self, p: &[f64], du: &[f64], scale: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(&self.p0)
            .enumerate()
            .map(|(j, (k, &p0))| {
                let (lo, hi) = k.bounds(p0);
                (p[j] + du[j] * scale[j]).clamp(lo, hi)
            })
            .collect()
    }

    /// The forward-difference Jacobian at `p` (`r` the residuals there):
    /// each column over the central difference's own + side (its − side where
    /// the + side is clamped at a bound), so that the central difference
    /// later finds that replay in the cache; n replays for n parameters.
    fn forward_jacobian(&self, p: &[f64], r: &[f64]) -> DMatrix<f64> {
        let m = r.len();
        let mut jac = DMatrix::<f64>::zeros(m, p.len());
        for (j, k) in self.params.iter().enumerate() {
            let h = k.fd_step(p[j]);
            let (lo, hi) = k.bounds(self.p0[j]);
            let b = if (p[j] + h).min(hi) > p[j] {
                (p[j] + h).min(hi)
            } else {
                (p[j] - h).max(lo)
            };
            let mut q = p.to_vec();
            q[j] = b;
            if let Some(rb) = self.residuals(&self.model(&q)).filter(|rb| rb.len() == m)
                && b != p[j]
            {
                for i in 0..m {
                    jac[(i, j)] = (rb[i] - r[i]) / (b - p[j]);
                }
            }
        }
        jac
    }

    /// The Gauss–Newton step at `p` and its Jacobian: forward differences
    /// (n replays) while `central` is false and that step is not yet small;
    /// then, and from then on, the analysis's central differences (n more,
    /// the + sides cached). `None` when the central step is small too: `p`
    /// is the fixed point, and the analysis's Jacobian there is cached.
    #[allow(clippy::type_complexity)]
    fn next_step(
        &self,
        p: &[f64],
        r: &[f64],
        central: &mut bool,
    ) -> Option<(DMatrix<f64>, Vec<f64>, Vec<f64>)> {
        let scale = parameter_scale(self, p);
        let small = |du: &[f64], sigma: &[f64]| {
            du.iter()
                .zip(sigma)
                .all(|(d, s)| d.abs() <= REFINE_TOL.max(SIGNIFICANT * s))
        };
        if !*central {
            let jac = self.forward_jacobian(p, r);
            let (du, sigma) = step(&jac, r, &scale, 0.0)?;
            if !small(&du, &sigma) {
                return Some((jac, du, scale));
            }
            *central = true;
        }
        let jac = super::jacobian(self, p, r.len());
        let (du, sigma) = step(&jac, r, &scale, 0.0)?;
        (!small(&du, &sigma)).then_some((jac, du, scale))
    }

    /// Gauss–Newton on every segment from the values `p` for at most
    /// `iters` iterations (see the module doc): the values it ends at, the
    /// last whose Jacobian it formed (the analysis's, from the cache).
    pub(super) fn refine(&self, mut p: Vec<f64>, iters: u64) -> Result<Vec<f64>> {
        let Some(mut r) = self.residuals(&self.model(&p)) else {
            self.check_stop()?;
            return Ok(p);
        };
        let mut cost = Problem::mean_square(&r);
        let mut central = false;
        for _ in 0..iters {
            let next = self.next_step(&p, &r, &mut central);
            self.check_stop()?;
            let Some((jac, du, scale)) = next else {
                break;
            };
            // Gauss–Newton first; where its step raises the cost (a direction
            // the logs barely see, whose cost is flat to the physics step),
            // Levenberg–Marquardt damping: the same optimum, a shorter step.
            let mut accepted = false;
            for lambda in DAMPING {
                // The undamped step is the one just computed.
                let du = if lambda == 0.0 {
                    du.clone()
                } else {
                    match step(&jac, &r, &scale, lambda) {
                        Some((du, _)) => du,
                        None => break,
                    }
                };
                let q = self.moved(&p, &du, &scale);
                let rq = self.residuals(&self.model(&q));
                self.check_stop()?;
                if let Some(rq) = rq.filter(|rq| rq.len() == r.len())
                    && Problem::mean_square(&rq) < cost
                {
                    (p, cost, r, accepted) = (q, Problem::mean_square(&rq), rq, true);
                    break;
                }
            }
            // A forward-difference step that no damping makes downhill: the
            // central difference's, before giving up.
            if !accepted && central {
                break;
            }
            central |= !accepted;
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::calibrate::{Options, bench_case};

    /// The cache answers only the very model it stored: one bit of one
    /// parameter changed is a replay, and its residuals are that model's.
    #[test]
    fn a_changed_parameter_misses_the_cache() {
        let asset =
            std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/garcia.toml"));
        let sc = crate::studies::replay::default_scenario(asset).unwrap();
        let (mut log, model, params) = bench_case(&sc).unwrap();
        // 10 s of the log: a few segments.
        log.poses.retain(|p| p.t < 10.0);
        let logs = [log];
        let p0: Vec<f64> = params.iter().map(|k| k.get(&model).unwrap()).collect();
        let opts = Options {
            exhaustive: false,
            ..Options::default()
        };
        let cached = Problem::new(&logs, &model, &params, p0.clone(), &opts).unwrap();
        let uncached_opts = Options::default();
        let fresh = Problem::new(&logs, &model, &params, p0.clone(), &uncached_opts).unwrap();
        assert!(fresh.cache.is_none() && cached.cache.is_some());

        let r0 = cached.residuals(&model).unwrap();
        assert_eq!(cached.residuals(&model).unwrap(), r0);
        assert_eq!(
            cached
                .evaluations
                .load(std::sync::atomic::Ordering::Relaxed),
            1
        );

        let mut moved = model.clone();
        let b = moved.robot.geometry.wheel_separation;
        moved.robot.geometry.wheel_separation = f64::from_bits(b.to_bits() + 1);
        let r1 = cached.residuals(&moved).unwrap();
        assert_eq!(
            cached
                .evaluations
                .load(std::sync::atomic::Ordering::Relaxed),
            2
        );
        assert_eq!(r1, fresh.residuals(&moved).unwrap());
        // A larger change: other residuals, not the stored ones.
        moved.robot.geometry.wheel_separation = b * 1.01;
        let r2 = cached.residuals(&moved).unwrap();
        assert_eq!(
            cached
                .evaluations
                .load(std::sync::atomic::Ordering::Relaxed),
            3
        );
        assert_ne!(r2, r0);
        assert_eq!(r2, fresh.residuals(&moved).unwrap());
        assert_eq!(cached.cache.as_ref().unwrap().hits(), 1);
    }

    /// The considered keys' rows of a long log are its every k-th segment's,
    /// the very residuals a replay of those segments alone gives.
    #[test]
    fn the_consider_rows_are_the_subsets_own_residuals() {
        let asset =
            std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/garcia.toml"));
        let sc = crate::studies::replay::default_scenario(asset).unwrap();
        let (mut log, model, params) = bench_case(&sc).unwrap();
        log.poses.retain(|p| p.t < 30.0);
        let logs = [log];
        let p0: Vec<f64> = params.iter().map(|k| k.get(&model).unwrap()).collect();
        let opts = Options {
            exhaustive: false,
            horizon: 0.1,
            ..Options::default()
        };
        let pb = Problem::new(&logs, &model, &params, p0, &opts).unwrap();
        let g = pb.segments.len();
        assert!(g > CONSIDER_SEGMENTS, "{g} segments");
        let r0 = pb.residuals(&model).unwrap();
        let js = DMatrix::from_fn(r0.len(), 2, |i, j| (i * (j + 1)) as f64);
        let (sub, js_sub, r0_sub) = super::super::consider_rows(&pb, &js, &r0);
        let sub = sub.expect("a subset");
        let k = g.div_ceil(CONSIDER_SEGMENTS);
        assert!(sub.segments.len() <= CONSIDER_SEGMENTS && sub.segments.len() == g.div_ceil(k));
        assert_eq!(sub.residuals(&model).unwrap(), r0_sub);
        // The first rows are segment 0's, the next ones segment k's.
        let len0 = 3 * pb.segments[0].query.len();
        assert_eq!(js_sub[(len0 - 1, 1)], js[(len0 - 1, 1)]);
        let start_k: usize = pb.segments[..k].iter().map(|s| 3 * s.query.len()).sum();
        assert_eq!(js_sub[(len0, 0)], js[(start_k, 0)]);
        // The exhaustive path forms them on every segment.
        let ex = Options::default();
        let p0: Vec<f64> = params.iter().map(|k| k.get(&model).unwrap()).collect();
        let pe = Problem::new(&logs, &model, &params, p0, &ex).unwrap();
        assert!(super::super::consider_rows(&pe, &js, &r0).0.is_none());
    }

    #[test]
    fn the_warm_start_subset_spreads_over_the_log() {
        assert_eq!(warm_start_subset(10), (0..10).collect::<Vec<_>>());
        let s = warm_start_subset(1140);
        assert!(s.len() <= WARM_START_SEGMENTS && s.len() >= WARM_START_SEGMENTS / 2);
        assert!(*s.last().unwrap() >= 1140 - 1140 / s.len());
    }
}
