//! `hardsoft.theory`: the kinetic theory of the checks and the reports
//! (hardsoft-core, hardsoft-checks), each function applied elementwise to
//! a float or an array.

use crate::convert::hardsoft_err;
use hardsoft_checks::theory::{self as th, JSolution, Psi};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::IntoPyObjectExt;

/// A float or an array of floats.
#[derive(FromPyObject)]
pub enum Floats<'py> {
    Scalar(f64),
    Array(PyReadonlyArrayDyn<'py, f64>),
}

/// `f` elementwise: a float for a float, an array of the same shape for an
/// array.
fn map<'py>(py: Python<'py>, x: Floats<'py>, f: impl Fn(f64) -> PyResult<f64>) -> PyResult<Bound<'py, PyAny>> {
    match x {
        Floats::Scalar(v) => f(v)?.into_bound_py_any(py),
        Floats::Array(a) => {
            let a = a.as_array();
            let mut out = a.to_owned();
            for v in out.iter_mut() {
                *v = f(*v)?;
            }
            let arr: Bound<'py, PyArrayDyn<f64>> = out.into_pyarray(py);
            Ok(arr.into_any())
        }
    }
}

fn dim_ok(dim: usize) -> PyResult<()> {
    if dim == 2 || dim == 3 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!("dim = {dim}: must be 2 or 3")))
    }
}

fn psi_of(name: &str) -> PyResult<Psi> {
    Psi::ALL
        .into_iter()
        .find(|p| p.name() == name)
        .ok_or_else(|| PyValueError::new_err(format!("psi `{name}`: third_order (Eq. 8) or luding_mcnamara (Ψ_LM)")))
}

/// Haff's law, Eq. (4): E_τ = (1 + τ)^−2.
#[pyfunction]
pub fn haff_energy<'py>(py: Python<'py>, tau: Floats<'py>) -> PyResult<Bound<'py, PyAny>> {
    map(py, tau, |t| Ok(th::haff_energy(t)))
}

/// Enskog time, Eq. (5): t_E = √π a / (2^(D−1) D ν g_D(ν) √(T/m)), a = σ/2.
#[pyfunction]
#[pyo3(signature = (dim, nu, diameter=1.0, temperature=1.0, mass=1.0))]
pub fn enskog_time<'py>(
    py: Python<'py>,
    dim: usize,
    nu: Floats<'py>,
    diameter: f64,
    temperature: f64,
    mass: f64,
) -> PyResult<Bound<'py, PyAny>> {
    dim_ok(dim)?;
    map(py, nu, |n| Ok(hardsoft_core::theory::enskog_time(dim, n, diameter, temperature, mass)))
}

/// Contact probability g_D(ν): Henderson's g_2 (dim 2), Carnahan–Starling's
/// g_3 (dim 3).
#[pyfunction]
pub fn contact_probability<'py>(py: Python<'py>, dim: usize, nu: Floats<'py>) -> PyResult<Bound<'py, PyAny>> {
    dim_ok(dim)?;
    map(py, nu, |n| Ok(hardsoft_core::theory::contact_probability(dim, n)))
}

/// Scaled time of Eq. (4): τ = λ t / (2 D t_E(0)), λ = 1 − r² (None for r = 1).
#[pyfunction]
pub fn scaled_time<'py>(
    py: Python<'py>,
    dim: usize,
    restitution: f64,
    enskog_time0: f64,
    t: Floats<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    dim_ok(dim)?;
    if restitution == 1.0 {
        return Ok(py.None().into_bound(py));
    }
    map(py, t, |t| Ok(hardsoft_core::theory::scaled_time(dim, restitution, enskog_time0, t).unwrap_or(f64::NAN)))
}

/// Collision frequency per particle, Eq. (6): f_c = √E / t_E(0).
#[pyfunction]
pub fn collision_frequency<'py>(
    py: Python<'py>,
    energy: Floats<'py>,
    enskog_time0: f64,
) -> PyResult<Bound<'py, PyAny>> {
    map(py, energy, |e| Ok(th::collision_frequency(e, enskog_time0)))
}

/// Eq. (6) with Haff's law: f_c = 1 / ((1 + τ) t_E(0)).
#[pyfunction]
pub fn haff_collision_frequency<'py>(
    py: Python<'py>,
    tau: Floats<'py>,
    enskog_time0: f64,
) -> PyResult<Bound<'py, PyAny>> {
    map(py, tau, |t| Ok(th::haff_collision_frequency(t, enskog_time0)))
}

/// Collisions per particle from 0 to τ, Eq. (6) integrated: (2D/λ) ln(1+τ).
#[pyfunction]
pub fn collisions_per_particle<'py>(
    py: Python<'py>,
    dim: usize,
    restitution: f64,
    tau: Floats<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    dim_ok(dim)?;
    map(py, tau, |t| Ok(th::collisions_per_particle(dim, restitution, t).unwrap_or(f64::NAN)))
}

/// The 2D global equation of state (Luding 2001): reduced pressure
/// P = p/(nT) − 1 of hard discs, fluid and dense branches merged.
#[pyfunction]
pub fn pressure_global_2d<'py>(py: Python<'py>, nu: Floats<'py>) -> PyResult<Bound<'py, PyAny>> {
    map(py, nu, |n| Ok(th::pressure_global_2d(n)))
}

/// Reduced pressure of elastic hard spheres, P = 2^(D−1) ν g_D(ν).
#[pyfunction]
pub fn pressure_elastic<'py>(py: Python<'py>, dim: usize, nu: Floats<'py>) -> PyResult<Bound<'py, PyAny>> {
    dim_ok(dim)?;
    map(py, nu, |n| Ok(th::pressure_elastic(dim, n)))
}

/// The correction J = exp(Ψ(√π τ_c(0) √E)) of Eq. (8).
#[pyfunction]
#[pyo3(signature = (tau_c0, energy, psi="third_order"))]
pub fn j_correction<'py>(py: Python<'py>, tau_c0: f64, energy: Floats<'py>, psi: &str) -> PyResult<Bound<'py, PyAny>> {
    let p = psi_of(psi)?;
    map(py, energy, |e| Ok(p.j(tau_c0, e)))
}

/// E(τ) solving the J equation, Eq. (7)–(8), for `tau_c0` = t_c/t_E(0)
/// with Ψ third order (Eq. 8) or `luding_mcnamara` (Ψ_LM), by the solver
/// the checks and the report use (Dop853, dense output). `ratio=True` gives
/// E/E_τ instead. `tau_max` (default: the largest τ asked for, as the
/// report's 1.001 × its largest τ) is where the integration ends.
#[pyfunction]
#[pyo3(signature = (tau_c0, tau, psi="third_order", ratio=false, tau_max=None))]
pub fn j_solution<'py>(
    py: Python<'py>,
    tau_c0: f64,
    tau: Floats<'py>,
    psi: &str,
    ratio: bool,
    tau_max: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let p = psi_of(psi)?;
    let hi = match (&tau, tau_max) {
        (_, Some(m)) => m,
        (Floats::Scalar(t), None) => t * 1.001,
        (Floats::Array(a), None) => a.as_array().iter().copied().filter(|t| t.is_finite()).fold(0.0, f64::max) * 1.001,
    };
    let j = py.detach(|| JSolution::solve(tau_c0, p, hi.max(1e-12))).map_err(|e| hardsoft_err(e.into()))?;
    map(py, tau, |t| {
        let r = if ratio { j.try_ratio_to_haff(t) } else { j.try_energy(t) };
        r.map_err(|e| hardsoft_err(e.into()))
    })
}

/// Where E/E_τ of the J solution peaks: (τ, E/E_τ) there.
#[pyfunction]
#[pyo3(signature = (tau_c0, tau_max, psi="third_order"))]
pub fn j_peak(py: Python<'_>, tau_c0: f64, tau_max: f64, psi: &str) -> PyResult<(f64, f64)> {
    let p = psi_of(psi)?;
    let j = py.detach(|| JSolution::solve(tau_c0, p, tau_max)).map_err(|e| hardsoft_err(e.into()))?;
    Ok(j.peak_ratio_to_haff())
}
