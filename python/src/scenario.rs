//! `Scenario`: a scenario file, its parameters by registry key, and the
//! compiled model the runs use.

use std::path::PathBuf;
use std::sync::Arc;

use garcia_twin::model::registry::{self, Home, Param};
use garcia_twin::sim::scenario::Scenario;
use pyo3::exceptions::{PyFileNotFoundError, PyKeyError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::document::{Document, unknown_key_message};

/// A scenario: what `garcia-twin run FILE` runs.
///
/// `Scenario.load(path)` reads a scenario file (and its robot asset);
/// `get`, `set`, `keys` and `describe` reach every parameter by the dotted
/// key of the parameter registry (`physics.friction`, `controller.gains.k1`,
/// `geometry.wheel_radius`, …), with the command line's checks and words.
#[pyclass(name = "Scenario", module = "garcia_twin")]
pub struct PyScenario {
    pub(crate) doc: Document,
    pub(crate) compiled: Arc<Scenario>,
}

impl PyScenario {
    /// The compiled scenario the runs use.
    pub(crate) fn model(&self) -> Arc<Scenario> {
        self.compiled.clone()
    }
}

/// The warnings of a freshly compiled scenario, through Python's `warnings`.
pub(crate) fn warn_all(py: Python<'_>, sc: &Scenario) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in sc.warnings() {
        let msg =
            std::ffi::CString::new(w.to_string().replace('\0', " ")).expect("NULs were replaced");
        PyErr::warn(py, category.as_any(), &msg, 2)?;
    }
    Ok(())
}

#[pymethods]
impl PyScenario {
    /// Read and check a scenario file; its plausibility warnings go out
    /// through `warnings.warn`. A bad file raises `ValueError` naming the
    /// file, the key and the reason.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        if !path.exists() {
            return Err(PyFileNotFoundError::new_err(format!(
                "{}: no such scenario file",
                path.display()
            )));
        }
        if garcia_twin::sim::fleet::spec::file_is_fleet(&path) {
            return Err(PyValueError::new_err(format!(
                "{}: a fleet scenario ([[robots]]): load it with garcia_twin.Fleet.load",
                path.display()
            )));
        }
        let doc = Document::load(&path).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let compiled = doc
            .compile()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        warn_all(py, &compiled)?;
        Ok(Self {
            doc,
            compiled: Arc::new(compiled),
        })
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.compiled.name.clone()
    }

    /// The file the scenario came from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.compiled.source.clone()
    }

    /// Simulated duration [s].
    #[getter]
    fn duration(&self) -> f64 {
        self.compiled.duration
    }

    /// Controller rate [Hz], or None for continuous control.
    #[getter]
    fn control_rate(&self) -> Option<f64> {
        match self.compiled.control_rate {
            garcia_twin::sim::scenario::ControlRate::Hz(hz) => Some(hz),
            garcia_twin::sim::scenario::ControlRate::Continuous => None,
        }
    }

    /// Every key `get` and `set` take: the registry's keys of a scenario and
    /// of its robot asset, with the indices of the arrays this scenario has
    /// (`arena.obstacles[0].radius`).
    fn keys(&self) -> Vec<String> {
        self.doc.keys()
    }

    /// The value of `key` as the file (or its asset) gives it: a number,
    /// text, true/false or a list; a number the file leaves out gives the
    /// registry's default, and None where there is none (a law's own
    /// defaults, say).
    /// An unknown key raises `KeyError` naming the nearest keys.
    fn get<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        self.doc.check_key(key).map_err(PyKeyError::new_err)?;
        match self.doc.get(key) {
            Some(v) => toml_to_py(py, &v),
            None => Ok(py.None().into_bound(py)),
        }
    }

    /// Set `key` to `value` and recompile: an unknown key raises `KeyError`
    /// naming the nearest keys, a bad value `ValueError` naming the field and
    /// the reason (the scenario is then unchanged), an implausible one a
    /// warning.
    fn set(&mut self, py: Python<'_>, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let dict = PyDict::new(py);
        dict.set_item(key, value)?;
        self.update(py, &dict)
    }

    /// Set several keys at once (a dict of key → value), compiled once; on
    /// an error nothing is changed.
    fn update(&mut self, py: Python<'_>, values: &Bound<'_, PyDict>) -> PyResult<()> {
        let mut doc = self.doc.clone();
        for (k, value) in values.iter() {
            let key: String = k.extract()?;
            doc.check_key(&key).map_err(PyKeyError::new_err)?;
            let v = py_to_toml(&value).map_err(|why| {
                PyTypeError::new_err(format!("{}: `{key}`: {why}", doc.path.display()))
            })?;
            doc.set(&key, v)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
        }
        let compiled = doc
            .compile()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        warn_all(py, &compiled)?;
        self.doc = doc;
        self.compiled = Arc::new(compiled);
        Ok(())
    }

    /// An independent copy (`set` on it leaves this one alone).
    fn copy(&self) -> Self {
        Self {
            doc: self.doc.clone(),
            compiled: self.compiled.clone(),
        }
    }

    /// What the registry says of `key`: unit, hard bounds, plausible range,
    /// whether it is a whole number, where it lives and its doc line.
    fn describe<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyDict>> {
        self.doc.check_key(key).map_err(PyKeyError::new_err)?;
        describe_key(py, key)
    }

    /// The scenario as TOML text: the file with every `set` of its keys
    /// applied (the asset's are in `asset_to_toml()`). Saved beside the
    /// original file, `garcia-twin run` of it runs this scenario.
    fn to_toml(&self) -> String {
        self.doc.to_toml()
    }

    /// The robot asset as TOML text, with every `set` of its keys
    /// (`geometry.wheel_radius`, `motor.resistance`, …).
    fn asset_to_toml(&self) -> Option<String> {
        self.doc.asset_to_toml()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, path={:?})",
            self.compiled.name,
            self.compiled.source.display().to_string()
        )
    }
}

/// Every key of the parameter registry (scenario and asset), in its order.
#[pyfunction]
pub fn registry_keys() -> Vec<&'static str> {
    registry::PARAMS.iter().map(|p| p.key).collect()
}

/// What the registry says of `key` (array indices may be given).
#[pyfunction]
pub fn describe_key<'py>(py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("key", key)?;
    match registry::find(key) {
        Some(p) => describe_param(&d, p)?,
        None => {
            let bare = registry::strip_indices(key);
            if !registry::OTHER_SCENARIO_KEYS.contains(&bare.as_str()) {
                return Err(PyKeyError::new_err(unknown_key_message(key)));
            }
            d.set_item("unit", "")?;
            d.set_item("kind", "text or choice")?;
            d.set_item("home", "scenario")?;
            d.set_item(
                "doc",
                "a scenario setting that is not a number (see docs/scenarios.md)",
            )?;
        }
    }
    Ok(d)
}

fn describe_param(d: &Bound<'_, PyDict>, p: &Param) -> PyResult<()> {
    d.set_item("unit", p.unit)?;
    d.set_item("kind", if p.integer { "whole number" } else { "number" })?;
    d.set_item("min", p.min.value)?;
    d.set_item("min_inclusive", p.min.inclusive)?;
    d.set_item("max", p.max.value)?;
    d.set_item("max_inclusive", p.max.inclusive)?;
    d.set_item("range", p.range_text())?;
    match p.plausible {
        Some((lo, hi, why)) => {
            d.set_item("plausible", (lo, hi))?;
            d.set_item("plausible_why", why)?;
        }
        None => {
            d.set_item("plausible", d.py().None())?;
        }
    }
    d.set_item(
        "home",
        match p.home {
            Home::Asset => "asset",
            Home::Scenario => "scenario",
        },
    )?;
    d.set_item("doc", p.doc)?;
    Ok(())
}

/// A Python value as TOML: numbers, text, true/false and lists of them.
pub(crate) fn py_to_toml(v: &Bound<'_, PyAny>) -> Result<toml::Value, String> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract().expect("a bool")));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| "must be a whole number between −2⁶³ and 2⁶³ − 1".into());
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract().expect("a float")));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_string()));
    }
    if let Ok(l) = v.cast::<PyList>() {
        return l
            .iter()
            .map(|x| py_to_toml(&x))
            .collect::<Result<_, _>>()
            .map(toml::Value::Array);
    }
    if let Ok(t) = v.cast::<PyTuple>() {
        return t
            .iter()
            .map(|x| py_to_toml(&x))
            .collect::<Result<_, _>>()
            .map(toml::Value::Array);
    }
    // numpy scalars and other numbers.
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(format!(
        "must be a number, text, true or false, or a list of them; got a {}",
        v.get_type()
            .name()
            .map_or_else(|_| "value".to_string(), |n| n.to_string())
    ))
}

/// A TOML value as Python's.
pub(crate) fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(x) => PyFloat::new(py, *x).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(toml_to_py(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}
