//! The native vector environment behind `garcia_twin.gym`: N episodes of the
//! path-following task (`garcia_twin::sim::gym_task`) stepped in Rust on
//! several threads with the GIL released, actions read from and results
//! written into numpy arrays, with Gymnasium's NEXT_STEP autoreset and
//! per-episode randomisation of registry keys.

use std::path::PathBuf;
use std::sync::Arc;

use garcia_twin::model::geometry::Pose;
use garcia_twin::model::posterior::Posterior;
use garcia_twin::model::registry;
use garcia_twin::sim::controller::{ControlOutput, ControllerState, Law, LawOutput};
use garcia_twin::sim::gym_task::{ActionMode, PathFollow, StepSignals, TaskConfig, Weights};
use garcia_twin::sim::scenario::Scenario;
use garcia_twin::sim::trace::{Event, EventKind, Sample};
use garcia_twin::sim::{Observer, PlantKind, SimError, Trace};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray2};
use pyo3::exceptions::{PyFileNotFoundError, PyIndexError, PyKeyError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

use crate::document::Document;
use crate::scenario::PyScenario;
use crate::stepping::{Episode, EpisodeStart, stepping_rate, write_rrd};
use crate::team::Team;

/// One randomised key: drawn uniformly from [lo, hi] every episode.
#[derive(Debug, Clone)]
struct Draw {
    key: String,
    lo: f64,
    hi: f64,
    /// A whole-number key: the draw is rounded.
    integer: bool,
}

impl Draw {
    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        // 53 random bits: u uniform on [0, 1).
        let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        let x = self.lo + (self.hi - self.lo) * u;
        if self.integer { x.round() } else { x }
    }
}

/// The scenario of an episode: `doc` with each drawn value set at its key,
/// compiled. The one place the environment edits a scenario document.
fn compile_drawn(doc: &Document, draws: &[Draw], values: &[f64]) -> Result<Scenario, String> {
    let mut doc = doc.clone();
    for (d, &x) in draws.iter().zip(values) {
        let v = if d.integer {
            toml::Value::Integer(x as i64)
        } else {
            toml::Value::Float(x)
        };
        doc.set(&d.key, v).map_err(|e| e.to_string())?;
    }
    doc.compile().map_err(|e| e.to_string())
}

/// The scenario of an episode drawn from `posterior`: `doc` with each key
/// of the draw `values` written as a sweep's posterior design writes a
/// variant ([`Document::set_drawn`]), compiled.
fn compile_posterior_draw(
    doc: &Document,
    posterior: &Posterior,
    values: &[f64],
) -> Result<Scenario, String> {
    let mut doc = doc.clone();
    for (k, &x) in posterior.keys().iter().zip(values) {
        doc.set_drawn(k, x)
            .map_err(|e| format!("{}: {k}: {e}", doc.path.display()))?;
    }
    doc.compile().map_err(|e| e.to_string())
}

/// Bits of a posterior stream that number the episode; the sub-environment's
/// index (below 2²⁰) sits above them.
const EPISODE_BITS: u32 = 44;

/// The posterior's ChaCha8 stream of episode `episode` of sub-environment
/// `index`: (index << 44) | episode, so that sub-environment k draws the same
/// robots whatever the number of sub-environments and threads.
fn posterior_stream(index: u64, episode: u64) -> Result<u64, String> {
    if episode >> EPISODE_BITS != 0 {
        return Err(format!(
            "episode {episode}: a posterior numbers at most 2^{EPISODE_BITS} episodes per \
             sub-environment; reset with a new seed"
        ));
    }
    Ok((index << EPISODE_BITS) | episode)
}

/// Read and check a posterior file (`calibrate --out X.toml` writes
/// `X.posterior.toml`): a missing file is `FileNotFoundError`, an unreadable
/// one `OSError`, a malformed one `ValueError`, each naming the file.
fn load_posterior(path: &std::path::Path) -> PyResult<Posterior> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        let msg = format!("{}: cannot read the posterior: {e}", path.display());
        if e.kind() == std::io::ErrorKind::NotFound {
            PyFileNotFoundError::new_err(msg)
        } else {
            PyOSError::new_err(msg)
        }
    })?;
    Posterior::from_toml(path, &text).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The keyed random stream of episode `episode` of sub-environment `index`
/// under `seed`: ChaCha8 keyed by the three numbers, so any episode's draws
/// follow from them alone (not from how many came before, nor from the
/// threads).
fn episode_rng(seed: u64, index: u64, episode: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&index.to_le_bytes());
    key[16..24].copy_from_slice(&episode.to_le_bytes());
    key[24..].copy_from_slice(b"gt-gym\0\0");
    ChaCha8Rng::from_seed(key)
}

/// Why a sub-environment could not go on.
enum EnvError {
    /// A drawn scenario that does not compile (file, key, reason).
    Config(String),
    /// The run stopped (a non-finite pose).
    Sim(Arc<Scenario>, SimError),
}

/// Where every episode of one compiled scenario starts: the plant and the
/// shaper, the task's closest points and the teacher's first state. Built
/// once per compiled scenario (once in all without randomisation) and copied
/// at each reset, so that a reset costs a copy and not a world build and two
/// global closest-point searches.
struct Start {
    sc: Arc<Scenario>,
    episode: EpisodeStart,
    task: PathFollow,
    teacher: Option<Teacher>,
}

impl Start {
    fn new(sc: Arc<Scenario>, sh: &Shared) -> Result<Self, EnvError> {
        let episode = EpisodeStart::new(&sc, sh.model).map_err(|e| EnvError::Sim(sc.clone(), e))?;
        let task = PathFollow::new(&sc, sh.config.clone(), 1.0 / sh.rate_hz);
        let teacher = sh.teacher.then(|| {
            let law = sc.build_law();
            Teacher {
                law,
                state: law.initial_state(sc.path.as_ref(), sc.initial_pose, sc.initial_state),
                held: None,
            }
        });
        Ok(Self {
            sc,
            episode,
            task,
            teacher,
        })
    }
}

/// What every sub-environment shares: the task, the base scenario and the
/// randomisation.
struct Shared {
    base: Arc<Scenario>,
    /// The base scenario's start, when no key is randomised.
    base_start: Option<Arc<Start>>,
    doc: Document,
    draws: Vec<Draw>,
    /// `randomize="FILE.posterior.toml"`: each episode's keys drawn from it.
    posterior: Option<Posterior>,
    model: PlantKind,
    rate_hz: f64,
    config: TaskConfig,
    seed: u64,
    keep_trace: bool,
    teacher: bool,
}

/// Rows into the episode's trace (when kept) and the step's collisions.
struct StepSink<'a> {
    trace: Option<&'a mut Trace>,
    collided: bool,
}

impl Observer for StepSink<'_> {
    fn sample(&mut self, s: &Sample) {
        if let Some(t) = self.trace.as_deref_mut() {
            t.sample(s);
        }
    }
    fn event(&mut self, e: &Event) {
        self.collided |= e.kind() == EventKind::Collision;
        if let Some(t) = self.trace.as_deref_mut() {
            t.event(e);
        }
    }
}

/// The scenario's own law run alongside the episode, for its commands
/// (`law_actions()`): its state integrated over each hold as `LawRunner`
/// does ([`ControllerState::advance`]), whatever the agent sends.
#[derive(Clone, Copy)]
struct Teacher {
    law: Law,
    state: ControllerState,
    held: Option<LawOutput>,
}

/// One sub-environment.
struct Sub {
    index: u64,
    sc: Arc<Scenario>,
    ep: Episode,
    task: PathFollow,
    /// The wheel speeds of the held command (the kinematic plant's wheels).
    wheels_cmd: [f64; 2],
    /// The number of the episode running, and of the next one.
    episode: u64,
    next_episode: u64,
    drawn: Vec<f64>,
    /// Terminated or truncated at the last step: the next step resets.
    done: bool,
    teacher: Option<Teacher>,
    law_action: [f64; 2],
    // The last step's results.
    reward: f64,
    terminated: bool,
    truncated: bool,
    code: i8,
    clipped: bool,
    cross_track: f64,
    progress: f64,
}

impl Sub {
    fn new(sh: &Shared, index: u64, obs: &mut [f64]) -> Result<Self, EnvError> {
        let start = match &sh.base_start {
            Some(s) => s.clone(),
            None => Arc::new(Start::new(sh.base.clone(), sh)?),
        };
        let ep = start
            .episode
            .begin(&start.sc, sh.rate_hz, 0, false)
            .map_err(|e| EnvError::Sim(start.sc.clone(), e))?;
        let mut s = Self {
            index,
            task: start.task.clone(),
            sc: start.sc.clone(),
            ep,
            wheels_cmd: [0.0; 2],
            episode: 0,
            next_episode: 0,
            drawn: Vec::new(),
            done: false,
            teacher: None,
            law_action: [0.0; 2],
            reward: 0.0,
            terminated: false,
            truncated: false,
            code: 0,
            clipped: false,
            cross_track: 0.0,
            progress: 0.0,
        };
        s.reset(sh, obs)?;
        Ok(s)
    }

    /// Start the next episode: draw, compile, place the robot, observe.
    fn reset(&mut self, sh: &Shared, obs: &mut [f64]) -> Result<(), EnvError> {
        let mut rng = episode_rng(sh.seed, self.index, self.next_episode);
        let sensor_seed = rng.next_u64();
        let sc = match &sh.posterior {
            Some(p) => {
                let stream =
                    posterior_stream(self.index, self.next_episode).map_err(EnvError::Config)?;
                let draw = p.draw_at(sh.seed, stream);
                self.drawn = draw.map_err(|e| EnvError::Config(e.to_string()))?;
                Some(compile_posterior_draw(&sh.doc, p, &self.drawn))
            }
            None => {
                self.drawn = sh.draws.iter().map(|d| d.draw(&mut rng)).collect();
                (!sh.draws.is_empty()).then(|| compile_drawn(&sh.doc, &sh.draws, &self.drawn))
            }
        };
        let start = match (&sh.base_start, sc) {
            (Some(s), _) => s.clone(),
            (None, sc) => {
                let sc = sc.unwrap_or_else(|| Ok((*sh.base).clone()));
                Arc::new(Start::new(Arc::new(sc.map_err(EnvError::Config)?), sh)?)
            }
        };
        let sc = start.sc.clone();
        start
            .episode
            .restart(&mut self.ep, &sc, sh.rate_hz, sensor_seed, sh.keep_trace)
            .map_err(|e| EnvError::Sim(sc.clone(), e))?;
        self.task = start.task.clone();
        self.wheels_cmd = [0.0; 2];
        self.teacher = start.teacher;
        self.sc = sc;
        self.episode = self.next_episode;
        self.next_episode += 1;
        self.done = false;
        (self.reward, self.terminated, self.truncated, self.code) = (0.0, false, false, 0);
        (self.clipped, self.progress) = (false, 0.0);
        self.at_update(obs);
        self.cross_track = garcia_twin::sim::gym_task::path_frame_errors(
            self.sc.path.as_ref(),
            self.task.theta_true(),
            self.ep.plant.as_plant().pose(),
        )[1];
        Ok(())
    }

    /// At an update: the observation, and the law's command if it runs.
    fn at_update(&mut self, obs: &mut [f64]) {
        let sc = &*self.sc;
        let plant = self.ep.plant.as_plant();
        let wheels = plant.wheels().map_or(self.wheels_cmd, |w| w.speed);
        let measured = self.ep.state.measured();
        self.task.observe(sc, measured, wheels, obs);
        if let Some(tc) = &mut self.teacher {
            let t = self.ep.state.t();
            let (v_d, v_d_dot) = sc.speed.at(t);
            let out = tc
                .law
                .evaluate(sc.path.as_ref(), tc.state, measured, v_d, v_d_dot);
            tc.state.theta = out.theta;
            tc.held = Some(out);
            self.law_action =
                self.task
                    .limits()
                    .normalise(self.task.config().action, sc, out.v, out.omega);
        }
    }

    /// One step with the normalised action `a` (checked finite), NEXT_STEP
    /// autoreset: after a done step this one resets and ignores `a`.
    fn step(&mut self, sh: &Shared, a: [f64; 2], obs: &mut [f64]) -> Result<(), EnvError> {
        if self.done {
            return self.reset(sh, obs);
        }
        let sc = self.sc.clone();
        let err = |e: SimError| EnvError::Sim(sc.clone(), e);
        let (command, clipped) = self
            .task
            .limits()
            .command(sh.config.action, a)
            .expect("actions are checked finite before the step");
        let Episode {
            plant,
            state,
            shaper,
            trace,
            ..
        } = &mut self.ep;
        let (t, measured) = state.update_point().map_err(err)?;
        let v_d = sc.speed.at(t).0;
        let u = shaper
            .shape(
                &sc,
                t,
                measured,
                ControlOutput {
                    command,
                    signals: None,
                    warning: None,
                },
            )
            .map_err(err)?;
        self.wheels_cmd = u.command.wheel_speeds;
        let mut sink = StepSink {
            trace: sh.keep_trace.then_some(trace),
            collided: false,
        };
        state.apply(plant.as_plant_mut(), &u, &mut sink);
        let teacher = &mut self.teacher;
        let mut hold = |dt: f64| {
            if let Some(Teacher {
                state,
                held: Some(out),
                ..
            }) = teacher
            {
                state.advance(out, dt);
            }
        };
        let running = state
            .advance(plant.as_plant_mut(), &mut hold, None, &mut sink)
            .map_err(err)?;
        let p = plant.as_plant();
        let outcome = self.task.judge(
            &sc,
            &StepSignals {
                truth: p.pose(),
                collided: sink.collided,
                loads: p
                    .wheels()
                    .map(|w| [w.normal_load[0], w.normal_load[1], w.caster_load]),
                v_d,
            },
        );
        self.reward = outcome.reward;
        self.progress = outcome.progress;
        self.cross_track = outcome.cross_track;
        self.terminated = outcome.terminated.is_some();
        self.code = outcome.terminated.map_or(0, |t| t.code());
        self.truncated = !running || self.ep.state.finished();
        self.clipped = clipped;
        self.done = self.terminated || self.truncated;
        self.at_update(obs);
        Ok(())
    }
}

/// The threads that step the sub-environments: a [`Team`] of the calling
/// thread and `threads − 1` workers. Each member has a home block of the
/// sub-environments, the same at every call, which it takes from the front;
/// a member done with its own block takes the others' from their backs.
///
/// Why home blocks: a sub-environment then mostly frees on the thread it
/// allocated on (glibc's arenas are per thread) and finds its state in that
/// core's cache; taking from the others' backs balances the episodes that
/// reset at a step and a worker that starts late. Results do not depend on
/// which thread ran what: every sub-environment steps on its own state from
/// its own keyed random stream.
struct Workers {
    team: Team,
}

/// The untaken part `[front, back)` of a block, both ends in one word so
/// that the owner (front) and the thieves (back) take each item once.
struct Block(std::sync::atomic::AtomicU64);

impl Block {
    fn new(front: usize, back: usize) -> Self {
        Self(std::sync::atomic::AtomicU64::new(
            ((back as u64) << 32) | front as u64,
        ))
    }

    /// The next item from the front (`true`) or the back, if any is left.
    fn take(&self, front: bool) -> Option<usize> {
        use std::sync::atomic::Ordering::{AcqRel, Acquire};
        let mut v = self.0.load(Acquire);
        // Each failed exchange means another thread took an item: at most
        // as many retries as the block has items.
        loop {
            let (f, b) = (v & 0xFFFF_FFFF, v >> 32);
            if f >= b {
                return None;
            }
            let (next, item) = if front {
                ((b << 32) | (f + 1), f)
            } else {
                (((b - 1) << 32) | f, b - 1)
            };
            match self.0.compare_exchange_weak(v, next, AcqRel, Acquire) {
                Ok(_) => return Some(item as usize),
                Err(now) => v = now,
            }
        }
    }
}

impl Workers {
    fn new(threads: usize) -> PyResult<Self> {
        if threads == 0 || threads > 1024 {
            return Err(PyValueError::new_err(format!(
                "`num_threads`: must be a whole number between 1 and 1024, got {threads}"
            )));
        }
        let team = Team::new(threads)
            .map_err(|e| PyOSError::new_err(format!("cannot start {threads} threads: {e}")))?;
        Ok(Self { team })
    }

    /// `f` of every item, in order.
    fn map<I: Send, R: Send>(&self, items: Vec<I>, f: impl Fn(I) -> R + Sync) -> Vec<R> {
        use std::sync::Mutex;
        let n = items.len();
        let blocks = self.team.size().min(n);
        if blocks <= 1 {
            return items.into_iter().map(f).collect();
        }
        let items: Vec<Mutex<Option<I>>> = items.into_iter().map(|i| Mutex::new(Some(i))).collect();
        let out: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
        // Blocks of ⌈n/blocks⌉ or ⌊n/blocks⌋ items, in order.
        let mut start = 0;
        let cursors: Vec<Block> = (0..blocks)
            .map(|b| {
                let len = n / blocks + usize::from(b < n % blocks);
                start += len;
                Block::new(start - len, start)
            })
            .collect();
        let run = |i: usize| {
            let item = items[i].lock().unwrap_or_else(|e| e.into_inner()).take();
            if let Some(item) = item {
                *out[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(f(item));
            }
        };
        let work = |home: usize| {
            while let Some(i) = cursors[home].take(true) {
                run(i);
            }
            for d in 1..blocks {
                while let Some(i) = cursors[(home + d) % blocks].take(false) {
                    run(i);
                }
            }
        };
        self.team.run(&|member| {
            if member < blocks {
                work(member)
            }
        });
        out.into_iter()
            .map(|r| {
                r.into_inner()
                    .unwrap_or_else(|e| e.into_inner())
                    .expect("every item was taken once and run")
            })
            .collect()
    }
}

/// N path-following episodes stepped together in Rust (the engine of
/// `garcia_twin.gym.VectorPathFollowEnv`; use that class).
#[pyclass(name = "VecPathFollow", module = "garcia_twin._native")]
pub struct PyVecPathFollow {
    sh: Shared,
    subs: Vec<Sub>,
    workers: Workers,
    obs_len: usize,
}

fn to_py_err(py: Python<'_>, e: EnvError) -> PyErr {
    match e {
        EnvError::Config(m) => PyValueError::new_err(m),
        EnvError::Sim(sc, e) => crate::run::simulation_error(py, &sc, &e, None),
    }
}

/// The first error of a parallel pass, by sub-environment index.
fn first_error(py: Python<'_>, results: Vec<Result<(), EnvError>>) -> PyResult<()> {
    match results.into_iter().find_map(|r| r.err()) {
        Some(e) => Err(to_py_err(py, e)),
        None => Ok(()),
    }
}

/// The task of the constructor's arguments `action`, `lookahead`,
/// `off_path_limit` and `weights`, checked.
pub(crate) fn task_config(
    action: &str,
    lookahead: Option<Vec<f64>>,
    off_path_limit: f64,
    weights: Option<&Bound<'_, PyDict>>,
) -> PyResult<TaskConfig> {
    let action = ActionMode::parse(action)
        .map_err(|why| PyValueError::new_err(format!("`action`: {why}")))?;
    let config = TaskConfig {
        action,
        lookahead: lookahead.unwrap_or_else(|| TaskConfig::default().lookahead),
        off_path_limit,
        weights: parse_weights(weights)?,
    };
    config
        .check()
        .map_err(|(field, why)| PyValueError::new_err(format!("`{field}`: {why}")))?;
    Ok(config)
}

/// The reward's weights: the defaults, with those `weights` names replaced.
fn parse_weights(weights: Option<&Bound<'_, PyDict>>) -> PyResult<Weights> {
    let mut w = Weights::default();
    if let Some(d) = weights {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let x: f64 = v
                .extract()
                .map_err(|_| PyValueError::new_err(format!("`weights.{k}`: must be a number")))?;
            match k.as_str() {
                "cross_track" => w.cross_track = x,
                "heading" => w.heading = x,
                "speed" => w.speed = x,
                _ => {
                    return Err(PyKeyError::new_err(format!(
                        "`weights`: unknown weight {k:?}; the weights are \"cross_track\", \"heading\" and \"speed\""
                    )));
                }
            }
        }
    }
    Ok(w)
}

/// `randomize`: a dict of ranges ([`parse_draws`]), or the path of a
/// posterior file (`str` or `os.PathLike`, made a `str` by `gym.py`) whose
/// mean must give a scenario that compiles (else the error names the key
/// now, not in the middle of training).
fn parse_randomize(
    scenario: &PyScenario,
    randomize: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Vec<Draw>, Option<Posterior>)> {
    let Some(r) = randomize else {
        return Ok((Vec::new(), None));
    };
    if let Ok(d) = r.cast::<PyDict>() {
        return Ok((parse_draws(scenario, Some(d))?, None));
    }
    let Ok(path) = r.extract::<PathBuf>() else {
        return Err(PyValueError::new_err(
            "`randomize`: a dict {key: (low, high)} or the path of a calibration's \
             FILE.posterior.toml",
        ));
    };
    let posterior = load_posterior(&path)?;
    let mean: Vec<f64> = posterior.mean().iter().copied().collect();
    compile_posterior_draw(&scenario.doc, &posterior, &mean).map_err(|e| {
        PyValueError::new_err(format!(
            "randomize: {}: its mean gives a bad scenario: {e}",
            path.display()
        ))
    })?;
    Ok((Vec::new(), Some(posterior)))
}

/// The randomised keys of `randomize` (key → (low, high)) in the order of
/// their keys, each a number of `scenario`, once; both ends of the ranges
/// compile (else the error names the key now, not in the middle of training).
fn parse_draws(
    scenario: &PyScenario,
    randomize: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<Draw>> {
    let mut draws = Vec::new();
    if let Some(r) = randomize {
        for (k, v) in r.iter() {
            let key: String = k.extract()?;
            scenario.doc.check_key(&key).map_err(PyKeyError::new_err)?;
            let Some(param) = registry::find(&key) else {
                return Err(PyValueError::new_err(format!(
                    "randomize[{key:?}]: not a number, so it cannot be drawn from a range"
                )));
            };
            let (lo, hi) = parse_range(&key, &v)?;
            draws.push(Draw {
                key,
                lo,
                hi,
                integer: param.integer,
            });
        }
    }
    // Drawn in the order of their keys, whatever the dict's order.
    draws.sort_by(|a, b| a.key.cmp(&b.key));
    if draws.windows(2).any(|w| w[0].key == w[1].key) {
        return Err(PyValueError::new_err("randomize: a key is given twice"));
    }
    for end in [0, 1] {
        let values: Vec<f64> = draws
            .iter()
            .map(|d| if end == 0 { d.lo } else { d.hi })
            .collect();
        compile_drawn(&scenario.doc, &draws, &values).map_err(|e| {
            PyValueError::new_err(format!(
                "randomize: the {} end of the ranges gives a bad scenario: {e}",
                if end == 0 { "low" } else { "high" }
            ))
        })?;
    }
    Ok(draws)
}

/// `(lo, hi)` of a randomised key.
fn parse_range(key: &str, v: &Bound<'_, PyAny>) -> PyResult<(f64, f64)> {
    let (lo, hi): (f64, f64) = v.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "randomize[{key:?}]: must be a pair (low, high) of numbers"
        ))
    })?;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(PyValueError::new_err(format!(
            "randomize[{key:?}]: must be finite with low ≤ high, got ({}, {})",
            garcia_twin::error::fmt_value(lo),
            garcia_twin::error::fmt_value(hi)
        )));
    }
    Ok((lo, hi))
}

impl PyVecPathFollow {
    /// `f(sub, shared, its row of obs, its arg)` for every sub-environment on
    /// the workers, the GIL released; the first error, if any.
    fn for_each_sub<A: Send>(
        &mut self,
        py: Python<'_>,
        obs: &mut PyReadwriteArray2<'_, f64>,
        args: Vec<A>,
        f: impl Fn(&mut Sub, &Shared, &mut [f64], A) -> Result<(), EnvError> + Sync,
    ) -> PyResult<()> {
        let out = obs
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let (sh, workers) = (&self.sh, &self.workers);
        let items = self
            .subs
            .iter_mut()
            .zip(out.chunks_mut(self.obs_len))
            .zip(args)
            .collect();
        let results = py.detach(|| workers.map(items, |((s, o), a)| f(s, sh, o, a)));
        first_error(py, results)
    }

    fn check_obs(&self, obs: &mut PyReadwriteArray2<'_, f64>) -> PyResult<()> {
        let shape = obs.as_array().shape().to_vec();
        if shape != [self.subs.len(), self.obs_len] {
            return Err(PyValueError::new_err(format!(
                "the observation buffer has shape {shape:?}, not ({}, {})",
                self.subs.len(),
                self.obs_len
            )));
        }
        Ok(())
    }

    fn column<'py, T: numpy::Element + Copy>(
        &self,
        py: Python<'py>,
        f: impl Fn(&Sub) -> T,
    ) -> Bound<'py, PyArray1<T>> {
        PyArray1::from_vec(py, self.subs.iter().map(f).collect())
    }

    fn sub(&self, index: usize) -> PyResult<&Sub> {
        self.subs.get(index).ok_or_else(|| {
            PyIndexError::new_err(format!(
                "sub-environment {index} does not exist (there are {})",
                self.subs.len()
            ))
        })
    }
}

#[pymethods]
impl PyVecPathFollow {
    #[new]
    #[pyo3(signature = (scenario, num_envs, model="twin", action="twist", lookahead=None, off_path_limit=0.5, weights=None, randomize=None, num_threads=None, seed=None, keep_trace=false, teacher=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: &PyScenario,
        num_envs: usize,
        model: &str,
        action: &str,
        lookahead: Option<Vec<f64>>,
        off_path_limit: f64,
        weights: Option<&Bound<'_, PyDict>>,
        randomize: Option<&Bound<'_, PyAny>>,
        num_threads: Option<usize>,
        seed: Option<u64>,
        keep_trace: bool,
        teacher: bool,
    ) -> PyResult<Self> {
        if num_envs == 0 || num_envs > 1 << 20 {
            return Err(PyValueError::new_err(format!(
                "`num_envs`: must be a whole number between 1 and 1048576, got {num_envs}"
            )));
        }
        let model = crate::parse_model(model)?;
        let config = task_config(action, lookahead, off_path_limit, weights)?;
        let base = scenario.model();
        let rate_hz = stepping_rate(&base)?;
        let (draws, posterior) = parse_randomize(scenario, randomize)?;
        let threads = num_threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        let workers = Workers::new(threads)?;
        let mut sh = Shared {
            seed: seed.unwrap_or(base.seed),
            base_start: None,
            base,
            doc: scenario.doc.clone(),
            draws,
            posterior,
            model,
            rate_hz,
            config,
            keep_trace,
            teacher,
        };
        if sh.draws.is_empty() && sh.posterior.is_none() {
            let start = Start::new(sh.base.clone(), &sh).map_err(|e| to_py_err(py, e))?;
            sh.base_start = Some(Arc::new(start));
        }
        let obs_len = sh.config.obs_len();
        // Each sub-environment is built on the thread that will step it.
        let subs = py.detach(|| {
            workers
                .map((0..num_envs as u64).collect(), |i| {
                    let mut o = vec![0.0; obs_len];
                    let mut s = Sub::new(&sh, i, &mut o)?;
                    // Construction is not an episode: reset() starts episode 0.
                    s.next_episode = 0;
                    Ok(s)
                })
                .into_iter()
                .collect::<Result<Vec<_>, EnvError>>()
        });
        let subs = subs.map_err(|e| to_py_err(py, e))?;
        Ok(Self {
            sh,
            subs,
            workers,
            obs_len,
        })
    }

    /// Reset every sub-environment into `obs` (shape (num_envs, obs_len)).
    /// With `seed`, the episodes are numbered from 0 again under that seed;
    /// without, the next episode of each goes on.
    #[pyo3(signature = (obs, seed=None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        mut obs: PyReadwriteArray2<'_, f64>,
        seed: Option<u64>,
    ) -> PyResult<()> {
        self.check_obs(&mut obs)?;
        if let Some(s) = seed {
            self.sh.seed = s;
            for sub in &mut self.subs {
                sub.next_episode = 0;
            }
        }
        let all = vec![(); self.subs.len()];
        self.for_each_sub(py, &mut obs, all, |s, sh, o, ()| s.reset(sh, o))
    }

    /// Reset only the sub-environments where `mask` is true (Gymnasium's
    /// `reset_mask`; an adapter to same-step autoreset calls it for the
    /// ones just done), writing their rows of `obs`; the other rows and
    /// sub-environments are left as they are.
    fn reset_mask(
        &mut self,
        py: Python<'_>,
        mask: PyReadonlyArray1<'_, bool>,
        mut obs: PyReadwriteArray2<'_, f64>,
    ) -> PyResult<()> {
        self.check_obs(&mut obs)?;
        let m = mask.as_array().to_vec();
        if m.len() != self.subs.len() {
            return Err(PyValueError::new_err(format!(
                "the reset mask has {} entries, not {}",
                m.len(),
                self.subs.len()
            )));
        }
        self.for_each_sub(
            py,
            &mut obs,
            m,
            |s, sh, o, on| {
                if on { s.reset(sh, o) } else { Ok(()) }
            },
        )
    }

    /// Step every sub-environment with its row of `actions` (shape
    /// (num_envs, 2), each in [−1, 1]; outside it is clipped, NaN is a
    /// ValueError), writing the observations into `obs`; rewards,
    /// terminations and truncations are then in `rewards()`, `terminated()`,
    /// `truncated()`. NEXT_STEP autoreset: a sub-environment done at the
    /// last step is reset by this one, its action ignored.
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f64>,
    ) -> PyResult<()> {
        self.check_obs(&mut obs)?;
        let n = self.subs.len();
        let shape = actions.as_array().shape().to_vec();
        if shape != [n, 2] {
            return Err(PyValueError::new_err(format!(
                "actions have shape {shape:?}, not ({n}, 2)"
            )));
        }
        let a = actions.as_array();
        let acts: Vec<[f64; 2]> = (0..n).map(|i| [a[[i, 0]], a[[i, 1]]]).collect();
        if let Some((i, x)) = acts
            .iter()
            .enumerate()
            .find(|(i, x)| !self.subs[*i].done && x.iter().any(|c| !c.is_finite()))
        {
            return Err(PyValueError::new_err(format!(
                "the action of sub-environment {i} is ({}, {}): actions must be finite numbers in [−1, 1]",
                x[0], x[1]
            )));
        }
        self.for_each_sub(py, &mut obs, acts, |s, sh, o, a| s.step(sh, a, o))
    }

    /// The last step's rewards [m].
    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.reward)
    }

    /// The last step's terminations.
    fn terminated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.column(py, |s| s.terminated)
    }

    /// The last step's truncations (the scenario's duration reached).
    fn truncated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.column(py, |s| s.truncated)
    }

    /// Why each episode terminated at the last step: 0 not, 1 off the path,
    /// 2 a collision, 3 a tipped contact.
    fn termination<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i8>> {
        self.column(py, |s| s.code)
    }

    /// Whether the last step clipped each action into [−1, 1].
    fn clipped<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.column(py, |s| s.clipped)
    }

    /// The true cross-track error at the last step's end [m].
    fn cross_track<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.cross_track)
    }

    /// The last step's progress along the path Δs [m].
    fn progress<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.progress)
    }

    /// The number of each sub-environment's running episode (0 after a
    /// seeded reset).
    fn episodes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        self.column(py, |s| s.episode)
    }

    /// Simulated time of each episode [s].
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.ep.state.t())
    }

    /// The randomised keys, in the order of `drawn()`'s columns (a
    /// posterior's in its file's order).
    fn keys(&self) -> Vec<String> {
        match &self.sh.posterior {
            Some(p) => p.keys(),
            None => self.sh.draws.iter().map(|d| d.key.clone()).collect(),
        }
    }

    /// The posterior of `randomize="FILE.posterior.toml"` as (keys, mean,
    /// covariance), SI units; `None` without one.
    #[allow(clippy::type_complexity)]
    fn posterior(&self) -> Option<(Vec<String>, Vec<f64>, Vec<Vec<f64>>)> {
        let p = self.sh.posterior.as_ref()?;
        let c = p.covariance();
        let rows = (0..c.nrows())
            .map(|i| c.row(i).iter().copied().collect())
            .collect();
        Some((p.keys(), p.mean().iter().copied().collect(), rows))
    }

    /// The values drawn for the running episodes, shape (num_envs, len(keys())).
    fn drawn<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let k = self.keys().len();
        let flat: Vec<f64> = self.subs.iter().flat_map(|s| s.drawn.clone()).collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([self.subs.len(), k])?
            .into_any())
    }

    /// The normalised action the scenario's own law commands at this update
    /// (shape (num_envs, 2); needs `teacher=True`; not clipped).
    fn law_actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        if !self.sh.teacher {
            return Err(PyValueError::new_err(
                "law_actions() needs the environment built with teacher=True",
            ));
        }
        let flat: Vec<f64> = self.subs.iter().flat_map(|s| s.law_action).collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([self.subs.len(), 2])?
            .into_any())
    }

    /// True poses (x, y, ψ), shape (num_envs, 3).
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self
            .subs
            .iter()
            .flat_map(|s| {
                let p: Pose = s.ep.plant.as_plant().pose();
                [p.x, p.y, p.psi]
            })
            .collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([self.subs.len(), 3])?
            .into_any())
    }

    /// Lateral slip speed at each wheel at this update [m/s], shape
    /// (num_envs, 2) (zeros on the kinematic plant).
    fn lateral_slip<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self
            .subs
            .iter()
            .flat_map(|s| {
                s.ep.plant
                    .as_plant()
                    .wheels()
                    .map_or([0.0; 2], |w| w.slip_lateral)
            })
            .collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([self.subs.len(), 2])?
            .into_any())
    }

    /// Length of an observation.
    #[getter]
    fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Number of sub-environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.subs.len()
    }

    /// Threads that step the sub-environments (the caller's among them).
    #[getter]
    fn num_threads(&self) -> usize {
        self.workers.team.size()
    }

    /// The control period T [s] (one step).
    #[getter]
    fn period(&self) -> f64 {
        1.0 / self.sh.rate_hz
    }

    /// The scenario's duration [s] (the truncation).
    #[getter]
    fn duration(&self) -> f64 {
        self.sh.base.duration
    }

    /// The seed of the episodes' draws.
    #[getter]
    fn seed(&self) -> u64 {
        self.sh.seed
    }

    /// (v_max [m/s], ω_max [rad/s], w_max [rad/s]), the action scales.
    #[getter]
    fn limits(&self) -> (f64, f64, f64) {
        let l = self.subs[0].task.limits();
        (l.v_max, l.omega_max, l.wheel_max)
    }

    /// `n + 1` points (x, y) of the path over its span, for drawing.
    fn path_points(&self, n: usize) -> Vec<(f64, f64)> {
        let path = self.sh.base.path.as_ref();
        let (lo, hi) = garcia_twin::model::reference_path::span(path);
        garcia_twin::model::reference_path::sample(path, lo, hi, n.clamp(1, 100_000))
            .into_iter()
            .map(|(_, p)| (p.x, p.y))
            .collect()
    }

    /// The arena's obstacles as polygons (lists of (x, y)), for drawing.
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for o in &self.sh.base.env.arena.obstacles {
            let pts: Vec<(f64, f64)> = o.outline(48).iter().map(|p| (p[0], p[1])).collect();
            l.append(pts)?;
        }
        Ok(l)
    }

    /// The robot's footprint (length, width [m]) and axle-to-nose distance [m].
    fn footprint(&self) -> (f64, f64, f64) {
        let g = &self.sh.base.robot.geometry;
        (g.length, g.width, g.axle_to_nose)
    }

    /// Write the running episode of sub-environment `index` (its rows so
    /// far; needs `keep_trace=True`) to an `.rrd` file with the command
    /// line's blueprint.
    fn record(&self, py: Python<'_>, index: usize, path: PathBuf) -> PyResult<()> {
        if !self.sh.keep_trace {
            return Err(PyValueError::new_err(
                "record() needs the environment built with keep_trace=True",
            ));
        }
        let sub = self.sub(index)?;
        let meta = garcia_twin::io::rrd::scenario_meta(&sub.sc, self.sh.model);
        let trace = &sub.ep.trace;
        py.detach(|| write_rrd(&meta, trace, &path))
            .map_err(|e| PyOSError::new_err(format!("cannot record to {}: {e}", path.display())))
    }

    fn __repr__(&self) -> String {
        format!(
            "VecPathFollow({:?}, num_envs={}, model={:?}, threads={})",
            self.sh.base.name,
            self.subs.len(),
            self.sh.model.name(),
            self.workers.team.size()
        )
    }
}

/// The paper scenario of the source tree the package was built from
/// (`scenarios/paper_table1.toml`).
#[pyfunction]
pub fn default_scenario_path() -> PathBuf {
    garcia_twin::sim::scenario::default_scenario_path()
}
