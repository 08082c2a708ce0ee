//! Calibration: the model parameters that make the twin replay logs best.
//!
//! Output error with multiple shooting: every log is cut into segments of
//! `horizon` seconds; each segment restarts the twin at its start
//! ([`crate::studies::replay::predict_restart`]: from the log's first pose, or after a
//! burn-in on the logged commands, re-anchored on the measured pose, so that no
//! guess of the twin's hidden state biases the fit) and runs open loop on
//! the logged commands; the cost is the mean square of the residuals
//! (x and y errors, and the heading error weighted by half the wheel
//! separation: the position error it makes at a wheel) over every measured pose
//! of every segment. Segments run in parallel (rayon) and their residuals are
//! summed in a fixed order, so the result does not depend on the thread count.
//!
//! The optimisers are argmin's: Nelder–Mead on normalised coordinates (a 10 %
//! step of a positive parameter, 10 ms of latency, is one unit), bounded by
//! clamping and a quadratic penalty outside, then Gauss–Newton on the
//! residuals from its result (kept only if it lowers the cost). At the optimum a central-difference
//! Jacobian of the residuals gives the standard deviations: the delete-one-segment
//! jackknife ([`uncertainty`]), which carries the model's misfit, and the
//! noise-only s² (JᵀJ)⁻¹ (s² the residual variance, inflated for the
//! residuals' serial correlation as an AR(1) process), which assumes the model
//! is right, and the correlation matrix; parameters in a flat direction of the
//! scaled Jacobian, or correlated above [`MAX_CORRELATION`], are reported as
//! not identifiable and keep their starting values in the output.
//!
//! A stop flag ([`Options::stop`], set by Ctrl-C or SIGTERM) is polled at
//! every cost evaluation: once it is set no further segment is replayed and
//! [`calibrate`] returns [`crate::interrupt::Interrupted`].

pub mod asset;
pub mod fast;
pub mod gauss_newton;
pub mod params;
pub mod uncertainty;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Result, bail};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::io::run_log::Log;
use crate::model::geometry::{Pose, wrap_angle};
use crate::studies::replay::{PlantKind, Prepared, ReplaySpec, predict_restart};
pub use params::{Consider, ConsiderList, PARAMS, Param, parse_consider, parse_keys};

/// Default segment length of the multiple shooting \[s\].
pub const DEFAULT_HORIZON: f64 = 3.0;
/// Above this |correlation| two parameters are not told apart.
pub const MAX_CORRELATION: f64 = 0.95;
/// A direction of the Jacobian (scaled to each parameter's size: its value, or
/// 50 ms of latency) is flat when the standard deviation along it exceeds this.
pub const MAX_RELATIVE_STD: f64 = 0.25;

/// Most Nelder–Mead iterations allowed (each one to a few replays of every segment).
pub const MAX_NELDER_MEAD_ITERS: u64 = 10_000;
/// Most Gauss–Newton iterations allowed (each one 2n + 1 replays for n parameters).
pub const MAX_GAUSS_NEWTON_ITERS: u64 = 1_000;

/// Knobs of a calibration.
#[derive(Debug, Clone)]
pub struct Options {
    /// Segment length \[s\].
    pub horizon: f64,
    /// Most Nelder–Mead iterations (0: none).
    pub max_iters: u64,
    /// Most Gauss–Newton iterations after Nelder–Mead (0: none).
    pub gauss_newton_iters: u64,
    /// Stop flag (Ctrl-C, SIGTERM), polled at every cost evaluation.
    pub stop: Option<&'static AtomicBool>,
    /// Unfitted keys whose values are uncertain, with their standard
    /// deviations: these enter the fitted ones' ([`uncertainty::consider`];
    /// one more replay each). Each replaces the asset's σ of its key (σ = 0:
    /// the key is not considered).
    pub consider: Vec<Consider>,
    /// Also consider every other unfitted numeric asset key whose
    /// provenance states its σ (`± σ unit`), so that the ± include what the
    /// asset does not know ([`params::considered_keys`]); `--consider none`
    /// turns it off.
    pub consider_asset: bool,
    /// The exhaustive path (the default): Nelder–Mead and Gauss–Newton on
    /// every segment, no cache; `false`: the fast path of [`fast`].
    pub exhaustive: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            horizon: DEFAULT_HORIZON,
            max_iters: 40,
            gauss_newton_iters: 10,
            stop: None,
            consider: Vec::new(),
            consider_asset: true,
            exhaustive: true,
        }
    }
}

/// One segment of the multiple shooting.
#[derive(Debug, Clone)]
struct Segment {
    log: usize,
    t0: f64,
    query: Vec<f64>,
    measured: Vec<Pose>,
}

/// Replay error over the segments.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SegmentError {
    /// RMS of |P_log − P_twin| over every pose of every segment \[m\].
    pub rms_position_m: f64,
    /// RMS heading error \[rad\].
    pub rms_heading_rad: f64,
}

/// A fitted parameter.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fitted {
    pub key: String,
    pub unit: String,
    pub start: f64,
    /// The optimum (reported even if not identifiable).
    pub fitted: f64,
    /// Standard deviation: the delete-one-segment jackknife, which carries the
    /// model's misfit, scaled by t₍G−1₎(0.975)/1.96 for its G segments so that
    /// ± 1.96 std is the 95 % interval (see `std_method`); `None` if the
    /// Jacobian is singular.
    pub std: Option<f64>,
    /// Standard deviation if the model were right and the residuals noise:
    /// s² (JᵀJ)⁻¹, AR(1)-inflated (`None` if singular). Too small when the
    /// replay error is above the noise floor.
    pub std_noise_only: Option<f64>,
    /// The part of `std` that the considered keys' uncertainty gives (`std`
    /// is the jackknife's and this in quadrature); `None` without considered keys.
    pub std_consider: Option<f64>,
    pub identifiable: bool,
    /// Why not, when not.
    pub reason: Option<String>,
    /// What the output model holds: `fitted` if identifiable, else `start`.
    pub value: f64,
}

impl Fitted {
    /// Where the value of a scenario key goes, in the registry's words
    /// ("set `[sensor] latency = 0.0123` in your scenario (not an asset
    /// key)"); `None` for an asset key, which the calibrated asset holds.
    pub fn scenario_setting(&self) -> Option<String> {
        crate::model::registry::find(&self.key)?.scenario_setting(self.value)
    }
}

/// The calibration report (`calibrate --json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Calibration {
    pub logs: Vec<String>,
    pub horizon_s: f64,
    pub segments: usize,
    pub samples: usize,
    /// Cost evaluations (each one replays every segment).
    pub evaluations: usize,
    /// Position noise of the logs, from their second differences: the RMS
    /// position error a perfect model would leave \[m\] (`None` if unsampled).
    pub noise_floor_m: Option<f64>,
    pub before: SegmentError,
    pub after: SegmentError,
    /// The replay error the noise does not explain, √(after² − floor²) of the
    /// RMS position errors \[m\] (`None` without a noise floor).
    pub model_error_m: Option<f64>,
    /// The model error exceeds the noise floor: the standard deviations are
    /// then dominated by model error, and `std_noise_only` is too small.
    pub model_error_dominates: bool,
    /// How `std` was estimated: the jackknife over the segments, or the
    /// noise-only covariance when the jackknife cannot be formed (and why).
    pub std_method: String,
    pub parameters: Vec<Fitted>,
    /// The unfitted keys whose uncertainty `std` includes, at the values
    /// the fit assumed.
    pub considered: Vec<Considered>,
    /// Correlation matrix of the fitted parameters, in their order.
    pub correlation: Vec<Vec<Option<f64>>>,
    pub not_identifiable: Vec<String>,
    /// How the optimum was searched: the exhaustive path, or the fast one
    /// ([`fast`]) with its warm start's and refinement's replays.
    pub search: String,
    pub wall_time_s: f64,
}

/// A considered key, as the report gives it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Considered {
    pub key: String,
    pub unit: String,
    /// The value the fit assumed (the starting model's).
    pub value: f64,
    /// Its standard deviation, as given.
    pub std: f64,
    /// The σ is the asset's (its provenance's `± σ unit`), not `--consider`'s.
    pub from_asset: bool,
}

struct Problem<'a> {
    base: &'a ReplaySpec,
    params: &'a [Param],
    consider: &'a [Consider],
    p0: Vec<f64>,
    prepared: Vec<Prepared<'a>>,
    segments: Vec<Segment>,
    heading_weight: f64,
    evaluations: AtomicUsize,
    stop: Option<&'static AtomicBool>,
    /// Cost at the start, which normalises the optimiser's cost.
    j0: f64,
    /// Replays already run, by model (the fast path's; `None`: every
    /// evaluation replays).
    cache: Option<fast::Cache>,
}

/// A cost for a model the twin cannot run (refused by validation, diverged).
const FAILED: f64 = 1e12;

impl Problem<'_> {
    fn model(&self, p: &[f64]) -> ReplaySpec {
        let mut m = self.base.clone();
        for (k, v) in self.params.iter().zip(p) {
            k.set(&mut m, *v);
        }
        m
    }

    /// Residuals of every segment in order: (dx, dy, w·dψ) per pose; `None` if the model fails.
    fn residuals(&self, m: &ReplaySpec) -> Option<Vec<f64>> {
        // Stopped: no more replays; the caller sees the flag and gives up.
        if self.stopped() {
            return None;
        }
        let Some(cache) = &self.cache else {
            return self.replay(m);
        };
        let key = fast::Cache::key(m);
        if let Some(r) = cache.get(&key) {
            return r;
        }
        let r = self.replay(m);
        // A stop mid-replay is no result of the model's: not stored.
        if !self.stopped() {
            cache.put(key, r.clone());
        }
        r
    }

    /// [`Problem::residuals`], replayed.
    fn replay(&self, m: &ReplaySpec) -> Option<Vec<f64>> {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        // One compiled model per evaluation (validated here); each segment
        // starts its own state on it.
        let m = m.compile().ok()?;
        let per: Vec<Option<Vec<f64>>> = self
            .segments
            .par_iter()
            .map(|s| {
                if self.stopped() {
                    return None;
                }
                let pred =
                    predict_restart(&m, &self.prepared[s.log], PlantKind::Twin, s.t0, &s.query)
                        .ok()?;
                let mut r = Vec::with_capacity(3 * pred.len());
                for (meas, p) in s.measured.iter().zip(&pred) {
                    r.push(meas.x - p.x);
                    r.push(meas.y - p.y);
                    r.push(self.heading_weight * wrap_angle(meas.psi - p.psi));
                }
                Some(r)
            })
            .collect();
        let mut out = Vec::new();
        for r in per {
            out.extend(r?);
        }
        Some(out)
    }

    fn stopped(&self) -> bool {
        crate::interrupt::check(self.stop).is_err()
    }

    /// `Err(Interrupted)` once the stop flag is set.
    fn check_stop(&self) -> Result<()> {
        crate::interrupt::check(self.stop).map_err(anyhow::Error::new)
    }

    fn mean_square(r: &[f64]) -> f64 {
        r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64
    }

    fn segment_error(&self, r: &[f64]) -> SegmentError {
        let n = (r.len() / 3).max(1) as f64;
        let (mut pos, mut head) = (0.0, 0.0);
        for c in r.chunks_exact(3) {
            pos += c[0] * c[0] + c[1] * c[1];
            head += (c[2] / self.heading_weight).powi(2);
        }
        SegmentError {
            rms_position_m: (pos / n).sqrt(),
            rms_heading_rad: (head / n).sqrt(),
        }
    }

    /// Values for optimiser coordinates, clamped to the bounds, and how far outside they were.
    fn values(&self, z: &[f64]) -> (Vec<f64>, f64) {
        let mut excess = 0.0;
        let v = self
            .params
            .iter()
            .zip(&self.p0)
            .zip(z)
            .map(|((k, &p0), &z)| {
                let (lo, hi) = k.bounds(p0);
                let p = k.from_z(p0, z);
                let c = p.clamp(lo, hi);
                if c != p {
                    // In units of z: how far past the bound.
                    excess += ((p - c) / (k.from_z(p0, 1.0) - p0).abs().max(1e-300)).powi(2);
                }
                c
            })
            .collect();
        (v, excess)
    }
}

/// The optimiser's view of a problem: the normalised cost of coordinates z.
struct Cost<'p, 'a> {
    pb: &'p Problem<'a>,
    /// Calls still to come in which a stop gives a failure value, not an error.
    tolerant_calls: AtomicUsize,
}

impl<'p, 'a> Cost<'p, 'a> {
    fn new(pb: &'p Problem<'a>) -> Self {
        Self::tolerant(pb, 0)
    }

    /// argmin's Nelder–Mead unwraps the costs of its initial simplex (its
    /// first `calls` evaluations): a stop during them gives those vertices
    /// [`FAILED`] without replaying anything, and the first cost after them
    /// the error that ends the run.
    fn tolerant(pb: &'p Problem<'a>, calls: usize) -> Self {
        Self {
            pb,
            tolerant_calls: AtomicUsize::new(calls),
        }
    }
}

impl CostFunction for Cost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, z: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let pb = self.pb;
        let tolerant = self
            .tolerant_calls
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |c| c.checked_sub(1))
            .is_ok();
        if pb.stopped() {
            // Ends the optimiser's run; `calibrate` reports the stop.
            return if tolerant {
                Ok(FAILED)
            } else {
                Err(argmin::core::Error::msg("interrupted"))
            };
        }
        let (p, excess) = pb.values(z);
        let j = match pb.residuals(&pb.model(&p)) {
            Some(r) => Problem::mean_square(&r) / pb.j0,
            None => FAILED,
        };
        // Nelder–Mead cannot order a NaN (argmin then stops at "unreachable"):
        // a cost that is not a finite number is a model that failed.
        let c = j + 10.0 * excess;
        Ok(if c.is_finite() { c } else { FAILED })
    }
}

/// Position noise floor of a log: σ from the second differences of x and y
/// (variance 6σ² for white noise; motion adds a ẍ dt² term, negligible at
/// motion-capture rates), as the RMS of the 2D error, √2 σ.
pub fn noise_floor(log: &Log) -> Option<f64> {
    let p = &log.poses;
    let (mut sum, mut n) = (0.0, 0usize);
    for w in p.windows(3) {
        let (d1, d2) = (w[1].t - w[0].t, w[2].t - w[1].t);
        // Uniform sampling only.
        if (d1 - d2).abs() > 0.01 * d1 {
            continue;
        }
        for f in [|q: &Pose| q.x, |q: &Pose| q.y] {
            let dd = f(&w[2].value) - 2.0 * f(&w[1].value) + f(&w[0].value);
            sum += dd * dd;
            n += 1;
        }
    }
    (n > 0).then(|| (2.0 * sum / n as f64 / 6.0).sqrt())
}

/// The window over which a cut's steadiness is judged \[s\]: where the commands
/// have not changed for a while the motion is smooth, and the anchor fit that a
/// segment is laid onto is at its most precise.
pub const SETTLE_S: f64 = 0.3;

/// How far the wheel set-points moved in the [`SETTLE_S`] before `t` [rad/s].
fn unsteadiness(p: &Prepared<'_>, t: f64) -> f64 {
    let c = &p.commands;
    let hi = c.partition_point(|s| s.t <= t);
    if hi == 0 {
        return 0.0;
    }
    let now = c[hi - 1].value.wheel_speeds;
    let lo = c.partition_point(|s| s.t < t - SETTLE_S).saturating_sub(1);
    c[lo..hi]
        .iter()
        .map(|s| {
            let w = s.value.wheel_speeds;
            (w[0] - now[0]).abs().max((w[1] - now[1]).abs())
        })
        .fold(0.0, f64::max)
}

/// Cut every log into segments of about `horizon` seconds. Each cut is moved,
/// within a third of a horizon, to the pose where the commands have been the
/// most steady (ideally at rest or cruising), where the anchor fit is best.
fn segments(prepared: &[Prepared<'_>], horizon: f64) -> Vec<Segment> {
    let mut out = Vec::new();
    for (li, p) in prepared.iter().enumerate() {
        let end = p.log.end();
        let mut cuts = vec![0usize];
        loop {
            let t = p.times[*cuts.last().expect("one cut")];
            let target = t + horizon;
            if target + horizon / 3.0 >= end {
                break;
            }
            let lo = p.index_at(target - horizon / 3.0);
            let hi = p.index_at(target + horizon / 3.0);
            let best = (lo..hi.max(lo + 1).min(p.times.len()))
                .min_by(|&a, &b| {
                    let key = |i: usize| (unsteadiness(p, p.times[i]), (p.times[i] - target).abs());
                    key(a)
                        .partial_cmp(&key(b))
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
                .unwrap_or(lo);
            if best <= *cuts.last().expect("one cut") {
                break;
            }
            cuts.push(best);
        }
        cuts.push(p.times.len() - 1);
        for w in cuts.windows(2) {
            let (i0, i1) = (w[0], w[1]);
            if i1 <= i0 {
                continue;
            }
            out.push(Segment {
                log: li,
                t0: p.times[i0],
                query: p.times[i0 + 1..=i1].to_vec(),
                measured: p.log.poses[i0 + 1..=i1].iter().map(|s| s.value).collect(),
            });
        }
    }
    out
}

/// The setting of [`Options`] that an error is about; the command line
/// names it with its flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// [`Options::horizon`].
    Horizon,
    /// [`Options::max_iters`].
    MaxIters,
    /// [`Options::gauss_newton_iters`].
    GaussNewtonIters,
    /// [`Options::consider`].
    Consider,
}

/// A setting of [`Options`] refused: the data. The message says what is
/// wrong with the value; the command line prefixes the setting's flag.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingError {
    /// The segment length.
    #[error("{0}")]
    Horizon(crate::studies::replay::HorizonError),
    /// More iterations of an optimiser than allowed.
    #[error("{n} iterations; at most {max} are allowed")]
    TooManyIterations { setting: Setting, n: u64, max: u64 },
    /// A considered key that is also fitted.
    #[error("`{0}` is fitted: a key is either fitted or considered, not both")]
    ConsideredAndFitted(String),
    /// A considered key without a value in the starting model.
    #[error("`{0}` is not set in the asset: give it a value to consider its uncertainty")]
    ConsideredUnset(String),
}

impl SettingError {
    /// The setting the error is about.
    pub fn setting(&self) -> Setting {
        match self {
            Self::Horizon(_) => Setting::Horizon,
            Self::TooManyIterations { setting, .. } => *setting,
            Self::ConsideredAndFitted(_) | Self::ConsideredUnset(_) => Setting::Consider,
        }
    }
}

/// Check the horizon against the logs and the iteration counts against their limits.
fn check_options(logs: &[Log], opts: &Options) -> Result<()> {
    let log_refs: Vec<&Log> = logs.iter().collect();
    crate::studies::replay::check_horizon(opts.horizon, &log_refs)
        .map_err(SettingError::Horizon)?;
    for (setting, n, max) in [
        (Setting::MaxIters, opts.max_iters, MAX_NELDER_MEAD_ITERS),
        (
            Setting::GaussNewtonIters,
            opts.gauss_newton_iters,
            MAX_GAUSS_NEWTON_ITERS,
        ),
    ] {
        if n > max {
            return Err(SettingError::TooManyIterations { setting, n, max }.into());
        }
    }
    Ok(())
}

/// The fitted parameters' starting values in `start`.
fn starting_values(start: &ReplaySpec, params: &[Param]) -> Result<Vec<f64>> {
    let mut p0 = Vec::new();
    for k in params {
        match k.get(start) {
            Some(v) if v.is_finite() => p0.push(v),
            _ => bail!(
                "`{}` is not set in the asset: give it a starting value to fit it",
                k.key
            ),
        }
    }
    Ok(p0)
}

/// The keys the fit considers ([`params::considered_keys`] of `opts`),
/// checked (none fitted, each set in `start`), and as the report lists them.
fn considered(
    start: &ReplaySpec,
    params: &[Param],
    opts: &Options,
) -> Result<(Vec<Consider>, Vec<Considered>)> {
    let keys = params::considered_keys(&start.robot, params, &opts.consider, opts.consider_asset);
    let mut considered = Vec::with_capacity(keys.len());
    for c in &keys {
        if params.iter().any(|k| k.key == c.key) {
            return Err(SettingError::ConsideredAndFitted(c.key.into()).into());
        }
        match c.get(start) {
            Some(v) if v.is_finite() => considered.push(Considered {
                key: c.key.into(),
                unit: c.unit().into(),
                value: v,
                std: c.std,
                from_asset: c.from_asset,
            }),
            _ => return Err(SettingError::ConsideredUnset(c.key.into()).into()),
        }
    }
    Ok((keys, considered))
}

/// The logs' files, as the report and messages name them.
fn log_names(logs: &[Log]) -> Vec<String> {
    logs.iter()
        .map(|l| l.source.display().to_string())
        .collect()
}

impl<'a> Problem<'a> {
    /// The problem of fitting `params` (starting at `p0`) of `start` to
    /// `logs` cut into segments; refused when the segments hold too few poses.
    fn new(
        logs: &'a [Log],
        start: &'a ReplaySpec,
        params: &'a [Param],
        p0: Vec<f64>,
        opts: &'a Options,
    ) -> Result<Self> {
        let prepared: Vec<Prepared<'_>> =
            logs.iter().map(|l| Prepared::new(l, start.conv)).collect();
        let segs = segments(&prepared, opts.horizon);
        let samples: usize = segs.iter().map(|s| s.query.len()).sum();
        if samples < 3 * params.len() + 3 {
            bail!(
                "{}: {samples} measured poses in the segments: too few to fit {} parameters \
                 (at least {} are needed)",
                log_names(logs).join(", "),
                params.len(),
                3 * params.len() + 3
            );
        }
        Ok(Problem {
            base: start,
            params,
            consider: &opts.consider,
            p0,
            prepared,
            segments: segs,
            heading_weight: 0.5 * start.robot.geometry.wheel_separation,
            evaluations: AtomicUsize::new(0),
            stop: opts.stop,
            j0: 1.0,
            cache: (!opts.exhaustive).then(fast::Cache::default),
        })
    }

    /// The same problem on the segments `idx` only, uncached (its own
    /// normalisation `j0` is set by its [`Problem::start_error`]).
    fn subset(&self, idx: &[usize]) -> Self {
        Problem {
            base: self.base,
            params: self.params,
            consider: self.consider,
            p0: self.p0.clone(),
            prepared: self.prepared.clone(),
            segments: idx.iter().map(|&i| self.segments[i].clone()).collect(),
            heading_weight: self.heading_weight,
            evaluations: AtomicUsize::new(0),
            stop: self.stop,
            j0: 1.0,
            cache: None,
        }
    }

    /// Measured poses over the segments.
    fn samples(&self) -> usize {
        self.segments.iter().map(|s| s.query.len()).sum()
    }

    /// The starting model's replay error, which also sets the cost's
    /// normalisation `j0`; an error saying why if the model does not run.
    fn start_error(&mut self, start: &ReplaySpec) -> Result<SegmentError> {
        let r_start = self.residuals(start);
        self.check_stop()?;
        let Some(r_start) = r_start else {
            // Say why: the model's own error, or the first segment's.
            let why = match start.compile() {
                Err(e) => Some(e),
                Ok(compiled) => self.segments.iter().find_map(|s| {
                    predict_restart(
                        &compiled,
                        &self.prepared[s.log],
                        PlantKind::Twin,
                        s.t0,
                        &s.query,
                    )
                    .err()
                }),
            }
            .map_or_else(String::new, |e| format!(": {e:#}"));
            bail!("the starting model does not run on the logs{why}");
        };
        if !r_start.iter().all(|r| r.is_finite()) {
            bail!("the starting model's replay error on the logs is not a finite number");
        }
        self.j0 = Problem::mean_square(&r_start).max(1e-300);
        Ok(self.segment_error(&r_start))
    }

    /// Nelder–Mead from the start (z = 0) for at most `max_iters`
    /// iterations: its best coordinates (robust far from the optimum).
    fn nelder_mead(&self, max_iters: u64) -> Result<Vec<f64>> {
        let n = self.params.len();
        let mut best = vec![0.0; n];
        let mut simplex = vec![best.clone()];
        for j in 0..n {
            let mut v = best.clone();
            v[j] += 1.0;
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-4)
            .map_err(optimiser_failed)?;
        let res = Executor::new(Cost::tolerant(self, n + 1), solver)
            .configure(|s| s.max_iters(max_iters))
            .run();
        self.check_stop()?;
        let res = res.map_err(optimiser_failed)?;
        if let Some(b) = res.state().get_best_param() {
            best = b.clone();
        }
        Ok(best)
    }

    /// Gauss–Newton on the residuals from `best` for at most `iters`
    /// iterations (fast and precise near the optimum): its result if it
    /// lowers the cost, else `best`.
    fn gauss_newton(&self, best: Vec<f64>, iters: u64) -> Result<Vec<f64>> {
        // Residuals in z, scaled by the start's RMS so that argmin's tolerance is relative.
        let scale = self.j0.sqrt();
        let apply = |z: &[f64]| -> Option<Vec<f64>> {
            let (p, excess) = self.values(z);
            let mut r = self.residuals(&self.model(&p))?;
            let k = 1.0 / (scale * (r.len() as f64).sqrt());
            r.iter_mut().for_each(|x| *x *= k);
            // Outside the bounds: one more residual that grows with the distance.
            r.push(10.0 * excess.sqrt());
            Some(r)
        };
        let op = gauss_newton::Residuals {
            apply: &apply,
            step: 0.1,
        };
        let start_cost = Cost::new(self).cost(&best);
        self.check_stop()?;
        let start_cost = start_cost.map_err(optimiser_failed)?;
        // A tight tolerance: weakly seen parameters (a motor behind a
        // speed loop) move little per iteration while the cost barely changes.
        let solver = argmin::solver::gaussnewton::GaussNewton::new()
            .with_tolerance(1e-7)
            .map_err(optimiser_failed)?;
        // A failed or worse Gauss–Newton run leaves the Nelder–Mead result.
        let res = Executor::new(op, solver)
            .configure(|s| s.param(best.clone()).max_iters(iters))
            .run();
        self.check_stop()?;
        if let Ok(res) = res
            && let Some(b) = res.state().get_best_param()
            && Cost::new(self).cost(b).is_ok_and(|c| c < start_cost)
        {
            return Ok(b.clone());
        }
        Ok(best)
    }
}

/// The RMS of the logs' noise floors, `None` if none has one.
fn mean_noise_floor(logs: &[Log]) -> Option<f64> {
    let f: Vec<f64> = logs.iter().filter_map(noise_floor).collect();
    (!f.is_empty()).then(|| (f.iter().map(|x| x * x).sum::<f64>() / f.len() as f64).sqrt())
}

/// Each fitted parameter as the report gives it: start `p0`, optimum
/// `fitted`, the analysis's ± and identifiability, the output `values`.
fn fitted_parameters(
    params: &[Param],
    p0: &[f64],
    fitted: &[f64],
    analysis: &Analysis,
    values: &[f64],
) -> Vec<Fitted> {
    params
        .iter()
        .enumerate()
        .map(|(j, k)| Fitted {
            key: k.key.into(),
            unit: k.unit().into(),
            start: p0[j],
            fitted: fitted[j],
            std: analysis.std[j],
            std_noise_only: analysis.std_noise_only[j],
            std_consider: analysis.std_consider[j],
            identifiable: analysis.not_identifiable[j].is_none(),
            reason: analysis.not_identifiable[j].clone(),
            value: values[j],
        })
        .collect()
}

/// Nelder–Mead from the start (robust far from the optimum), then
/// Gauss–Newton on the residuals (fast and precise near it): the best
/// optimiser coordinates.
fn optimise(problem: &Problem<'_>, opts: &Options) -> Result<Vec<f64>> {
    let mut best = vec![0.0; problem.params.len()];
    if opts.max_iters > 0 {
        best = problem.nelder_mead(opts.max_iters)?;
    }
    if opts.gauss_newton_iters > 0 {
        best = problem.gauss_newton(best, opts.gauss_newton_iters)?;
    }
    Ok(best)
}

/// How the optimum was found, for [`Calibration::search`].
enum Search {
    Exhaustive,
    /// The fast path: the warm start's segments and replays (of them), and
    /// the full problem's replays before the refinement.
    Fast {
        warm_segments: usize,
        warm_evaluations: usize,
        evaluations_before: usize,
    },
}

impl Search {
    fn describe(&self, problem: &Problem<'_>) -> String {
        match self {
            Self::Exhaustive => {
                "exhaustive: Nelder–Mead and Gauss–Newton on every segment".to_string()
            }
            Self::Fast {
                warm_segments,
                warm_evaluations,
                evaluations_before,
            } => format!(
                "fast: warm start on {warm_segments} of {} segments ({warm_evaluations} evaluations \
                 of them), then Gauss–Newton on every segment ({} evaluations, {} more answered \
                 from the cache)",
                problem.segments.len(),
                problem.evaluations.load(Ordering::Relaxed) - evaluations_before,
                problem.cache.as_ref().map_or(0, fast::Cache::hits)
            ),
        }
    }
}

/// The optimum's values: the exhaustive path's search on every segment, or
/// the fast path's ([`fast`]: the same search on a subset, refined on all).
fn search(
    problem: &mut Problem<'_>,
    start: &ReplaySpec,
    opts: &Options,
) -> Result<(Vec<f64>, Search)> {
    if opts.exhaustive {
        let best = optimise(problem, opts)?;
        return Ok((problem.values(&best).0, Search::Exhaustive));
    }
    let idx = fast::warm_start_subset(problem.segments.len());
    let (warm, warm_evaluations) = if idx.len() == problem.segments.len() {
        let before = problem.evaluations.load(Ordering::Relaxed);
        let best = optimise(problem, opts)?;
        (best, problem.evaluations.load(Ordering::Relaxed) - before)
    } else {
        let mut sub = problem.subset(&idx);
        sub.start_error(start)?;
        (
            optimise(&sub, opts)?,
            sub.evaluations.load(Ordering::Relaxed),
        )
    };
    let evaluations_before = problem.evaluations.load(Ordering::Relaxed);
    let p = problem.refine(problem.values(&warm).0, fast::MAX_REFINE_ITERS)?;
    let how = Search::Fast {
        warm_segments: idx.len(),
        warm_evaluations,
        evaluations_before,
    };
    Ok((p, how))
}

/// Fit `params` of `start` to `logs`.
///
/// A setting of `opts` out of range is a [`SettingError`].
pub fn calibrate(
    logs: &[Log],
    start: &ReplaySpec,
    params: &[Param],
    opts: Options,
) -> Result<(Calibration, ReplaySpec)> {
    let t_wall = Instant::now();
    if logs.is_empty() {
        bail!("no log to calibrate from");
    }
    check_options(logs, &opts)?;
    let p0 = starting_values(start, params)?;
    let (consider, considered) = considered(start, params, &opts)?;
    let opts = Options { consider, ..opts };
    let mut problem = Problem::new(logs, start, params, p0.clone(), &opts)?;
    let before = problem.start_error(start)?;
    let (fitted, search) = search(&mut problem, start, &opts)?;
    let analysis = analyse(&problem, &fitted);
    problem.check_stop()?;

    // The output: identifiable parameters fitted, the others at their start.
    let mut out_values = fitted.clone();
    for (j, a) in analysis.not_identifiable.iter().enumerate() {
        if a.is_some() {
            out_values[j] = p0[j];
        }
    }
    let out_model = problem.model(&out_values);
    let r_after = problem.residuals(&out_model);
    problem.check_stop()?;
    let r_after =
        r_after.ok_or_else(|| anyhow::anyhow!("the calibrated model does not run on the logs"))?;
    let after = problem.segment_error(&r_after);
    let noise_floor_m = mean_noise_floor(logs);
    let model_error_m = noise_floor_m.map(|f| uncertainty::model_error(after.rms_position_m, f));
    let parameters = fitted_parameters(params, &p0, &fitted, &analysis, &out_values);
    let report = Calibration {
        logs: log_names(logs),
        horizon_s: opts.horizon,
        segments: problem.segments.len(),
        samples: problem.samples(),
        evaluations: problem.evaluations.load(Ordering::Relaxed),
        noise_floor_m,
        before,
        after,
        model_error_m,
        model_error_dominates: model_error_m.zip(noise_floor_m).is_some_and(|(e, f)| e > f),
        std_method: analysis.method,
        not_identifiable: parameters
            .iter()
            .filter(|p| !p.identifiable)
            .map(|p| p.key.clone())
            .collect(),
        parameters,
        considered,
        correlation: analysis.correlation,
        search: search.describe(&problem),
        wall_time_s: t_wall.elapsed().as_secs_f64(),
    };
    Ok((report, out_model))
}

/// An error of argmin's, explained: the optimiser, not the logs, failed.
fn optimiser_failed(e: argmin::core::Error) -> anyhow::Error {
    anyhow::anyhow!(
        "the calibration's optimiser (argmin) stopped on an internal error, not on \
         anything in the logs; please report it with the command and the logs ({e})"
    )
}

struct Analysis {
    std: Vec<Option<f64>>,
    std_noise_only: Vec<Option<f64>>,
    /// [`Fitted::std_consider`].
    std_consider: Vec<Option<f64>>,
    /// [`Calibration::std_method`].
    method: String,
    correlation: Vec<Vec<Option<f64>>>,
    /// Per parameter: why it is not identifiable, if it is not.
    not_identifiable: Vec<Option<String>>,
}

/// ∂r/∂φ for a considered key at the fit `p` (`r0` the residuals there):
/// one replay, a forward difference over one σ (the secant over the range
/// the key is uncertain in, well above the encoders' and the clock's
/// quantisation), backward where the forward side leaves the key's hard
/// range, makes an invalid asset or does not run. A key that does not move
/// the residuals at all gives an exact zero column.
fn consider_column(
    problem: &Problem<'_>,
    p: &[f64],
    c: &Consider,
    r0: &[f64],
) -> Option<DVector<f64>> {
    let fitted = problem.model(p);
    let v0 = c.get(&fitted)?;
    for h in [c.std, -c.std] {
        let Some(m) = c.moved(&fitted, v0 + h) else {
            continue;
        };
        if let Some(r) = problem.residuals(&m).filter(|r| r.len() == r0.len()) {
            let col = r.iter().zip(r0).map(|(b, a)| (b - a) / h).collect();
            return Some(DVector::from_vec(col));
        }
    }
    None
}

/// The central-difference Jacobian of the residuals at `p` (`m` rows, the
/// residuals' count there), each step clamped to the parameter's bounds; a
/// column stays zero where a side does not run.
fn jacobian(problem: &Problem<'_>, p: &[f64], m: usize) -> DMatrix<f64> {
    let n = p.len();
    let mut jac = DMatrix::<f64>::zeros(m, n);
    for (j, k) in problem.params.iter().enumerate() {
        let h = k.fd_step(p[j]);
        let (lo, hi) = k.bounds(problem.p0[j]);
        let (a, b) = ((p[j] - h).max(lo), (p[j] + h).min(hi));
        let eval = |v: f64| {
            let mut q = p.to_vec();
            q[j] = v;
            problem.residuals(&problem.model(&q))
        };
        if let (Some(ra), Some(rb)) = (eval(a), eval(b))
            && ra.len() == m
            && rb.len() == m
            && b > a
        {
            for i in 0..m {
                jac[(i, j)] = (rb[i] - ra[i]) / (b - a);
            }
        }
    }
    jac
}

/// How much the residuals' serial correlation inflates the white-noise
/// variances: lag one sample, same component, same segment. An AR(1) process
/// carries (1 − ρ)/(1 + ρ) of the information of white residuals, so the
/// inflation is the inverse.
fn ar1_inflation(problem: &Problem<'_>, r0: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    let mut off = 0;
    for seg in &problem.segments {
        let len = 3 * seg.query.len();
        if off + len > r0.len() {
            break;
        }
        let r = &r0[off..off + len];
        for i in 0..len.saturating_sub(3) {
            num += r[i] * r[i + 3];
        }
        den += r.iter().map(|x| x * x).sum::<f64>();
        off += len;
    }
    let rho = if den > 0.0 {
        (num / den).clamp(0.0, 0.999)
    } else {
        0.0
    };
    (1.0 + rho) / (1.0 - rho)
}

/// Each parameter's own size at `p`, which scales its Jacobian column: its
/// value (log scale), or five optimiser steps (linear: 50 ms of latency).
fn parameter_scale(problem: &Problem<'_>, p: &[f64]) -> Vec<f64> {
    problem
        .params
        .iter()
        .zip(p)
        .map(|(k, &v)| match k.scale {
            params::Scale::Log => v.abs(),
            params::Scale::Linear { step, .. } => 5.0 * step,
        })
        .collect()
}

/// Mark the parameters in a flat direction of the scaled Jacobian `js`
/// (singular, or a relative std above [`MAX_RELATIVE_STD`] for the
/// residual variance `var`) as not identifiable, in `why`.
fn flat_directions(js: &DMatrix<f64>, var: f64, why: &mut [Option<String>]) {
    let svd = js.clone().svd(false, true);
    let Some(vt) = &svd.v_t else {
        return;
    };
    let smax = svd.singular_values.max();
    for (k, &sv) in svd.singular_values.iter().enumerate() {
        let rel_std = if sv > 0.0 {
            var.sqrt() / sv
        } else {
            f64::INFINITY
        };
        if sv <= 1e-6 * smax || rel_std > MAX_RELATIVE_STD {
            let dir = vt.row(k);
            for (j, w) in why.iter_mut().enumerate() {
                if dir[j].abs() >= 0.3 && w.is_none() {
                    *w = Some(if rel_std < 1e3 {
                        format!(
                            "flat direction: the logs barely change with it \
                             (relative std {rel_std:.2} along it)"
                        )
                    } else {
                        "flat direction: the logs do not change with it".to_string()
                    });
                }
            }
        }
    }
}

/// The noise-only standard deviations (residual variance `var`, scaled
/// covariance `c`, parameter sizes `scale`) and the correlation matrix;
/// parameters correlated above [`MAX_CORRELATION`] are marked in `why`.
fn noise_only(
    problem: &Problem<'_>,
    c: &DMatrix<f64>,
    var: f64,
    scale: &[f64],
    why: &mut [Option<String>],
) -> (Vec<Option<f64>>, Vec<Vec<Option<f64>>>) {
    let n = scale.len();
    let mut std_noise_only = vec![None; n];
    let mut corr = vec![vec![None; n]; n];
    for i in 0..n {
        if c[(i, i)] > 0.0 {
            std_noise_only[i] = Some((var * c[(i, i)]).sqrt() * scale[i]);
        }
    }
    for i in 0..n {
        for j in 0..n {
            let d = (c[(i, i)] * c[(j, j)]).sqrt();
            if d > 0.0 {
                corr[i][j] = Some(c[(i, j)] / d);
            }
        }
    }
    for (i, row) in corr.iter().enumerate() {
        for (j, r) in row.iter().enumerate() {
            if i != j
                && let Some(r) = r
                && r.abs() > MAX_CORRELATION
                && why[i].is_none()
            {
                why[i] = Some(format!(
                    "correlated with {} (r = {r:.3}): the logs cannot tell them apart",
                    problem.params[j].key
                ));
            }
        }
    }
    (std_noise_only, corr)
}

/// `std` and how it was estimated: the jackknife over the segments, in the
/// scaled coordinates (better conditioned), each segment's rows as
/// `residuals` lays them out; the noise-only values when it cannot be formed.
fn jackknife_std(
    problem: &Problem<'_>,
    js: &DMatrix<f64>,
    r0: &[f64],
    invertible: bool,
    std_noise_only: &[Option<f64>],
    scale: &[f64],
) -> (Vec<Option<f64>>, String) {
    let n = scale.len();
    let mut clusters = Vec::with_capacity(problem.segments.len());
    let mut off = 0;
    for seg in &problem.segments {
        let len = 3 * seg.query.len();
        clusters.push(off..off + len);
        off += len;
    }
    let jack = if off == r0.len() {
        uncertainty::jackknife(js, r0, &clusters)
    } else {
        None
    };
    match (invertible, jack) {
        (true, Some(v)) => {
            // ± 1.96 std is the t interval of the jackknife's G − 1 degrees of freedom.
            let t = uncertainty::t_975(clusters.len() - 1) / 1.96;
            (
                (0..n)
                    .map(|i| (v[(i, i)] > 0.0).then(|| v[(i, i)].sqrt() * scale[i] * t))
                    .collect(),
                format!(
                    "jackknife over {} segments (× t{}(0.975)/1.96 = {t:.3})",
                    clusters.len(),
                    clusters.len() - 1
                ),
            )
        }
        (true, None) => (
            std_noise_only.to_vec(),
            if clusters.len() < 2 {
                "noise only: one segment, no jackknife (use a shorter horizon or more logs)"
                    .to_string()
            } else {
                "noise only: without one of the segments the fit is singular \
                 (that segment alone shows a parameter), no jackknife"
                    .to_string()
            },
        ),
        (false, _) => (vec![None; n], "none: the Jacobian is singular".to_string()),
    }
}

/// The considered keys' share of each parameter's variance at the fit `p`
/// (`r0` its residuals, `js` the scaled Jacobian), added to `std` in
/// quadrature and named in `method`; the shares, `None` where not formed.
fn add_considered(
    problem: &Problem<'_>,
    p: &[f64],
    r0: &[f64],
    js: &DMatrix<f64>,
    scale: &[f64],
    std: &mut [Option<f64>],
    method: &mut String,
) -> Vec<Option<f64>> {
    let n = scale.len();
    let mut std_consider = vec![None; n];
    // A key whose replays all fail (both sides leave its range, or the
    // model does not run) is left out and named, not the whole term.
    let mut columns = Vec::with_capacity(problem.consider.len());
    let mut failed = Vec::new();
    let (sub, js_sub, r0_sub) = consider_rows(problem, js, r0);
    let (pb, js, r0) = match &sub {
        Some(s) => (s, &js_sub, &r0_sub[..]),
        None => (problem, js, r0),
    };
    for c in problem.consider {
        match consider_column(pb, p, c, r0) {
            Some(col) => columns.push((col, c.std)),
            None => failed.push(c.key),
        }
    }
    // Keys that move no residual at all (a footprint without obstacles, a
    // limit never reached) add nothing: counted for the report.
    let still = columns
        .iter()
        .filter(|(c, _)| c.iter().all(|x| *x == 0.0))
        .count();
    match uncertainty::consider(js, &columns) {
        Some(v) => {
            for i in 0..n {
                let var = v[(i, i)].max(0.0) * scale[i] * scale[i];
                std_consider[i] = Some(var.sqrt());
                std[i] = std[i].map(|s: f64| (s * s + var).sqrt());
            }
            *method += &format!(" + considered: {}", considered_names(problem.consider));
            if still > 0 {
                *method += &format!(" ({still} of them move no residual)");
            }
        }
        None => *method += " (the considered keys' share could not be formed)",
    }
    if let Some(sub) = &sub {
        *method += &format!(
            " (their columns on every k-th segment, {} of {})",
            sub.segments.len(),
            problem.segments.len()
        );
    }
    if !failed.is_empty() {
        *method += &format!(
            " (not considered, no replay with it moved ran: {})",
            failed.join(", ")
        );
    }
    std_consider
}

/// The segments the considered keys' columns are formed on: on the fast
/// path with more than [`fast::CONSIDER_SEGMENTS`] segments, every k-th
/// (the sub-problem, the scaled Jacobian's and the residuals' rows of it);
/// else all (`None`).
fn consider_rows<'a>(
    problem: &Problem<'a>,
    js: &DMatrix<f64>,
    r0: &[f64],
) -> (Option<Problem<'a>>, DMatrix<f64>, Vec<f64>) {
    let limit = fast::CONSIDER_SEGMENTS;
    let g = problem.segments.len();
    if problem.cache.is_none() || g <= limit {
        return (None, DMatrix::zeros(0, 0), Vec::new());
    }
    let idx: Vec<usize> = (0..g).step_by(g.div_ceil(limit)).collect();
    let mut offsets = Vec::with_capacity(g + 1);
    offsets.push(0);
    for s in &problem.segments {
        offsets.push(offsets.last().copied().unwrap_or(0) + 3 * s.query.len());
    }
    if offsets[g] != r0.len() || js.nrows() != r0.len() {
        return (None, DMatrix::zeros(0, 0), Vec::new());
    }
    let rows: Vec<usize> = idx
        .iter()
        .flat_map(|&i| offsets[i]..offsets[i + 1])
        .collect();
    let js_sub = DMatrix::from_fn(rows.len(), js.ncols(), |i, j| js[(rows[i], j)]);
    let r0_sub = rows.iter().map(|&i| r0[i]).collect();
    (Some(problem.subset(&idx)), js_sub, r0_sub)
}

/// The considered keys as `std_method` names them: each with its σ, or,
/// beyond three, their count (the report's `considered` lists them all).
fn considered_names(consider: &[Consider]) -> String {
    if consider.len() <= 3 {
        let names: Vec<String> = consider
            .iter()
            .map(|c| format!("{} ± {}", c.key, crate::error::fmt_value(c.std)))
            .collect();
        return names.join(", ");
    }
    let asset = consider.iter().filter(|c| c.from_asset).count();
    format!(
        "{} keys ({asset} with the asset's σ, {} given)",
        consider.len(),
        consider.len() - asset
    )
}

/// Jacobian, covariance and identifiability at the optimum `p`.
fn analyse(problem: &Problem<'_>, p: &[f64]) -> Analysis {
    let n = p.len();
    let r0 = problem.residuals(&problem.model(p)).unwrap_or_default();
    let m = r0.len();
    let jac = jacobian(problem, p, m);
    let dof = m.saturating_sub(n).max(1) as f64;
    let s2 = r0.iter().map(|x| x * x).sum::<f64>() / dof;
    let inflation = ar1_inflation(problem, &r0);
    let mut why: Vec<Option<String>> = vec![None; n];

    // Flat directions of the Jacobian scaled to each parameter's own size.
    let scale = parameter_scale(problem, p);
    let js = DMatrix::from_fn(m, n, |i, j| jac[(i, j)] * scale[j]);
    flat_directions(&js, inflation * s2, &mut why);
    let jtj = js.transpose() * &js;
    let cov_scaled = jtj
        .clone()
        .try_inverse()
        .filter(|c| c.iter().all(|v| v.is_finite()));
    let (std_noise_only, corr) = match &cov_scaled {
        Some(c) => noise_only(problem, c, inflation * s2, &scale, &mut why),
        None => (vec![None; n], vec![vec![None; n]; n]),
    };
    let (mut std, mut method) = jackknife_std(
        problem,
        &js,
        &r0,
        cov_scaled.is_some(),
        &std_noise_only,
        &scale,
    );
    let std_consider = if !problem.consider.is_empty() && cov_scaled.is_some() {
        add_considered(problem, p, &r0, &js, &scale, &mut std, &mut method)
    } else {
        vec![None; n]
    };
    Analysis {
        std,
        std_consider,
        std_noise_only,
        method,
        correlation: corr,
        not_identifiable: why,
    }
}

impl Calibration {
    /// A report for a person.
    pub fn human(&self) -> String {
        let mut s = format!(
            "calibrated from {} ({} segments of {} s, {} poses, {} evaluations, {:.1} s)\n",
            self.logs.join(", "),
            self.segments,
            crate::io::run_log::show(self.horizon_s),
            self.samples,
            self.evaluations,
            self.wall_time_s
        );
        s += &format!(
            "  replay error (rms over the segments): before {:.2} mm, {:.2} mrad; after {:.2} mm, {:.2} mrad",
            self.before.rms_position_m * 1e3,
            self.before.rms_heading_rad * 1e3,
            self.after.rms_position_m * 1e3,
            self.after.rms_heading_rad * 1e3
        );
        if let Some(f) = self.noise_floor_m {
            s += &format!("; noise floor {:.2} mm", f * 1e3);
        }
        if let Some(e) = self.model_error_m {
            s += &format!("; model error √(after² − floor²) {:.2} mm", e * 1e3);
        }
        s += "\n";
        if let (Some(e), true) = (self.model_error_m, self.model_error_dominates) {
            s += &format!(
                "  MODEL ERROR ABOVE THE NOISE FLOOR: {:.2} mm of the replay error is not noise; \
                 the ± are dominated by model error (the noise-only ± are too small)\n",
                e * 1e3
            );
        }
        if self.search.starts_with("fast") {
            s += &format!("  search: {}\n", self.search);
        }
        s += &format!("  ± : {}; in [ ]: noise only\n", self.std_method);
        for c in &self.considered {
            s += &format!(
                "  considered (not fitted): {} = {} ± {}{}{}\n",
                c.key,
                crate::error::fmt_value(c.value),
                crate::error::fmt_value(c.std),
                if c.unit.is_empty() { "" } else { " " },
                c.unit
            );
        }
        for p in &self.parameters {
            let std = p.std.map_or("—".into(), |v| format!("{v:.3e}"));
            let noise = p.std_noise_only.map_or("—".into(), |v| format!("{v:.3e}"));
            s += &format!(
                "  {:<34} {:>12.6} → {:>12.6} ± {std} [{noise}] {}",
                p.key, p.start, p.fitted, p.unit
            );
            if let (Some(c), Some(all)) = (p.std_consider, p.std) {
                s += &format!(
                    "  ({:.0} % of the variance from the considered keys)",
                    100.0 * (c * c) / (all * all).max(f64::MIN_POSITIVE)
                );
            }
            if let Some(r) = &p.reason {
                s += &format!("  NOT IDENTIFIABLE ({r}); kept at {}", p.start);
            }
            s += "\n";
        }
        if self.parameters.len() > 1 {
            s += "  correlation:\n";
            for (i, row) in self.correlation.iter().enumerate() {
                s += &format!("    {:<34}", self.parameters[i].key);
                for c in row {
                    s += &c.map_or("      —".into(), |v| format!(" {v:>6.3}"));
                }
                s += "\n";
            }
        }
        s
    }
}

/// The speed case of `garcia-twin bench`: a 60 s closed-loop run of `sc` on
/// the twin with its wheel separation +3 %, winding resistance +30 %, 20 ms
/// latency and 1 mm noise, and the four parameters to fit from `sc`'s model
/// (`wheel_radius`, `wheel_separation`, `motor.resistance`, `sensor.latency`).
pub fn bench_case(sc: &crate::sim::scenario::Scenario) -> Result<(Log, ReplaySpec, Vec<Param>)> {
    let mut hidden = sc.clone();
    hidden.duration = 60.0;
    hidden.robot.geometry.wheel_separation *= 1.03;
    hidden.robot.motor.resistance *= 1.3;
    hidden.sensor.latency = 0.02;
    hidden.sensor.noise_xy = 0.001;
    let mut tr = crate::sim::Trace::default();
    crate::sim::run(
        &hidden,
        crate::sim::PlantKind::Twin,
        crate::sim::RunOptions::default(),
        &mut tr,
    )
    .map_err(|e| anyhow::anyhow!("bench log: {e}"))?;
    let log = Log::from_rows(
        std::path::Path::new("<bench: 60 s run>"),
        &crate::io::run_log::run_rows(&hidden, &tr.samples),
    );
    let params =
        parse_keys(&["wheel_radius,wheel_separation,motor.resistance,sensor.latency".to_string()])
            .map_err(anyhow::Error::msg)?;
    Ok((log, ReplaySpec::from_scenario(sc), params))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stop while Nelder–Mead evaluates its first simplex ends the run,
    /// replaying nothing more; an error there instead of a value would be a
    /// panic (argmin unwraps those costs).
    #[test]
    fn a_stop_during_the_first_simplex_ends_the_run_without_a_panic() {
        static STOP: AtomicBool = AtomicBool::new(true);
        let asset =
            std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/garcia.toml"));
        let model =
            ReplaySpec::from_scenario(&crate::studies::replay::default_scenario(asset).unwrap());
        let params = parse_keys(&["wheel_separation".into()]).unwrap();
        let problem = Problem {
            base: &model,
            params: &params,
            consider: &[],
            p0: vec![model.robot.geometry.wheel_separation],
            prepared: Vec::new(),
            segments: Vec::new(),
            heading_weight: 0.1,
            evaluations: AtomicUsize::new(0),
            stop: Some(&STOP),
            j0: 1.0,
            cache: None,
        };
        let run = |cost: Cost| {
            let solver: NelderMead<Vec<f64>, f64> = NelderMead::new(vec![vec![0.0], vec![1.0]]);
            Executor::new(cost, solver)
                .configure(|s| s.max_iters(10))
                .run()
                .map(|_| ())
        };
        // Ends (every vertex FAILED: the simplex has converged, or the first
        // cost after it errs) without a panic, and `calibrate` sees the stop.
        let _ = run(Cost::tolerant(&problem, 2));
        assert_eq!(problem.evaluations.load(Ordering::Relaxed), 0);
        assert!(problem.check_stop().is_err());
        let untolerant =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(Cost::new(&problem))));
        assert!(
            untolerant.is_err(),
            "argmin no longer unwraps: simplify Cost"
        );
    }
}
