//! Fidelity: how well the twin predicts a real robot.
//!
//! On a dataset of several robots under motion capture (UTIAS MRCLAM: five
//! iRobot Creates under Vicon), each robot's log is cut in two halves at its
//! middle. Every prediction is scored on the second half (the held-out half),
//! in windows of each horizon re-anchored at the log as `replay` does
//! ([`crate::studies::replay::predict_restart`]): the RMS position and
//! heading error at the window's end. The predictors:
//! - the twin and the kinematic plant with the nominal asset;
//! - both plants with the asset calibrated ([`crate::studies::calibrate`]) on the
//!   first [`Options::fit_seconds`] of the robot's own first half;
//! - both plants calibrated leave-one-robot-out: on the first halves of the
//!   other robots, never on the held-out one;
//! - dead reckoning from the commands with a speed and a turn-rate scale fitted
//!   on the same data ([`dead_reckoning`]): the baseline to beat;
//! - the Vicon noise floor of the held-out half ([`calibrate::noise_floor`]).
//!
//! The error at the end of each window is also split into its component
//! along the measured heading (a speed error) and across it (a heading error
//! turned into position), and binned by the window's mean commanded turn
//! rate: what the remaining error is made of.
//!
//! Everything is computed in a fixed order from the data (windows in
//! parallel, collected in order), so the study does not depend on the thread count.

pub mod dead_reckoning;
pub mod plot;
pub mod report;

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use crate::io::run_log::Log;
use crate::io::run_log::mrclam::{self, Window};
use crate::model::geometry::wrap_angle;
use crate::studies::calibrate::{self, Param};
use crate::studies::replay::{
    self, CompiledReplay, PlantKind, Prepared, ReplaySpec, Track, pose_error, predict_restart,
};
pub use dead_reckoning::Scales;

/// Default length of the fit data taken from each robot's first half \[s\].
/// The study's ten fits (five on one robot's 60 s, five on four robots'
/// 240 s: 1500 s of log) took 1567 s of its 1868 s on MRCLAM dataset 6, on
/// 2 cores shared at a load average of about 12; calibrate's 0.2 s per second
/// of log on an idle machine makes them about 5 minutes.
pub const DEFAULT_FIT_SECONDS: f64 = 60.0;
/// Default calibrated keys: the wheels' radii and their separation.
pub const DEFAULT_FIT_KEYS: [&str; 3] = [
    "wheel_radius_left",
    "wheel_radius_right",
    "wheel_separation",
];
/// Upper edges of the turn-rate bins [rad/s] (the last bin is open).
pub const TURN_RATE_BINS: [f64; 2] = [0.1, 0.25];
/// The calibrated twin's target at the verdict's horizon: at most this times the nominal twin's error.
pub const TARGET_RATIO: f64 = 0.8;
/// The horizon of the verdict \[s\] (the nearest one studied).
pub const VERDICT_HORIZON: f64 = 5.0;

/// Knobs of the study.
#[derive(Debug, Clone)]
pub struct Options {
    /// The robots of the dataset, by number.
    pub robots: Vec<u32>,
    /// Horizons of the windows \[s\].
    pub horizons: Vec<f64>,
    /// Seconds of fit data from the start of each robot's first half (all of it if shorter).
    pub fit_seconds: f64,
    /// Keys calibrated.
    pub fit: Vec<Param>,
    /// The calibration's own options (segment length, iterations, stop flag).
    pub calibration: calibrate::Options,
    /// The robot whose held-out half is returned as an overlay track.
    pub overlay_robot: Option<u32>,
}

impl Default for Options {
    fn default() -> Self {
        let keys: Vec<String> = DEFAULT_FIT_KEYS.iter().map(|k| k.to_string()).collect();
        Self {
            robots: vec![1, 2, 3, 4, 5],
            horizons: replay::DEFAULT_HORIZONS.to_vec(),
            fit_seconds: DEFAULT_FIT_SECONDS,
            fit: calibrate::parse_keys(&keys).expect("the default keys are registry keys"),
            calibration: calibrate::Options::default(),
            overlay_robot: Some(5),
        }
    }
}

/// What a prediction is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Predictor {
    Twin,
    Kinematic,
    DeadReckoning,
}

/// What a predictor was fitted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Training {
    /// The asset as it is (dead reckoning: scales 1).
    Nominal,
    /// The first part of the robot's own first half.
    OwnFirstHalf,
    /// The first halves of the other robots (leave one robot out).
    OtherRobots,
}

/// The turn-rate dependence of a score: windows whose mean |commanded ω| is below `below`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TurnBin {
    /// Upper edge [rad/s] (`None`: open).
    pub below_rad_s: Option<f64>,
    pub windows: usize,
    pub rms_position_m: Option<f64>,
}

/// The errors at the end of one horizon's windows.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Score {
    pub horizon_s: f64,
    pub windows: usize,
    pub rms_position_m: Option<f64>,
    pub rms_heading_rad: Option<f64>,
    /// The position error along the measured heading (speed) and across it (heading).
    pub rms_along_m: Option<f64>,
    pub rms_across_m: Option<f64>,
    pub by_turn_rate: Vec<TurnBin>,
}

/// One predictor's scores at every horizon.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Row {
    pub predictor: Predictor,
    pub training: Training,
    pub scores: Vec<Score>,
}

/// A fit: the asset's keys and dead reckoning's scales.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fit {
    pub training: Training,
    /// The robots whose data it saw.
    pub robots: Vec<u32>,
    /// Seconds of log it saw.
    pub seconds: f64,
    pub parameters: Vec<calibrate::Fitted>,
    /// Calibration segments' RMS position error before and after \[m\].
    pub before_rms_position_m: f64,
    pub after_rms_position_m: f64,
    pub dead_reckoning: Scales,
    pub wall_time_s: f64,
}

/// One robot's results.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobotResult {
    pub robot: u32,
    /// The held-out half [s from the robot's first ground-truth stamp].
    pub test_from_s: f64,
    pub test_to_s: f64,
    /// Vicon's position noise on the held-out half \[m\].
    pub noise_floor_m: Option<f64>,
    pub rows: Vec<Row>,
    pub fits: Vec<Fit>,
}

/// The study (the JSON report).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Study {
    pub dataset: String,
    pub horizons_s: Vec<f64>,
    pub fit_seconds: f64,
    pub fit_keys: Vec<String>,
    pub calibration_horizon_s: f64,
    pub robots: Vec<RobotResult>,
    /// Every robot's windows pooled: √(mean square) over all of them.
    pub pooled: Vec<Row>,
    /// RMS of the robots' noise floors \[m\].
    pub pooled_noise_floor_m: Option<f64>,
    pub verdict: Option<report::Verdict>,
    pub wall_time_s: f64,
}

/// One robot's log and its halves.
struct RobotData {
    robot: u32,
    log: Log,
    /// The fit data: the first `fit_seconds` of the first half.
    train: Log,
    /// The held-out second half.
    test: Log,
}

/// A step of the study, for a progress bar: `done` of `total`, and what runs now.
#[derive(Debug, Clone)]
pub struct Progress {
    pub done: usize,
    pub total: usize,
    pub what: String,
}

/// Check the options that need no data: robots, fit seconds, horizons, keys.
fn check_options(o: &Options) -> Result<()> {
    if o.robots.len() < 2 {
        bail!(
            "the study needs at least two robots (leave-one-robot-out), got {}",
            o.robots.len()
        );
    }
    let mut seen = o.robots.clone();
    seen.sort_unstable();
    seen.dedup();
    if seen.len() != o.robots.len() {
        bail!("robots: each robot once, got {:?}", o.robots);
    }
    let f = o.fit_seconds;
    if !(f.is_finite() && f > 0.0 && f <= replay::MAX_HORIZON_S) {
        bail!(
            "fit seconds: a positive number of seconds up to {} is needed, got {}",
            replay::MAX_HORIZON_S,
            crate::io::run_log::show(f)
        );
    }
    if f < o.calibration.horizon {
        bail!(
            "fit seconds: {} s is shorter than one {} s calibration segment",
            crate::io::run_log::show(f),
            crate::io::run_log::show(o.calibration.horizon)
        );
    }
    if o.horizons.is_empty() || o.horizons.len() > replay::MAX_HORIZONS {
        bail!(
            "horizons: from 1 to {} are needed, got {}",
            replay::MAX_HORIZONS,
            o.horizons.len()
        );
    }
    if o.fit.is_empty() {
        bail!("fit keys: at least one key to calibrate is needed");
    }
    if let Some(r) = o.overlay_robot
        && !o.robots.contains(&r)
    {
        bail!(
            "overlay robot {r} is not one of the robots studied {:?}",
            o.robots
        );
    }
    Ok(())
}

/// Read robot `robot` of `dir` and cut it into its fit data and held-out half.
fn load_robot(dir: &Path, robot: u32, o: &Options) -> Result<RobotData> {
    let log = mrclam::import(dir, robot, Window::default())?.log;
    let (t0, t1) = (log.start(), log.end());
    let mid = 0.5 * (t0 + t1);
    let train = log.window(t0, (t0 + o.fit_seconds).min(mid));
    let test = log.window(mid, t1);
    for &h in &o.horizons {
        replay::check_horizon(h, &[&test]).map_err(|e| anyhow::anyhow!("horizons: {e}"))?;
        if h > test.duration() {
            bail!(
                "horizons: {} s is longer than robot {robot}'s held-out half (t = {} s to {} s, \
                 {} s): no window of it fits",
                crate::io::run_log::show(h),
                crate::io::run_log::show_fixed(mid, 1),
                crate::io::run_log::show_fixed(t1, 1),
                crate::io::run_log::show_fixed(test.duration(), 1)
            );
        }
    }
    if train.poses.len() < 2 {
        bail!("robot {robot}: its first half has no pose to fit on");
    }
    Ok(RobotData {
        robot,
        log,
        train,
        test,
    })
}

/// The error of one window: position, heading, along and across the measured
/// heading, and the window's mean |commanded ω|.
struct WindowError {
    position: f64,
    heading: f64,
    along: f64,
    across: f64,
    turn_rate: f64,
}

/// A predictor ready to predict.
#[derive(Clone, Copy)]
enum Model<'a> {
    Plant(&'a CompiledReplay, PlantKind),
    DeadReckoning(Scales),
}

/// Mean |ω| of the commands in force over [t0, t1].
fn mean_turn_rate(p: &Prepared<'_>, t0: f64, t1: f64) -> f64 {
    let c = &p.commands;
    let lo = c.partition_point(|s| s.t <= t0).saturating_sub(1);
    let hi = c.partition_point(|s| s.t < t1).max(lo + 1).min(c.len());
    let n = hi.saturating_sub(lo).max(1);
    c[lo..hi].iter().map(|s| s.value.omega.abs()).sum::<f64>() / n as f64
}

/// The errors at the end of each `horizon` window of the held-out `test`
/// half, predicted on the whole log `full` (so a restart's burn-in may reach
/// back before the half).
fn window_errors(
    m: Model<'_>,
    full: &Prepared<'_>,
    test: &Prepared<'_>,
    horizon: f64,
) -> Result<Vec<WindowError>> {
    replay::windows(test, horizon)
        .par_iter()
        .map(|&(t0, i)| {
            let t1 = test.times[i];
            let measured = test.log.poses[i].value;
            let p = match m {
                Model::Plant(c, kind) => predict_restart(c, full, kind, t0, &[t1])?[0],
                Model::DeadReckoning(s) => dead_reckoning::predict(full, t0, &[t1], s)[0],
            };
            let (position, _) = pose_error(measured, p);
            let (dx, dy) = (measured.x - p.x, measured.y - p.y);
            let (s, c) = measured.psi.sin_cos();
            Ok(WindowError {
                position,
                heading: wrap_angle(measured.psi - p.psi),
                along: dx * c + dy * s,
                across: -dx * s + dy * c,
                turn_rate: mean_turn_rate(full, t0, t1),
            })
        })
        .collect()
}

/// √(mean square) of `v`, or `None` if empty.
fn rms_of(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (n > 0).then(|| (s / n as f64).sqrt())
}

fn score(horizon: f64, e: &[WindowError]) -> Score {
    let mut edges: Vec<Option<f64>> = TURN_RATE_BINS.iter().map(|&b| Some(b)).collect();
    edges.push(None);
    let mut lower = 0.0;
    let by_turn_rate = edges
        .into_iter()
        .map(|below| {
            let inside =
                |w: &&WindowError| w.turn_rate >= lower && below.is_none_or(|b| w.turn_rate < b);
            let bin: Vec<&WindowError> = e.iter().filter(inside).collect();
            lower = below.unwrap_or(f64::INFINITY);
            TurnBin {
                below_rad_s: below,
                windows: bin.len(),
                rms_position_m: rms_of(bin.iter().map(|w| w.position)),
            }
        })
        .collect();
    Score {
        horizon_s: horizon,
        windows: e.len(),
        rms_position_m: rms_of(e.iter().map(|w| w.position)),
        rms_heading_rad: rms_of(e.iter().map(|w| w.heading)),
        rms_along_m: rms_of(e.iter().map(|w| w.along)),
        rms_across_m: rms_of(e.iter().map(|w| w.across)),
        by_turn_rate,
    }
}

/// A predictor's row on one robot's held-out half.
fn row(
    m: Model<'_>,
    predictor: Predictor,
    training: Training,
    full: &Prepared<'_>,
    test: &Prepared<'_>,
    horizons: &[f64],
) -> Result<Row> {
    let scores = horizons
        .iter()
        .map(|&h| Ok(score(h, &window_errors(m, full, test, h)?)))
        .collect::<Result<_>>()?;
    Ok(Row {
        predictor,
        training,
        scores,
    })
}

/// The rows of one model (a spec and dead reckoning's scales) on one robot.
fn rows_of(
    spec: &ReplaySpec,
    scales: Scales,
    training: Training,
    d: &RobotData,
    horizons: &[f64],
) -> Result<(Vec<Row>, CompiledReplay)> {
    let compiled = spec.compile()?;
    let full = Prepared::new(&d.log, spec.conv);
    let test = Prepared::new(&d.test, spec.conv);
    let mut out = Vec::new();
    for (m, p) in [
        (Model::Plant(&compiled, PlantKind::Twin), Predictor::Twin),
        (
            Model::Plant(&compiled, PlantKind::Kinematic),
            Predictor::Kinematic,
        ),
        (Model::DeadReckoning(scales), Predictor::DeadReckoning),
    ] {
        out.push(row(m, p, training, &full, &test, horizons)?);
    }
    Ok((out, compiled))
}

/// Calibrate `spec` and fit dead reckoning's scales on `data`'s fit halves.
fn fit(
    spec: &ReplaySpec,
    data: &[&RobotData],
    training: Training,
    o: &Options,
) -> Result<(Fit, ReplaySpec)> {
    let t = Instant::now();
    let logs: Vec<Log> = data.iter().map(|d| d.train.clone()).collect();
    let (cal, fitted) = calibrate::calibrate(&logs, spec, &o.fit, o.calibration.clone())?;
    let prepared: Vec<Prepared<'_>> = logs.iter().map(|l| Prepared::new(l, spec.conv)).collect();
    let scales = dead_reckoning::fit_scales(
        &prepared,
        o.calibration.horizon,
        0.5 * spec.conv.wheel_separation,
    )?;
    let f = Fit {
        training,
        robots: data.iter().map(|d| d.robot).collect(),
        seconds: logs.iter().map(Log::duration).sum(),
        parameters: cal.parameters,
        before_rms_position_m: cal.before.rms_position_m,
        after_rms_position_m: cal.after.rms_position_m,
        dead_reckoning: scales,
        wall_time_s: t.elapsed().as_secs_f64(),
    };
    Ok((f, fitted))
}

/// The held-out half's track on both plants of `compiled`, from its first pose.
fn overlay_track(compiled: &CompiledReplay, spec: &ReplaySpec, d: &RobotData) -> Result<Track> {
    replay::track(compiled, &Prepared::new(&d.test, spec.conv))
}

/// The study's outcome: the report and the overlay of one robot.
pub struct Outcome {
    pub study: Study,
    /// The overlay robot's held-out half on the leave-one-out calibrated plants.
    pub overlay: Option<(u32, Track)>,
}

/// One robot's part of the study: nominal, own-half and leave-one-out fits, scored.
fn study_robot(
    spec: &ReplaySpec,
    data: &[RobotData],
    k: usize,
    o: &Options,
    step: &mut dyn FnMut(String),
) -> Result<(RobotResult, Option<Track>)> {
    let d = &data[k];
    let name = format!("robot {}", d.robot);
    step(format!("{name}: nominal replay of the held-out half"));
    let (mut rows, _) = rows_of(spec, Scales::UNIT, Training::Nominal, d, &o.horizons)?;
    step(format!("{name}: calibrating on its first half"));
    let (own, own_spec) =
        fit(spec, &[d], Training::OwnFirstHalf, o).with_context(|| format!("{name}, own half"))?;
    step(format!("{name}: predicting with its own calibration"));
    rows.extend(
        rows_of(
            &own_spec,
            own.dead_reckoning,
            Training::OwnFirstHalf,
            d,
            &o.horizons,
        )?
        .0,
    );
    let others: Vec<&RobotData> = data.iter().filter(|x| x.robot != d.robot).collect();
    step(format!(
        "{name}: calibrating on robots {}",
        others
            .iter()
            .map(|x| x.robot.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    let (loo, loo_spec) = fit(spec, &others, Training::OtherRobots, o)
        .with_context(|| format!("{name}, leave one out"))?;
    step(format!(
        "{name}: predicting with the other robots' calibration"
    ));
    let (loo_rows, compiled) = rows_of(
        &loo_spec,
        loo.dead_reckoning,
        Training::OtherRobots,
        d,
        &o.horizons,
    )?;
    rows.extend(loo_rows);
    let track = match o.overlay_robot == Some(d.robot) {
        true => Some(overlay_track(&compiled, &loo_spec, d)?),
        false => None,
    };
    let r = RobotResult {
        robot: d.robot,
        test_from_s: d.test.start(),
        test_to_s: d.test.end(),
        noise_floor_m: calibrate::noise_floor(&d.test),
        rows,
        fits: vec![own, loo],
    };
    Ok((r, track))
}

/// Steps of the progress: five per robot.
pub const STEPS_PER_ROBOT: usize = 5;

/// Run the study on the MRCLAM dataset folder `dir` with the nominal model
/// `spec`; `progress` hears of every step before it runs.
pub fn fidelity_mrclam(
    dir: &Path,
    spec: &ReplaySpec,
    o: &Options,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome> {
    let t = Instant::now();
    check_options(o)?;
    let data = o
        .robots
        .iter()
        .map(|&r| load_robot(dir, r, o))
        .collect::<Result<Vec<_>>>()?;
    let total = STEPS_PER_ROBOT * data.len();
    let mut done = 0;
    let mut step = |what: String| {
        progress(Progress { done, total, what });
        done += 1;
    };
    let (mut robots, mut overlay) = (Vec::new(), None);
    for k in 0..data.len() {
        let (r, track) = study_robot(spec, &data, k, o, &mut step)?;
        if let Some(tr) = track {
            overlay = Some((r.robot, tr));
        }
        robots.push(r);
    }
    let study = report::assemble(dir, o, robots, t.elapsed().as_secs_f64());
    Ok(Outcome { study, overlay })
}
