//! The `garcia-twin` command line: it only parses, calls the library and
//! prints. Each subcommand lives in its own file.

pub(crate) mod output;

mod bench;
mod calibrate;
mod common;
mod compare;
mod coordination;
mod fidelity;
mod fleet;
mod fleet_sweep;
mod import;
mod replay;
#[cfg(feature = "ros2")]
mod ros2;
mod run;
mod sweep;
mod validate;

use std::path::Path;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::error::{Checker, ConfigError};
use crate::model::clock::Ticker;
use crate::sim::scenario::{ControlRate, Scenario, default_scenario_path};
use output::errln;

pub use bench::BenchArgs;
pub use calibrate::CalibrateArgs;
pub use common::{BatchArgs, SettleArgs};
pub use compare::{CompareArgs, parse_controllers};
pub use coordination::CoordinationArgs;
pub use fidelity::{FidelityArgs, FidelityFormat, FidelityMrclamArgs};
pub use import::{ImportArgs, ImportFormat, MrclamArgs};
pub use replay::{LogArgs, ReplayArgs};
#[cfg(feature = "ros2")]
pub use ros2::{Ros2Args, Ros2Command, Ros2ControlArgs, Ros2SimArgs};
pub use run::RunArgs;
pub use sweep::SweepArgs;
pub use validate::ValidateArgs;

#[derive(Debug, Parser)]
#[command(
    name = "garcia-twin",
    version,
    about = "Digital twin of the Acroname Garcia (or any (2,0) robot asset) and its maneuvering path-following controller",
    long_about = "Digital twin of the Acroname Garcia (2,0) robot, or of any (2,0) robot \
described by an asset file (assets/turtlebot3_burger.toml is a second one), and of the \
maneuvering controller of Reyes-Báez et al. With no arguments, runs the paper's experiment \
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
    /// Run a parameter sweep into Parquet (`sweep merge` joins shards, `sweep plot` draws).
    Sweep(SweepArgs),
    /// Replay a log (CSV or ROS 2 bag) open loop on the twin and the kinematic plant.
    Replay(ReplayArgs),
    /// Fit asset parameters (and the sensor latency, the floor friction) to logs.
    Calibrate(CalibrateArgs),
    /// Run the controllers side by side on the same scenarios and compare them.
    Compare(CompareArgs),
    /// Measure the path parameters' coordination loop's delay margins against theory.
    Coordination(CoordinationArgs),
    /// Turn a public dataset's robot logs into the CSV log format (`import mrclam`).
    Import(ImportArgs),
    /// The twin on a ROS 2 network (`ros2 sim`), over DDS with no ROS install.
    #[cfg(feature = "ros2")]
    Ros2(Ros2Args),
    /// How well the twin predicts real robots: a dataset replayed, calibrated and predicted (`fidelity mrclam`).
    Fidelity(FidelityArgs),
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
        .unwrap_or_else(|| Command::Run(run::default_run_args()));
    if let Command::Bench(_) = command {
        // The other commands print through `output`, which takes a reader that
        // has gone away (EPIPE) quietly and finishes the command's files. `bench`
        // prints with `println!`, which panics on EPIPE; it writes no file
        // anyone reads, so SIGPIPE's default action (a quiet exit, as for
        // any Unix filter) ends it instead.
        restore_sigpipe();
    }
    let result = match command {
        Command::Run(a) => run::cmd_run(&a),
        Command::Validate(a) => validate::cmd_validate(&a),
        Command::Bench(a) => bench::cmd_bench(&a),
        Command::Sweep(a) => sweep::cmd_sweep(&a),
        Command::Replay(a) => replay::cmd_replay(&a),
        Command::Calibrate(a) => calibrate::cmd_calibrate(&a),
        Command::Compare(a) => compare::cmd_compare(&a),
        Command::Import(a) => import::cmd_import(&a),
        #[cfg(feature = "ros2")]
        Command::Ros2(a) => ros2::cmd_ros2(&a),
        Command::Fidelity(a) => fidelity::cmd_fidelity(&a),
        Command::Coordination(a) => coordination::cmd_coordination(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            errln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// SIGPIPE back to its default action (Rust ignores it, turning EPIPE into
/// write errors).
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called at start-up, before any other thread exists; SIG_DFL is a
    // valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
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
    print_warnings(&sc);
    if let Some(d) = duration {
        sc.duration = flags().param_as("--duration", "duration", d)?;
    }
    if let Some(r) = control_rate {
        sc.control_rate = parse_rate(r, &sc)?;
    }
    Ok(sc)
}

/// A scenario's plausibility warnings, on stderr.
fn print_warnings(sc: &Scenario) {
    for w in sc.warnings() {
        errln!("warning: {w}");
    }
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

/// Fail early if a file cannot be created at `path` (see
/// [`crate::io::atomic_file::check_writable`]: nothing is created under `path`).
pub fn check_writable(path: &Path) -> anyhow::Result<()> {
    crate::io::atomic_file::check_writable(path)
}
