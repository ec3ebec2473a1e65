//! Scenes, runs, run folders, gates and reports: the runner's, the series
//! reader's, the checks' and the reports' functions, as the CLI calls them.

use crate::convert::{hardsoft_err, json_to_py, scene_err, sets, to_table, EngineError, SceneError};
use hardsoft_core::{Scene, State};
use hardsoft_series::interrupt;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pyo3::IntoPyObjectExt;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

/// How often a call that runs with the GIL released looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// A scene from a dict (the TOML's keys), a file path or a built-in name,
/// with `sets` applied, checked by [`Scene::from_toml_with`] with its
/// messages; and the name a run folder gets.
pub fn load_scene(scene: &Bound<'_, PyAny>, sets: &[String]) -> PyResult<(String, Scene)> {
    if let Ok(d) = scene.extract::<Bound<'_, pyo3::types::PyDict>>() {
        let text = toml::to_string(&to_table(&d)?).map_err(|e| scene_err(format!("scene dict: {e}")))?;
        let s = Scene::from_toml_with(&text, sets).map_err(|e| scene_err(format!("scene dict: {e}")))?;
        return Ok(("scene".to_string(), s));
    }
    let spec: PathBuf = scene
        .extract()
        .map_err(|_| pyo3::exceptions::PyTypeError::new_err("scene: a path, a built-in scene's name or a dict"))?;
    hardsoft_reference::scenes::load_with(&spec.to_string_lossy(), sets).map_err(|e| scene_err(format!("{e:#}")))
}

/// The Python exception for an error of a run: scene and engine errors by
/// their kind, anything else as `HardsoftError`.
pub fn run_err(e: anyhow::Error) -> PyErr {
    if e.chain().any(|c| c.is::<hardsoft_core::SceneError>()) {
        return SceneError::new_err(format!("{e:#}"));
    }
    if e.chain().any(|c| c.is::<hardsoft_core::EngineError>()) {
        return EngineError::new_err(format!("{e:#}"));
    }
    hardsoft_err(e)
}

/// Runs `work` on a thread of its own with the GIL released, looking for
/// Ctrl-C every [`SIGNAL_POLL`]: on a signal the work is asked to stop (as
/// the CLI's handler asks: it writes its checkpoint), awaited, and the
/// signal's exception (KeyboardInterrupt) raised. No handler is installed.
pub fn polled<T: Send>(py: Python<'_>, work: impl FnOnce() -> anyhow::Result<T> + Send) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::scope(|s| {
        s.spawn(move || {
            let _ = tx.send(work());
        });
        // A Receiver is not Sync: it goes into each wait and comes back.
        let mut rx = rx;
        loop {
            let (back, got) = py.detach(move || {
                let got = rx.recv_timeout(SIGNAL_POLL);
                (rx, got)
            });
            rx = back;
            match got {
                Ok(r) => return r.map_err(run_err),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(signal) = py.check_signals() {
                        interrupt::request_stop();
                        let _ = py.detach(move || rx.recv());
                        interrupt::clear_stop();
                        return Err(signal);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(hardsoft_err(anyhow::anyhow!("the run's thread ended without a result")))
                }
            }
        }
    })
}

#[pyfunction]
#[pyo3(signature = (scene, out, set=None, force=false, quiet=true, state=None, frame=None))]
#[allow(clippy::too_many_arguments)]
pub fn run_scene(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    out: PathBuf,
    set: Option<Bound<'_, PyDict>>,
    force: bool,
    quiet: bool,
    state: Option<PathBuf>,
    frame: Option<usize>,
) -> PyResult<String> {
    let (name, scene) = load_scene(scene, &sets(set.as_ref())?)?;
    let opts = hardsoft_runner::run::RunOptions {
        state,
        frame,
        force,
        progress: !quiet,
        ..hardsoft_runner::run::RunOptions::new(&out)
    };
    let r = polled(py, || hardsoft_runner::run::run(&name, &scene, &opts))?;
    Ok(r.out.to_string_lossy().into_owned())
}

#[pyfunction]
#[pyo3(signature = (dir, quiet=true))]
pub fn resume_run(py: Python<'_>, dir: PathBuf, quiet: bool) -> PyResult<String> {
    let r = polled(py, || hardsoft_runner::run::resume(&dir, !quiet))?;
    Ok(r.out.to_string_lossy().into_owned())
}

/// A CSV of a run folder, read by the series crate's table reader: column
/// → float64 array (NaN where empty), or a list of str for a text column.
#[pyfunction]
pub fn read_table<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let t = hardsoft_series::Table::read(&path).map_err(hardsoft_err)?;
    let d = PyDict::new(py);
    for (k, name) in t.header.iter().enumerate() {
        let cells: Vec<&hardsoft_series::Cell> = t.rows.iter().filter_map(|r| r.get(k)).collect();
        let numeric = cells.iter().all(|c| c.as_f64().is_some() || matches!(c, hardsoft_series::Cell::Missing));
        if numeric {
            let v: Vec<f64> = cells.iter().map(|c| c.as_f64().unwrap_or(f64::NAN)).collect();
            d.set_item(name, v.into_pyarray(py))?;
        } else {
            let l = PyList::empty(py);
            for c in cells {
                match c {
                    hardsoft_series::Cell::Missing => l.append(py.None())?,
                    c => l.append(c.to_string())?,
                }
            }
            d.set_item(name, l)?;
        }
    }
    Ok(d)
}

/// A JSON record of a run folder (summary, provenance, checks) as dicts.
#[pyfunction]
pub fn read_json<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| hardsoft_err(anyhow::anyhow!("cannot read {}: {e}", path.display())))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| hardsoft_err(anyhow::anyhow!("{}: not JSON: {e}", path.display())))?;
    json_to_py(py, &v)
}

/// `(N, D)` rows of vectors as a numpy array.
pub fn vectors<'py, const D: usize>(
    py: Python<'py>,
    v: &[hardsoft_core::Vector<D>],
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
    let a =
        numpy::ndarray::Array2::from_shape_vec((v.len(), D), flat).map_err(|e| hardsoft_err(anyhow::anyhow!("{e}")))?;
    Ok(a.into_pyarray(py))
}

/// A state as a dict: `positions`, `velocities` (N × D, in particle-id
/// order), `box` (the side L), `diameter`, `mass`, `time`, `dim`, `meta`.
pub fn state_dict<'py, const D: usize>(py: Python<'py>, s: &State<D>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("dim", D)?;
    d.set_item("positions", vectors(py, &s.positions)?)?;
    d.set_item("velocities", vectors(py, &s.velocities)?)?;
    d.set_item("box", s.pbox.length)?;
    d.set_item("diameter", s.diameter)?;
    d.set_item("mass", s.mass)?;
    d.set_item("time", s.time)?;
    d.set_item("meta", s.meta.clone())?;
    Ok(d)
}

/// A hardsoft state file (`initial_state.txt`, `hardsoft init`), checked
/// against its SHA-256 line.
#[pyfunction]
pub fn read_state<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| hardsoft_err(anyhow::anyhow!("cannot read {}: {e}", path.display())))?;
    let name = path.display().to_string();
    match hardsoft_core::state::peek_dimension(&text) {
        Some(2) => state_dict(py, &State::<2>::from_text(&text, &name).map_err(|e| hardsoft_err(e.into()))?),
        _ => state_dict(py, &State::<3>::from_text(&text, &name).map_err(|e| hardsoft_err(e.into()))?),
    }
}

/// A configuration in another program's format (a snapshot's extended XYZ,
/// LAMMPS data or dump), read by the importer: `positions` (N × 3),
/// `velocities` (or None), `bounds` ((lo, hi) per axis), `time`, `frames`.
#[pyfunction]
#[pyo3(signature = (path, frame=None))]
pub fn read_configuration<'py>(py: Python<'py>, path: PathBuf, frame: Option<usize>) -> PyResult<Bound<'py, PyDict>> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| hardsoft_err(anyhow::anyhow!("cannot read {}: {e}", path.display())))?;
    let c = hardsoft_core::import::read(&text, frame)
        .map_err(|e| hardsoft_err(anyhow::Error::new(e).context(path.display().to_string())))?;
    let rows = |v: &[[f64; 3]]| -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let flat: Vec<f64> = v.iter().flatten().copied().collect();
        let a = numpy::ndarray::Array2::from_shape_vec((v.len(), 3), flat)
            .map_err(|e| hardsoft_err(anyhow::anyhow!("{e}")))?;
        Ok(a.into_pyarray(py))
    };
    let d = PyDict::new(py);
    d.set_item("positions", rows(&c.positions)?)?;
    d.set_item("velocities", c.velocities.as_deref().map(rows).transpose()?)?;
    d.set_item("radii", c.radii.map(|r| PyArray1::from_vec(py, r)))?;
    d.set_item("bounds", c.bounds.to_vec())?;
    d.set_item("time", c.time)?;
    d.set_item("frames", c.frames)?;
    d.set_item("frame", c.frame)?;
    Ok(d)
}

/// `hardsoft validate --suite SUITE --out OUT`: every gate's result as a
/// dict (`id`, `passed`, `value`, `tolerance`, `metric`, `reason`, …).
#[pyfunction]
#[pyo3(signature = (suite, out))]
pub fn validate_suite<'py>(py: Python<'py>, suite: &str, out: PathBuf) -> PyResult<Bound<'py, PyList>> {
    use hardsoft::commands::validate as gates;
    let s = match suite {
        "ci" => gates::Suite::Ci,
        "full" => gates::Suite::Full,
        "stress" => gates::Suite::Stress,
        other => return Err(pyo3::exceptions::PyValueError::new_err(format!("suite `{other}`: ci, full or stress"))),
    };
    let v = polled(py, || {
        let v = gates::validate_with(s, &out, gates::Faults::default(), None, &mut |_| {})?;
        gates::write_reports(&v, &out, None)?;
        Ok(v)
    })?;
    let l = PyList::empty(py);
    for g in &v.results {
        let j = serde_json::to_value(g).map_err(|e| hardsoft_err(e.into()))?;
        l.append(json_to_py(py, &j)?)?;
    }
    Ok(l)
}

/// `hardsoft report TARGET [--out OUT] [--quick] [--set …]`: the path of
/// `report.html`.
#[pyfunction]
#[pyo3(signature = (target, out=None, quick=false, set=None, quiet=true))]
pub fn write_report(
    py: Python<'_>,
    target: PathBuf,
    out: Option<PathBuf>,
    quick: bool,
    set: Option<Bound<'_, PyDict>>,
    quiet: bool,
) -> PyResult<String> {
    let opts = hardsoft::commands::report::ReportOptions {
        out,
        quick,
        rerun_references: false,
        work_precision: None,
        progress: !quiet,
        sets: sets(set.as_ref())?,
        single_file: false,
    };
    let spec = target.to_string_lossy().into_owned();
    let r = polled(py, || hardsoft::commands::report::report(&spec, &opts))?;
    Ok(r.html.to_string_lossy().into_owned())
}

/// The built-in scenes' names and their TOML text.
#[pyfunction]
pub fn builtin_scenes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (name, text) in hardsoft_reference::scenes::BUILTIN {
        d.set_item(name, text.into_bound_py_any(py)?)?;
    }
    Ok(d)
}

/// The resolved scene (defaults filled in) as TOML text.
#[pyfunction]
#[pyo3(signature = (scene, set=None))]
pub fn resolve_scene(scene: &Bound<'_, PyAny>, set: Option<Bound<'_, PyDict>>) -> PyResult<String> {
    Ok(load_scene(scene, &sets(set.as_ref())?)?.1.to_toml())
}
