//! `Sim`: the sampled loop one control period at a time, the command given
//! by the caller; `snapshot()` and `restore()` from the model/state split.

use std::path::PathBuf;
use std::sync::Arc;

use garcia_twin::sim::controller::ControlOutput;
use garcia_twin::sim::scenario::{ControlRate, Scenario};
use garcia_twin::sim::{AnyPlant, CommandShaper, LoopState, Observer, PlantKind, SimError, Trace};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::control::parse_command;
use crate::run::{events_to_py, simulation_error, trace_columns};
use crate::scenario::PyScenario;

/// Everything a stepped run changes: the plant, the loop, the shaper's
/// closest point and the rows so far. A copy of it is a snapshot;
/// `clone_from` keeps the target twin's stepper (rapier's working memory).
pub(crate) struct Episode {
    pub(crate) plant: AnyPlant,
    pub(crate) state: LoopState,
    pub(crate) shaper: CommandShaper,
    pub(crate) trace: Trace,
    /// Where the run stopped early (a non-finite pose), if it did.
    pub(crate) failed: Option<SimError>,
}

/// What every episode of one compiled scenario starts from: the plant at the
/// initial pose and at rest, and the shaper's first closest point. Building
/// them costs a twin's world and a global closest-point search (about a
/// millisecond each, most of a short episode's reset), and neither depends on
/// the sensor's seed, so a reset copies them instead, as MuJoCo's
/// `mj_resetData` copies the model's initial state.
#[derive(Clone)]
pub(crate) struct EpisodeStart {
    plant: AnyPlant,
    shaper: CommandShaper,
}

impl Clone for Episode {
    fn clone(&self) -> Self {
        Self {
            plant: self.plant.clone(),
            state: self.state.clone(),
            shaper: self.shaper,
            trace: self.trace.clone(),
            failed: self.failed.clone(),
        }
    }

    fn clone_from(&mut self, source: &Self) {
        self.plant.clone_from(&source.plant);
        self.state.clone_from(&source.state);
        self.shaper = source.shaper;
        self.trace.clone_from(&source.trace);
        self.failed.clone_from(&source.failed);
    }
}

impl EpisodeStart {
    /// The start of every run of `sc` on `model`.
    pub(crate) fn new(sc: &Scenario, model: PlantKind) -> Result<Self, SimError> {
        Ok(Self {
            plant: AnyPlant::new(sc, model)?,
            shaper: CommandShaper::new(sc),
        })
    }

    /// A run from this start with the sensor seeded by `seed`, standing at
    /// its first update: the same episode, bit for bit, as building the
    /// plant and the shaper anew.
    pub(crate) fn begin(
        &self,
        sc: &Scenario,
        rate_hz: f64,
        seed: u64,
        keep_trace: bool,
    ) -> Result<Episode, SimError> {
        let mut ep = Episode {
            plant: self.plant.clone(),
            state: LoopState::start(sc, rate_hz, seed, None)?,
            shaper: self.shaper,
            trace: Trace::default(),
            failed: None,
        };
        self.restart(&mut ep, sc, rate_hz, seed, keep_trace)?;
        Ok(ep)
    }

    /// `ep` started anew as [`EpisodeStart::begin`] starts one (the same
    /// episode, bit for bit), its plant's stepper kept: a reset copies the
    /// state alone.
    pub(crate) fn restart(
        &self,
        ep: &mut Episode,
        sc: &Scenario,
        rate_hz: f64,
        seed: u64,
        keep_trace: bool,
    ) -> Result<(), SimError> {
        ep.plant.clone_from(&self.plant);
        ep.state = LoopState::start(sc, rate_hz, seed, None)?;
        ep.shaper = self.shaper;
        ep.trace = Trace::default();
        if !keep_trace {
            ep.trace.samples.shrink_to(0);
        }
        ep.failed = None;
        ep.state.measure(ep.plant.as_plant())?;
        // Step 0 always fires; a loop that stood elsewhere would advance here.
        if !ep.state.at_update() {
            let running =
                ep.state
                    .advance(ep.plant.as_plant_mut(), &mut |_| {}, None, &mut ep.trace)?;
            debug_assert!(running);
        }
        Ok(())
    }
}

impl Episode {
    /// Apply `out` at this update and run to the next one; `Ok(false)` at
    /// the run's end.
    pub(crate) fn step(
        &mut self,
        sc: &Scenario,
        out: ControlOutput,
        sink: Option<&mut dyn Observer>,
    ) -> Result<bool, SimError> {
        let (t, measured) = self.state.update_point()?;
        let u = self.shaper.shape(sc, t, measured, out)?;
        let mut discard = Discard;
        let obs: &mut dyn Observer = match sink {
            Some(o) => o,
            None => &mut discard,
        };
        self.state.apply(self.plant.as_plant_mut(), &u, obs);
        self.state
            .advance(self.plant.as_plant_mut(), &mut |_| {}, None, obs)
    }
}

/// A trace's rows and events, in time order as a run feeds them, to an
/// `.rrd` file.
pub(crate) fn write_rrd(
    meta: &garcia_twin::io::rrd::RecordMeta,
    trace: &Trace,
    path: &std::path::Path,
) -> Result<(), String> {
    let mut rec = garcia_twin::io::rrd::Recorder::create(
        meta,
        &[garcia_twin::io::rrd::Sink::File(path.to_path_buf())],
    )
    .map_err(|e| format!("{e:#}"))?;
    let mut events = trace.events.iter().peekable();
    for s in &trace.samples {
        while let Some(e) = events.next_if(|e| e.t_ns <= s.t_ns) {
            rec.event(e);
        }
        rec.sample(s);
    }
    for e in events {
        rec.event(e);
    }
    rec.finish().map_err(|e| format!("{e:#}"))
}

/// Rows nobody keeps (the vector environment's).
pub(crate) struct Discard;

impl Observer for Discard {
    fn sample(&mut self, _: &garcia_twin::sim::trace::Sample) {}
    fn event(&mut self, _: &garcia_twin::sim::trace::Event) {}
}

/// The control rate a stepped run uses.
pub(crate) fn stepping_rate(sc: &Scenario) -> PyResult<f64> {
    match sc.control_rate {
        ControlRate::Hz(hz) => Ok(hz),
        ControlRate::Continuous => Err(PyValueError::new_err(format!(
            "{}: `controller.rate_hz`: a stepped run needs a control rate in Hz, not continuous control",
            sc.source.display()
        ))),
    }
}

/// The scenario stepped from Python, one control period per `step`.
///
/// `Sim(scenario, model="twin")` stands at t = 0, at the first controller
/// update. `step(command)` sends `(v, omega)` (or `Wheels(left, right)`)
/// as the scenario's controller would, holds it for one control period
/// (the physics, the sensor's rate, latency and noise run as in `run()`)
/// and returns the observation at the next update. `snapshot()` and
/// `restore()` copy the whole state: the same snapshot stepped with the same
/// commands has the same future, bit for bit.
#[pyclass(name = "Sim", module = "garcia_twin", subclass)]
pub struct PySim {
    sc: Arc<Scenario>,
    model: PlantKind,
    rate_hz: f64,
    seed: u64,
    start: EpisodeStart,
    ep: Episode,
}

/// A copy of a `Sim`'s state, for `Sim.restore`.
#[pyclass(name = "Snapshot", module = "garcia_twin", frozen)]
pub struct Snapshot {
    scenario: usize,
    ep: Episode,
}

impl PySim {
    fn done(&self) -> bool {
        self.ep.failed.is_some() || self.ep.state.finished()
    }

    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let plant = self.ep.plant.as_plant();
        let p = plant.pose();
        let m = self.ep.state.measured();
        d.set_item("t", self.ep.state.t())?;
        d.set_item("pose", (p.x, p.y, p.psi))?;
        d.set_item("measured_pose", (m.x, m.y, m.psi))?;
        d.set_item("velocity", plant.velocity())?;
        match plant.wheels() {
            Some(w) => {
                d.set_item("wheel_speeds", (w.speed[0], w.speed[1]))?;
                d.set_item("loads", (w.normal_load[0], w.normal_load[1], w.caster_load))?;
            }
            None => {
                d.set_item("wheel_speeds", py.None())?;
                d.set_item("loads", py.None())?;
            }
        }
        d.set_item("done", self.done())?;
        Ok(d)
    }
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (scenario, model="twin", seed=None))]
    fn new(
        py: Python<'_>,
        scenario: &PyScenario,
        model: &str,
        seed: Option<u64>,
    ) -> PyResult<Self> {
        let model = crate::parse_model(model)?;
        let sc = scenario.model();
        let rate_hz = stepping_rate(&sc)?;
        let seed = seed.unwrap_or(sc.seed);
        let start =
            EpisodeStart::new(&sc, model).map_err(|e| simulation_error(py, &sc, &e, None))?;
        let ep = start
            .begin(&sc, rate_hz, seed, true)
            .map_err(|e| simulation_error(py, &sc, &e, None))?;
        Ok(Self {
            sc,
            model,
            rate_hz,
            seed,
            start,
            ep,
        })
    }

    /// Back to t = 0 (the sensor's noise seeded with `seed`, default the
    /// last one used); returns the first observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyDict>> {
        if let Some(s) = seed {
            self.seed = s;
        }
        self.start
            .restart(&mut self.ep, &self.sc, self.rate_hz, self.seed, true)
            .map_err(|e| simulation_error(py, &self.sc, &e, None))?;
        self.observation(py)
    }

    /// Send `command` — `(v, omega)` [m/s, rad/s] or `Wheels(left, right)`
    /// [rad/s] — at this update, hold it one control period, and return the
    /// observation at the next update (`done` once the scenario's duration
    /// is reached). Stepping past the end raises `RuntimeError`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        command: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if self.done() {
            return Err(PyRuntimeError::new_err(format!(
                "the run has ended at t = {:.3} s; call reset()",
                self.ep.state.t()
            )));
        }
        let command = parse_command(command, "the command")?;
        let out = ControlOutput {
            command,
            signals: None,
            warning: None,
        };
        let sc = self.sc.clone();
        let ep = &mut self.ep;
        let res = py.detach(|| {
            let mut trace = std::mem::take(&mut ep.trace);
            let r = ep.step(&sc, out, Some(&mut trace));
            ep.trace = trace;
            r
        });
        if let Err(e) = res {
            self.ep.failed = Some(e.clone());
            return Err(simulation_error(py, &self.sc, &e, None));
        }
        self.observation(py)
    }

    /// A copy of the whole state (plant, sensor, loop, rows so far).
    fn snapshot(&self) -> PyResult<Snapshot> {
        Ok(Snapshot {
            scenario: Arc::as_ptr(&self.sc) as *const () as usize,
            ep: self.ep.clone(),
        })
    }

    /// Go back to `snap` (taken from this Sim).
    fn restore(&mut self, snap: &Snapshot) -> PyResult<()> {
        if snap.scenario != Arc::as_ptr(&self.sc) as *const () as usize {
            return Err(PyValueError::new_err(
                "this snapshot was taken from another Sim",
            ));
        }
        self.ep.clone_from(&snap.ep);
        Ok(())
    }

    /// The observation at the current update (what `step` returned last).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.observation(py)
    }

    /// Simulated time [s].
    #[getter]
    fn time(&self) -> f64 {
        self.ep.state.t()
    }

    /// The true pose (x, y [m], ψ [rad]).
    #[getter]
    fn pose(&self) -> (f64, f64, f64) {
        let p = self.ep.plant.as_plant().pose();
        (p.x, p.y, p.psi)
    }

    /// The pose the controller sees: measured at the sensor's rate, late and
    /// noisy as the scenario says.
    #[getter]
    fn measured_pose(&self) -> (f64, f64, f64) {
        let m = self.ep.state.measured();
        (m.x, m.y, m.psi)
    }

    /// True wheel spin speeds (left, right) [rad/s]; None on the kinematic plant.
    #[getter]
    fn wheel_speeds(&self) -> Option<(f64, f64)> {
        self.ep
            .plant
            .as_plant()
            .wheels()
            .map(|w| (w.speed[0], w.speed[1]))
    }

    /// Normal loads (left, right, caster) [N]; None on the kinematic plant.
    #[getter]
    fn loads(&self) -> Option<(f64, f64, f64)> {
        self.ep
            .plant
            .as_plant()
            .wheels()
            .map(|w| (w.normal_load[0], w.normal_load[1], w.caster_load))
    }

    /// The scenario's duration is reached (or the run stopped).
    #[getter(done)]
    fn is_done(&self) -> bool {
        self.done()
    }

    /// The rows so far: the `--csv` columns as numpy arrays.
    #[getter]
    fn trace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, col) in trace_columns(&self.ep.trace.samples) {
            d.set_item(name, numpy::PyArray1::from_vec(py, col))?;
        }
        Ok(d)
    }

    /// The events so far, as `run()`'s.
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        events_to_py(py, &self.ep.trace.events)
    }

    /// Write the run so far to an `.rrd` file, with the command line's blueprint.
    fn record(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let meta = garcia_twin::io::rrd::scenario_meta(&self.sc, self.model);
        let trace = &self.ep.trace;
        py.detach(|| write_rrd(&meta, trace, &path))
            .map_err(|e| PyOSError::new_err(format!("cannot record to {}: {e}", path.display())))
    }

    fn __repr__(&self) -> String {
        format!(
            "Sim({:?}, model={:?}, t={:.3})",
            self.sc.name,
            self.model.name(),
            self.ep.state.t()
        )
    }
}
