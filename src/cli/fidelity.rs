//! `garcia-twin fidelity`: how well the twin predicts a real robot (a dataset's
//! robots, replayed, calibrated and predicted).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

use super::common::{
    commit_unless_interrupted, progress_bar, stage_readme, unless_interrupted, worker_pool,
};
use super::output::{errln, out, outln};
use super::replay::{horizon_flag, iterations, number};
use super::{CLI_FILE, check_writable, flags};
use crate::error::ConfigError;
use crate::io::markdown::replace_between;
use crate::studies::calibrate::{self, DEFAULT_HORIZON};
use crate::studies::fidelity::{self, DEFAULT_FIT_KEYS, DEFAULT_FIT_SECONDS, Options, report};
use crate::studies::replay::{self, DEFAULT_HORIZONS};

#[derive(Debug, Clone, Args)]
pub struct FidelityArgs {
    #[command(subcommand)]
    pub format: FidelityFormat,
}

/// The datasets `fidelity` reads.
#[derive(Debug, Clone, Subcommand)]
pub enum FidelityFormat {
    /// UTIAS MRCLAM (Leung et al., IJRR 2011): every robot's second half
    /// predicted, nominal, calibrated on its first half, and leave-one-robot-out.
    Mrclam(FidelityMrclamArgs),
}

#[derive(Debug, Clone, Args)]
pub struct FidelityMrclamArgs {
    /// The dataset's folder (MRCLAM_DatasetK), holding RobotN_Groundtruth.dat and RobotN_Odometry.dat.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Robot asset [default: assets/create.toml].
    #[arg(long, value_name = "FILE")]
    pub asset: Option<PathBuf>,
    /// The robots, comma separated (at least two).
    #[arg(long, value_name = "N,N,…", value_delimiter = ',', default_values_t = vec![1u32, 2, 3, 4, 5])]
    pub robots: Vec<u32>,
    /// Horizons of the held-out windows [s], comma separated [default: 1,5,10].
    #[arg(long, value_name = "S,S,…", value_delimiter = ',', default_values_t = DEFAULT_HORIZONS.to_vec(),
          hide_default_value = true, value_parser = number, allow_negative_numbers = true)]
    pub horizons: Vec<f64>,
    /// Seconds of fit data from the start of each robot's first half (all of it if shorter).
    #[arg(long, value_name = "S", default_value_t = DEFAULT_FIT_SECONDS,
          value_parser = number, allow_negative_numbers = true)]
    pub fit_seconds: f64,
    /// Keys calibrated, comma separated [default: wheel_radius_left,wheel_radius_right,wheel_separation].
    #[arg(long, value_name = "KEYS", value_delimiter = ',')]
    pub fit: Vec<String>,
    /// Segment length of the calibration (and of dead reckoning's fit) [s].
    #[arg(long, value_name = "S", default_value_t = DEFAULT_HORIZON,
          value_parser = number, allow_negative_numbers = true)]
    pub horizon: f64,
    /// Most Nelder–Mead iterations of each calibration (at most 10000).
    #[arg(long, value_name = "N", default_value_t = calibrate::Options::default().max_iters,
          value_parser = |s: &str| iterations(s, calibrate::MAX_NELDER_MEAD_ITERS))]
    pub max_iters: u64,
    /// Most Gauss–Newton iterations of each calibration (at most 1000).
    #[arg(long, value_name = "N", default_value_t = calibrate::Options::default().gauss_newton_iters,
          value_parser = |s: &str| iterations(s, calibrate::MAX_GAUSS_NEWTON_ITERS))]
    pub gauss_newton_iters: u64,
    /// The robot whose held-out half is recorded (twin, kinematic plant and Vicon) [default: the last of --robots].
    #[arg(long, value_name = "N")]
    pub overlay_robot: Option<u32>,
    /// Write report.json, report.md, the figure and the overlay .rrd into DIR.
    #[arg(long, value_name = "DIR", default_value = "out/fidelity")]
    pub out: PathBuf,
    /// Also write the figure of error against horizon here [default: DIR/error_vs_horizon.svg].
    #[arg(long, value_name = "FILE.svg")]
    pub figure: Option<PathBuf>,
    /// Rewrite the study's table between its markers in this Markdown file (docs/validation.md).
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

pub(super) fn cmd_fidelity(a: &FidelityArgs) -> anyhow::Result<ExitCode> {
    match &a.format {
        FidelityFormat::Mrclam(m) => cmd_mrclam(m),
    }
}

/// The study's options from the flags (`stop` the stop flag).
fn options(
    a: &FidelityMrclamArgs,
    stop: &'static std::sync::atomic::AtomicBool,
) -> anyhow::Result<Options> {
    let f = flags();
    f.positive("--fit-seconds", a.fit_seconds)?;
    f.positive("--horizon", a.horizon)?;
    let keys: Vec<String> = match a.fit.is_empty() {
        true => DEFAULT_FIT_KEYS.iter().map(|k| k.to_string()).collect(),
        false => a.fit.clone(),
    };
    let fit = calibrate::parse_keys(&keys).map_err(|r| ConfigError::new(CLI_FILE, "--fit", r))?;
    if let Some(r) = a.robots.iter().find(|r| !(1..=5).contains(*r)) {
        return Err(f
            .err(
                "--robots",
                format!("{r} is not a robot of MRCLAM: a whole number from 1 to 5"),
            )
            .into());
    }
    let calibration = calibrate::Options {
        horizon: a.horizon,
        max_iters: a.max_iters,
        gauss_newton_iters: a.gauss_newton_iters,
        stop: Some(stop),
        consider: Vec::new(),
        // The study scores the fitted values only, never their ±: the
        // asset's σ would cost one replay of every fit per considered key.
        consider_asset: false,
        exhaustive: true,
    };
    Ok(Options {
        robots: a.robots.clone(),
        horizons: a.horizons.clone(),
        fit_seconds: a.fit_seconds,
        fit,
        calibration,
        overlay_robot: a.overlay_robot.or(a.robots.last().copied()),
    })
}

/// The study's outputs under their temporary names.
fn stage(
    a: &FidelityMrclamArgs,
    sc: &crate::sim::scenario::Scenario,
    o: &fidelity::Outcome,
) -> anyhow::Result<Vec<crate::io::atomic_file::Staged>> {
    use crate::io::atomic_file::stage;
    let s = &o.study;
    let md = format!(
        "{}\n{}\n{}\n{}",
        report::human(s),
        report::markdown(s),
        report::fits_markdown(s),
        report::analysis_markdown(s)
    );
    let svg = fidelity::plot::svg(s, "MRCLAM: RMS position error of the held-out halves")?;
    let figure = a
        .figure
        .clone()
        .unwrap_or_else(|| a.out.join("error_vs_horizon.svg"));
    let mut staged = vec![
        stage(&a.out.join("report.json"), serde_json::to_string_pretty(s)?)?,
        stage(&a.out.join("report.md"), md)?,
        stage(&figure, svg)?,
    ];
    if let Some((robot, track)) = &o.overlay {
        let mut meta = crate::io::rrd::scenario_meta(sc, crate::sim::PlantKind::Twin);
        meta.scenario_name = format!("mrclam-robot{robot}");
        meta.path_points.clear();
        let p = a.out.join(format!("robot{robot}-overlay.rrd"));
        staged.push(replay::recording::stage(&p, &meta, track)?);
    }
    if let Some(md) = &a.readme {
        let table = report::markdown(s);
        staged.push(stage_readme(md, |text| {
            replace_between(text, report::TABLE_BEGIN, report::TABLE_END, &table)
        })?);
    }
    Ok(staged)
}

fn cmd_mrclam(a: &FidelityMrclamArgs) -> anyhow::Result<ExitCode> {
    let stop = crate::interrupt::install();
    let o = options(a, stop)?;
    let asset = a.asset.clone().unwrap_or_else(|| {
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/create.toml"))
    });
    let sc = replay::default_scenario(&asset)?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| anyhow::anyhow!("--out {}: {e}", a.out.display()))?;
    check_writable(&a.out.join("report.json"))?;
    let spec = replay::ReplaySpec::from_scenario(&sc);
    let pool = worker_pool(a.threads)?;
    let bar = progress_bar(
        (o.robots.len() * fidelity::STEPS_PER_ROBOT) as u64,
        "{bar:30} {pos}/{len} {elapsed} {msg}",
    );
    let t = std::time::Instant::now();
    let run = pool.install(|| {
        fidelity::fidelity_mrclam(&a.dir, &spec, &o, &mut |p| {
            bar.set_position(p.done as u64);
            bar.set_message(p.what.clone());
            if bar.is_hidden() {
                errln!(
                    "[{}/{} {:.0} s] {}",
                    p.done + 1,
                    p.total,
                    t.elapsed().as_secs_f64(),
                    p.what
                );
            }
        })
    });
    bar.finish_and_clear();
    let outcome = match unless_interrupted(run.map_err(horizon_flag("--horizons")))? {
        Ok(o) => o,
        Err(code) => return Ok(code),
    };
    if let Err(code) = commit_unless_interrupted(stage(a, &sc, &outcome)?, "no report written")? {
        return Ok(code);
    }
    out!("{}", report::human(&outcome.study));
    outln!("{}", report::markdown(&outcome.study));
    outln!(
        "report written to {} in {:.0} s",
        a.out.display(),
        outcome.study.wall_time_s
    );
    Ok(ExitCode::SUCCESS)
}
