//! `run()`: one scenario from start to summary, as `garcia-twin run`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use garcia_twin::sim::experiment::{self, RunReport};
use garcia_twin::sim::scenario::{ControlRate, Scenario};
use garcia_twin::sim::trace::{Event, Sample};
use garcia_twin::sim::{Observer, PlantKind, RunOptions, SimError};
use numpy::PyArray1;
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::SimulationError;
use crate::control::PyController;
use crate::scenario::PyScenario;

/// The result of a run: its summary (the dict `garcia-twin run --json`
/// prints), its trace (the `--csv` columns as numpy arrays) and its events.
#[pyclass(name = "RunResult", module = "garcia_twin", frozen)]
pub struct RunResult {
    summary_json: String,
    columns: Vec<(&'static str, Vec<f64>)>,
    events: Vec<Event>,
    /// The recording written, if any.
    #[pyo3(get)]
    recording: Option<PathBuf>,
}

impl RunResult {
    pub(crate) fn new(sc: &Scenario, report: &RunReport, recording: Option<PathBuf>) -> Self {
        let json = experiment::summary_json(sc, report, recording.as_deref());
        Self {
            summary_json: serde_json::to_string(&json).expect("a summary serialises"),
            columns: trace_columns(&report.trace.samples),
            events: report.trace.events.clone(),
            recording,
        }
    }
}

/// The `--csv` columns of `samples`, by name.
pub(crate) fn trace_columns(samples: &[Sample]) -> Vec<(&'static str, Vec<f64>)> {
    let names = garcia_twin::io::trace_csv::COLUMNS;
    let mut cols: Vec<(&'static str, Vec<f64>)> = names
        .iter()
        .map(|n| (*n, Vec::with_capacity(samples.len())))
        .collect();
    for s in samples {
        for (c, x) in cols.iter_mut().zip(garcia_twin::io::trace_csv::row(s)) {
            c.1.push(x);
        }
    }
    cols
}

/// Events as a list of dicts `{"t": s, "kind": "collision", "message": …}`.
pub(crate) fn events_to_py<'py>(py: Python<'py>, events: &[Event]) -> PyResult<Bound<'py, PyList>> {
    let l = PyList::empty(py);
    for e in events {
        let d = PyDict::new(py);
        d.set_item("t", e.t_ns as f64 * 1e-9)?;
        let kind = serde_json::to_value(e.kind()).expect("a kind serialises");
        d.set_item("kind", kind.as_str().unwrap_or("event"))?;
        d.set_item("message", e.message())?;
        l.append(d)?;
    }
    Ok(l)
}

#[pymethods]
impl RunResult {
    /// The summary: the dict `garcia-twin run --json` prints, key for key
    /// (`real_time_factor` is this run's own wall-clock figure).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?
            .call_method1("loads", (&self.summary_json,))
    }

    /// The trace: the `--csv` column names (`t`, `x`, `y`, `psi`, `theta`,
    /// `omega_s`, `v`, `omega`, `x_e`, `y_e`, `psi_e`, `zeta`, `W`) mapped to
    /// numpy arrays, one row per controller update.
    #[getter]
    fn trace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, col) in &self.columns {
            d.set_item(*name, PyArray1::from_slice(py, col))?;
        }
        Ok(d)
    }

    /// The run's events: start, collisions, slip onsets, saturation,
    /// warnings, settling and end, as dicts with `t` [s], `kind` and `message`.
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        events_to_py(py, &self.events)
    }

    /// The trace as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pd = py.import("pandas").map_err(|e| {
            pyo3::exceptions::PyImportError::new_err(format!(
                "to_pandas() needs pandas (pip install pandas): {e}"
            ))
        })?;
        pd.call_method1("DataFrame", (self.trace(py)?,))
    }

    /// The trace as a pyarrow Table (needs pyarrow).
    fn to_arrow<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pa = py.import("pyarrow").map_err(|e| {
            pyo3::exceptions::PyImportError::new_err(format!(
                "to_arrow() needs pyarrow (pip install pyarrow): {e}"
            ))
        })?;
        pa.call_method1("table", (self.trace(py)?,))
    }

    fn __repr__(&self) -> String {
        format!(
            "RunResult({} rows, {} events)",
            self.columns.first().map_or(0, |c| c.1.len()),
            self.events.len()
        )
    }
}

/// Checks Python's signals (Ctrl-C) every few thousand rows, so that a long
/// run stops at a step boundary like the command line's.
struct SignalWatch<'a> {
    inner: &'a mut dyn Observer,
    stop: &'a AtomicBool,
    rows: u64,
    error: Option<PyErr>,
}

impl Observer for SignalWatch<'_> {
    fn sample(&mut self, s: &Sample) {
        self.inner.sample(s);
        self.rows += 1;
        if self.rows.is_multiple_of(2048)
            && self.error.is_none()
            && let Err(e) = Python::attach(|py| py.check_signals())
        {
            self.error = Some(e);
            self.stop.store(true, Ordering::Relaxed);
        }
    }
    fn event(&mut self, e: &Event) {
        self.inner.event(e);
    }
    fn reserve(&mut self, rows: usize) {
        self.inner.reserve(rows);
    }
}

/// An observer that records nothing (the trace is kept by `experiment`).
struct Nothing;

impl Observer for Nothing {
    fn sample(&mut self, _: &Sample) {}
    fn event(&mut self, _: &Event) {}
}

/// `run()` on one robot's scenario (`entry::run`, the Python function,
/// documents the arguments).
pub(crate) fn run_one(
    py: Python<'_>,
    scenario: &PyScenario,
    model: PlantKind,
    controller: Option<Py<PyAny>>,
    seed: Option<u64>,
    record: Option<PathBuf>,
    settle_tol: f64,
) -> PyResult<RunResult> {
    let sc = scenario.model();
    let mut ctrl = match controller {
        None => None,
        Some(obj) => {
            let info = run_info(py, &sc, model, seed)?;
            Some(PyController::new(py, obj, sc.clone(), &info)?)
        }
    };
    let mut recorder = match &record {
        None => None,
        Some(f) => Some(
            garcia_twin::io::rrd::Recorder::create(
                &garcia_twin::io::rrd::scenario_meta(&sc, model),
                &[garcia_twin::io::rrd::Sink::File(f.clone())],
            )
            .map_err(|e| PyOSError::new_err(format!("cannot record to {}: {e:#}", f.display())))?,
        ),
    };
    let stop = AtomicBool::new(false);
    let (report, res, watch_error) = py.detach(|| {
        let mut nothing = Nothing;
        let inner: &mut dyn Observer = match recorder.as_mut() {
            Some(r) => r,
            None => &mut nothing,
        };
        let mut watch = SignalWatch {
            inner,
            stop: &stop,
            rows: 0,
            error: None,
        };
        let opts = RunOptions {
            stop: Some(&stop),
            fault_at: None,
            seed,
        };
        let (report, res) = match ctrl.as_mut() {
            None => experiment::execute(&sc, model, opts, settle_tol, Some(&mut watch)),
            Some(c) => {
                experiment::execute_controller(&sc, model, c, opts, settle_tol, Some(&mut watch))
            }
        };
        (report, res, watch.error)
    });
    // The recording is closed, with its footer, on every way out.
    if let Some(mut rec) = recorder {
        garcia_twin::io::rrd::log_outcome(&mut rec, &report, &res);
        rec.finish()
            .map_err(|e| PyOSError::new_err(format!("cannot finish the recording: {e:#}")))?;
    }
    let result = RunResult::new(&sc, &report, record);
    if let Some(e) = ctrl.and_then(|c| c.error) {
        return Err(e);
    }
    if let Some(e) = watch_error {
        return Err(e);
    }
    match res {
        Ok(()) => Ok(result),
        Err(e) => Err(simulation_error(py, &sc, &e, Some(result))),
    }
}

/// `SimulationError` with the command line's words and the partial result.
pub(crate) fn simulation_error(
    py: Python<'_>,
    sc: &Scenario,
    e: &SimError,
    result: Option<RunResult>,
) -> PyErr {
    let err = SimulationError::new_err(format!("scenario {}: {e}", sc.source.display()));
    let value = err.value(py);
    let partial = match result {
        Some(r) => Py::new(py, r)
            .map(|r| r.into_any())
            .unwrap_or_else(|_| py.None()),
        None => py.None(),
    };
    // Best effort: an attribute on the exception instance.
    let _ = value.setattr("result", partial);
    err
}

/// What a controller's `reset(info)` is told.
pub(crate) fn run_info<'py>(
    py: Python<'py>,
    sc: &Arc<Scenario>,
    model: PlantKind,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scenario", &sc.name)?;
    d.set_item("model", model.name())?;
    let hz = match sc.control_rate {
        ControlRate::Hz(hz) => Some(hz),
        ControlRate::Continuous => None,
    };
    d.set_item("rate_hz", hz)?;
    d.set_item("dt", hz.map(|h| 1.0 / h))?;
    d.set_item("duration", sc.duration)?;
    d.set_item("seed", seed.unwrap_or(sc.seed))?;
    d.set_item("wheel_radius", sc.controller_wheel_radius)?;
    d.set_item("wheel_separation", sc.controller_wheel_separation)?;
    let p = sc.initial_pose;
    d.set_item("initial_pose", (p.x, p.y, p.psi))?;
    d.set_item("initial_theta", sc.initial_state.theta)?;
    Ok(d)
}

/// What an `.rrd` file holds: whether it was closed (`has_footer`, its CRC
/// checked), whether its blueprint travels with it, its application and
/// recording ids, and the rows per entity on the `sim_time` timeline.
#[pyfunction]
pub fn inspect_recording<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let s = py
        .detach(|| garcia_twin::io::rrd::read_back(&path))
        .map_err(|e| PyOSError::new_err(format!("{}: {e:#}", path.display())))?;
    let d = PyDict::new(py);
    d.set_item("application_id", &s.application_id)?;
    d.set_item("recording_id", &s.recording_id)?;
    d.set_item("has_footer", s.has_footer)?;
    d.set_item("has_blueprint", s.has_blueprint)?;
    d.set_item("entities", s.entity_paths.iter().collect::<Vec<_>>())?;
    let rows = PyDict::new(py);
    for (k, v) in &s.rows {
        rows.set_item(k, v)?;
    }
    d.set_item("rows", rows)?;
    Ok(d)
}
