//! `garcia-twin run`: one scenario, its summary, its recording.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Args, Parser};

use super::common::SettleArgs;
use super::output::{errln, outln};
use super::{CLI_FILE, DEFAULT_CONNECT_URL, check_writable, flags, load_scenario};
use crate::io::rrd::scenario_meta;
use crate::sim::experiment::{RunReport, execute};
use crate::sim::scenario::{ControlRate, Scenario};
use crate::sim::{self, PlantKind, RunOptions, SimError};

#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Scenario file [default: scenarios/paper_table1.toml].
    pub scenario: Option<PathBuf>,
    /// Plant to close the loop on (`--model` and `dynamic` are older names).
    #[arg(
        long,
        visible_alias = "model",
        value_name = "PLANT",
        value_parser = super::common::plant_parser(),
        default_value = "twin"
    )]
    pub plant: PlantKind,
    /// Controller rate in Hz, or `continuous` (kinematic plant only) [default: the scenario's].
    #[arg(long, value_name = "HZ|continuous")]
    pub control_rate: Option<String>,
    /// Simulated duration [s] [default: the scenario's].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write one CSV row per controller update (per integration step in continuous mode).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write the run as a log (CSV log format: t, measured pose, commands sent), for replay and calibrate.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Write the run as a ROS 2 bag in MCAP (cmd_vel, odom, tf, mocap/pose, ground_truth/pose, joint_states).
    #[arg(long, value_name = "FILE.mcap")]
    pub bag: Option<PathBuf>,
    #[command(flatten)]
    pub settle: SettleArgs,
    /// Seed of the sensor noise [default: the scenario's].
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Recording file [default: out/<scenario>-<dynamic|kinematic>.rrd].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write no recording.
    #[arg(long, conflicts_with = "out")]
    pub no_record: bool,
    /// Stream the recording live to a running Rerun viewer (besides the file, unless --no-record)
    /// [URL default: rerun+http://127.0.0.1:9876/proxy, the viewer's own].
    #[arg(
        long,
        value_name = "URL",
        num_args = 0..=1,
        default_missing_value = DEFAULT_CONNECT_URL
    )]
    pub connect: Option<String>,
    /// Display rate of poses in the recording [Hz] (scalars are recorded at full rate).
    #[arg(long, value_name = "HZ", default_value_t = crate::io::rrd::DEFAULT_POSE_RATE_HZ)]
    pub pose_rate: f64,
    /// Test hook: make the measured pose NaN from this time on [s].
    #[arg(long, hide = true, value_name = "S")]
    pub fault_at: Option<f64>,
}

pub(super) fn default_run_args() -> RunArgs {
    RunArgs::parse_from_defaults()
}

impl RunArgs {
    fn parse_from_defaults() -> Self {
        #[derive(Parser)]
        struct Wrap {
            #[command(flatten)]
            a: RunArgs,
        }
        Wrap::parse_from(["garcia-twin"]).a
    }
}

/// Refuse continuous control on the twin, blaming whoever asked for it: the
/// flag, or the scenario file.
fn check_continuous(a: &RunArgs, sc: &Scenario) -> anyhow::Result<()> {
    if a.plant == PlantKind::Twin && sc.control_rate == ControlRate::Continuous {
        let (file, key) = match a.control_rate {
            Some(_) => (CLI_FILE.to_string(), "--control-rate"),
            None => (sc.source.display().to_string(), "controller.rate_hz"),
        };
        bail!(
            "{file}: `{key}`: continuous control runs only on the kinematic plant; give the twin a rate in Hz (or run with --plant kinematic)"
        );
    }
    Ok(())
}

/// The recording's file (unless `--no-record`) and the recorder to it and
/// to the viewer (`--connect`); `None` when there is neither. Opened before
/// the simulation: an unwritable `--out` fails here, not after the run.
fn open_recorder(
    a: &RunArgs,
    sc: &Scenario,
) -> anyhow::Result<(Option<PathBuf>, Option<crate::io::rrd::Recorder>)> {
    let out_file = (!a.no_record).then(|| {
        a.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("out/{}-{}.rrd", sc.name, a.plant.name())))
    });
    let mut sinks = Vec::new();
    if let Some(f) = &out_file {
        sinks.push(crate::io::rrd::Sink::File(f.clone()));
    }
    if let Some(url) = &a.connect {
        sinks.push(crate::io::rrd::Sink::Connect(url.clone()));
    }
    if sinks.is_empty() {
        return Ok((out_file, None));
    }
    let mut meta = scenario_meta(sc, a.plant);
    meta.pose_rate_hz = a.pose_rate;
    let recorder =
        crate::io::rrd::Recorder::create(&meta, &sinks).with_context(|| match &out_file {
            Some(f) => format!("cannot record to {}", f.display()),
            None => "cannot connect to the viewer".to_string(),
        })?;
    Ok((out_file, Some(recorder)))
}

/// Write the run's `--csv` trace, `--log` and `--bag`, if asked for.
fn write_files(a: &RunArgs, sc: &Scenario, report: &RunReport) -> anyhow::Result<()> {
    if let Some(csv) = &a.csv {
        crate::io::trace_csv::write(csv, &report.trace.samples)?;
    }
    if let Some(log) = &a.log {
        crate::io::run_log::csv::write(
            log,
            &crate::io::run_log::run_rows(sc, &report.trace.samples),
        )?;
    }
    if let Some(bag) = &a.bag {
        crate::io::run_log::bag_write::write_run(bag, sc, &report.trace.samples)?;
    }
    Ok(())
}

pub(super) fn cmd_run(a: &RunArgs) -> anyhow::Result<ExitCode> {
    if let Some(p) = &a.scenario
        && crate::sim::fleet::spec::file_is_fleet(p)
    {
        return super::fleet::cmd_run_fleet(a, p);
    }
    let settle_tol = a.settle.checked()?;
    let sc = load_scenario(a.scenario.as_deref(), a.control_rate.as_deref(), a.duration)?;
    check_continuous(a, &sc)?;
    if let Some(csv) = &a.csv {
        check_writable(csv).with_context(|| format!("`--csv` {}", csv.display()))?;
    }
    if let Some(log) = &a.log {
        check_writable(log).with_context(|| format!("`--log` {}", log.display()))?;
    }
    if let Some(bag) = &a.bag {
        check_writable(bag).with_context(|| format!("`--bag` {}", bag.display()))?;
    }
    flags().positive("--pose-rate", a.pose_rate)?;
    let (out_file, mut recorder) = open_recorder(a, &sc)?;
    // Ctrl-C and SIGTERM stop the run at a step boundary; the recording is then closed.
    let stop = crate::interrupt::install();
    let opts = RunOptions {
        stop: Some(stop),
        fault_at: a.fault_at,
        seed: a.seed,
    };
    let (report, res) = execute(
        &sc,
        a.plant,
        opts,
        settle_tol,
        recorder.as_mut().map(|r| r as &mut dyn sim::Observer),
    );
    if let Some(mut rec) = recorder {
        crate::io::rrd::log_outcome(&mut rec, &report, &res);
        // Closed on every exit path: finished here, or by Drop if finishing fails.
        rec.finish().context("cannot finish the recording")?;
    }
    write_files(a, &sc, &report)?;
    print_summary(&sc, &report, a.json, out_file.as_deref())?;
    match res {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(SimError::Interrupted { t }) => {
            errln!("interrupted at t = {t:.3} s");
            Ok(ExitCode::from(crate::interrupt::EXIT_INTERRUPTED))
        }
        Err(e) => Err(anyhow::Error::new(e).context(format!("scenario {}", sc.source.display()))),
    }
}

fn print_summary(
    sc: &Scenario,
    r: &RunReport,
    json: bool,
    recording: Option<&Path>,
) -> anyhow::Result<()> {
    if json {
        let v = crate::sim::experiment::summary_json(sc, r, recording);
        outln!("{}", serde_json::to_string(&v)?);
    } else if sc.commands.is_some() {
        // Open loop: no path to follow, so none of the controller's metrics.
        outln!("scenario {} ({}), open loop", sc.name, sc.source.display());
        let rows = &r.trace.samples;
        let travelled: f64 = rows
            .windows(2)
            .map(|w| (w[1].pose.x - w[0].pose.x).hypot(w[1].pose.y - w[0].pose.y))
            .sum();
        if let Some(last) = rows.last() {
            let p = last.pose;
            outln!(
                "  {:.3} s, {} rows; final pose ({:.4} m, {:.4} m, {:.4} rad), {:.3} m travelled",
                last.t(),
                rows.len(),
                p.x,
                p.y,
                p.psi,
                travelled
            );
        }
        if let Some(line) = r
            .summary
            .human()
            .lines()
            .find(|l| l.trim_start().starts_with("max lateral slip"))
        {
            outln!("{line}");
        }
    } else {
        outln!("scenario {} ({})", sc.name, sc.source.display());
        outln!("{}", r.summary.human());
    }
    if !json {
        outln!("  real-time factor {:.0}×", r.real_time_factor);
        if let Some(p) = recording {
            outln!(
                "  recording: {} (open with `rerun {}`)",
                p.display(),
                p.display()
            );
        }
    }
    Ok(())
}
