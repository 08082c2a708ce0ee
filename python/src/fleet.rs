//! Fleets from Python: `Fleet` (a scenario file with `[[robots]]`),
//! `run()` on it (`FleetRunResult`), `FleetSim` (stepped) and the native
//! environment behind `garcia_twin.multiagent` (`FleetPathFollow`). The
//! stepping is the library's `FleetState`; the task is
//! `garcia_twin::sim::fleet_task`.

use std::path::PathBuf;
use std::sync::Arc;

use garcia_twin::sim::controller::ControlOutput;
use garcia_twin::sim::fleet::Fleet;
use garcia_twin::sim::fleet::metrics::{summarize, summary_json};
use garcia_twin::sim::fleet::run::{FleetState, run_fleet, start_events};
use garcia_twin::sim::fleet_task::{FleetStepError, FleetTask};
use garcia_twin::sim::{PlantKind, RunOptions, SimError, Trace};
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1};
use numpy::{PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::SimulationError;
use crate::control::parse_command;
use crate::run::{events_to_py, trace_columns};

/// A fleet scenario: several robots on one floor, their path parameters
/// synchronised (`garcia-twin run FILE` on a file with `[[robots]]`).
#[pyclass(name = "Fleet", module = "garcia_twin", frozen)]
pub struct PyFleet {
    pub(crate) fleet: Arc<Fleet>,
}

#[pymethods]
impl PyFleet {
    /// Read and check a fleet file; a bad one raises `ValueError` naming
    /// the file, the key and the reason.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        if !path.exists() {
            return Err(PyFileNotFoundError::new_err(format!(
                "{}: no such scenario file",
                path.display()
            )));
        }
        let fleet = Fleet::load(&path).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self {
            fleet: Arc::new(fleet),
        })
    }

    /// The fleet's name.
    #[getter]
    fn name(&self) -> String {
        self.fleet.name.clone()
    }

    /// The file it came from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.fleet.source.clone()
    }

    /// The robots' names, in the file's order (the graph's indices).
    #[getter]
    fn robots(&self) -> Vec<String> {
        self.fleet.robots.iter().map(|r| r.name.clone()).collect()
    }

    /// The simulated time [s].
    #[getter]
    fn duration(&self) -> f64 {
        self.fleet.duration()
    }

    /// The controllers' common rate [Hz].
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.fleet.control_hz
    }

    /// k_c [1/s], the coordination gain.
    #[getter]
    fn k_c(&self) -> f64 {
        self.fleet.k_c
    }

    fn __len__(&self) -> usize {
        self.fleet.len()
    }

    fn __repr__(&self) -> String {
        format!("Fleet({:?}, {} robots)", self.fleet.name, self.fleet.len())
    }
}

/// The error of a fleet that could not run: a setup the library refuses
/// (the twin plant, for now) is a `ValueError`, a run that stopped a
/// `SimulationError`, both with the command line's words.
fn fleet_error(fleet: &Fleet, e: &SimError) -> PyErr {
    let msg = format!("scenario {}: {e}", fleet.source.display());
    match e {
        // The command line's words; `--plant` is `model=` here.
        SimError::Setup(_) => PyValueError::new_err(format!("{msg} (from Python: model=...)")),
        _ => SimulationError::new_err(msg),
    }
}

/// A fleet run: its summary (the dict `garcia-twin run --json` prints on
/// a fleet) and each robot's trace and events.
#[pyclass(name = "FleetRunResult", module = "garcia_twin", frozen)]
pub struct FleetRunResult {
    summary_json: String,
    names: Vec<String>,
    traces: Vec<Trace>,
}

#[pymethods]
impl FleetRunResult {
    /// The summary: each robot's summary under `robots` and the fleet's
    /// `coordination_error_*`, distance and message keys, as `run --json`.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?
            .call_method1("loads", (&self.summary_json,))
    }

    /// Each robot's trace, by name: the `--csv` columns as numpy arrays.
    #[getter]
    fn traces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        traces_to_py(py, &self.names, &self.traces)
    }

    /// Each robot's events, by name (as `run()`'s).
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, t) in self.names.iter().zip(&self.traces) {
            d.set_item(n, events_to_py(py, &t.events)?)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("FleetRunResult({} robots)", self.names.len())
    }
}

/// `{name: {column: array}}` of every robot's rows.
fn traces_to_py<'py>(
    py: Python<'py>,
    names: &[String],
    traces: &[Trace],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (n, t) in names.iter().zip(traces) {
        let cols = PyDict::new(py);
        for (name, col) in trace_columns(&t.samples) {
            cols.set_item(name, numpy::PyArray1::from_vec(py, col))?;
        }
        d.set_item(n, cols)?;
    }
    Ok(d)
}

/// `run()` on a fleet: the library's `run_fleet` and fleet summary.
pub(crate) fn run_fleet_py(
    py: Python<'_>,
    f: &PyFleet,
    model: PlantKind,
    seed: Option<u64>,
    settle_tol: f64,
) -> PyResult<FleetRunResult> {
    let fleet = f.fleet.clone();
    let mut traces = vec![Trace::default(); fleet.len()];
    let opts = RunOptions {
        stop: None,
        fault_at: None,
        seed,
    };
    let end = py
        .detach(|| run_fleet(&fleet, model, opts, &mut traces))
        .map_err(|e| fleet_error(&fleet, &e))?;
    let s = summarize(&fleet, model.name(), &traces, &end, settle_tol);
    let v = summary_json(&fleet, model.name(), &s, None);
    Ok(FleetRunResult {
        summary_json: v.to_string(),
        names: robot_names(&fleet),
        traces,
    })
}

/// A fleet's state beside the model it borrows. The state borrows the
/// fleet for `'static` through the `Arc`, whose heap value never moves
/// and outlives it: `state` is declared first, so it is dropped first.
struct Stepper {
    state: FleetState<'static>,
    traces: Vec<Trace>,
    fleet: Arc<Fleet>,
}

impl Stepper {
    /// The fleet at t = 0 on `model`, the sensors seeded by `seed` (None:
    /// each robot's own).
    fn start(fleet: Arc<Fleet>, model: PlantKind, seed: Option<u64>) -> PyResult<Self> {
        // SAFETY: see the struct's note; the reference never leaves `Stepper`.
        let f: &'static Fleet = unsafe { &*Arc::as_ptr(&fleet) };
        let state = FleetState::start(f, model, seed).map_err(|e| fleet_error(&fleet, &e))?;
        let mut traces = vec![Trace::default(); fleet.len()];
        start_events(&fleet, model, &mut traces);
        Ok(Self {
            state,
            traces,
            fleet,
        })
    }

    /// The fleet: a borrow of the model the state holds.
    fn fleet(&self) -> &Fleet {
        &self.fleet
    }

    /// Back to t = 0 from the compiled model (nothing is read or compiled).
    fn restart(&mut self, model: PlantKind, seed: Option<u64>) -> PyResult<()> {
        // SAFETY: as in `start`; the old state is replaced, not kept.
        let f: &'static Fleet = unsafe { &*Arc::as_ptr(&self.fleet) };
        self.state = FleetState::start(f, model, seed).map_err(|e| fleet_error(f, &e))?;
        self.traces = vec![Trace::default(); f.len()];
        start_events(f, model, &mut self.traces);
        Ok(())
    }

    fn done(&self) -> bool {
        self.state.robots[0].lp.finished()
    }

    fn t(&self) -> f64 {
        self.state.robots[0].lp.t()
    }
}

/// A fleet stepped from Python, one control period per `step`.
///
/// `FleetSim(fleet, model="twin", seed=None)` (or `Sim(fleet, …)`) stands at
/// t = 0. `step()` runs every robot's coordinated law one control period, as
/// `run()` does; `step(commands)` sends robot i `commands[i]` — `(v, omega)`
/// or `Wheels(left, right)`, or None for its law's — instead. Each returns
/// the observation: one dict per robot.
#[pyclass(name = "FleetSim", module = "garcia_twin")]
pub struct PyFleetSim {
    model: PlantKind,
    seed: Option<u64>,
    st: Stepper,
}

impl PyFleetSim {
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        let fleet = self.st.fleet();
        for (r, m) in self.st.state.robots.iter().zip(&fleet.robots) {
            let d = PyDict::new(py);
            let plant = r.plant.as_plant();
            let (p, me) = (plant.pose(), r.lp.measured());
            d.set_item("name", &m.name)?;
            d.set_item("t", r.lp.t())?;
            d.set_item("pose", (p.x, p.y, p.psi))?;
            d.set_item("measured_pose", (me.x, me.y, me.psi))?;
            d.set_item("velocity", plant.velocity())?;
            d.set_item("theta", r.law.state.theta)?;
            d.set_item("eta", r.law.state.theta / m.theta_scale)?;
            d.set_item(
                "wheel_speeds",
                plant.wheels().map(|w| (w.speed[0], w.speed[1])),
            )?;
            d.set_item("done", self.st.done())?;
            l.append(d)?;
        }
        Ok(l)
    }
}

#[pymethods]
impl PyFleetSim {
    #[new]
    #[pyo3(signature = (fleet, model="twin", seed=None))]
    fn new(fleet: &PyFleet, model: &str, seed: Option<u64>) -> PyResult<Self> {
        let model = crate::parse_model(model)?;
        let st = Stepper::start(fleet.fleet.clone(), model, seed)?;
        Ok(Self { model, seed, st })
    }

    /// Back to t = 0 (the sensors seeded with `seed`, default the last one
    /// used); the model is not read or compiled again. The first observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyList>> {
        if seed.is_some() {
            self.seed = seed;
        }
        self.st.restart(self.model, self.seed)?;
        self.observation(py)
    }

    /// One control period (see the class); stepping past the end raises
    /// `RuntimeError`.
    #[pyo3(signature = (commands=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        commands: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyList>> {
        if self.st.done() {
            return Err(PyRuntimeError::new_err(format!(
                "the run has ended at t = {:.3} s; call reset()",
                self.st.t()
            )));
        }
        let n = self.st.fleet().len();
        let mut cmds = Vec::with_capacity(n);
        if let Some(c) = commands {
            let items: Vec<Bound<'py, PyAny>> = c.try_iter()?.collect::<PyResult<_>>()?;
            if items.len() != n {
                return Err(PyValueError::new_err(format!(
                    "`commands`: one per robot ({n}), got {}",
                    items.len()
                )));
            }
            for (i, it) in items.iter().enumerate() {
                cmds.push(match it.is_none() {
                    true => None,
                    false => Some(parse_command(it, &format!("the command of robot {i}"))?),
                });
            }
        }
        let st = &mut self.st;
        let res = py.detach(|| {
            let fleet = st.fleet.clone();
            let mut adjust = |i: usize, out: &mut ControlOutput| {
                if let Some(Some(c)) = cmds.get(i) {
                    out.command = *c;
                }
            };
            let more = st
                .state
                .advance_with(&fleet, None, &mut st.traces, &mut adjust)?;
            if more && st.state.robots[0].lp.finished() {
                // The update at the end (t = duration), its row as a fleet
                // run writes it: the laws' commands, no period follows.
                st.state.advance(&fleet, None, &mut st.traces)?;
            }
            Ok(())
        });
        res.map_err(|e| fleet_error(self.st.fleet(), &e))?;
        self.observation(py)
    }

    /// The observation at the current update (what `step` returned last).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        self.observation(py)
    }

    /// Simulated time [s].
    #[getter]
    fn time(&self) -> f64 {
        self.st.t()
    }

    /// The fleet's duration is reached.
    #[getter(done)]
    fn is_done(&self) -> bool {
        self.st.done()
    }

    /// The robots' names.
    #[getter]
    fn robots(&self) -> Vec<String> {
        robot_names(self.st.fleet())
    }

    /// The rows so far, by robot name: the `--csv` columns as numpy arrays.
    #[getter]
    fn traces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        traces_to_py(py, &self.robots(), &self.st.traces)
    }

    fn __repr__(&self) -> String {
        format!(
            "FleetSim({:?}, model={:?}, t={:.3})",
            self.st.fleet().name,
            self.model.name(),
            self.st.t()
        )
    }
}

/// The native fleet environment of `garcia_twin.multiagent`: one agent per
/// robot, the task of `garcia_twin::sim::fleet_task`, stepped in Rust with
/// the GIL released, actions read from and results written into numpy
/// arrays.
#[pyclass(name = "FleetPathFollow", module = "garcia_twin._native")]
pub struct PyFleetEnv {
    model: PlantKind,
    seed: Option<u64>,
    keep_trace: bool,
    start_task: FleetTask,
    task: FleetTask,
    st: Stepper,
}

impl PyFleetEnv {
    fn check(&self, name: &str, shape: &[usize], want: &[usize]) -> PyResult<()> {
        if shape != want {
            return Err(PyValueError::new_err(format!(
                "`{name}` has shape {shape:?}, not {want:?}"
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl PyFleetEnv {
    #[new]
    #[pyo3(signature = (fleet, model="twin", action="twist", residual=false, lookahead=None, off_path_limit=0.5, weights=None, seed=None, keep_trace=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        fleet: &PyFleet,
        model: &str,
        action: &str,
        residual: bool,
        lookahead: Option<Vec<f64>>,
        off_path_limit: f64,
        weights: Option<&Bound<'_, PyDict>>,
        seed: Option<u64>,
        keep_trace: bool,
    ) -> PyResult<Self> {
        let model = crate::parse_model(model)?;
        let config = crate::env::task_config(action, lookahead, off_path_limit, weights)?;
        let st = Stepper::start(fleet.fleet.clone(), model, seed)?;
        let task = FleetTask::new(&fleet.fleet, &config, residual);
        Ok(Self {
            model,
            seed,
            keep_trace,
            start_task: task.clone(),
            task,
            st,
        })
    }

    /// Back to t = 0 (sensors seeded by `seed`, else as before), the first
    /// observations written into `obs` (shape (robots, obs_len)).
    #[pyo3(signature = (obs, seed=None))]
    fn reset(&mut self, mut obs: PyReadwriteArray2<'_, f64>, seed: Option<u64>) -> PyResult<()> {
        let (n, m) = (self.st.fleet().len(), self.task.obs_len());
        self.check("obs", obs.shape(), &[n, m])?;
        if seed.is_some() {
            self.seed = seed;
        }
        self.st.restart(self.model, self.seed)?;
        self.task.clone_from(&self.start_task);
        let out = obs
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        self.task.observe(&self.st.fleet, &self.st.state, out);
        Ok(())
    }

    /// One control period: robot i's action `actions[i]` (ignored, zero,
    /// where `active[i]` is false), the observations into `obs`, rewards
    /// into `rewards`, termination codes (0 none, 1 off the path, 2 a
    /// collision, 3 tipped) into `terminated`. True once the fleet's
    /// duration is reached (every agent truncated).
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        active: PyReadonlyArray1<'_, bool>,
        mut obs: PyReadwriteArray2<'_, f64>,
        mut rewards: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, i8>,
    ) -> PyResult<bool> {
        let (n, m) = (self.st.fleet().len(), self.task.obs_len());
        self.check("actions", actions.shape(), &[n, 2])?;
        self.check("active", active.shape(), &[n])?;
        self.check("obs", obs.shape(), &[n, m])?;
        self.check("rewards", rewards.shape(), &[n])?;
        self.check("terminated", terminated.shape(), &[n])?;
        let a = actions.as_array();
        let acts: Vec<[f64; 2]> = (0..n).map(|i| [a[[i, 0]], a[[i, 1]]]).collect();
        let on = active.as_array().to_vec();
        let (task, st, keep) = (&mut self.task, &mut self.st, self.keep_trace);
        let out = obs
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let res = py.detach(|| {
            let fleet = st.fleet.clone();
            if !keep {
                st.traces.iter_mut().for_each(|t| {
                    t.samples.clear();
                    t.events.clear();
                });
            }
            let r = task.step(&fleet, &mut st.state, &acts, &on, &mut st.traces);
            if let Ok(Some(_)) = &r {
                task.observe(&fleet, &st.state, out);
            }
            r
        });
        let (outcomes, end) = match res {
            Ok(Some(x)) => x,
            Ok(None) => {
                return Err(PyRuntimeError::new_err(format!(
                    "the fleet's run has ended at t = {:.3} s; call reset()",
                    self.st.t()
                )));
            }
            Err(FleetStepError::Action(m)) => return Err(PyValueError::new_err(m)),
            Err(FleetStepError::Sim(e)) => return Err(fleet_error(self.st.fleet(), &e)),
        };
        let (r, tm) = (rewards.as_slice_mut()?, terminated.as_slice_mut()?);
        for (i, o) in outcomes.iter().enumerate() {
            r[i] = o.reward;
            tm[i] = o.terminated.map_or(0, |t| t.code());
        }
        Ok(end)
    }

    /// Length of one robot's observation.
    #[getter]
    fn obs_len(&self) -> usize {
        self.task.obs_len()
    }

    /// The robots' names (the agents).
    #[getter]
    fn robots(&self) -> Vec<String> {
        robot_names(self.st.fleet())
    }

    /// Simulated time [s].
    #[getter]
    fn time(&self) -> f64 {
        self.st.t()
    }

    /// The rows since the reset, by robot (needs `keep_trace=True`).
    #[getter]
    fn traces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if !self.keep_trace {
            return Err(PyValueError::new_err(
                "traces needs the environment built with keep_trace=True",
            ));
        }
        traces_to_py(py, &self.robots(), &self.st.traces)
    }
}

/// The fleet's robot names, in the file's order (the agents).
fn robot_names(fleet: &Fleet) -> Vec<String> {
    fleet.robots.iter().map(|r| r.name.clone()).collect()
}
