//! `garcia-twin calibrate`: fit asset (and sensor, floor) parameters to logs.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use super::common::{commit_unless_interrupted, unless_interrupted_then};
use super::output::{errln, out, outln};
use super::replay::{LogArgs, iterations, log_stem, number, read_log};
use super::{check_writable, flags};
use crate::studies::calibrate::{self, DEFAULT_HORIZON, Options, asset};
use crate::studies::replay::ReplaySpec;

#[derive(Debug, Clone, Args)]
pub struct CalibrateArgs {
    /// Logs: CSV files or ROS 2 bags (directories or .mcap files), fitted together.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Parameters to fit, comma separated: asset keys (`wheel_separation`,
    /// `motor.resistance`, …) and `sensor.latency`, `physics.friction`.
    #[arg(long, required = true, value_delimiter = ',', value_name = "KEYS")]
    pub fit: Vec<String>,
    /// Keys held at the asset's values but uncertain: by default every
    /// unfitted asset key whose provenance states its standard deviation
    /// (`± σ unit`); `KEY=STD` (in the key's unit, comma separated) sets
    /// or replaces one key's (0: not considered), `none` drops the asset's.
    /// Their uncertainty enters the fitted parameters' ± through the fit's
    /// sensitivity to them.
    #[arg(long, value_delimiter = ',', value_name = "KEY=STD")]
    pub consider: Vec<String>,
    #[command(flatten)]
    pub input: LogArgs,
    /// Calibrated asset [default: out/<first log>-calibrated.toml].
    #[arg(long, value_name = "FILE.toml")]
    pub out: Option<PathBuf>,
    /// Segment length of the multiple shooting [s] (at least 5 pose periods of the logs and 0.1 s).
    #[arg(long, value_name = "S", default_value_t = DEFAULT_HORIZON,
          value_parser = number, allow_negative_numbers = true)]
    pub horizon: f64,
    /// Most Nelder–Mead iterations (0: none; at most 10000).
    #[arg(long, value_name = "N", default_value_t = Options::default().max_iters,
          value_parser = |s: &str| iterations(s, calibrate::MAX_NELDER_MEAD_ITERS),
          allow_negative_numbers = true)]
    pub max_iters: u64,
    /// Most Gauss–Newton iterations after Nelder–Mead (0: none; at most 1000).
    #[arg(long, value_name = "N", default_value_t = Options::default().gauss_newton_iters,
          value_parser = |s: &str| iterations(s, calibrate::MAX_GAUSS_NEWTON_ITERS),
          allow_negative_numbers = true)]
    pub gauss_newton_iters: u64,
    /// Search the optimum the fast way: the exhaustive search on a subset
    /// of at most 48 segments, then Gauss–Newton on all of them, identical
    /// replays cached, the considered keys' columns on at most 240 segments
    /// (see docs/calibration.md: within half a standard deviation of the
    /// default exhaustive search, in a fraction of its time on an hour of logs).
    #[arg(long)]
    pub fast: bool,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also write the JSON report to this file.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
}

/// The keys to fit and the fit's options, from the flags (`stop` the stop flag).
fn fit_options(
    a: &CalibrateArgs,
    stop: &'static std::sync::atomic::AtomicBool,
) -> anyhow::Result<(Vec<calibrate::Param>, Options)> {
    let params = calibrate::parse_keys(&a.fit)
        .map_err(|r| crate::error::ConfigError::new(super::CLI_FILE, "--fit", r))?;
    let consider = calibrate::parse_consider(&a.consider, &params)
        .map_err(|r| crate::error::ConfigError::new(super::CLI_FILE, "--consider", r))?;
    flags().positive("--horizon", a.horizon)?;
    if a.max_iters == 0 && a.gauss_newton_iters == 0 {
        anyhow::bail!(
            "{}: `--max-iters`, `--gauss-newton-iters`: at least one optimiser must run",
            super::CLI_FILE
        );
    }
    let opts = Options {
        horizon: a.horizon,
        max_iters: a.max_iters,
        gauss_newton_iters: a.gauss_newton_iters,
        stop: Some(stop),
        consider: consider.keys,
        consider_asset: !consider.none,
        exhaustive: !a.fast,
    };
    Ok((params, opts))
}

/// A setting refused by the calibration (`calibrate::SettingError`), worded
/// with its flag (`--horizon: …`); any other error as it is.
fn setting_flag(e: anyhow::Error) -> anyhow::Error {
    let Some(s) = e.downcast_ref::<calibrate::SettingError>() else {
        return e;
    };
    let flag = match s.setting() {
        calibrate::Setting::Horizon => "--horizon",
        calibrate::Setting::MaxIters => "--max-iters",
        calibrate::Setting::GaussNewtonIters => "--gauss-newton-iters",
        calibrate::Setting::Consider => "--consider",
    };
    anyhow::anyhow!("{flag}: {s}")
}

pub(super) fn cmd_calibrate(a: &CalibrateArgs) -> anyhow::Result<ExitCode> {
    // Ctrl-C, SIGTERM and SIGHUP stop the fit at its next cost evaluation;
    // nothing is written then (the outputs land together, or not at all).
    // Installed first, so that a stop during start-up is one too.
    let stop = crate::interrupt::install();
    let (params, opts) = fit_options(a, stop)?;
    let sc = a.input.scenario()?;
    let logs = a
        .input
        .with_commands(&a.logs)?
        .into_iter()
        .map(|(p, c)| read_log(p, c, &sc.log))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let stem = log_stem(&a.logs[0]);
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/{stem}-calibrated.toml")));
    for p in std::iter::once(&out).chain(&a.report) {
        check_writable(p).with_context(|| format!("{}", p.display()))?;
    }
    let model = ReplaySpec::from_scenario(&sc);
    errln!(
        "fitting {} to {} log(s); Ctrl-C stops without writing",
        params.iter().map(|p| p.key).collect::<Vec<_>>().join(", "),
        logs.len()
    );
    const NOT_WRITTEN: &str = "no calibrated asset written";
    let (cal, fitted) = match unless_interrupted_then(
        calibrate::calibrate(&logs, &model, &params, opts).map_err(setting_flag),
        NOT_WRITTEN,
    )? {
        Ok(r) => r,
        Err(code) => return Ok(code),
    };
    let overridden =
        sc.log.command_wheel_radius.is_some() || sc.log.command_wheel_separation.is_some();
    let robot = asset::with_conversion(&fitted.robot, model.conv, overridden);
    let (staged, v) = asset::stage_outputs(&out, a.report.as_deref(), &robot, &cal)?;
    if let Err(code) = commit_unless_interrupted(staged, NOT_WRITTEN)? {
        return Ok(code);
    }
    if a.json {
        outln!("{}", serde_json::to_string(&v)?);
    } else {
        print_human(&cal, &out, &logs, &model, robot.firmware.is_some());
        match (v["posterior"].as_str(), v["posterior_skipped"].as_str()) {
            (Some(p), _) => outln!("  posterior (means and covariance): {p}"),
            (None, Some(why)) => outln!("  no posterior written: {why}"),
            _ => {}
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The report for a person, where the asset went, the scenario settings of
/// the fitted scenario keys, and how to replay (v, ω) logs with it (with
/// no flag if the written asset has a `[firmware]`).
fn print_human(
    cal: &calibrate::Calibration,
    out: &std::path::Path,
    logs: &[crate::io::run_log::Log],
    model: &ReplaySpec,
    firmware: bool,
) {
    out!("{}", cal.human());
    outln!("  calibrated asset: {}", out.display());
    for p in cal.parameters.iter().filter(|p| p.identifiable) {
        if let Some(line) = p.scenario_setting() {
            outln!("  {line}");
        }
    }
    if !logs.iter().any(|l| l.wheels.is_none()) {
        return;
    }
    let (r, b) = (model.conv.wheel_radius, model.conv.wheel_separation);
    if firmware {
        outln!(
            "  the logs' (v, ω) commands were turned into wheel set-points with r = {r} m, B = {b} m; \
             the calibrated asset's [firmware] keeps them: `replay --asset {}` needs no other flag",
            out.display()
        );
    } else {
        outln!(
            "  the logs' (v, ω) commands were turned into wheel set-points with r = {r} m, B = {b} m; \
             replay them with `--command-wheel-radius {r} --command-wheel-separation {b}` \
             (or give the asset a [firmware] table with them)"
        );
    }
}
