//! Python values ↔ TOML (scenes, `--set` values) and JSON (summaries,
//! provenance, gate results), and the exceptions the package raises.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use pyo3::IntoPyObjectExt;

create_exception!(hardsoft, HardsoftError, PyException, "An error of hardsoft, with the message the CLI prints.");
create_exception!(
    hardsoft,
    SceneError,
    HardsoftError,
    "A scene that cannot be used: unknown key, bad value, no such file or built-in name (the CLI's message)."
);
create_exception!(
    hardsoft,
    EngineError,
    HardsoftError,
    "An engine that cannot go on: overlap, inelastic collapse, unstable step (the engine's message)."
);

/// Any error of the Rust side, with its whole chain as the CLI prints it.
pub fn hardsoft_err(e: anyhow::Error) -> PyErr {
    HardsoftError::new_err(format!("{e:#}"))
}

pub fn scene_err(e: impl std::fmt::Display) -> PyErr {
    SceneError::new_err(e.to_string())
}

pub fn engine_err(e: hardsoft_core::EngineError) -> PyErr {
    EngineError::new_err(e.to_string())
}

/// A Python value as TOML: bool, int, float, str, list/tuple, dict.
pub fn to_toml(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    // bool first: a Python bool is also an int.
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyDict>() {
        return Ok(toml::Value::Table(to_table(&v.extract::<Bound<'_, PyDict>>()?)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.extract()?;
        return Ok(toml::Value::Array(items.iter().map(to_toml).collect::<PyResult<_>>()?));
    }
    // numpy scalars and the like: a float if they convert to one.
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(PyTypeError::new_err(format!("cannot put a {} into a scene", v.get_type().name()?)))
}

pub fn to_table(d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| PyTypeError::new_err("scene keys must be strings"))?;
        t.insert(key, to_toml(&v)?);
    }
    Ok(t)
}

/// `set={"stop.tau": 5}` as the CLI's `--set stop.tau=5` strings.
pub fn sets(set: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    if let Some(d) = set {
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| PyTypeError::new_err("set keys must be strings"))?;
            out.push(format!("{key}={}", to_toml(&v)?));
        }
    }
    Ok(out)
}

/// JSON as Python: objects → dict, arrays → list, null → None.
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    match v {
        Value::Null => Ok(py.None().into_bound(py)),
        Value::Bool(b) => b.into_bound_py_any(py),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_bound_py_any(py),
            (None, Some(i)) => i.into_bound_py_any(py),
            _ => n.as_f64().unwrap_or(f64::NAN).into_bound_py_any(py),
        },
        Value::String(s) => s.into_bound_py_any(py),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json_to_py(py, x)?)?;
            }
            Ok(l.into_any())
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            Ok(d.into_any())
        }
    }
}
