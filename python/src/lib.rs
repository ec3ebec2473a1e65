//! The native part of the Python package `hardsoft` (`hardsoft._hardsoft`):
//! thin bindings of the workspace crates; the package's Python files add
//! the `Run` class and the documentation. Nothing here re-implements the
//! physics, the scene checks or the file formats.

mod convert;
mod engines;
mod runs;
mod theory;

use pyo3::prelude::*;

#[pymodule]
fn _hardsoft(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("HardsoftError", py.get_type::<convert::HardsoftError>())?;
    m.add("SceneError", py.get_type::<convert::SceneError>())?;
    m.add("EngineError", py.get_type::<convert::EngineError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("GIT_COMMIT", hardsoft_series::provenance::GIT_COMMIT)?;
    m.add_class::<engines::PyEd>()?;
    m.add_class::<engines::PyMd>()?;
    m.add_function(wrap_pyfunction!(runs::run_scene, m)?)?;
    m.add_function(wrap_pyfunction!(runs::resume_run, m)?)?;
    m.add_function(wrap_pyfunction!(runs::read_table, m)?)?;
    m.add_function(wrap_pyfunction!(runs::read_json, m)?)?;
    m.add_function(wrap_pyfunction!(runs::read_state, m)?)?;
    m.add_function(wrap_pyfunction!(runs::read_configuration, m)?)?;
    m.add_function(wrap_pyfunction!(runs::validate_suite, m)?)?;
    m.add_function(wrap_pyfunction!(runs::write_report, m)?)?;
    m.add_function(wrap_pyfunction!(runs::builtin_scenes, m)?)?;
    m.add_function(wrap_pyfunction!(runs::resolve_scene, m)?)?;
    m.add_function(wrap_pyfunction!(theory::haff_energy, m)?)?;
    m.add_function(wrap_pyfunction!(theory::enskog_time, m)?)?;
    m.add_function(wrap_pyfunction!(theory::contact_probability, m)?)?;
    m.add_function(wrap_pyfunction!(theory::scaled_time, m)?)?;
    m.add_function(wrap_pyfunction!(theory::collision_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(theory::haff_collision_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(theory::collisions_per_particle, m)?)?;
    m.add_function(wrap_pyfunction!(theory::pressure_global_2d, m)?)?;
    m.add_function(wrap_pyfunction!(theory::pressure_elastic, m)?)?;
    m.add_function(wrap_pyfunction!(theory::j_correction, m)?)?;
    m.add_function(wrap_pyfunction!(theory::j_solution, m)?)?;
    m.add_function(wrap_pyfunction!(theory::j_peak, m)?)?;
    Ok(())
}
