//! `garcia-twin bench`: the speed figures of docs/speed.md.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::load_scenario;
use crate::sim::scenario::Scenario;
use crate::studies::bench::{self, RunCase};

#[derive(Debug, Clone, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    /// `sweep`: the sweep figures (parallel efficiency, per-run overhead, peak memory).
    #[command(subcommand)]
    pub what: Option<BenchWhat>,
    /// Scenario to time [default: scenarios/paper_table1.toml].
    pub scenario: Option<PathBuf>,
    /// Repetitions of each measurement (the best is reported).
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub repeat: u32,
}

#[derive(Debug, Clone, clap::Subcommand)]
pub enum BenchWhat {
    /// Sweeps: runs/s on 1 and 2 threads, overhead per run, peak memory of 1,000 vs 10,000 runs.
    Sweep(super::sweep::BenchSweepArgs),
}

pub(super) fn cmd_bench(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    if let Some(BenchWhat::Sweep(s)) = &a.what {
        return super::sweep::cmd_bench_sweep(s);
    }
    if cfg!(debug_assertions) {
        eprintln!(
            "warning: a debug build; run `cargo run --release -- bench` for figures that mean something"
        );
    }
    let sc = load_scenario(a.scenario.as_deref(), None, None)?;
    println!(
        "scenario {} ({} s simulated), best of {}",
        sc.name,
        sc.duration,
        a.repeat.max(1)
    );

    print_runs(&sc, a.repeat)?;
    print_physics(&sc, a.repeat)?;
    print_studies(&sc)?;
    Ok(ExitCode::SUCCESS)
}

/// The whole runs: kinematic (continuous and sampled), the twin with and
/// without a recording.
fn print_runs(sc: &Scenario, repeat: u32) -> anyhow::Result<()> {
    let t = bench::time_run(sc, RunCase::KinematicContinuous, repeat)?;
    println!(
        "  kinematic, continuous (RK4 at {} s):  {:8.2} ms  {:7.0}× real time",
        sc.env.physics_dt,
        t * 1e3,
        sc.duration / t
    );
    let t = bench::time_run(sc, RunCase::KinematicSampled, repeat)?;
    println!(
        "  kinematic, sampled:                   {:8.2} ms  {:7.0}× real time",
        t * 1e3,
        sc.duration / t
    );

    let t_twin = bench::time_run(sc, RunCase::Twin, repeat)?;
    println!(
        "  twin, no recording:                   {:8.2} ms  {:7.0}× real time",
        t_twin * 1e3,
        sc.duration / t_twin
    );
    let (t_rec, size) = bench::time_recording(sc, repeat)?;
    println!(
        "  twin, recording to .rrd:              {:8.2} ms  {:7.0}× real time  (ratio {:.2}, file {:.1} MB)",
        t_rec * 1e3,
        sc.duration / t_rec,
        t_rec / t_twin,
        size as f64 / 1e6
    );
    Ok(())
}

/// The physics step (twin, bare rapier, coasting body, cloned twin) and the
/// cost of building a twin.
fn print_physics(sc: &Scenario, repeat: u32) -> anyhow::Result<()> {
    let st = bench::physics_step(sc, repeat)?;
    let us = |t: f64| t * 1e6;
    println!(
        "  physics step: twin {:.2} µs, bare rapier {:.2} µs  (ratio {:.2}; fastest of {} interleaved chunks of {} steps)",
        us(st.twin_s),
        us(st.bare_s),
        st.twin_s / st.bare_s,
        st.chunks,
        st.chunk
    );
    println!(
        "  physics step against the bare body moving at the twin's speed, accessed each step as the twin does: {:.2} µs  (ratio {:.2}: the twin's own cost)",
        us(st.coasting_s),
        st.twin_s / st.coasting_s
    );

    println!(
        "  physics step of a cloned twin (a snapshot): {:.2} µs  (ratio {:.2} to the twin's)",
        us(st.snapshot_s),
        st.snapshot_s / st.original_s
    );
    let counts = [1, 8, 64];
    let per = bench::fleet_world_step(sc, &counts, repeat)?;
    println!(
        "  fleet in one rapier world, per robot-step: {}  (64 robots {:.2}× one; target ≤ 1.5×)",
        counts
            .iter()
            .zip(&per)
            .map(|(n, t)| format!("{n} robots {:.2} µs", us(*t)))
            .collect::<Vec<_>>()
            .join(", "),
        per[2] / per[0]
    );
    let [t_compile, t_start, t_clone, t_stepper] = bench::construction(sc, 200)?;
    println!(
        "  twin model compile {:.1} µs, state start {:.1} µs, state clone {:.1} µs, stepper {:.1} µs  (fastest of 200; a physics step {:.2} µs)",
        us(t_compile),
        us(t_start),
        us(t_clone),
        us(t_stepper),
        us(st.twin_s)
    );
    Ok(())
}

/// The studies, once each: a calibration, an import and the controller comparison.
fn print_studies(sc: &Scenario) -> anyhow::Result<()> {
    // Calibration: four parameters on a 60 s log, the fast path against the
    // exhaustive one on the same log (once each: they take seconds).
    let [f, e] = bench::calibration(sc)?;
    println!(
        "  calibrate 4 parameters, 60 s log, {} s segments: fast {:.2} s CPU, {:.2} s wall; exhaustive {:.2} s CPU, {:.2} s wall  (CPU ratio {:.2}; {} and {} evaluations of {} segments, {} threads; replay error {:.2} → {:.2} mm and {:.2} mm)",
        bench::CALIBRATION_HORIZON,
        f.cpu_s,
        f.wall_s,
        e.cpu_s,
        e.wall_s,
        e.cpu_s / f.cpu_s,
        f.cal.evaluations,
        e.cal.evaluations,
        f.cal.segments,
        rayon::current_num_threads(),
        f.cal.before.rms_position_m * 1e3,
        f.cal.after.rms_position_m * 1e3,
        e.cal.after.rms_position_m * 1e3
    );

    // import mrclam on a robot's 15 minutes (the target: ≤ 2 s).
    let (t, [poses, commands]) = bench::import_mrclam(bench::IMPORT_SECONDS, 3)?;
    println!(
        "  import mrclam, {} min of one robot:     {:8.2} s  ({poses} poses, {commands} commands, best of 3)",
        bench::IMPORT_SECONDS / 60,
        t
    );

    // The comparison of every controller over the shipped set on the twin, once.
    let (cmp, t) = bench::comparison(Some(crate::interrupt::install()))?;
    let runs: u32 = cmp.iter().map(|c| c.seeds * c.rows.len() as u32).sum();
    println!(
        "  compare, {} controllers × scenarios/compare ({runs} runs) on the twin: {:8.2} s",
        cmp.first().map_or(0, |c| c.rows.len()),
        t
    );
    Ok(())
}
