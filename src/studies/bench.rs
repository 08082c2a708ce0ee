//! The benchmark suite of `garcia-twin bench` and `bench sweep` (the figures
//! of docs/speed.md): each measurement is a function that returns its
//! figures, so that a program can time the twin as the command line does; the
//! command line prints them as they come.
//!
//! Times are wall-clock seconds, the best of `repeat` repetitions where a
//! measurement repeats (the least disturbed by other load on the machine).
//! Compare figures as ratios measured side by side in one run.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::Context;
use rapier2d_f64::math::Vector;

use crate::io::rrd::{Recorder, Sink, scenario_meta};
use crate::io::run_log::mrclam;
use crate::model::geometry::Pose;
use crate::model::robot::Robot;
use crate::sim::closed_loop::{PlantKind, RunOptions};
use crate::sim::plant::kinematic::unicycle_exact;
use crate::sim::plant::twin::{
    CompileOptions, RapierWorld, TwinEnv, TwinModel, TwinRobot, TwinStart, TwinStepper,
    WorldRobots, WorldTemplate,
};
use crate::sim::plant::{Plant, PlantCommand};
use crate::sim::scenario::{ControlRate, Scenario};
use crate::sim::trace::{Observer, Tee, Trace};
use crate::studies::calibrate::{self, Calibration};
use crate::studies::compare::{self, CompareOptions, ScenarioComparison};
use crate::studies::sweep::results::{ResultsWriter, Schema};
use crate::studies::sweep::{self, JobOptions, Plan, Record, Row, Shard, Spec, Status};

/// The fastest of `repeat` (at least one) calls of `f` \[s\].
pub fn best_of(repeat: u32, f: &mut dyn FnMut() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// `sim::run` of `sc` on `model`; a run that fails is an error naming the
/// scenario and the plant (in words, not the type's variant), not a panic.
fn run_with(sc: &Scenario, model: PlantKind, obs: &mut dyn Observer) -> anyhow::Result<()> {
    let plant = match model {
        PlantKind::Twin => "twin",
        PlantKind::Kinematic => "kinematic",
    };
    crate::sim::run(sc, model, RunOptions::default(), obs)
        .map(drop)
        .map_err(|e| anyhow::anyhow!("bench: the {plant} run of {}: {e}", sc.name))
}

/// The runs `bench` times on a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunCase {
    /// The kinematic plant with the controller inside its RK4 right-hand side.
    KinematicContinuous,
    /// The kinematic plant in the sampled loop, at the scenario's rate.
    KinematicSampled,
    /// The physics twin, no recording.
    Twin,
}

/// The best time of `repeat` runs of `sc` as `case` says, the rows kept in memory \[s\].
pub fn time_run(sc: &Scenario, case: RunCase, repeat: u32) -> anyhow::Result<f64> {
    match case {
        RunCase::KinematicContinuous => {
            let mut continuous = sc.clone();
            continuous.control_rate = ControlRate::Continuous;
            best_of(repeat, &mut || {
                run_with(&continuous, PlantKind::Kinematic, &mut Trace::default())
            })
        }
        RunCase::KinematicSampled => best_of(repeat, &mut || {
            run_with(sc, PlantKind::Kinematic, &mut Trace::default())
        }),
        RunCase::Twin => best_of(repeat, &mut || {
            run_with(sc, PlantKind::Twin, &mut Trace::default())
        }),
    }
}

/// The best time of `repeat` twin runs of `sc` recorded to an .rrd file in a
/// temporary directory \[s\], and the file's size \[bytes\].
pub fn time_recording(sc: &Scenario, repeat: u32) -> anyhow::Result<(f64, u64)> {
    let dir = std::env::temp_dir().join(format!("garcia-twin-bench-{}", std::process::id()));
    let file = dir.join("bench.rrd");
    let mut size = 0;
    let t_rec = best_of(repeat, &mut || {
        let meta = scenario_meta(sc, PlantKind::Twin);
        let mut rec = Recorder::create(&meta, &[Sink::File(file.clone())])?;
        let mut tr = Trace::default();
        run_with(sc, PlantKind::Twin, &mut Tee(&mut tr, &mut rec))?;
        rec.finish()?;
        size = std::fs::metadata(&file).map_or(0, |m| m.len());
        Ok(())
    });
    let _ = std::fs::remove_dir_all(&dir);
    Ok((t_rec?, size))
}

/// One physics step of the twin against bare rapier steps of the same body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTimes {
    /// The twin's step (contacts, motors, inner loop, rapier) \[s\].
    pub twin_s: f64,
    /// A bare rapier step of the same body and colliders \[s\].
    pub bare_s: f64,
    /// A bare step of the body coasting at the twin's speed, touched every
    /// step as the twin touches it \[s\].
    pub coasting_s: f64,
    /// A step of a cloned twin (a snapshot: a new, primed rapier pipeline
    /// over the cloned sets) \[s\], and of the original in the same
    /// interleaved chunks \[s\].
    pub snapshot_s: f64,
    /// The original twin's step, timed against the snapshot's \[s\].
    pub original_s: f64,
    /// Chunks timed, each of [`StepTimes::chunk`] steps.
    pub chunks: u64,
    /// Steps per chunk.
    pub chunk: u64,
}

/// The physics step of the twin on `sc` against a bare rapier step, timed
/// in interleaved chunks of 500 steps and taking each one's fastest chunk:
/// on a shared machine the three see the same load.
pub fn physics_step(sc: &Scenario, repeat: u32) -> anyhow::Result<StepTimes> {
    let steps = sc.clock().steps_in(sc.duration).max(1);
    let cmd = PlantCommand {
        v: 0.0,
        omega: 0.0,
        wheel_speeds: [4.0, 5.0],
    };
    let chunk = 500u64;
    let chunks = (steps / chunk).max(1) * u64::from(repeat.max(1));
    let mut tw = crate::sim::plant::twin::Twin::new(&sc.robot, &sc.env, sc.initial_pose)?;
    tw.set_command(&cmd);
    let mut snap = tw.clone();
    let mut bare = BareRapier::new(&sc.robot, &sc.env, sc.initial_pose)?;
    // The same body coasting at the twin's speed under these commands (r ω̄,
    // r Δω / B) and touched every step as the twin touches it.
    let r = sc.robot.geometry.wheel_radius;
    let (v, w) = (
        r * 4.5,
        r * (cmd.wheel_speeds[1] - cmd.wheel_speeds[0]) / sc.robot.geometry.wheel_separation,
    );
    let mut coasting = BareRapier::new(&sc.robot, &sc.env, sc.initial_pose)?.driven(v, w);
    let (mut t_step, mut t_bare, mut t_coast) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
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
    let (mut t_orig, mut t_snap) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..chunks {
        time(&mut || (0..chunk).for_each(|_| tw.step()), &mut t_orig);
        time(&mut || (0..chunk).for_each(|_| snap.step()), &mut t_snap);
    }
    std::hint::black_box((tw.pose(), bare.pose(), coasting.pose(), snap.pose()));
    let per = |t: f64| t / chunk as f64;
    Ok(StepTimes {
        twin_s: per(t_step),
        bare_s: per(t_bare),
        coasting_s: per(t_coast),
        snapshot_s: per(t_snap),
        original_s: per(t_orig),
        chunks,
        chunk,
    })
}

/// `n` twins of one model in one rapier world, driven on circles (wheel
/// set-points 4 and 5 rad/s) from a grid 2 m apart (circles of 0.8 m radius:
/// no contact), as a fleet steps them ([`TwinStepper::step_robots`]).
struct FleetWorld {
    model: TwinModel,
    robots: Vec<TwinRobot>,
}

impl WorldRobots for FleetWorld {
    fn count(&self) -> usize {
        self.robots.len()
    }
    fn robot(&mut self, i: usize) -> (&TwinModel, &mut TwinRobot) {
        (&self.model, &mut self.robots[i])
    }
}

/// Time per robot-step \[s\] of each count of `counts` robots in one rapier
/// world (the twin's physics step of every robot, one rapier step), fastest
/// of interleaved chunks of 500 steps (`repeat` rounds of 4 chunks each).
pub fn fleet_world_step(sc: &Scenario, counts: &[usize], repeat: u32) -> anyhow::Result<Vec<f64>> {
    let mut worlds = Vec::new();
    for &n in counts {
        let model = TwinModel::compile(&sc.robot, &sc.env, &CompileOptions::default())?;
        let side = (n as f64).sqrt().ceil() as usize;
        let poses: Vec<Pose> = (0..n)
            .map(|i| Pose::new(2.0 * (i % side) as f64, 2.0 * (i / side) as f64, 0.0))
            .collect();
        let layout: Vec<_> = poses.iter().map(|&p| (model.world(), p)).collect();
        let (mut rw, stepper) = model.world().build_fleet(&layout)?;
        let cmd = PlantCommand {
            v: 0.0,
            omega: 0.0,
            wheel_speeds: [4.0, 5.0],
        };
        let mut robots = Vec::with_capacity(n);
        for (i, &p) in poses.iter().enumerate() {
            let chassis = rw.chassis[i];
            let mut r = TwinRobot::start(&model, &mut rw, chassis, TwinStart::AtRest(p))?;
            r.set_command(&model, &cmd);
            robots.push(r);
        }
        worlds.push((FleetWorld { model, robots }, rw, stepper));
    }
    let chunk = 500;
    let mut best = vec![f64::INFINITY; counts.len()];
    for _ in 0..4 * repeat.max(1) {
        for ((fw, rw, stepper), b) in worlds.iter_mut().zip(&mut best) {
            let params = *fw.model.world().params();
            let t = Instant::now();
            for _ in 0..chunk {
                stepper.step_robots(&params, rw, fw);
            }
            *b = b.min(t.elapsed().as_secs_f64() / (chunk * fw.robots.len()) as f64);
        }
    }
    std::hint::black_box(
        worlds
            .iter()
            .map(|w| w.0.robots[0].pose())
            .collect::<Vec<_>>(),
    );
    Ok(best)
}

/// What a twin costs to make, fastest of `n` \[s\]: compiling its model
/// (validation, loads, the rapier world's recipe), starting a state on it,
/// cloning a state, and making a stepper (priming rapier's pipeline).
pub fn construction(sc: &Scenario, n: u32) -> anyhow::Result<[f64; 4]> {
    use crate::sim::plant::twin::{CompileOptions, TwinModel, TwinStart, TwinState};
    let model = TwinModel::compile(&sc.robot, &sc.env, &CompileOptions::default())?;
    let start = TwinStart::Moving {
        pose: sc.initial_pose,
        v: 0.2,
        omega: 0.1,
    };
    let [mut t_compile, mut t_start, mut t_clone, mut t_stepper] = [f64::INFINITY; 4];
    for _ in 0..n.max(1) {
        let t = Instant::now();
        let m = TwinModel::compile(&sc.robot, &sc.env, &CompileOptions::default())?;
        t_compile = t_compile.min(t.elapsed().as_secs_f64());
        std::hint::black_box(&m);
        let t = Instant::now();
        let st = TwinState::new(&model, start)?;
        t_start = t_start.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let cl = st.clone();
        t_clone = t_clone.min(t.elapsed().as_secs_f64());
        std::hint::black_box((st.pose(), cl.pose()));
        let t = Instant::now();
        let stepper = TwinStepper::for_model(&model);
        t_stepper = t_stepper.min(t.elapsed().as_secs_f64());
        std::hint::black_box(&stepper);
    }
    Ok([t_compile, t_start, t_clone, t_stepper])
}

/// Segment length of the calibration bench \[s\]: on its 60 s log, more
/// segments than the fast path's warm start takes
/// ([`calibrate::fast::WARM_START_SEGMENTS`]), so that both paths do their work.
pub const CALIBRATION_HORIZON: f64 = 1.0;

/// This process's CPU time so far, user and system, over all its threads
/// \[s\] (`getrusage`): on a shared machine the work done, which wall time is not.
pub fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes only into the zeroed struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return f64::NAN;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(u.ru_utime) + secs(u.ru_stime)
}

/// A calibration of the bench and what it cost.
#[derive(Debug, Clone)]
pub struct TimedCalibration {
    /// The report.
    pub cal: Calibration,
    /// Wall time \[s\].
    pub wall_s: f64,
    /// CPU time, user and system, all threads \[s\] ([`cpu_seconds`]).
    pub cpu_s: f64,
}

/// Calibrating four parameters on a 60 s log of `sc` on a perturbed twin
/// ([`calibrate::bench_case`]) in [`CALIBRATION_HORIZON`] segments, once by
/// the fast path and once by the exhaustive one (the default), side by side.
pub fn calibration(sc: &Scenario) -> anyhow::Result<[TimedCalibration; 2]> {
    let (log, model, params) = calibrate::bench_case(sc)?;
    let run = |exhaustive: bool| -> anyhow::Result<TimedCalibration> {
        let opts = calibrate::Options {
            horizon: CALIBRATION_HORIZON,
            exhaustive,
            ..calibrate::Options::default()
        };
        let (t, c) = (Instant::now(), cpu_seconds());
        let (cal, _) = calibrate::calibrate(std::slice::from_ref(&log), &model, &params, opts)?;
        Ok(TimedCalibration {
            cal,
            wall_s: t.elapsed().as_secs_f64(),
            cpu_s: cpu_seconds() - c,
        })
    };
    Ok([run(false)?, run(true)?])
}

/// Seconds of one robot that [`import_mrclam`] times: MRCLAM's 15 minutes.
pub const IMPORT_SECONDS: u32 = 900;

/// `import mrclam` on `seconds` of one robot in the dataset's layout (a
/// unicycle on arcs, ground truth every 16 ms, commands every 10 ms, Unix
/// stamps; written once to a scratch folder), read and written as the CSV
/// log, the best of `repeat`: the time \[s\] and the rows read.
pub fn import_mrclam(seconds: u32, repeat: u32) -> anyhow::Result<(f64, [usize; 2])> {
    let dir = std::env::temp_dir().join(format!("garcia-twin-bench-mrclam-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let result = (|| {
        write_mrclam_robot(&dir, seconds)?;
        let out = dir.join("robot1.csv");
        let mut rows = [0, 0];
        let t = best_of(repeat, &mut || {
            let imp = mrclam::import(&dir, 1, mrclam::Window::default())?;
            mrclam::write_csv(&out, &imp)?;
            rows = imp.report.rows_read;
            Ok(())
        })?;
        Ok((t, rows))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// Robot 1's two `.dat` files of `seconds` in `dir`: (v, ω) changing every
/// 2 s within MRCLAM's range, the pose on the unicycle's exact arcs
/// ([`unicycle_exact`], a millisecond at a time).
fn write_mrclam_robot(dir: &Path, seconds: u32) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    const EPOCH_MS: i64 = 1_248_444_175_103;
    let stamp = |ms: i64| format!("{}.{:03}", (EPOCH_MS + ms) / 1000, (EPOCH_MS + ms) % 1000);
    let command = |ms: i64| {
        let k = (ms / 2000) as usize;
        (
            [0.086, 0.05, 0.0, 0.07][k % 4],
            [0.3, -0.45, 0.5, 0.0, -0.2][k % 5],
        )
    };
    let (mut gt, mut od) = (String::new(), String::new());
    let mut p = Pose::new(0.0, 0.0, 0.0);
    let end = i64::from(seconds) * 1000;
    for ms in 0..=end {
        let (v, w) = command(ms);
        if ms % 10 == 0 {
            writeln!(od, "{}\t{v}\t{w}", stamp(ms))?;
        }
        if ms % 16 == 0 {
            // The plant's pose is wrapped into (−π, π], as Vicon prints it.
            writeln!(gt, "{}\t{}\t{}\t{}", stamp(ms), p.x, p.y, p.psi)?;
        }
        p = unicycle_exact(p, v, w, 1e-3);
    }
    let [gt_path, od_path] = mrclam::stream_files(dir, 1);
    std::fs::write(&gt_path, gt).with_context(|| format!("cannot write {}", gt_path.display()))?;
    std::fs::write(&od_path, od).with_context(|| format!("cannot write {}", od_path.display()))?;
    Ok(())
}

/// Every controller over the shipped comparison set ([`compare::DEFAULT_DIR`])
/// on the twin, once, on the current rayon pool: the comparison and its time \[s\].
pub fn comparison(
    stop: Option<&'static AtomicBool>,
) -> anyhow::Result<(Vec<ScenarioComparison>, f64)> {
    let t = Instant::now();
    let files = compare::compare_files(&[])?;
    let opts = CompareOptions {
        controllers: crate::sim::controller::ControllerKind::ALL.to_vec(),
        model: PlantKind::Twin,
        seeds: None,
        settle_tol: crate::sim::metrics::DEFAULT_SETTLE_TOL,
        keep_traces: false,
        stop,
    };
    let cmp = compare::compare(&files, &opts, &|_| {})?;
    Ok((cmp, t.elapsed().as_secs_f64()))
}

/// The sweep benchmark's working directory and its sweep: `runs` seeds of the
/// paper scenario on the twin, no recording. The directory (under the
/// system's temporary directory) is removed when this is dropped.
pub struct SweepBench {
    dir: PathBuf,
    /// The scenario swept.
    pub base: PathBuf,
    /// The expanded sweep.
    pub plan: Plan,
    /// Its number of runs.
    pub runs: u64,
}

/// Where the time of one sweep run goes, outside the simulation and in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOverheads {
    /// The simulation of one run \[s\].
    pub simulation_s: f64,
    /// Building the run's scenario from the plan \[s\].
    pub variant_s: f64,
    /// Its metrics \[s\].
    pub metrics_s: f64,
    /// Writing its Parquet row \[s\].
    pub row_s: f64,
}

impl RunOverheads {
    /// Everything outside the simulation \[s\].
    pub fn outside_s(&self) -> f64 {
        self.variant_s + self.metrics_s + self.row_s
    }
}

/// The peak memory of a kinematic sweep run as a child process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakMemory {
    /// Runs of the sweep (a k1 × k2 grid, at least the runs asked for).
    pub runs: u64,
    /// Peak resident memory \[KiB\].
    pub kib: u64,
    /// Wall time of the child \[s\].
    pub wall_s: f64,
}

impl SweepBench {
    /// The sweep of `runs` (≥ 1) twin runs, written into a fresh temporary directory.
    pub fn new(runs: u64) -> anyhow::Result<Self> {
        let dir =
            std::env::temp_dir().join(format!("garcia-twin-bench-sweep-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let base = crate::sim::scenario::default_scenario_path();
        let file = dir.join("twin.toml");
        crate::io::atomic_file::write(
            &file,
            format!(
                "base = {:?}\nmodels = [\"dynamic\"]\nseeds = {}\n",
                base.display().to_string(),
                runs
            ),
        )?;
        let plan = Plan::expand(Spec::load(&file)?)?;
        Ok(Self {
            dir,
            base,
            plan,
            runs,
        })
    }

    /// Runs per second of the whole job on `threads` workers, Parquet file included.
    pub fn throughput(&self, threads: usize) -> anyhow::Result<f64> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .context("cannot start worker threads")?;
        let out = self.dir.join(format!("out-{threads}"));
        let t = Instant::now();
        pool.install(|| {
            sweep::run_to_dir(
                &self.plan,
                &JobOptions {
                    out: &out,
                    shard: Shard::default(),
                    resume: false,
                    record: Record::None,
                    stop: None,
                    progress: None,
                    on_start: None,
                    threads,
                },
            )
        })?;
        let dt = t.elapsed().as_secs_f64();
        Ok(self.runs as f64 / dt)
    }

    /// The parts of a run outside the simulation, each timed on its own,
    /// against the simulation (the mean of 3 to 10 runs).
    pub fn overheads(&self) -> anyhow::Result<RunOverheads> {
        let sc = self.plan.scenario(0)?;
        let n_sim = self.runs.clamp(3, 10);
        let mut trace = Trace::default();
        let t = Instant::now();
        for _ in 0..n_sim {
            trace = Trace::default();
            crate::sim::run(&sc, PlantKind::Twin, RunOptions::default(), &mut trace)?;
        }
        let t_sim = t.elapsed().as_secs_f64() / n_sim as f64;
        let n = 200;
        let t = Instant::now();
        for _ in 0..n {
            std::hint::black_box(self.plan.scenario(0)?);
        }
        let t_build = t.elapsed().as_secs_f64() / n as f64;
        let t = Instant::now();
        let mut summary = None;
        for _ in 0..20 {
            summary = Some(crate::sim::metrics::summarize(
                "dynamic",
                sc.path.as_ref(),
                &sc.speed,
                &trace.samples,
                self.plan.spec.settle_tol,
                None,
            ));
        }
        let t_metrics = t.elapsed().as_secs_f64() / 20.0;
        let row = Row {
            run: 0,
            variant: 0,
            values: Vec::new(),
            model: PlantKind::Twin,
            seed: 0,
            status: Status::Ok,
            error: None,
            summary,
            real_time_factor: Some(1.0),
            wall_s: 1.0,
        };
        let schema = Schema::for_plan(&self.plan);
        let mut w =
            ResultsWriter::create(&self.dir.join("rows.parquet"), schema.clone(), &[], 5000)?;
        let rows = 5000u64;
        let t = Instant::now();
        for i in 0..rows {
            let mut r = row.clone();
            r.run = i;
            w.push(schema.record(&r))?;
        }
        w.finish(&[])?;
        let t_row = t.elapsed().as_secs_f64() / rows as f64;
        Ok(RunOverheads {
            simulation_s: t_sim,
            variant_s: t_build,
            metrics_s: t_metrics,
            row_s: t_row,
        })
    }

    /// The peak memory of a kinematic sweep of about `runs` variants (a k1 ×
    /// k2 grid). `measure(sweep_file, out_dir)` runs the sweep on 2 threads
    /// in a process of its own and returns that process's peak resident
    /// memory \[KiB\] (the command line runs itself as a child: Linux
    /// reports a process's peak in /proc).
    pub fn peak_memory(
        &self,
        runs: u64,
        measure: &dyn Fn(&Path, &Path) -> anyhow::Result<u64>,
    ) -> anyhow::Result<PeakMemory> {
        // A kinematic grid of `runs` variants: k1 × k2.
        let n1 = 100.min(runs);
        let n2 = runs.div_ceil(n1);
        let f = self.dir.join(format!("kin-{runs}.toml"));
        crate::io::atomic_file::write(
            &f,
            format!(
                "base = {:?}\nmodels = [\"kinematic\"]\n[[axis]]\nkey = \"duration\"\nvalues = [10.0]\n[[axis]]\nkey = \"controller.gains.k1\"\nlinspace = [0.5, 3.0, {n1}]\n[[axis]]\nkey = \"controller.gains.k2\"\nlinspace = [0.5, 3.0, {n2}]\n",
                self.base.display().to_string()
            ),
        )?;
        let t = Instant::now();
        let kib = measure(&f, &self.dir.join(format!("kin-{runs}")))?;
        Ok(PeakMemory {
            runs: n1 * n2,
            kib,
            wall_s: t.elapsed().as_secs_f64(),
        })
    }
}

impl Drop for SweepBench {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The same body and colliders as the twin, stepped by rapier alone (no wheel
/// contacts, motors or inner loop): the baseline for the twin's step cost.
pub struct BareRapier {
    template: WorldTemplate,
    world: RapierWorld,
    stepper: TwinStepper,
    /// Touch the body mutably every step (see [`BareRapier::driven`]).
    driven: bool,
}

impl BareRapier {
    /// The twin's rapier world (same body, colliders and `dt`) for stepping alone.
    pub fn new(robot: &Robot, env: &TwinEnv, initial: Pose) -> anyhow::Result<Self> {
        let template = WorldTemplate::new(robot, env)?;
        let (world, stepper) = template.build(initial)?;
        Ok(BareRapier {
            template,
            world,
            stepper,
            driven: false,
        })
    }

    /// One rapier step (after touching the body, if [`BareRapier::driven`]).
    pub fn step(&mut self) {
        if self.driven {
            // What a body driven by impulses costs rapier: its bookkeeping of
            // a body touched through the public API (no impulse here).
            let rb = &mut self.world.bodies[self.world.chassis[0].body];
            rb.apply_impulse(Vector::ZERO, false);
        }
        self.stepper
            .step_world(self.template.params(), &mut self.world);
    }

    /// The same world with the body coasting at forward speed `v` [m/s] and
    /// yaw rate `omega` [rad/s] and, every step, accessed mutably as the twin
    /// does to apply its impulses (rapier then re-checks the body: its
    /// islands, colliders and solver caches). The twin's own cost is its step
    /// over this one.
    pub fn driven(mut self, v: f64, omega: f64) -> Self {
        self.driven = true;
        let w = &mut self.world;
        let rb = &mut w.bodies[w.chassis[0].body];
        let pos = *rb.position();
        let heading = pos.rotation.transform_vector(Vector::X);
        let linvel = heading * v + (rb.center_of_mass() - pos.translation).perp() * omega;
        rb.set_linvel(linvel, true);
        rb.set_angvel(omega, true);
        self
    }

    /// The chassis' pose.
    pub fn pose(&self) -> Pose {
        let b = &self.world.bodies[self.world.chassis[0].body];
        let p = b.position();
        Pose::new(p.translation.x, p.translation.y, p.rotation.angle())
    }
}
