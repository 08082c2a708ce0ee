//! The `garcia-twin` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand};

use crate::error::{Checker, ConfigError};
use crate::metrics::{self, DEFAULT_SETTLE_TOL, Summary};
use crate::scenario::{ControlRate, Scenario, default_scenario_path};
use crate::schedule::Ticker;
use crate::sim::{self, Model, RunOptions, SimError, Trace};

#[derive(Debug, Parser)]
#[command(
    name = "garcia-twin",
    version,
    about = "Digital twin of the Acroname Garcia and its maneuvering path-following controller",
    long_about = "Digital twin of the Acroname Garcia (2,0) robot and of the maneuvering \
controller of Reyes-Báez et al. With no arguments, runs the paper's experiment \
(scenarios/paper_table1.toml) on the default model, exactly like `garcia-twin run`."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one scenario and print its summary.
    Run(RunArgs),
    /// Run scenarios on both plants, compare them and check their expectations.
    Validate(ValidateArgs),
    /// Time the simulator and print figures (release builds only give meaningful numbers).
    Bench(BenchArgs),
}

#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Scenario file [default: scenarios/paper_table1.toml].
    pub scenario: Option<PathBuf>,
    /// Plant to close the loop on.
    #[arg(long, value_enum, default_value_t = Model::Dynamic)]
    pub model: Model,
    /// Controller rate in Hz, or `continuous` (kinematic model only) [default: the scenario's].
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
    /// Settling tolerance on |Y_r(θ) − P| [m].
    #[arg(long, value_name = "M", default_value_t = DEFAULT_SETTLE_TOL, allow_negative_numbers = true)]
    pub settle_tol: f64,
    /// Seed of the sensor noise [default: the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Recording file [default: out/<scenario>-<model>.rrd].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write no recording.
    #[arg(long, conflicts_with = "out")]
    pub no_record: bool,
    /// Stream the recording live to a running Rerun viewer (besides the file, unless --no-record).
    #[arg(
        long,
        value_name = "URL",
        num_args = 0..=1,
        default_missing_value = DEFAULT_CONNECT_URL
    )]
    pub connect: Option<String>,
    /// Display rate of poses in the recording [Hz] (scalars are recorded at full rate).
    #[arg(long, value_name = "HZ", default_value_t = crate::record::DEFAULT_POSE_RATE_HZ)]
    pub pose_rate: f64,
    /// Test hook: make the measured pose NaN from this time on [s].
    #[arg(long, hide = true, value_name = "S")]
    pub fault_at: Option<f64>,
}

#[derive(Debug, Clone, Args)]
pub struct ValidateArgs {
    /// Scenario files or directories [default: scenarios/validation/].
    pub scenarios: Vec<PathBuf>,
    /// Write report.json, report.md and one overlay .rrd per scenario into DIR.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Monte Carlo seeds for scenarios with sensor noise [default: the scenario's, else 8].
    #[arg(long, value_name = "N")]
    pub seeds: Option<u32>,
    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Only the scenarios tagged `fast`.
    #[arg(long)]
    pub fast: bool,
    /// Rewrite the validation table between the markers in this Markdown file (e.g. README.md).
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
    /// Settling tolerance on |Y_r(θ) − P| [m].
    #[arg(long, value_name = "M", default_value_t = DEFAULT_SETTLE_TOL, allow_negative_numbers = true)]
    pub settle_tol: f64,
}

#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Scenario to time [default: scenarios/paper_table1.toml].
    pub scenario: Option<PathBuf>,
    /// Repetitions of each measurement (the best is reported).
    #[arg(long, default_value_t = 5)]
    pub repeat: u32,
}

const CLI_FILE: &str = "<command line>";

/// Checks of command-line values, reported like scenario errors.
fn flags() -> Checker<'static> {
    Checker::new(Path::new(CLI_FILE))
}

/// The Rerun viewer's default gRPC proxy.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let command = cli
        .command
        .unwrap_or_else(|| Command::Run(default_run_args()));
    let result = match command {
        Command::Run(a) => cmd_run(&a),
        Command::Validate(a) => cmd_validate(&a),
        Command::Bench(a) => cmd_bench(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn default_run_args() -> RunArgs {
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

/// Load the scenario named on the command line (or the default) and apply overrides.
pub fn load_scenario(
    path: Option<&Path>,
    control_rate: Option<&str>,
    duration: Option<f64>,
) -> anyhow::Result<Scenario> {
    let path = path
        .map(Path::to_path_buf)
        .unwrap_or_else(default_scenario_path);
    let mut sc = Scenario::load(&path)?;
    if let Some(d) = duration {
        sc.duration = flags().positive("--duration", d)?;
    }
    if let Some(r) = control_rate {
        sc.control_rate = parse_rate(r, &sc)?;
    }
    Ok(sc)
}

fn parse_rate(r: &str, sc: &Scenario) -> Result<ControlRate, ConfigError> {
    if r.eq_ignore_ascii_case("continuous") {
        return Ok(ControlRate::Continuous);
    }
    let hz: f64 = r.parse().map_err(|_| {
        ConfigError::new(
            CLI_FILE,
            "--control-rate",
            format!("`{r}` is neither a rate in Hz nor `continuous`"),
        )
    })?;
    Ticker::new(sc.clock(), hz).map_err(|e| ConfigError::new(CLI_FILE, "--control-rate", e))?;
    Ok(ControlRate::Hz(hz))
}

/// The result of one `run`, before it is printed.
pub struct RunReport {
    pub summary: Summary,
    pub real_time_factor: f64,
    pub trace: Trace,
}

/// Run a loaded scenario and summarise it.
pub fn execute(
    sc: &Scenario,
    model: Model,
    opts: RunOptions<'_>,
    settle_tol: f64,
    extra: Option<&mut dyn sim::Observer>,
) -> (RunReport, Result<(), SimError>) {
    let mut trace = Trace::default();
    let t0 = Instant::now();
    let res = match extra {
        Some(o) => sim::run(sc, model, opts, &mut sim::Tee(&mut trace, o)),
        None => sim::run(sc, model, opts, &mut trace),
    };
    let wall = t0.elapsed().as_secs_f64();
    let (dynamic, res) = match res {
        Ok(end) => (end.dynamic, Ok(())),
        Err(e) => (None, Err(e)),
    };
    let summary = metrics::summarize(
        model.name(),
        sc.path.as_ref(),
        &sc.speed,
        &trace.samples,
        settle_tol,
        dynamic,
    );
    let simulated = trace.samples.last().map_or(0.0, |s| s.t());
    let report = RunReport {
        summary,
        real_time_factor: if wall > 0.0 {
            simulated / wall
        } else {
            f64::INFINITY
        },
        trace,
    };
    (report, res)
}

fn cmd_run(a: &RunArgs) -> anyhow::Result<ExitCode> {
    flags().positive("--settle-tol", a.settle_tol)?;
    let sc = load_scenario(a.scenario.as_deref(), a.control_rate.as_deref(), a.duration)?;
    if a.model == Model::Dynamic && sc.control_rate == ControlRate::Continuous {
        bail!("{CLI_FILE}: `--control-rate`: continuous control runs only on the kinematic model");
    }
    if let Some(csv) = &a.csv {
        check_writable(csv).with_context(|| format!("`--csv` {}", csv.display()))?;
    }
    flags().positive("--pose-rate", a.pose_rate)?;
    let out_file = (!a.no_record).then(|| {
        a.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("out/{}-{}.rrd", sc.name, a.model.name())))
    });
    let mut sinks = Vec::new();
    if let Some(f) = &out_file {
        sinks.push(crate::record::Sink::File(f.clone()));
    }
    if let Some(url) = &a.connect {
        sinks.push(crate::record::Sink::Connect(url.clone()));
    }
    // Opened before the simulation: an unwritable --out fails here, not after the run.
    let mut recorder = if sinks.is_empty() {
        None
    } else {
        let mut meta = record_meta(&sc, a.model);
        meta.pose_rate_hz = a.pose_rate;
        Some(
            crate::record::Recorder::create(&meta, &sinks).with_context(|| match &out_file {
                Some(f) => format!("cannot record to {}", f.display()),
                None => "cannot connect to the viewer".to_string(),
            })?,
        )
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        // A second Ctrl-C while shutting down falls through to the default handler.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let opts = RunOptions {
        stop: Some(&stop),
        fault_at: a.fault_at,
        seed: a.seed,
    };
    let (report, res) = execute(
        &sc,
        a.model,
        opts,
        a.settle_tol,
        recorder.as_mut().map(|r| r as &mut dyn sim::Observer),
    );
    if let Some(mut rec) = recorder {
        log_outcome(&mut rec, &report, &res);
        // Closed on every exit path: finished here, or by Drop if finishing fails.
        rec.finish().context("cannot finish the recording")?;
    }
    if let Some(csv) = &a.csv {
        crate::csv::write(csv, &report.trace.samples)?;
    }
    print_summary(&sc, &report, a.json, out_file.as_deref())?;
    match res {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(SimError::Interrupted { t }) => {
            eprintln!("interrupted at t = {t:.3} s");
            Ok(ExitCode::from(130))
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
        let mut v = serde_json::to_value(&r.summary)?;
        let o = v.as_object_mut().expect("a struct serialises to an object");
        o.insert("scenario".into(), sc.name.clone().into());
        o.insert(
            "real_time_factor".into(),
            serde_json::json!(r.real_time_factor),
        );
        o.insert(
            "recording".into(),
            recording.map_or(serde_json::Value::Null, |p| p.display().to_string().into()),
        );
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!("scenario {} ({})", sc.name, sc.source.display());
        println!("{}", r.summary.human());
        println!("  real-time factor {:.0}×", r.real_time_factor);
        if let Some(p) = recording {
            println!(
                "  recording: {} (open with `rerun {}`)",
                p.display(),
                p.display()
            );
        }
    }
    Ok(())
}

/// The settling time and the end of the run, as log entries.
fn log_outcome(rec: &mut crate::record::Recorder, r: &RunReport, res: &Result<(), SimError>) {
    use crate::trace::{Event, EventKind};
    let s = &r.summary;
    if let Some(t) = s.settling_time_s {
        rec.event(&Event {
            t_ns: (t * 1e9).round() as i64,
            kind: EventKind::Settled,
            message: format!("settled: |Y_r(θ) − P| ≤ {} m from here on", s.settle_tol_m),
        });
    }
    let t_ns = r.trace.samples.last().map_or(0, |x| x.t_ns);
    let (kind, message) = match res {
        Ok(()) => (
            EventKind::End,
            format!(
                "end: final |Y_r(θ) − P| = {:.2e} m",
                s.final_reference_error_m
            ),
        ),
        Err(e) => (EventKind::Warning, format!("run stopped: {e}")),
    };
    rec.event(&Event {
        t_ns,
        kind,
        message,
    });
}

/// What the recorder needs to know about a scenario.
pub fn record_meta(sc: &Scenario, model: Model) -> crate::record::RecordMeta {
    let path = sc.path.as_ref();
    let (lo, hi) = match path.domain() {
        crate::path::Domain::Periodic { period } => (0.0, period),
        crate::path::Domain::Open { lo, hi } => {
            // An open path is drawn over its span and as far as v_d can take θ.
            let th0 = sc.initial_state.theta;
            let s0 = path.eval(th0).s();
            let reach = max_speed(&sc.speed) * sc.duration / s0 + 1.0;
            (lo.min(th0 - reach), hi.max(th0 + reach))
        }
    };
    let points = crate::path::sample(path, lo, hi, 2000)
        .into_iter()
        .map(|(_, p)| [p.x, p.y])
        .collect();
    crate::record::RecordMeta::new(
        sc.name.clone(),
        model.name(),
        points,
        sc.env.arena.clone(),
        sc.robot.geometry.clone(),
    )
}

fn max_speed(p: &crate::profile::SpeedProfile) -> f64 {
    match p {
        crate::profile::SpeedProfile::Constant(v) => v.abs(),
        crate::profile::SpeedProfile::Schedule(pts) => {
            pts.iter().map(|p| p[1].abs()).fold(0.0, f64::max)
        }
    }
}

/// Fail early if a file cannot be created at `path`.
pub fn check_writable(path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!("is a directory");
    }
    let existed = path.exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .context("cannot be written")?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

fn cmd_bench(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    use crate::plant::Plant;
    if cfg!(debug_assertions) {
        eprintln!(
            "warning: a debug build; run `cargo run --release -- bench` for figures that mean something"
        );
    }
    let sc = load_scenario(a.scenario.as_deref(), None, None)?;
    let best = |f: &mut dyn FnMut()| {
        (0..a.repeat.max(1))
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let run_with = |sc: &Scenario, model: Model, obs: &mut dyn sim::Observer| {
        sim::run(sc, model, RunOptions::default(), obs).expect("bench run");
    };
    println!(
        "scenario {} ({} s simulated), best of {}",
        sc.name,
        sc.duration,
        a.repeat.max(1)
    );

    let mut continuous = sc.clone();
    continuous.control_rate = ControlRate::Continuous;
    let t = best(&mut || run_with(&continuous, Model::Kinematic, &mut Trace::default()));
    println!(
        "  kinematic, continuous (RK4 at {} s):  {:8.2} ms  {:7.0}× real time",
        sc.env.physics_dt,
        t * 1e3,
        sc.duration / t
    );
    let t = best(&mut || run_with(&sc, Model::Kinematic, &mut Trace::default()));
    println!(
        "  kinematic, sampled:                   {:8.2} ms  {:7.0}× real time",
        t * 1e3,
        sc.duration / t
    );

    let t_twin = best(&mut || run_with(&sc, Model::Dynamic, &mut Trace::default()));
    println!(
        "  twin, no recording:                   {:8.2} ms  {:7.0}× real time",
        t_twin * 1e3,
        sc.duration / t_twin
    );
    let dir = std::env::temp_dir().join(format!("garcia-twin-bench-{}", std::process::id()));
    let file = dir.join("bench.rrd");
    let mut size = 0;
    let t_rec = best(&mut || {
        let meta = record_meta(&sc, Model::Dynamic);
        let mut rec =
            crate::record::Recorder::create(&meta, &[crate::record::Sink::File(file.clone())])
                .expect("bench recording");
        let mut tr = Trace::default();
        run_with(&sc, Model::Dynamic, &mut sim::Tee(&mut tr, &mut rec));
        rec.finish().expect("bench recording");
        size = std::fs::metadata(&file).map_or(0, |m| m.len());
    });
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "  twin, recording to .rrd:              {:8.2} ms  {:7.0}× real time  (ratio {:.2}, file {:.1} MB)",
        t_rec * 1e3,
        sc.duration / t_rec,
        t_rec / t_twin,
        size as f64 / 1e6
    );

    // One physics step of the twin (contacts, motors, inner loop, rapier)
    // against a bare rapier step of the same body and colliders.
    let steps = sc.clock().steps_in(sc.duration).max(1);
    let cmd = crate::plant::PlantCommand {
        v: 0.0,
        omega: 0.0,
        wheel_speeds: [4.0, 5.0],
    };
    let t_step = best(&mut || {
        let mut tw =
            crate::plant::twin::Twin::new(&sc.robot, &sc.env, sc.initial_pose).expect("twin");
        tw.set_command(&cmd);
        for _ in 0..steps {
            tw.step();
        }
        std::hint::black_box(tw.pose());
    });
    let t_bare = best(&mut || {
        let mut w = crate::plant::twin::bare_rapier_step_world(&sc.robot, &sc.env, sc.initial_pose)
            .expect("rapier");
        for _ in 0..steps {
            w.step();
        }
        std::hint::black_box(w.pose());
    });
    println!(
        "  physics step: twin {:.2} µs, bare rapier {:.2} µs  (ratio {:.2})",
        t_step / steps as f64 * 1e6,
        t_bare / steps as f64 * 1e6,
        t_step / t_bare
    );
    Ok(ExitCode::SUCCESS)
}

/// The scenarios `validate` would run for these arguments.
pub fn validation_set(a: &ValidateArgs) -> anyhow::Result<Vec<Scenario>> {
    let roots = if a.scenarios.is_empty() {
        vec![PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/validation"
        ))]
    } else {
        a.scenarios.clone()
    };
    let mut files = Vec::new();
    for r in roots {
        if r.is_dir() {
            files.extend(crate::validate::scenario_files(&r)?);
        } else {
            files.push(r);
        }
    }
    let mut out = Vec::new();
    for f in files {
        let sc = Scenario::load(&f)?;
        if !a.fast || sc.tags.iter().any(|t| t == "fast") {
            out.push(sc);
        }
    }
    if out.is_empty() {
        bail!("no scenario to validate");
    }
    Ok(out)
}

/// Run the validation and return the reports (used by the command and the tests).
pub fn run_validation(a: &ValidateArgs) -> anyhow::Result<Vec<crate::validate::ScenarioReport>> {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use rayon::prelude::*;
    use std::io::IsTerminal;

    flags().positive("--settle-tol", a.settle_tol)?;
    if a.seeds == Some(0) {
        return Err(ConfigError::new(CLI_FILE, "--seeds", "must be ≥ 1").into());
    }
    let set = validation_set(a)?;
    if let Some(dir) = &a.report {
        std::fs::create_dir_all(dir).with_context(|| format!("`--report` {}", dir.display()))?;
        check_writable(&dir.join("report.json"))
            .with_context(|| format!("`--report` {}", dir.display()))?;
    }
    let bar = ProgressBar::new(set.len() as u64);
    if std::io::stderr().is_terminal() {
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}").expect("valid template"),
        );
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let opts = crate::validate::ValidateOptions {
        seeds: a.seeds,
        keep_traces: a.report.is_some(),
        settle_tol: a.settle_tol,
    };
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = a.threads {
        if n == 0 {
            return Err(ConfigError::new(CLI_FILE, "--threads", "must be ≥ 1").into());
        }
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("cannot start worker threads")?;
    let reports = pool.install(|| {
        set.par_iter()
            .map(|sc| {
                let r = crate::validate::validate_scenario(sc, &opts);
                bar.inc(1);
                bar.set_message(sc.name.clone());
                r
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    bar.finish_and_clear();
    Ok(reports)
}

fn cmd_validate(a: &ValidateArgs) -> anyhow::Result<ExitCode> {
    let mut reports = run_validation(a)?;
    println!("{}", crate::validate::table(&reports));
    for r in &reports {
        println!("{}", r.explanation);
    }
    if let Some(dir) = &a.report {
        write_report(dir, &mut reports)?;
        println!("report written to {}", dir.display());
    }
    if let Some(md) = &a.readme {
        let text =
            std::fs::read_to_string(md).with_context(|| format!("`--readme` {}", md.display()))?;
        let new = crate::validate::replace_table(&text, &crate::validate::table(&reports))
            .with_context(|| format!("`--readme` {}", md.display()))?;
        std::fs::write(md, new).with_context(|| format!("`--readme` {}", md.display()))?;
        println!("table written to {}", md.display());
    }
    let failures: Vec<_> = reports.iter().flat_map(|r| r.failures.iter()).collect();
    if failures.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        for f in &failures {
            eprintln!("expectation failed: {f}");
        }
        Ok(ExitCode::FAILURE)
    }
}

fn write_report(dir: &Path, reports: &mut [crate::validate::ScenarioReport]) -> anyhow::Result<()> {
    for r in reports.iter_mut() {
        if let Some((kin, twin)) = r.traces.take() {
            let sc = Scenario::load(&r.file)?;
            let meta = record_meta(&sc, Model::Dynamic);
            let file = dir.join(format!("{}.rrd", r.scenario));
            crate::record::write_overlay(&file, &meta, &kin.samples, &twin.samples)
                .with_context(|| format!("cannot write {}", file.display()))?;
        }
    }
    let json = serde_json::to_string_pretty(&*reports)?;
    std::fs::write(dir.join("report.json"), json).context("cannot write report.json")?;
    std::fs::write(dir.join("report.md"), crate::validate::markdown(reports))
        .context("cannot write report.md")?;
    Ok(())
}
