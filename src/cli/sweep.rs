//! `garcia-twin sweep`: a parameter study into Parquet; `sweep merge` joins
//! shards; `sweep plot` draws a results file.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, Subcommand};

use super::common::{checked_threads, progress_bar, worker_pool};
use super::output::{errln, out, outln};
use super::{CLI_FILE, flags};
use crate::error::ConfigError;
use crate::studies::bench::SweepBench;
use crate::studies::sweep::merge::Missing;
use crate::studies::sweep::plan::{Check, Limits, Size};
use crate::studies::sweep::plot::{PlotError, Role, SETTLED_FRACTION};
use crate::studies::sweep::shard::EnvError;
use crate::studies::sweep::spec::count_str;
use crate::studies::sweep::{self, JobOptions, Plan, Record, Row, Shard, Spec, Status};

#[derive(Debug, Clone, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    #[command(flatten)]
    pub run: SweepRunArgs,
}

#[derive(Debug, Clone, Subcommand)]
pub enum SweepAction {
    /// Merge the shards in DIR into DIR/results.parquet.
    Merge(MergeArgs),
    /// Draw a metric of a results file against one or two axes, or its histogram (SVG or PNG).
    Plot(PlotArgs),
}

#[derive(Debug, Clone, Args)]
pub struct SweepRunArgs {
    /// The sweep file (see sweeps/ and docs/sweeps.md).
    #[arg(required = true)]
    pub file: Option<PathBuf>,
    /// Output directory [default: out/sweeps/<sweep name>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads [default: $SLURM_CPUS_PER_TASK, else every core].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Run only shard I of N (run i belongs to shard i mod N), or `auto`: from
    /// a Slurm job array or a Kubernetes Indexed Job.
    #[arg(long, value_name = "I/N|auto")]
    pub shard: Option<String>,
    /// The number of shards, for `--shard auto` under Kubernetes
    /// (JOB_COMPLETION_INDEX), or under Slurm when the array task ids are the
    /// shard numbers (e.g. a resubmission `--array=3,7`).
    #[arg(long, value_name = "N")]
    pub shards: Option<u32>,
    /// Keep the rows already in the output (same sweep, same shard, same garcia-twin version) and run only the missing ones.
    #[arg(long)]
    pub resume: bool,
    /// Write a Rerun recording for no run, the runs that failed or did not settle, or every run.
    #[arg(long, value_enum, default_value_t = RecordArg::None)]
    pub record: RecordArg,
    /// Validate the sweep and print its size; run nothing. Checks every
    /// variant of a sweep of up to 10,000 variants; of a larger one, the
    /// first variant, every listed value of each axis and the ends of each
    /// linspace, logspace and range (the sweep itself checks every variant
    /// before its first run).
    #[arg(long)]
    pub dry_run: bool,
    /// The most runs (variants × models × seeds) the sweep may have; a larger
    /// one is refused, with its size, before anything is expanded or written.
    #[arg(long, value_name = "N", default_value_t = Limits::DEFAULT_MAX_RUNS,
          value_parser = clap::value_parser!(u64).range(1..))]
    pub max_runs: u64,
    /// Print run I as a scenario file for `garcia-twin run` (its variant and noise seed); run nothing.
    #[arg(long, value_name = "I")]
    pub show_run: Option<u64>,
    /// Seconds between progress lines when stderr is not a terminal.
    #[arg(long, hide = true, default_value_t = 10.0)]
    pub progress_every: f64,
    /// Print the peak resident memory at the end (for benchmarks).
    #[arg(long, hide = true)]
    pub peak_memory: bool,
}

/// `--record`: which runs leave a Rerun recording ([`Record`] in the library).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum RecordArg {
    #[default]
    None,
    /// Runs that errored or did not settle.
    Failed,
    All,
}

impl From<RecordArg> for Record {
    fn from(r: RecordArg) -> Self {
        match r {
            RecordArg::None => Record::None,
            RecordArg::Failed => Record::Failed,
            RecordArg::All => Record::All,
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// The directory the shards wrote to.
    pub dir: PathBuf,
}

#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// A results file (results.parquet or a shard).
    pub results: PathBuf,
    /// The axis along x (an axis key, e.g. physics.friction, or any column);
    /// without it, a histogram of the metric per model.
    #[arg(long, value_name = "KEY")]
    pub x: Option<String>,
    /// A second axis along y: a heatmap.
    #[arg(long, value_name = "KEY")]
    pub y: Option<String>,
    /// The metric to draw: a metric column (e.g. settling_time_s) or `settled_fraction`.
    #[arg(long, value_name = "NAME")]
    pub metric: String,
    /// The model to draw in a heatmap [default: the first in the file].
    #[arg(long, value_name = "M")]
    pub model: Option<String>,
    /// The figure: .svg or .png [default: beside RESULTS, named after the metric and axes].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

pub(super) fn cmd_sweep(a: &SweepArgs) -> anyhow::Result<ExitCode> {
    match &a.action {
        Some(SweepAction::Merge(m)) => cmd_merge(m),
        Some(SweepAction::Plot(p)) => cmd_plot(p),
        None => cmd_run(&a.run),
    }
}

fn cmd_merge(m: &MergeArgs) -> anyhow::Result<ExitCode> {
    let r = sweep::merge(&m.dir).map_err(|e| match e.downcast_ref::<Missing>() {
        Some(missing) => anyhow::anyhow!("{}", how_to_rerun(missing)),
        None => e,
    })?;
    outln!(
        "merged {} shard(s), {} runs → {}",
        r.shards.len(),
        r.rows,
        r.output.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The missing runs of a merge, with the commands that rerun their shards
/// (a Slurm array of only them, or one shard here).
fn how_to_rerun(m: &Missing) -> String {
    let shards = match &m.shards {
        Some((n, missing)) => {
            let list: Vec<String> = missing.iter().map(u64::to_string).collect();
            let (dir, file) = (m.dir.display(), &m.sweep_file);
            format!(
                "{}\nresubmit only them with\n  sbatch --array={} deploy/slurm/sweep.sbatch {file} {dir} --shards {n}\nor run one here with\n  garcia-twin sweep {file} --out {dir} --shard {}/{n} --resume",
                m.shards_line(),
                list.join(","),
                list[0],
            )
        }
        None => m.shards_line(),
    };
    format!(
        "{}{shards}{}",
        m.summary(),
        m.interrupted_line("finish them with --resume")
    )
}

/// A figure's error with the flags of `sweep plot`.
fn plot_words(e: &PlotError) -> String {
    let flag = |r: &Role| match r {
        Role::X => "--x",
        Role::Y => "--y",
        Role::Metric => "--metric",
    };
    match e {
        PlotError::NoColumn { role, name, hint } => {
            format!(
                "`{}`: no column `{name}` in the results; {hint}",
                flag(role)
            )
        }
        PlotError::NotNumeric { name, choices } => {
            format!("`--metric`: `{name}` is not a numeric column; it takes one of {choices}")
        }
        PlotError::FractionWithoutX => {
            format!("`{SETTLED_FRACTION}` needs an axis (--x) to be a fraction of")
        }
        PlotError::YWithoutX => "--y needs --x".into(),
    }
}

fn cmd_plot(p: &PlotArgs) -> anyhow::Result<ExitCode> {
    let out = p.out.clone().unwrap_or_else(|| {
        let mut name = p.metric.clone();
        for k in [&p.x, &p.y].into_iter().flatten() {
            name += &format!("-{k}");
        }
        p.results
            .with_file_name(format!("{}.svg", name.replace(['/', '\\'], "_")))
    });
    let opts = sweep::plot::PlotOptions {
        x: p.x.clone(),
        y: p.y.clone(),
        metric: p.metric.clone(),
        model: p.model.clone(),
    };
    sweep::plot::plot_file(&p.results, &opts, &out).map_err(|e| {
        match e.downcast_ref::<PlotError>() {
            // Figure::new's errors, which plot_file gives the results file as context.
            Some(pe) => anyhow::anyhow!("{}: {}", p.results.display(), plot_words(pe)),
            None => e,
        }
    })?;
    outln!("figure written to {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn shard_of(a: &SweepRunArgs) -> Result<Shard, ConfigError> {
    let cli = |key: &str, r: String| ConfigError::new(CLI_FILE, key, r);
    match a.shard.as_deref() {
        None if a.shards.is_some() => Err(cli(
            "--shards",
            "goes with --shard auto (for --shard I/N, N is in the value)".into(),
        )),
        None => Ok(Shard::default()),
        Some("auto") => Shard::from_env(a.shards, &|k| std::env::var(k).ok())
            .map_err(|e| cli("--shard", shard_env_words(&e))),
        Some(_) if a.shards.is_some() => Err(cli(
            "--shards",
            "goes with --shard auto (for --shard I/N, N is in the value)".into(),
        )),
        Some(s) => Shard::parse(s).map_err(|r| cli("--shard", r)),
    }
}

/// Why `--shard auto` found no shard, with the flag that gives the number of shards.
fn shard_env_words(e: &EnvError) -> String {
    match e {
        EnvError::Gaps {
            id,
            min,
            step,
            count,
            reason,
        } => format!(
            "SLURM_ARRAY_TASK_ID = {id} (min {min}, step {step}, count {count}): {reason}; \
             an array with gaps (e.g. --array=3,7) needs --shards N"
        ),
        EnvError::NoCompletions => format!("{e} with --shards N"),
        EnvError::NotAnArray => format!("--shard auto: {e}"),
        EnvError::Bad(r) => r.clone(),
    }
}

fn cmd_run(a: &SweepRunArgs) -> anyhow::Result<ExitCode> {
    let file = a.file.as_deref().expect("required by clap");
    let shard = shard_of(a)?;
    let threads = match checked_threads(a.threads)? {
        Some(n) => n,
        None => sweep::shard::default_threads(&|k| std::env::var(k).ok()),
    };
    flags().positive("--progress-every", a.progress_every)?;
    let pool = worker_pool(Some(threads))?;
    // The whole sweep is validated here, before anything runs or is written
    // (a dry run of a large sweep, and --show-run, check its probes only).
    let spec = Spec::load(file)?;
    if crate::studies::fleet_sweep::is_fleet_sweep(&spec) {
        return super::fleet_sweep::cmd_sweep_fleet(a, &spec, shard, &pool);
    }
    let check = if a.show_run.is_some() {
        Check::Probes
    } else if a.dry_run {
        Check::for_dry_run(&spec)
    } else {
        Check::Every
    };
    let limits = Limits {
        max_runs: a.max_runs,
        check,
    };
    // A loaded spec is checked: past the limit, the size is expand_with's first error.
    let over_limit = Size::of(&spec).runs > u128::from(a.max_runs);
    let plan = pool
        .install(|| Plan::expand_with(spec, limits))
        .map_err(|e| worded(e, over_limit))?;
    for w in plan.warnings() {
        errln!("warning: {w}");
    }
    if let Some(i) = a.show_run {
        return show_run(&plan, i);
    }
    let out = a.out.clone().unwrap_or_else(|| default_out(&plan));
    print_size(&plan, shard, threads);
    if a.dry_run {
        return dry_run(&plan);
    }
    let t0 = Instant::now();
    let o = run_job(&plan, a, &out, shard, threads, &pool).map_err(worded_job)?;
    report(
        a,
        &o,
        t0.elapsed().as_secs_f64(),
        &out,
        shard,
        plan.run_count(),
    )
}

/// A sweep error in the command line's words: a sweep past the run limit
/// (`over_limit`) is told the flag that raises it.
fn worded(mut e: sweep::SweepError, over_limit: bool) -> sweep::SweepError {
    if over_limit {
        e.reason += " with --max-runs N";
    }
    e
}

/// A job's error in the command line's words: what to do instead of resuming.
fn worded_job(e: anyhow::Error) -> anyhow::Error {
    use sweep::job::ResumeError;
    match e.downcast_ref::<ResumeError>() {
        Some(r @ ResumeError::OtherSweep { .. }) => {
            anyhow::anyhow!("{r}: run without --resume to replace them, or choose another --out")
        }
        Some(r @ ResumeError::OtherVersion { theirs, .. }) => anyhow::anyhow!(
            "{r}; run without --resume to replace them, or finish the sweep with garcia-twin {theirs}"
        ),
        Some(r @ ResumeError::OtherColumns { .. }) => {
            anyhow::anyhow!("{r}: run without --resume")
        }
        None => e,
    }
}

/// `--show-run I`: run I as a scenario file for `garcia-twin run`.
fn show_run(plan: &Plan, i: u64) -> anyhow::Result<ExitCode> {
    let total = plan.run_count();
    if i >= total {
        return Err(ConfigError::new(
            CLI_FILE,
            "--show-run",
            format!("the sweep has {total} runs (0 to {})", total - 1),
        )
        .into());
    }
    let (model, toml) = plan.run_toml(i)?;
    out!("# garcia-twin run FILE --model {}\n{toml}", model.name());
    Ok(ExitCode::SUCCESS)
}

/// `sweep NAME: 3 variant(s) × 1 model(s) × 4 seed(s) = 12 runs; 2 thread(s)`.
fn print_size(plan: &Plan, shard: Shard, threads: usize) {
    let total = plan.run_count();
    outln!(
        "sweep {}: {} variant(s) × {} model(s) × {} seed(s) = {} runs{}; {threads} thread(s)",
        plan.spec.name,
        count_str(plan.variant_count() as u128),
        plan.spec.models.len(),
        plan.spec.seeds,
        count_str(total as u128),
        if shard.is_whole() {
            String::new()
        } else {
            format!(", shard {shard}: {} runs", shard.len(total))
        },
    );
}

/// `--dry-run`: what was checked, and the columns.
fn dry_run(plan: &Plan) -> anyhow::Result<ExitCode> {
    match plan.checked() {
        (n, true) => outln!("checked: all {} variant(s)", count_str(n as u128)),
        (n, false) => outln!(
            "checked: {n} of {} variants (the first, every listed value of each axis, the ends of \
             each linspace, logspace and range); the sweep checks every variant before its first run",
            count_str(plan.variant_count() as u128)
        ),
    }
    outln!(
        "valid; columns: {}",
        sweep::results::Schema::for_plan(plan).names().join(", ")
    );
    Ok(ExitCode::SUCCESS)
}

/// The job on `pool`, with a progress bar (or plain lines) and Ctrl-C.
fn run_job(
    plan: &Plan,
    a: &SweepRunArgs,
    out: &Path,
    shard: Shard,
    threads: usize,
    pool: &rayon::ThreadPool,
) -> anyhow::Result<sweep::JobOutcome> {
    let stop = crate::interrupt::install();
    let progress = Progress::new(&plan.spec.name, a.progress_every);
    let done = AtomicBool::new(false);
    let outcome = std::thread::scope(|s| {
        let reporter = progress
            .plain
            .then(|| s.spawn(|| progress.plain_loop(&done)));
        let on_row = |r: &Row| progress.row(r);
        let res = pool.install(|| {
            sweep::run_to_dir(
                plan,
                &JobOptions {
                    out,
                    shard,
                    resume: a.resume,
                    record: a.record.into(),
                    stop: Some(stop),
                    progress: Some(&on_row),
                    on_start: Some(&|_, n| progress.set_total(n)),
                    threads,
                },
            )
        });
        done.store(true, Ordering::SeqCst);
        if let Some(h) = reporter {
            let _ = h.join();
        }
        res
    });
    progress.finish();
    outcome
}

/// What the job did, and where its results are; the exit code says whether it finished.
fn report(
    a: &SweepRunArgs,
    o: &sweep::JobOutcome,
    elapsed: f64,
    out: &Path,
    shard: Shard,
    total: u64,
) -> anyhow::Result<ExitCode> {
    for p in &o.stale_removed {
        errln!(
            "removed {}: a temporary left by a process that is gone",
            p.display()
        );
    }
    if o.resumed > 0 {
        outln!("resumed: {} run(s) already done", o.resumed);
    }
    let st = o.stats;
    outln!(
        "{} run(s) in {elapsed:.1} s ({:.1} runs/s): {} ok, {} not settled, {} error(s)",
        st.rows,
        st.rows as f64 / elapsed.max(1e-9),
        st.ok,
        st.not_settled,
        st.errors
    );
    if a.record != RecordArg::None {
        outln!(
            "recordings: {}",
            sweep::job::Files::new(out, shard).recordings.display()
        );
    }
    if a.peak_memory {
        errln!("peak_rss_kib {}", peak_rss_kib().unwrap_or(0));
    }
    if o.complete {
        outln!("results: {}", o.results.display());
        Ok(ExitCode::SUCCESS)
    } else {
        errln!(
            "interrupted: {} of {} run(s) are in {}; continue with --resume",
            o.rows,
            shard.len(total),
            o.results.display()
        );
        Ok(ExitCode::from(crate::interrupt::EXIT_INTERRUPTED))
    }
}

/// The peak resident set of this process [KiB] (Linux: VmHWM).
pub fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// An indicatif bar on a terminal, a plain line every few seconds otherwise
/// (a cluster job's log).
struct Progress {
    name: String,
    bar: Option<indicatif::ProgressBar>,
    plain: bool,
    every: Duration,
    done: AtomicU64,
    errors: AtomicU64,
    not_settled: AtomicU64,
    total: AtomicU64,
    start: Instant,
}

impl Progress {
    fn new(name: &str, every_s: f64) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar =
            tty.then(|| progress_bar(0, "{bar:30} {pos}/{len} runs  {per_sec}  ETA {eta}  {msg}"));
        Self {
            name: name.into(),
            bar,
            plain: !tty,
            every: Duration::from_secs_f64(every_s),
            done: AtomicU64::new(0),
            errors: AtomicU64::new(0),
            not_settled: AtomicU64::new(0),
            total: AtomicU64::new(0),
            start: Instant::now(),
        }
    }

    fn row(&self, r: &Row) {
        self.done.fetch_add(1, Ordering::Relaxed);
        match r.status {
            Status::Error => {
                self.errors.fetch_add(1, Ordering::Relaxed);
            }
            Status::NotSettled => {
                self.not_settled.fetch_add(1, Ordering::Relaxed);
            }
            Status::Ok => {}
        }
        if let Some(b) = &self.bar {
            b.inc(1);
            b.set_message(self.counts());
        }
    }

    fn counts(&self) -> String {
        format!(
            "{} not settled, {} error(s)",
            self.not_settled.load(Ordering::Relaxed),
            self.errors.load(Ordering::Relaxed)
        )
    }

    /// The number of runs to do, known once the job has read what exists.
    fn set_total(&self, n: u64) {
        self.total.store(n, Ordering::Relaxed);
        if let Some(b) = &self.bar {
            b.set_length(n);
        }
    }

    fn line(&self) -> String {
        let done = self.done.load(Ordering::Relaxed);
        let total = self.total.load(Ordering::Relaxed);
        let t = self.start.elapsed().as_secs_f64();
        let rate = done as f64 / t.max(1e-9);
        let eta = if done > 0 && total >= done {
            format!("{:.0} s", (total - done) as f64 / rate)
        } else {
            "?".into()
        };
        let pct = if total > 0 {
            100.0 * done as f64 / total as f64
        } else {
            0.0
        };
        format!(
            "sweep {}: {done}/{total} runs ({pct:.1} %), {rate:.2} runs/s, ETA {eta}, {}",
            self.name,
            self.counts()
        )
    }

    fn plain_loop(&self, stop: &AtomicBool) {
        let mut last = Instant::now();
        while !stop.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(50).min(self.every));
            if last.elapsed() >= self.every {
                last = Instant::now();
                errln!("{}", self.line());
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Where a sweep file's results go by default.
pub fn default_out(plan: &Plan) -> PathBuf {
    Path::new("out/sweeps").join(&plan.spec.name)
}

#[derive(Debug, Clone, Args)]
pub struct BenchSweepArgs {
    /// Twin runs (the paper scenario, no recording) per throughput measurement.
    #[arg(long, value_name = "N", default_value_t = 48)]
    pub runs: u64,
    /// Kinematic runs of the small memory sweep.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub small: u64,
    /// Kinematic runs of the large memory sweep.
    #[arg(long, value_name = "N", default_value_t = 10000)]
    pub large: u64,
    /// Skip the memory measurement (two child processes).
    #[arg(long)]
    pub no_memory: bool,
}

/// `garcia-twin bench sweep`: the sweep targets of issue 9, measured.
pub(super) fn cmd_bench_sweep(a: &BenchSweepArgs) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        errln!("warning: a debug build; run `cargo run --release -- bench sweep`");
    }
    if a.runs == 0 || a.small == 0 || a.large == 0 {
        return Err(ConfigError::new(CLI_FILE, "--runs", "counts must be ≥ 1").into());
    }
    let b = SweepBench::new(a.runs)?;
    outln!(
        "sweep bench: {} twin runs of {} ({} s simulated each), no recording",
        a.runs,
        b.base.display(),
        b.plan.scenario(0)?.duration
    );

    // Throughput on 1 and 2 threads, the whole job (Parquet file included).
    let mut rate = [0.0; 2];
    for (k, threads) in [1usize, 2].into_iter().enumerate() {
        rate[k] = b.throughput(threads)?;
        outln!(
            "  {threads} thread(s): {:6.2} runs/s ({:.1} ms per run)",
            rate[k],
            1e3 / rate[k]
        );
    }
    outln!(
        "  parallel efficiency: 2 threads give {:.2}× the runs/s of 1 (target ≥ 1.8)",
        rate[1] / rate[0]
    );

    // The parts of a run outside the simulation, each timed on its own.
    let o = b.overheads()?;
    let t_sim = o.simulation_s;
    let over = o.outside_s();
    outln!(
        "  per run: simulation {:.2} ms; outside it: variant {:.3} ms + metrics {:.3} ms + Parquet row {:.4} ms = {:.3} ms = {:.2} % (target ≤ 5 %)",
        1e3 * t_sim,
        1e3 * o.variant_s,
        1e3 * o.metrics_s,
        1e3 * o.row_s,
        1e3 * over,
        100.0 * over / t_sim
    );
    outln!(
        "  end to end on 1 thread: {:.2} ms per run = simulation + {:.2} %",
        1e3 / rate[0],
        100.0 * (1.0 / rate[0] - t_sim) / t_sim
    );

    if !a.no_memory {
        let exe = std::env::current_exe().context("cannot find this executable")?;
        let child = |file: &Path, out: &Path| child_peak_kib(&exe, file, out);
        let peak = |runs: u64| -> anyhow::Result<u64> {
            let p = b.peak_memory(runs, &child)?;
            outln!(
                "  kinematic sweep of {} runs: peak resident {:.1} MiB ({:.1} s)",
                p.runs,
                p.kib as f64 / 1024.0,
                p.wall_s
            );
            Ok(p.kib)
        };
        let small = peak(a.small)?;
        let large = peak(a.large)?;
        outln!(
            "  peak memory, {} vs {} runs: {:.3}× (target ≤ 1.2)",
            a.large,
            a.small,
            large as f64 / small as f64
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The peak resident memory \[KiB\] of `sweep FILE --out OUT --threads 2`
/// run by `exe` (this executable) as a child process, which reports it.
fn child_peak_kib(exe: &Path, file: &Path, out: &Path) -> anyhow::Result<u64> {
    let o = std::process::Command::new(exe)
        .args(["sweep", &file.display().to_string(), "--out"])
        .arg(out)
        .args(["--threads", "2", "--peak-memory"])
        .output()?;
    let err = String::from_utf8_lossy(&o.stderr);
    anyhow::ensure!(o.status.success(), "the memory sweep failed: {err}");
    err.lines()
        .find_map(|l| l.strip_prefix("peak_rss_kib "))
        .and_then(|v| v.trim().parse().ok())
        .context("no peak memory reported (needs Linux /proc)")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn missing(shards: Option<(u32, Vec<u64>)>, partial: &[&str]) -> Missing {
        Missing {
            dir: "out/sweeps/s".into(),
            sweep_file: "sweeps/s.toml".into(),
            total: 40,
            missing: 2,
            runs: vec![4, 12],
            shards,
            counts: vec![4, 8],
            partial: partial.iter().map(|p| p.to_string()).collect(),
        }
    }

    #[test]
    fn missing_runs_are_told_how_to_rerun_on_the_command_line_only() {
        let m = missing(Some((8, vec![4])), &["shard-0001-of-0008.partial.parquet"]);
        // The library's words: the data, no command.
        assert_eq!(
            m.to_string(),
            "2 of 40 runs are missing (runs 4, 12)\nmissing shards of 8: 4\n\
             interrupted shards: shard-0001-of-0008.partial.parquet"
        );
        assert_eq!(
            how_to_rerun(&m),
            "2 of 40 runs are missing (runs 4, 12)\nmissing shards of 8: 4\n\
             resubmit only them with\n  sbatch --array=4 deploy/slurm/sweep.sbatch sweeps/s.toml out/sweeps/s --shards 8\n\
             or run one here with\n  garcia-twin sweep sweeps/s.toml --out out/sweeps/s --shard 4/8 --resume\n\
             interrupted shards (finish them with --resume): shard-0001-of-0008.partial.parquet"
        );
        let m = missing(None, &[]);
        assert_eq!(
            how_to_rerun(&m),
            "2 of 40 runs are missing (runs 4, 12)\nthe shards were cut 2 ways: 4, 8"
        );
        assert_eq!(m.to_string(), how_to_rerun(&m));
    }

    #[test]
    fn library_errors_get_the_flags_of_the_command_line() {
        assert_eq!(
            shard_env_words(&EnvError::NoCompletions),
            "JOB_COMPLETION_INDEX is set: give the number of shards (the Job's completions) with --shards N"
        );
        assert!(shard_env_words(&EnvError::NotAnArray).starts_with("--shard auto: neither"));
        assert_eq!(
            plot_words(&PlotError::NoColumn {
                role: Role::Y,
                name: "q".into(),
                hint: "h".into()
            }),
            "`--y`: no column `q` in the results; h"
        );
        assert_eq!(plot_words(&PlotError::YWithoutX), "--y needs --x");
        let e = worded_job(
            sweep::job::ResumeError::OtherColumns {
                path: "r.parquet".into(),
                theirs: "0.1.0".into(),
            }
            .into(),
        );
        assert_eq!(
            e.to_string(),
            "r.parquet has other columns than this build writes (written by garcia-twin 0.1.0): run without --resume"
        );
    }
}
