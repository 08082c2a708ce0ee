//! A controller written in Python, seen by the Rust loop as a
//! [`Controller`], and the path it steers by.

use std::sync::Arc;

use garcia_twin::model::reference_path::Domain;
use garcia_twin::sim::controller::{
    self, Command, ControlError, ControlInput, ControlOutput, Controller,
};
use garcia_twin::sim::scenario::Scenario;
use nalgebra::Vector2;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

/// The scenario's reference path Y_r(θ), for a controller to steer by.
///
/// θ is the path parameter of the scenario's `[path]` (an angle for the
/// closed curves, arc length for lines and splines). Positions in metres,
/// world frame (REP 103: x forward, y left, angles counter-clockwise).
#[pyclass(name = "Path", module = "garcia_twin", frozen)]
pub struct PyPath {
    pub(crate) scenario: Arc<Scenario>,
    /// How far past an open path the closest-point search looks (the loop's).
    reach: f64,
}

impl PyPath {
    /// The path of `scenario`.
    pub(crate) fn new(scenario: Arc<Scenario>) -> Self {
        let reach = (scenario.speed.max_abs() * scenario.duration).max(1.0);
        Self { scenario, reach }
    }

    fn eval(&self, theta: f64) -> PyResult<garcia_twin::model::reference_path::PathPoint> {
        if !theta.is_finite() {
            return Err(PyValueError::new_err(format!(
                "θ must be a finite number, got {theta}"
            )));
        }
        Ok(self.scenario.path.eval(theta))
    }
}

#[pymethods]
impl PyPath {
    /// Y_r(θ) = (x, y) [m].
    fn point(&self, theta: f64) -> PyResult<(f64, f64)> {
        let p = self.eval(theta)?.p;
        Ok((p.x, p.y))
    }

    /// The unit tangent Y_r'(θ)/|Y_r'(θ)|.
    fn tangent(&self, theta: f64) -> PyResult<(f64, f64)> {
        let d = self.eval(theta)?.d1;
        let n = d.norm();
        Ok((d.x / n, d.y / n))
    }

    /// Y_r'(θ), the derivative with respect to θ (its norm is the
    /// parametrisation's speed s of eq. 16).
    fn derivative(&self, theta: f64) -> PyResult<(f64, f64)> {
        let d = self.eval(theta)?.d1;
        Ok((d.x, d.y))
    }

    /// The path's heading ψ_r(θ) = atan2(y_r', x_r') [rad].
    fn heading(&self, theta: f64) -> PyResult<f64> {
        Ok(self.eval(theta)?.psi_r())
    }

    /// Signed curvature κ(θ) = (x' y'' − y' x'') / |Y_r'|³ [1/m]
    /// (positive turning left).
    fn curvature(&self, theta: f64) -> PyResult<f64> {
        let q = self.eval(theta)?;
        Ok(q.c() / q.s())
    }

    /// θ of the point of the path closest to (x, y). With `near` (the last
    /// θ found, as a tracking law keeps it), the local minimum followed from
    /// there (Newton; a global search if that minimum has vanished), which is
    /// cheap; without it, a global search over the whole path (one period of
    /// a closed path), which samples the path and costs far more per call.
    #[pyo3(signature = (x, y, near=None))]
    fn closest(&self, x: f64, y: f64, near: Option<f64>) -> PyResult<f64> {
        if !(x.is_finite() && y.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "closest: (x, y) must be finite, got ({x}, {y})"
            )));
        }
        let path = self.scenario.path.as_ref();
        let p = Vector2::new(x, y);
        Ok(match near {
            Some(th) if th.is_finite() => controller::closest::track(path, p, th, self.reach).0,
            Some(th) => {
                return Err(PyValueError::new_err(format!(
                    "closest: `near` must be a finite θ, got {th}"
                )));
            }
            None => {
                controller::closest::global(path, p, self.scenario.initial_state.theta, self.reach)
            }
        })
    }

    /// The desired speed along the path at time t: (v_d, dv_d/dt) [m/s, m/s²].
    fn desired_speed(&self, t: f64) -> (f64, f64) {
        self.scenario.speed.at(t)
    }

    /// ("periodic", period) for a closed path, ("open", lo, hi) for an open
    /// one (the span worth drawing).
    fn domain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        match self.scenario.path.domain() {
            Domain::Periodic { period } => ("periodic", period).into_pyobject(py),
            Domain::Open { lo, hi } => ("open", lo, hi).into_pyobject(py),
        }
    }

    fn __repr__(&self) -> String {
        format!("Path({:?})", self.scenario.path_spec)
    }
}

/// A wheel-speed command: left and right wheel spin rates [rad/s] (REP 103:
/// positive drives the robot forward). Return it from a controller instead
/// of (v, ω).
#[pyclass(name = "Wheels", module = "garcia_twin", frozen)]
#[derive(Clone, Copy)]
pub struct Wheels {
    /// Left wheel speed [rad/s].
    #[pyo3(get)]
    left: f64,
    /// Right wheel speed [rad/s].
    #[pyo3(get)]
    right: f64,
}

#[pymethods]
impl Wheels {
    #[new]
    fn new(left: f64, right: f64) -> Self {
        Self { left, right }
    }

    fn __repr__(&self) -> String {
        format!("Wheels(left={}, right={})", self.left, self.right)
    }
}

/// A command from Python: `(v, ω)` or `Wheels(left, right)`.
pub(crate) fn parse_command(v: &Bound<'_, PyAny>, who: &str) -> PyResult<Command> {
    if let Ok(w) = v.cast::<Wheels>() {
        let w = w.get();
        return Ok(Command::Wheels {
            left: w.left,
            right: w.right,
        });
    }
    let pair: Result<(f64, f64), _> = v.extract();
    match pair {
        Ok((v, omega)) => Ok(Command::Twist { v, omega }),
        Err(_) => Err(PyTypeError::new_err(format!(
            "{who} must be (v, omega) in m/s and rad/s, or garcia_twin.Wheels(left, right) in rad/s; got {}",
            v.repr()
                .map_or_else(|_| "a value".into(), |r| r.to_string())
        ))),
    }
}

/// A Python controller: a callable `(t, measured_pose, path) -> command`,
/// and optionally `reset(info)` before each run.
pub(crate) struct PyController {
    obj: Py<PyAny>,
    path: Py<PyPath>,
    /// The first Python exception the controller raised (or its bad
    /// output's), re-raised once the run has stopped and its recording is
    /// closed.
    pub(crate) error: Option<PyErr>,
}

impl PyController {
    /// Wrap `obj`, calling its `reset(info)` if it has one.
    pub(crate) fn new(
        py: Python<'_>,
        obj: Py<PyAny>,
        scenario: Arc<Scenario>,
        info: &Bound<'_, PyDict>,
    ) -> PyResult<Self> {
        let b = obj.bind(py);
        if !b.is_callable() {
            return Err(PyTypeError::new_err(
                "controller must be callable as controller(t, measured_pose, path) -> (v, omega)",
            ));
        }
        if b.hasattr("reset")? {
            b.call_method1("reset", (info,))?;
        }
        let path = Py::new(py, PyPath::new(scenario))?;
        Ok(Self {
            obj,
            path,
            error: None,
        })
    }
}

impl Controller for PyController {
    fn update(&mut self, input: &ControlInput<'_>) -> Result<ControlOutput, ControlError> {
        Python::attach(|py| {
            let m = input.measured;
            let out = self
                .obj
                .bind(py)
                .call1((input.t, (m.x, m.y, m.psi), self.path.bind(py)))
                .and_then(|r| parse_command(&r, "the controller's return value"));
            match out {
                Ok(command) => {
                    let (a, b) = match command {
                        Command::Twist { v, omega } => (v, omega),
                        Command::Wheels { left, right } => (left, right),
                    };
                    if !(a.is_finite() && b.is_finite()) {
                        return Err(ControlError::NonFinite {
                            what: format!("{command:?}"),
                        });
                    }
                    Ok(ControlOutput {
                        command,
                        signals: None,
                        warning: None,
                    })
                }
                Err(e) => {
                    let message = e.to_string();
                    self.error.get_or_insert(e);
                    Err(ControlError::Failed(message))
                }
            }
        })
    }
}
