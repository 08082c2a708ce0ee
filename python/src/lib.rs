//! `garcia_twin._native`: the pyo3 face of the garcia-twin library.
//!
//! Every capability lives in the Rust library; this crate only converts
//! Python values to the library's, calls it (with the GIL released while the
//! twin runs) and converts the results back. The pure-Python package
//! `garcia_twin` (python/garcia_twin/) re-exports these classes and adds
//! the Gymnasium environments.

use pyo3::prelude::*;

mod control;
mod document;
mod entry;
mod env;
mod fleet;
mod run;
mod scenario;
mod stepping;
mod team;

pyo3::create_exception!(
    _native,
    SimulationError,
    pyo3::exceptions::PyRuntimeError,
    "A run that stopped before its end: a non-finite pose or command, or a controller that gave up. `.result` holds the rows up to the stop (None for a stepped Sim)."
);

/// The Python module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<control::PyPath>()?;
    m.add_class::<control::Wheels>()?;
    m.add_class::<run::RunResult>()?;
    m.add_class::<stepping::PySim>()?;
    m.add_class::<stepping::Snapshot>()?;
    m.add_class::<env::PyVecPathFollow>()?;
    m.add_class::<fleet::PyFleet>()?;
    m.add_class::<fleet::FleetRunResult>()?;
    m.add_class::<fleet::PyFleetSim>()?;
    m.add_class::<fleet::PyFleetEnv>()?;
    m.add_function(wrap_pyfunction!(entry::run, m)?)?;
    m.add_function(wrap_pyfunction!(env::default_scenario_path, m)?)?;
    m.add_function(wrap_pyfunction!(run::inspect_recording, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::registry_keys, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::describe_key, m)?)?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

/// Parse a plant's name as the command line's `--plant` does: `"twin"` (or
/// its older name `"dynamic"`) or `"kinematic"`.
pub(crate) fn parse_model(model: &str) -> PyResult<garcia_twin::sim::PlantKind> {
    garcia_twin::sim::PlantKind::parse(model).ok_or_else(|| {
        pyo3::exceptions::PyValueError::new_err(format!(
            "`model`: must be \"twin\" (the physics twin; \"dynamic\" is its older name) or \"kinematic\" (the ideal unicycle), got {model:?}"
        ))
    })
}
