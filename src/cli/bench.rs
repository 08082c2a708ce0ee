//! `garcia-twin bench`: the speed figures of docs/speed.md.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use super::load_scenario;
use crate::io::rrd::scenario_meta;
use crate::sim::scenario::{ControlRate, Scenario};
use crate::sim::{self, Model, RunOptions, Trace};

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
    use crate::sim::plant::Plant;
    if let Some(BenchWhat::Sweep(s)) = &a.what {
        return super::sweep::cmd_bench_sweep(s);
    }
    if cfg!(debug_assertions) {
        eprintln!(
            "warning: a debug build; run `cargo run --release -- bench` for figures that mean something"
        );
    }
    let sc = load_scenario(a.scenario.as_deref(), None, None)?;
    // A run that fails is an error naming the scenario and the model, not a panic.
    let best = |f: &mut dyn FnMut() -> anyhow::Result<()>| -> anyhow::Result<f64> {
        let mut best = f64::INFINITY;
        for _ in 0..a.repeat.max(1) {
            let t = Instant::now();
            f()?;
            best = best.min(t.elapsed().as_secs_f64());
        }
        Ok(best)
    };
    let run_with = |sc: &Scenario, model: Model, obs: &mut dyn sim::Observer| {
        sim::run(sc, model, RunOptions::default(), obs)
            .map(drop)
            .map_err(|e| anyhow::anyhow!("bench: the {model:?} run of {}: {e}", sc.name))
    };
    println!(
        "scenario {} ({} s simulated), best of {}",
        sc.name,
        sc.duration,
        a.repeat.max(1)
    );

    let mut continuous = sc.clone();
    continuous.control_rate = ControlRate::Continuous;
    let t = best(&mut || run_with(&continuous, Model::Kinematic, &mut Trace::default()))?;
    println!(
        "  kinematic, continuous (RK4 at {} s):  {:8.2} ms  {:7.0}× real time",
        sc.env.physics_dt,
        t * 1e3,
        sc.duration / t
    );
    let t = best(&mut || run_with(&sc, Model::Kinematic, &mut Trace::default()))?;
    println!(
        "  kinematic, sampled:                   {:8.2} ms  {:7.0}× real time",
        t * 1e3,
        sc.duration / t
    );

    let t_twin = best(&mut || run_with(&sc, Model::Dynamic, &mut Trace::default()))?;
    println!(
        "  twin, no recording:                   {:8.2} ms  {:7.0}× real time",
        t_twin * 1e3,
        sc.duration / t_twin
    );
    let dir = std::env::temp_dir().join(format!("garcia-twin-bench-{}", std::process::id()));
    let file = dir.join("bench.rrd");
    let mut size = 0;
    let t_rec = best(&mut || {
        let meta = scenario_meta(&sc, Model::Dynamic);
        let mut rec =
            crate::io::rrd::Recorder::create(&meta, &[crate::io::rrd::Sink::File(file.clone())])?;
        let mut tr = Trace::default();
        run_with(&sc, Model::Dynamic, &mut sim::Tee(&mut tr, &mut rec))?;
        rec.finish()?;
        size = std::fs::metadata(&file).map_or(0, |m| m.len());
        Ok(())
    });
    let _ = std::fs::remove_dir_all(&dir);
    let t_rec = t_rec?;
    println!(
        "  twin, recording to .rrd:              {:8.2} ms  {:7.0}× real time  (ratio {:.2}, file {:.1} MB)",
        t_rec * 1e3,
        sc.duration / t_rec,
        t_rec / t_twin,
        size as f64 / 1e6
    );

    // One physics step of the twin (contacts, motors, inner loop, rapier)
    // against a bare rapier step of the same body and colliders, timed in
    // interleaved chunks of 500 steps and taking each one's fastest chunk:
    // on a shared machine the two see the same load.
    let steps = sc.clock().steps_in(sc.duration).max(1);
    let cmd = crate::sim::plant::PlantCommand {
        v: 0.0,
        omega: 0.0,
        wheel_speeds: [4.0, 5.0],
    };
    let chunk = 500u64;
    let chunks = (steps / chunk).max(1) * u64::from(a.repeat.max(1));
    let mut tw = crate::sim::plant::twin::Twin::new(&sc.robot, &sc.env, sc.initial_pose)?;
    tw.set_command(&cmd);
    // A snapshot of it (a new, primed rapier pipeline over the cloned sets).
    let mut snap = tw.clone();
    let mut bare =
        crate::sim::plant::twin::bare_rapier_step_world(&sc.robot, &sc.env, sc.initial_pose)?;
    // The same body coasting at the twin's speed under these commands (r ω̄,
    // r Δω / B) and touched every step as the twin touches it.
    let r = sc.robot.geometry.wheel_radius;
    let (v, w) = (
        r * 4.5,
        r * (cmd.wheel_speeds[1] - cmd.wheel_speeds[0]) / sc.robot.geometry.wheel_separation,
    );
    let mut coasting =
        crate::sim::plant::twin::bare_rapier_step_world(&sc.robot, &sc.env, sc.initial_pose)?
            .driven(v, w);
    let (mut t_step, mut t_bare, mut t_coast) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut t_snap = f64::INFINITY;
    let time = |f: &mut dyn FnMut(), best: &mut f64| {
        let t = Instant::now();
        f();
        *best = best.min(t.elapsed().as_secs_f64());
    };
    for _ in 0..chunks {
        time(&mut || (0..chunk).for_each(|_| tw.step()), &mut t_step);
        time(&mut || (0..chunk).for_each(|_| bare.step()), &mut t_bare);
        time(
            &mut || (0..chunk).for_each(|_| coasting.step()),
            &mut t_coast,
        );
    }
    // The snapshot's step against the twin's, in their own interleaved chunks
    // (the three-way figures above stay comparable with earlier builds').
    let mut t_orig = f64::INFINITY;
    for _ in 0..chunks {
        time(&mut || (0..chunk).for_each(|_| tw.step()), &mut t_orig);
        time(&mut || (0..chunk).for_each(|_| snap.step()), &mut t_snap);
    }
    std::hint::black_box((tw.pose(), bare.pose(), coasting.pose(), snap.pose()));
    let us = |t: f64| t / chunk as f64 * 1e6;
    println!(
        "  physics step: twin {:.2} µs, bare rapier {:.2} µs  (ratio {:.2}; fastest of {chunks} interleaved chunks of {chunk} steps)",
        us(t_step),
        us(t_bare),
        t_step / t_bare
    );
    println!(
        "  physics step against the bare body moving at the twin's speed, accessed each step as the twin does: {:.2} µs  (ratio {:.2}: the twin's own cost)",
        us(t_coast),
        t_step / t_coast
    );

    println!(
        "  physics step of a cloned twin (a snapshot): {:.2} µs  (ratio {:.2} to the twin's)",
        us(t_snap),
        t_snap / t_orig
    );
    // What a twin costs to make: compiling its model (validation, loads,
    // the rapier world's recipe), starting a state on it, cloning a state.
    let model = std::sync::Arc::new(crate::sim::plant::twin::TwinModel::compile(
        &sc.robot,
        &sc.env,
        &crate::sim::plant::twin::CompileOptions::default(),
    )?);
    let start = crate::sim::plant::twin::TwinStart::Moving {
        pose: sc.initial_pose,
        v,
        omega: w,
    };
    let n = 200;
    let mut t_compile = f64::INFINITY;
    let mut t_start = f64::INFINITY;
    let mut t_clone = f64::INFINITY;
    for _ in 0..n {
        let t = Instant::now();
        let m = crate::sim::plant::twin::TwinModel::compile(
            &sc.robot,
            &sc.env,
            &crate::sim::plant::twin::CompileOptions::default(),
        )?;
        t_compile = t_compile.min(t.elapsed().as_secs_f64());
        std::hint::black_box(&m);
        let t = Instant::now();
        let st = crate::sim::plant::twin::TwinState::new(&model, start)?;
        t_start = t_start.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let cl = st.clone();
        t_clone = t_clone.min(t.elapsed().as_secs_f64());
        std::hint::black_box((st.pose(), cl.pose()));
    }
    println!(
        "  twin model compile {:.1} µs, state start {:.1} µs, state clone {:.1} µs  (fastest of {n}; a physics step {:.2} µs)",
        t_compile * 1e6,
        t_start * 1e6,
        t_clone * 1e6,
        us(t_step)
    );

    // Calibration: four parameters on a 60 s log (once: it takes seconds).
    let (log, model, params) = crate::studies::calibrate::bench_case(&sc)?;
    let t = Instant::now();
    let (cal, _) = crate::studies::calibrate::calibrate(
        std::slice::from_ref(&log),
        &model,
        &params,
        crate::studies::calibrate::Options::default(),
    )?;
    println!(
        "  calibrate 4 parameters, 60 s log:     {:8.2} s  ({} evaluations of {} segments, {} threads; replay error {:.2} → {:.2} mm)",
        t.elapsed().as_secs_f64(),
        cal.evaluations,
        cal.segments,
        rayon::current_num_threads(),
        cal.before.rms_position_m * 1e3,
        cal.after.rms_position_m * 1e3
    );

    // The comparison of every controller over the shipped set on the twin, once.
    let t = Instant::now();
    let cmp = super::run_comparison(&super::CompareArgs::new(Vec::new()))?;
    let runs: u32 = cmp.iter().map(|c| c.seeds * c.rows.len() as u32).sum();
    println!(
        "  compare, {} controllers × scenarios/compare ({runs} runs) on the twin: {:8.2} s",
        cmp.first().map_or(0, |c| c.rows.len()),
        t.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
