//! `run()` from Python: one robot's scenario (`run::run_one`) or a fleet
//! (`fleet::run_fleet_py`), as `garcia-twin run` picks by the file.

use std::path::PathBuf;

use garcia_twin::sim::metrics::DEFAULT_SETTLE_TOL;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::fleet;
use crate::scenario::PyScenario;

/// Run `scenario` on `model` ("twin", or its older name "dynamic": the
/// physics twin; "kinematic": the ideal unicycle) and summarise it, as `garcia-twin run` does.
///
/// - `controller`: None for the scenario's own law; else a callable
///   `controller(t, measured_pose, path) -> (v, omega)` (or
///   `garcia_twin.Wheels(left, right)`), called at the scenario's control
///   rate on the measured pose (the scenario's sensor rate, latency and
///   noise), its command held between calls. An object with `reset(info)`
///   has it called first. An exception inside it stops the run and
///   propagates, the recording closed.
/// - `seed`: the sensor noise's seed (default: the scenario's).
/// - `record`: an `.rrd` file to write, with the command line's blueprint.
/// - `settle_tol`: the settling tolerance on |Y_r(θ) − P| [m].
///
/// A run that stops early (a non-finite value, a controller that gives up)
/// raises `SimulationError`, its partial result in `.result`.
///
/// On a `Fleet` it runs every robot's coordinated law and returns a
/// `FleetRunResult` (the summary `garcia-twin run --json` prints on a fleet);
/// `controller` and `record` are one robot's only, for now.
#[pyfunction]
#[pyo3(signature = (scenario, model="twin", controller=None, seed=None, record=None, settle_tol=DEFAULT_SETTLE_TOL))]
pub fn run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    model: &str,
    controller: Option<Py<PyAny>>,
    seed: Option<u64>,
    record: Option<PathBuf>,
    settle_tol: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let model = crate::parse_model(model)?;
    if !(settle_tol.is_finite() && settle_tol > 0.0) {
        return Err(PyValueError::new_err(format!(
            "`settle_tol`: must be a positive distance in m, got {settle_tol}"
        )));
    }
    if let Ok(fleet) = scenario.cast::<fleet::PyFleet>() {
        for (name, given) in [
            ("controller", controller.is_some()),
            ("record", record.is_some()),
        ] {
            if given {
                return Err(PyValueError::new_err(format!(
                    "`{name}`: not available for a fleet yet (one robot only)"
                )));
            }
        }
        let r = fleet::run_fleet_py(py, fleet.get(), model, seed, settle_tol)?;
        return Ok(Bound::new(py, r)?.into_any());
    }
    let scenario = scenario.cast::<PyScenario>().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(
            "`scenario`: must be a garcia_twin.Scenario or a garcia_twin.Fleet",
        )
    })?;
    let r = crate::run::run_one(
        py,
        &scenario.borrow(),
        model,
        controller,
        seed,
        record,
        settle_tol,
    )?;
    Ok(Bound::new(py, r)?.into_any())
}
