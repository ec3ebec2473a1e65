//! `EdEngine` and `MdEngine` step by step: the engines of the CLI, built
//! from a scene as the runner builds them, advanced in chunks between which
//! Ctrl-C is looked for, so that an interrupted call leaves the engine
//! usable (a chunk ends after a whole event or step, and calling again
//! continues as one call would).

use crate::convert::{engine_err, hardsoft_err, HardsoftError};
use crate::runs::{load_scene, state_dict, vectors};
use hardsoft_core::{Checkpoint, Dec, Enc, Engine, PeriodicBox, Scene, State, Target, Vector};
use hardsoft_ed::{EdConfig, EdEngine};
use hardsoft_md::MdEngine;
use numpy::{PyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::PathBuf;

/// ED events per chunk between looks for Ctrl-C (a few ms).
const ED_CHUNK: u64 = 1 << 14;
/// MD atom-steps per chunk (the runner's chunk, about 2^20).
const MD_ATOM_STEPS: u64 = 1 << 20;

/// What an engine needs of its scene for `tau`.
#[derive(Clone, Copy)]
struct Units {
    dim: usize,
    restitution: f64,
    enskog_time0: f64,
}

impl Units {
    fn of(scene: &Scene) -> Self {
        Units { dim: scene.dim, restitution: scene.restitution, enskog_time0: scene.enskog_time0() }
    }
    fn tau(u: Option<Units>, t: f64) -> Option<f64> {
        u.and_then(|u| hardsoft_core::theory::scaled_time(u.dim, u.restitution, u.enskog_time0, t))
    }
}

/// The initial state from `state` (None: the scene's generator; a path:
/// a state file or another program's configuration, checked against the
/// scene; a dict as `Run.initial_state()` gives) or from arrays.
#[allow(clippy::too_many_arguments)]
fn initial<const D: usize>(
    py: Python<'_>,
    scene: &Scene,
    state: Option<&Bound<'_, PyAny>>,
    positions: Option<PyReadonlyArray2<'_, f64>>,
    velocities: Option<PyReadonlyArray2<'_, f64>>,
    length: Option<f64>,
    diameter: Option<f64>,
    mass: Option<f64>,
    frame: Option<usize>,
) -> PyResult<State<D>> {
    use hardsoft_runner::state::{obtain_state_from, StateSource};
    if let Some(s) = state {
        if let Ok(d) = s.extract::<Bound<'_, PyDict>>() {
            let get = |k: &str| d.get_item(k).ok().flatten();
            let pos = get("positions").ok_or_else(|| PyValueError::new_err("state dict: no `positions`"))?;
            let vel = get("velocities").ok_or_else(|| PyValueError::new_err("state dict: no `velocities`"))?;
            let num = |k: &str| get(k).map(|v| v.extract::<f64>()).transpose();
            let mut st = from_arrays::<D>(
                scene,
                pos.extract()?,
                vel.extract()?,
                length.or(num("box")?),
                diameter.or(num("diameter")?),
                mass.or(num("mass")?),
            )?;
            st.time = num("time")?.unwrap_or(0.0);
            return Ok(st);
        }
        let path: PathBuf = s.extract().map_err(|_| PyTypeError::new_err("state: a path or a dict"))?;
        let src = StateSource { path, frame };
        return py
            .detach(|| obtain_state_from::<D>(scene, Some(&src), false))
            .map(|(s, _)| s)
            .map_err(crate::runs::run_err);
    }
    match (positions, velocities) {
        (Some(p), Some(v)) => from_arrays::<D>(scene, p, v, length, diameter, mass),
        (None, None) => crate::runs::polled(py, || obtain_state_from::<D>(scene, None, false)).map(|(s, _)| s),
        _ => Err(PyValueError::new_err("give both positions and velocities")),
    }
}

fn rows<const D: usize>(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<Vector<D>>> {
    let a = a.as_array();
    if a.ncols() != D {
        return Err(PyValueError::new_err(format!("{what}: {} columns, the scene has dim = {D}", a.ncols())));
    }
    Ok(a.rows().into_iter().map(|r| Vector::<D>::from_fn(|k, _| r[k])).collect())
}

fn from_arrays<const D: usize>(
    scene: &Scene,
    p: PyReadonlyArray2<'_, f64>,
    v: PyReadonlyArray2<'_, f64>,
    length: Option<f64>,
    diameter: Option<f64>,
    mass: Option<f64>,
) -> PyResult<State<D>> {
    let (positions, velocities) = (rows::<D>(&p, "positions")?, rows::<D>(&v, "velocities")?);
    if positions.len() != velocities.len() {
        return Err(PyValueError::new_err(format!(
            "{} positions but {} velocities",
            positions.len(),
            velocities.len()
        )));
    }
    let l = length.unwrap_or(scene.pbox().length);
    if !(l.is_finite() && l > 0.0) {
        return Err(PyValueError::new_err(format!("box = {l}: the side must be positive")));
    }
    Ok(State {
        pbox: PeriodicBox::new(l),
        diameter: diameter.unwrap_or(scene.diameter),
        mass: mass.unwrap_or(scene.mass),
        time: 0.0,
        positions,
        velocities,
        meta: Vec::new(),
    })
}

/// An engine snapshot as the CLI writes one: the engine's own encoding
/// ([`Checkpoint::save`]), sealed with length and SHA-256.
fn sealed<E: Checkpoint>(e: &E) -> Vec<u8> {
    let mut enc = Enc::new();
    e.save(&mut enc);
    enc.seal()
}

/// The tag and dimension a snapshot starts with.
fn peek(bytes: &[u8]) -> PyResult<(String, usize)> {
    let mut d = Dec::unseal(bytes).map_err(|e| hardsoft_err(e.into()))?;
    let tag = d.string().map_err(|e| hardsoft_err(e.into()))?;
    let dim = d.usize().map_err(|e| hardsoft_err(e.into()))?;
    Ok((tag, dim))
}

/// Decodes an engine from a sealed snapshot: one written by
/// `save_checkpoint`, or the snapshot of a CLI task in progress
/// (`RUN/checkpoint/*.ckpt`), which opens with the engine and goes on with
/// the runner's own fields (left unread; the seal covers them all).
fn unsealed<E: Checkpoint>(bytes: &[u8]) -> PyResult<E> {
    let mut d = Dec::unseal(bytes).map_err(|e| hardsoft_err(e.into()))?;
    E::load(&mut d).map_err(|e| hardsoft_err(e.into()))
}

/// The bytes of `source`: bytes as they are, else a file's.
fn snapshot_bytes(source: &Bound<'_, PyAny>) -> PyResult<Vec<u8>> {
    if source.is_instance_of::<PyBytes>() {
        return source.extract();
    }
    let path: PathBuf = source.extract()?;
    read_bytes(&path)
}

fn read_bytes(path: &std::path::Path) -> PyResult<Vec<u8>> {
    std::fs::read(path).map_err(|e| hardsoft_err(anyhow::anyhow!("cannot read {}: {e}", path.display())))
}

fn write_bytes(path: &std::path::Path, b: &[u8]) -> PyResult<()> {
    hardsoft_series::write_atomic(path, b).map_err(hardsoft_err)
}

/// Advances in chunks of `budget`, looking for Ctrl-C between them with
/// the GIL held, the work itself with the GIL released.
fn advance_polled<const D: usize, E: Engine<D> + Send>(
    py: Python<'_>,
    e: &mut E,
    target: Target,
    budget: u64,
) -> PyResult<()> {
    loop {
        let done = py.detach(|| e.advance_some(target, budget)).map_err(engine_err)?;
        if done {
            return Ok(());
        }
        py.check_signals()?;
    }
}

enum Ed {
    D2(EdEngine<2>),
    D3(EdEngine<3>),
}

macro_rules! each {
    ($v:expr, $t:ident, $e:ident => $body:expr) => {
        match $v {
            $t::D2($e) => $body,
            $t::D3($e) => $body,
        }
    };
}

/// Event-driven hard spheres with the TC model, the CLI's ED engine.
///
/// EdEngine(scene, state=None, *, positions=None, velocities=None, box=None,
///          diameter=None, mass=None, frame=None, set=None)
///
/// `scene`: a path, a built-in name or a dict (as `hardsoft.run`); its
/// restitution and TC contact time configure the engine. The initial state
/// is the scene's generated one when `state` and the arrays are omitted; a
/// path (state file, extended XYZ, LAMMPS data or dump; `frame` picks one),
/// a dict as `Run.initial_state()` returns, or `positions` and `velocities`
/// (N × D arrays) with the box side `box` (default: the scene's).
#[pyclass(name = "EdEngine", module = "hardsoft")]
pub struct PyEd {
    e: Ed,
    units: Option<Units>,
}

#[pymethods]
impl PyEd {
    #[new]
    #[pyo3(signature = (scene, state=None, *, positions=None, velocities=None, r#box=None, diameter=None, mass=None, frame=None, set=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: &Bound<'_, PyAny>,
        state: Option<&Bound<'_, PyAny>>,
        positions: Option<PyReadonlyArray2<'_, f64>>,
        velocities: Option<PyReadonlyArray2<'_, f64>>,
        r#box: Option<f64>,
        diameter: Option<f64>,
        mass: Option<f64>,
        frame: Option<usize>,
        set: Option<Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let (_, scene) = load_scene(scene, &crate::convert::sets(set.as_ref())?)?;
        // As the runner configures it (hardsoft_runner::ed::run_ed).
        let config =
            EdConfig { restitution: scene.restitution, contact_time: scene.ed_contact_time(), contact_stats: None };
        let e = match scene.dim {
            2 => {
                let s = initial::<2>(py, &scene, state, positions, velocities, r#box, diameter, mass, frame)?;
                Ed::D2(EdEngine::new(&s, config).map_err(engine_err)?)
            }
            _ => {
                let s = initial::<3>(py, &scene, state, positions, velocities, r#box, diameter, mass, frame)?;
                Ed::D3(EdEngine::new(&s, config).map_err(engine_err)?)
            }
        };
        Ok(PyEd { e, units: Some(Units::of(&scene)) })
    }

    /// Advances to time `t` exactly (every event before it, then the free
    /// flight up to it). Pieces end where one call does, to the bit.
    fn advance(&mut self, py: Python<'_>, t: f64) -> PyResult<()> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t = {t} is not finite")));
        }
        each!(&mut self.e, Ed, e => advance_polled(py, e, Target::Time(t), ED_CHUNK))
    }

    /// Advances until `n` more binary collisions have happened.
    fn advance_collisions(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let c = self.collisions() + n;
        each!(&mut self.e, Ed, e => advance_polled(py, e, Target::Collisions(c), ED_CHUNK))
    }

    /// Simulated time now.
    #[getter]
    fn time(&self) -> f64 {
        each!(&self.e, Ed, e => e.time())
    }

    /// Scaled time τ = λ t / (2 D t_E(0)) of the scene (None for r = 1 or
    /// an engine loaded without a scene).
    #[getter]
    fn tau(&self) -> Option<f64> {
        Units::tau(self.units, self.time())
    }

    #[getter]
    fn dim(&self) -> usize {
        if matches!(self.e, Ed::D2(_)) {
            2
        } else {
            3
        }
    }

    /// Binary collisions since the start.
    #[getter]
    fn collisions(&self) -> u64 {
        each!(&self.e, Ed, e => e.collisions())
    }

    /// Collisions per particle (each collision counts for both), by id.
    fn particle_collisions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_vec(py, each!(&self.e, Ed, e => e.particle_collisions()))
    }

    /// The engine's counters: collisions, tc_elastic, crossings, stale.
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = each!(&self.e, Ed, e => e.counters());
        let d = PyDict::new(py);
        d.set_item("collisions", c.collisions)?;
        d.set_item("tc_elastic", c.tc_elastic)?;
        d.set_item("crossings", c.crossings)?;
        d.set_item("stale", c.stale)?;
        Ok(d)
    }

    /// Kinetic energy Σ m v²/2 now (summed in particle-id order).
    #[getter]
    fn kinetic_energy(&self) -> f64 {
        each!(&self.e, Ed, e => e.kinetic_energy())
    }

    /// Positions at the current time (N × D copy, by id, wrapped into the
    /// box), computed from the particles' own clocks; the engine is not
    /// changed.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        each!(&self.e, Ed, e => vectors(py, &e.state().positions))
    }

    /// Velocities now (N × D copy, by id).
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        each!(&self.e, Ed, e => vectors(py, &e.state().velocities))
    }

    /// The state now as a dict (positions, velocities, box, diameter, mass,
    /// time, dim, meta), as `Run.initial_state()` gives it.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        each!(&self.e, Ed, e => state_dict(py, &e.state()))
    }

    /// The engine's sealed snapshot: the encoding the CLI's checkpoints use.
    fn checkpoint<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &each!(&self.e, Ed, e => sealed(e)))
    }

    /// Writes `checkpoint()` to `path` (atomically).
    fn save_checkpoint(&self, path: PathBuf) -> PyResult<()> {
        write_bytes(&path, &each!(&self.e, Ed, e => sealed(e)))
    }

    /// An engine from `checkpoint()` bytes or a `save_checkpoint` file, or
    /// from the ED task snapshot of an interrupted CLI run
    /// (`RUN/checkpoint/*.ckpt`), continuing from the same bits.
    /// `scene` (optional) gives `tau`.
    #[staticmethod]
    #[pyo3(signature = (source, scene=None))]
    fn load_checkpoint(source: &Bound<'_, PyAny>, scene: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let bytes = snapshot_bytes(source)?;
        let e = match peek(&bytes)? {
            (t, 2) if t == "ed" => Ed::D2(unsealed(&bytes)?),
            (t, 3) if t == "ed" => Ed::D3(unsealed(&bytes)?),
            (t, d) => return Err(HardsoftError::new_err(format!("a snapshot of the `{t}` engine in {d}D, not ED"))),
        };
        let units = scene.map(|s| load_scene(s, &[])).transpose()?.map(|(_, s)| Units::of(&s));
        Ok(PyEd { e, units })
    }

    fn __repr__(&self) -> String {
        format!("EdEngine(dim={}, t={}, collisions={})", self.dim(), self.time(), self.collisions())
    }
}

enum Md {
    D2(MdEngine<2>),
    D3(MdEngine<3>),
}

/// Time-stepped soft spheres with a linear spring-dashpot contact, the
/// CLI's MD engine.
///
/// MdEngine(scene, state=None, *, positions=None, velocities=None, box=None,
///          diameter=None, mass=None, frame=None, set=None)
///
/// As `EdEngine`; the scene's `[md]` section gives the contact law and the
/// step, checked against the stability limit as the CLI checks it.
#[pyclass(name = "MdEngine", module = "hardsoft")]
pub struct PyMd {
    e: Md,
    units: Option<Units>,
    budget: u64,
}

#[pymethods]
impl PyMd {
    #[new]
    #[pyo3(signature = (scene, state=None, *, positions=None, velocities=None, r#box=None, diameter=None, mass=None, frame=None, set=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: &Bound<'_, PyAny>,
        state: Option<&Bound<'_, PyAny>>,
        positions: Option<PyReadonlyArray2<'_, f64>>,
        velocities: Option<PyReadonlyArray2<'_, f64>>,
        r#box: Option<f64>,
        diameter: Option<f64>,
        mass: Option<f64>,
        frame: Option<usize>,
        set: Option<Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let (_, scene) = load_scene(scene, &crate::convert::sets(set.as_ref())?)?;
        // As the runner builds it (hardsoft_runner::md::run_md).
        let config = scene.md_config().map_err(engine_err)?;
        macro_rules! build {
            ($d:literal, $v:ident) => {{
                let s = initial::<$d>(py, &scene, state, positions, velocities, r#box, diameter, mass, frame)?;
                let md = MdEngine::new(&s, config).map_err(engine_err)?;
                hardsoft_md::check_step(md.contact_law(), config.dt, s.diameter).map_err(engine_err)?;
                (Md::$v(md), s.len())
            }};
        }
        let (e, n) = match scene.dim {
            2 => build!(2, D2),
            _ => build!(3, D3),
        };
        Ok(PyMd { e, units: Some(Units::of(&scene)), budget: (MD_ATOM_STEPS / n.max(1) as u64).max(1) })
    }

    /// Advances to the first step boundary at or after time `t`.
    fn advance(&mut self, py: Python<'_>, t: f64) -> PyResult<()> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t = {t} is not finite")));
        }
        let b = self.budget;
        each!(&mut self.e, Md, e => advance_polled(py, e, Target::Time(t), b))
    }

    /// `n` more time steps.
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let mut left = n;
        while left > 0 {
            let k = left.min(self.budget);
            // A target beyond any step: exactly `k` steps are made.
            py.detach(|| each!(&mut self.e, Md, e => e.advance_some(Target::Time(f64::MAX), k))).map_err(engine_err)?;
            left -= k;
            if left > 0 {
                py.check_signals()?;
            }
        }
        Ok(())
    }

    /// Advances until `n` more contacts have begun.
    fn advance_collisions(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let c = self.collisions() + n;
        let b = self.budget;
        each!(&mut self.e, Md, e => advance_polled(py, e, Target::Collisions(c), b))
    }

    /// Simulated time now (t0 + steps · dt).
    #[getter]
    fn time(&self) -> f64 {
        each!(&self.e, Md, e => e.time())
    }

    /// Scaled time τ of the scene (None for r = 1 or without a scene).
    #[getter]
    fn tau(&self) -> Option<f64> {
        Units::tau(self.units, self.time())
    }

    #[getter]
    fn dim(&self) -> usize {
        if matches!(self.e, Md::D2(_)) {
            2
        } else {
            3
        }
    }

    /// Time steps made.
    #[getter]
    fn steps(&self) -> u64 {
        each!(&self.e, Md, e => e.steps())
    }

    /// The time step.
    #[getter]
    fn dt(&self) -> f64 {
        each!(&self.e, Md, e => e.dt())
    }

    /// Contacts begun since the start.
    #[getter]
    fn collisions(&self) -> u64 {
        each!(&self.e, Md, e => e.collisions())
    }

    /// Contacts begun per particle, by id.
    fn particle_collisions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_vec(py, each!(&self.e, Md, e => e.particle_collisions()))
    }

    /// Kinetic energy Σ m v²/2 now.
    #[getter]
    fn kinetic_energy(&self) -> f64 {
        each!(&self.e, Md, e => e.kinetic_energy())
    }

    /// Positions now (N × D copy, by id, wrapped into the box).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        each!(&self.e, Md, e => vectors(py, &e.state().positions))
    }

    /// Velocities now (N × D copy, by id).
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        each!(&self.e, Md, e => vectors(py, e.velocities()))
    }

    /// The state now as a dict (see `EdEngine.state`).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        each!(&self.e, Md, e => state_dict(py, &e.state()))
    }

    /// The engine's sealed snapshot: the encoding the CLI's checkpoints use.
    fn checkpoint<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &each!(&self.e, Md, e => sealed(e)))
    }

    /// Writes `checkpoint()` to `path` (atomically).
    fn save_checkpoint(&self, path: PathBuf) -> PyResult<()> {
        write_bytes(&path, &each!(&self.e, Md, e => sealed(e)))
    }

    /// An engine from `checkpoint()` bytes, a `save_checkpoint` file or the
    /// MD task snapshot of an interrupted CLI run (`*.ckpt`).
    #[staticmethod]
    #[pyo3(signature = (source, scene=None))]
    fn load_checkpoint(source: &Bound<'_, PyAny>, scene: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let bytes = snapshot_bytes(source)?;
        let (e, n) = match peek(&bytes)? {
            (t, 2) if t == "md" => {
                let e: MdEngine<2> = unsealed(&bytes)?;
                let n = e.positions().len();
                (Md::D2(e), n)
            }
            (t, 3) if t == "md" => {
                let e: MdEngine<3> = unsealed(&bytes)?;
                let n = e.positions().len();
                (Md::D3(e), n)
            }
            (t, d) => return Err(HardsoftError::new_err(format!("a snapshot of the `{t}` engine in {d}D, not MD"))),
        };
        let units = scene.map(|s| load_scene(s, &[])).transpose()?.map(|(_, s)| Units::of(&s));
        Ok(PyMd { e, units, budget: (MD_ATOM_STEPS / n.max(1) as u64).max(1) })
    }

    fn __repr__(&self) -> String {
        format!("MdEngine(dim={}, t={}, steps={})", self.dim(), self.time(), self.steps())
    }
}
