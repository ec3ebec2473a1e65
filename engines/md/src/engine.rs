//! The time-stepped engine: velocity Verlet as LAMMPS `fix nve` with the
//! pair force of `pair_style gran/hooke` (physics.md, "LAMMPS and
//! LIGGGHTS"), a Verlet list over a cell grid, and guards that stop a run
//! with a diagnosis instead of producing garbage.
//!
//! One step (`h = dt`), as LAMMPS `Verlet::run` orders it:
//! 1. `v ← v + (h/2m) F(t)`, `x ← x + h v` (`initial_integrate`),
//! 2. rebuild the list if some particle moved more than half the skin,
//! 3. `F(t+h)` from the new positions and the *half-step* velocities,
//! 4. `v ← v + (h/2m) F(t+h)` (`final_integrate`).
//!
//! Only particles in contact feel a force, so the kicks of steps 1 and 4
//! touch just them (`v + (h/2m)·0 = v` for the rest); the drift and the
//! displacement check are the only loops over all particles. Positions go
//! to a spare buffer, kicked velocities are logged: only a step that passes
//! every guard is committed (buffers swapped), a failed one is undone, so
//! after an error the last good step is what the engine shows.
//!
//! Forces: a search over the half pair list collects the open contacts in
//! pair order with their force; a serial pass then adds `+F` to `i` and
//! `−F` to `j` in contact order. Contacts are few (0.01–0.3 per particle in
//! the scenes of the paper), so the serial part is small, and every sum has
//! one fixed order.
//!
//! Threads: the drift, the contact search and the list build run on the
//! current rayon pool (the caller picks its size with
//! `ThreadPoolBuilder::install`), over blocks of fixed size (particles,
//! pairs, cells), each block into its own buffer, combined in block order;
//! what is combined across blocks is either concatenated, a boolean, an
//! integer or a maximum. The results are therefore bit-identical for any
//! number of threads (`tests/threads.rs`). A system of one block per loop
//! runs serially, without touching rayon.
//!
//! The Verlet skin adapts at each rebuild to the fastest particle (see
//! [`optimal_skin`]); the grid keeps the cell size of the first skin, so a
//! cooling gas only ever shrinks it.

use crate::law::ContactLaw;
use crate::neighbour::{find_pair, Builder, Pair};
use hardsoft_core::{
    Checkpoint, CheckpointError, Dec, Enc, Engine, EngineError, PeriodicBox, Scene, State, Target, Vector,
};
use rayon::prelude::*;

/// Range of the adaptive Verlet skin, in units of σ.
const MIN_SKIN: f64 = 0.02;
const MAX_SKIN: f64 = 0.5;

/// Cost of one list build per particle, in units of the force loop's cost
/// per listed pair and step (measured with `benches/throughput.rs`, 3D,
/// ν = 0.25). It sets the adaptive skin: see [`optimal_skin`].
const REBUILD_COST_PAIRS: f64 = 48.0;

/// Skin that minimises the cost per particle and step, `½ n V_D (σ + s)^D`
/// listed pairs plus a rebuild every `s / (2 v_max dt)` steps (the fastest
/// particle crossing half the skin).
fn optimal_skin<const D: usize>(density: f64, sigma: f64, v_max: f64, dt: f64) -> f64 {
    let unit_ball = match D {
        1 => 2.0,
        2 => std::f64::consts::PI,
        _ => 4.0 / 3.0 * std::f64::consts::PI,
    };
    let cost =
        |s: f64| 0.5 * density * unit_ball * (sigma + s).powi(D as i32) + REBUILD_COST_PAIRS * 2.0 * v_max * dt / s;
    // A log grid over the allowed range is plenty for a flat optimum.
    (0..=64)
        .map(|k| sigma * MIN_SKIN * (MAX_SKIN / MIN_SKIN).powf(k as f64 / 64.0))
        .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
        .expect("non-empty grid")
}

/// `t` within this fraction of a step of a step boundary counts as that
/// boundary (a time target computed as `n·dt` must not cost a step more).
const TIME_SLACK: f64 = 1e-9;

/// What the engine needs beyond the particles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MdConfig {
    /// Duration `t_c` of an unclamped binary contact.
    pub contact_time: f64,
    /// Normal restitution `r`, `0 < r ≤ 1`.
    pub restitution: f64,
    /// Time step.
    pub dt: f64,
    /// Clamp the normal force to `F ≥ 0`.
    pub clamp: bool,
    /// Largest overlap, as a fraction of σ, before a run is stopped.
    pub max_overlap: f64,
}

impl MdConfig {
    /// From a scene's `[md]` section (`contact_time | tau_c0`,
    /// `steps_per_contact | dt`, `clamp`, `max_overlap`).
    pub fn from_scene(scene: &Scene) -> Result<Self, EngineError> {
        let contact_time = scene.md_contact_time().ok_or_else(|| {
            EngineError::Config("soft spheres need a contact duration: give [md] contact_time or tau_c0".into())
        })?;
        let dt = scene.md_dt().expect("a contact time gives a step");
        Ok(Self {
            contact_time,
            restitution: scene.restitution,
            dt,
            clamp: scene.md.clamp,
            max_overlap: scene.md.max_overlap,
        })
    }
}

/// One open contact of the step: pair `(i, j)` (`i < j`), the force on `i`
/// (`−force` acts on `j`), the overlap `δ`, and whether it opened this step.
#[derive(Clone, Copy, Debug)]
struct Contact<const D: usize> {
    /// Index in the pair list.
    pair: u32,
    i: u32,
    j: u32,
    force: Vector<D>,
    overlap: f64,
    opened: bool,
}

/// Results of the contact search over a block of pairs. Only quantities
/// whose combination does not depend on how the pairs are split: counts,
/// the first maximum, the first bad pair.
#[derive(Clone, Copy, Debug)]
struct Tally {
    /// Contacts that opened this step.
    opened: u64,
    /// Largest overlap `δ` and its pair (the first in pair order on ties).
    worst: f64,
    worst_pair: (u32, u32),
    /// First pair whose force is not finite.
    bad_force: Option<(u32, u32)>,
}

impl Default for Tally {
    fn default() -> Self {
        Tally::EMPTY
    }
}

impl Tally {
    const EMPTY: Tally = Tally { opened: 0, worst: f64::NEG_INFINITY, worst_pair: (0, 0), bad_force: None };

    /// Combines with the tally of the next block.
    fn absorb(&mut self, o: &Tally) {
        self.opened += o.opened;
        if o.worst > self.worst {
            self.worst = o.worst;
            self.worst_pair = o.worst_pair;
        }
        self.bad_force = self.bad_force.or(o.bad_force);
    }
}

/// Pairs per block of the contact search. A parallel search runs blocks
/// on threads, each into its own contact buffer, and concatenates the
/// buffers in block order: the contact list, and with it every force sum
/// (formed in contact order), is then the same for any thread count.
const PAIR_BLOCK: usize = 4096;

/// Constants of the pair force, in LAMMPS' form.
#[derive(Clone, Copy, Debug)]
struct PairForce {
    /// `kn`.
    stiffness: f64,
    /// `meff·gamman` (`gamman = γ/m_red`), the product LAMMPS forms first.
    meff_gamman: f64,
    /// `radsum = σ`.
    sigma: f64,
    sigma_sq: f64,
    clamp: bool,
}

impl PairForce {
    /// `ccel` of `pair_gran_hooke.cpp` for `del = x_i − x_j` (`rsq = |del|²`
    /// < σ²) and `vr = v_i − v_j`; the force on `i` is `del·ccel`. Also
    /// returns the overlap `δ = σ − r`.
    #[inline(always)]
    fn ccel<const D: usize>(&self, del: &Vector<D>, rsq: f64, vr: &Vector<D>) -> (f64, f64) {
        let r = rsq.sqrt();
        let rinv = 1.0 / r;
        let rsqinv = 1.0 / rsq;
        let vnnr = dot(vr, del);
        let damp = self.meff_gamman * vnnr * rsqinv;
        let overlap = self.sigma - r;
        let mut ccel = self.stiffness * overlap * rinv - damp;
        if self.clamp && ccel < 0.0 {
            ccel = 0.0;
        }
        (ccel, overlap)
    }
}

/// `Σ a_k b_k` left to right, as LAMMPS writes it out.
#[inline(always)]
fn dot<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        s += a[k] * b[k];
    }
    s
}

/// All components finite; no short circuit, so loops stay branch-free.
#[inline(always)]
fn finite<const D: usize>(a: &Vector<D>) -> bool {
    a.iter().fold(true, |ok, c| ok & c.is_finite())
}

/// Appends the open contacts among `pairs` (global indices from `first`) to
/// `out`, in pair order. `prev` are the contacts of the last good step,
/// sorted by pair index: a contact not among them has just opened. Reads
/// only shared data, so blocks of pairs can run in parallel and their
/// outputs be concatenated in block order.
#[allow(clippy::too_many_arguments)]
fn find_contacts<const D: usize>(
    pf: &PairForce,
    shifts: &[Vector<D>],
    pairs: &[Pair],
    first: usize,
    x: &[Vector<D>],
    v: &[Vector<D>],
    prev: &[Contact<D>],
    out: &mut Vec<Contact<D>>,
) -> Tally {
    let mut t = Tally::EMPTY;
    let mut k = prev.partition_point(|c| (c.pair as usize) < first);
    for (p, pair) in pairs.iter().enumerate() {
        let (i, j) = (pair.i as usize, pair.j() as usize);
        let del = x[i] - (x[j] + shifts[pair.shift()]);
        let rsq = dot(&del, &del);
        if rsq < pf.sigma_sq {
            let (ccel, overlap) = pf.ccel(&del, rsq, &(v[i] - v[j]));
            let force = del * ccel;
            let index = (first + p) as u32;
            while k < prev.len() && prev[k].pair < index {
                k += 1;
            }
            let opened = !(k < prev.len() && prev[k].pair == index);
            let (i, j) = (i as u32, j as u32);
            out.push(Contact { pair: index, i, j, force, overlap, opened });
            t.opened += u64::from(opened);
            if overlap > t.worst {
                t.worst = overlap;
                t.worst_pair = (i, j);
            }
            if t.bad_force.is_none() && !finite(&force) {
                t.bad_force = Some((i, j));
            }
        }
    }
    t
}

/// The contact search over all pairs, block by block (serially here; see
/// [`PAIR_BLOCK`]), into `out`.
#[allow(clippy::too_many_arguments)]
fn search_contacts<const D: usize>(
    pf: &PairForce,
    shifts: &[Vector<D>],
    pairs: &[Pair],
    x: &[Vector<D>],
    v: &[Vector<D>],
    prev: &[Contact<D>],
    out: &mut Vec<Contact<D>>,
    block: usize,
) -> Tally {
    out.clear();
    let mut tally = Tally::EMPTY;
    for (b, chunk) in pairs.chunks(block).enumerate() {
        tally.absorb(&find_contacts(pf, shifts, chunk, b * block, x, v, prev, out));
    }
    tally
}

/// Particles per block of the integration loops. Blocks only split
/// per-particle work, so their size changes no result; they are large
/// enough that a small system runs serially, without rayon's overhead.
const PARTICLE_BLOCK: usize = 8192;

/// Whether to run `blocks` blocks on the current rayon pool.
fn parallel(blocks: usize) -> bool {
    blocks > 1 && rayon::current_num_threads() > 1
}

/// What step 1 found: a particle beyond half the skin, a non-finite
/// coordinate. Boolean flags combine the same in any grouping.
#[derive(Clone, Copy, Debug, Default)]
struct Flags {
    far: bool,
    bad: bool,
}

impl Flags {
    fn or(self, o: Flags) -> Flags {
        Flags { far: self.far | o.far, bad: self.bad | o.bad }
    }
}

/// The drift of `initial_integrate` for one block, `x ← x + dt v` (v
/// already kicked). A non-finite velocity makes the position non-finite
/// too (dt > 0), and that makes the squared displacement non-finite: one
/// test per particle. Flags instead of a running maximum or sum keep the
/// loop free of a floating-point dependency chain.
#[inline(always)]
fn drift<const D: usize>(
    x: &[Vector<D>],
    v: &[Vector<D>],
    xb: &[Vector<D>],
    xn: &mut [Vector<D>],
    dt: f64,
    far_sq: f64,
) -> Flags {
    let (mut far, mut bad) = (false, false);
    for i in 0..xn.len() {
        let xh = x[i] + v[i] * dt;
        xn[i] = xh;
        let d = xh - xb[i];
        let d2 = dot(&d, &d);
        far |= d2 > far_sq;
        bad |= !d2.is_finite();
    }
    Flags { far, bad }
}

/// The half kick `v ← v + dtfm·f` of `fix nve` for the particles of
/// `contacts` (each once), logging the old velocities in `undo`. Returns
/// whether a new velocity is not finite. `touching` is zero on entry and
/// on return.
fn kick<const D: usize>(
    contacts: &[Contact<D>],
    touching: &mut [u32],
    v: &mut [Vector<D>],
    f: &[Vector<D>],
    dtfm: f64,
    undo: &mut Vec<(u32, Vector<D>)>,
) -> bool {
    let mut bad = false;
    for c in contacts {
        for p in [c.i, c.j] {
            let k = p as usize;
            if touching[k] == 0 {
                touching[k] = 1;
                undo.push((p, v[k]));
                let vk = v[k] + f[k] * dtfm;
                bad |= !finite(&vk);
                v[k] = vk;
            }
        }
    }
    for c in contacts {
        touching[c.i as usize] = 0;
        touching[c.j as usize] = 0;
    }
    bad
}

/// Soft frictionless spheres (3D) or disks (2D) with the linear
/// spring-dashpot of [`ContactLaw`], integrated by velocity Verlet.
#[derive(Clone)]
pub struct MdEngine<const D: usize> {
    config: MdConfig,
    law: ContactLaw,
    pbox: PeriodicBox,
    diameter: f64,
    mass: f64,
    time0: f64,
    dt: f64,
    /// `dtf/m` of `fix nve` (`dtf = dt/2`).
    dtfm: f64,
    pair: PairForce,
    skin: f64,
    adaptive_skin: bool,
    density: f64,
    meta: Vec<String>,

    // Struct of arrays; `*_next` hold the step in progress.
    x: Vec<Vector<D>>,
    v: Vec<Vector<D>>,
    f: Vec<Vector<D>>,
    x_next: Vec<Vector<D>>,
    f_next: Vec<Vector<D>>,
    /// Velocities before the kicks of the step in progress (a step that
    /// fails restores them).
    undo: Vec<(u32, Vector<D>)>,
    /// Positions at the last list build.
    x_build: Vec<Vector<D>>,

    builder: Builder<D>,
    pairs: Vec<Pair>,
    /// Open contacts of the last good step (sorted by pair), and of the
    /// step in progress.
    contacts: Vec<Contact<D>>,
    contacts_next: Vec<Contact<D>>,
    /// Per-block output of a parallel contact search.
    block_contacts: Vec<(Vec<Contact<D>>, Tally)>,
    /// Contacts per particle, scratch (zero between steps).
    touching: Vec<u32>,

    particle_collisions: Vec<u64>,
    collisions: u64,
    steps: u64,
    rebuilds: u64,

    // Contact statistics of the last good step.
    overlap_sq: f64,
    multi: u64,
    /// Largest overlap / σ since [`MdEngine::take_max_overlap`], and over the run.
    window_overlap: f64,
    run_overlap: f64,

    failed: Option<EngineError>,
}

impl<const D: usize> MdEngine<D> {
    /// Checks the configuration (the step against the integrator's own
    /// stability limit), builds the list and evaluates `F(0)` from the
    /// initial positions and velocities, as LAMMPS' `setup` does. Contacts
    /// already open at the start do not count as collisions.
    pub fn new(state: &State<D>, config: MdConfig) -> Result<Self, EngineError> {
        Self::build(state, config, None)
    }

    /// [`MdEngine::new`] with a fixed Verlet skin (length units; it shrinks
    /// in a box narrower than `2(σ + skin)`) instead of the adaptive one.
    /// The skin changes the trajectory only through when positions are
    /// wrapped into the box (round-off).
    pub fn with_skin(state: &State<D>, config: MdConfig, skin: f64) -> Result<Self, EngineError> {
        if !(skin.is_finite() && skin > 0.0) {
            return Err(EngineError::Config(format!("skin = {skin}: must be positive and finite")));
        }
        Self::build(state, config, Some(skin))
    }

    fn build(state: &State<D>, config: MdConfig, fixed_skin: Option<f64>) -> Result<Self, EngineError> {
        let cfg = |s: String| Err(EngineError::Config(s));
        let n = state.len();
        if n < 2 {
            return cfg(format!("soft-sphere MD needs at least 2 particles, the state has {n}"));
        }
        if n > crate::neighbour::MAX_INDEX {
            return cfg(format!(
                "{n} particles: more than the neighbour list can index ({})",
                crate::neighbour::MAX_INDEX
            ));
        }
        if !(state.diameter.is_finite() && state.diameter > 0.0) {
            return cfg(format!("diameter = {}: must be positive and finite", state.diameter));
        }
        if !state.time.is_finite() {
            return cfg(format!("the state's time {} is not finite", state.time));
        }
        if let Some(i) = (0..n).find(|&i| !(finite(&state.positions[i]) && finite(&state.velocities[i]))) {
            return cfg(format!("particle {i} has a non-finite position or velocity in the initial state"));
        }
        let law = ContactLaw::new(config.contact_time, config.restitution, state.mass, config.clamp)?;
        let dt = config.dt;
        if !(dt.is_finite() && dt > 0.0) {
            return cfg(format!("dt = {dt}: the step must be positive and finite"));
        }
        let limit = law.stability_limit();
        if dt > limit {
            return cfg(format!(
                "dt = {dt:.6e} = {:.4} t_c (t_c/{:.3}) is above the stability limit of velocity Verlet with \
                 half-step damping for one contact at r = {}: dt_max = {limit:.6e} = {:.4} t_c \
                 (t_c/{:.3}; the undamped bound 2 t_c/√(π² + ln² r) = {:.4} t_c does not apply to this scheme, \
                 and several simultaneous contacts lower the limit further); use at least {} steps per contact",
                dt / law.contact_time(),
                law.contact_time() / dt,
                law.restitution(),
                limit / law.contact_time(),
                law.contact_time() / limit,
                law.undamped_stability_limit() / law.contact_time(),
                (law.contact_time() / limit).floor() as u64 + 1,
            ));
        }
        if !(config.max_overlap > 0.0 && config.max_overlap < 1.0) {
            return cfg(format!("max_overlap = {}: must lie in (0, 1) (a fraction of σ)", config.max_overlap));
        }
        let length = state.pbox.length;
        let sigma = state.diameter;
        if length <= 2.0 * sigma {
            return cfg(format!(
                "box side L = {length} is not above 2σ = {}: a particle could touch two images of another \
                 at once, which this engine (one image per pair) does not model",
                2.0 * sigma
            ));
        }
        // The adaptive skin starts from the fastest particle and only
        // shrinks as the gas cools (the grid is made for the first one).
        let density = n as f64 / state.pbox.volume(D);
        let v_max = state.velocities.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let skin = fixed_skin.unwrap_or_else(|| optimal_skin::<D>(density, sigma, v_max, dt));
        // The skin shrinks in a box narrower than 2(σ + skin), so that a
        // pair can only ever meet through its minimum image.
        let cutoff = (sigma + skin).min(0.5 * length);
        let skin = cutoff - sigma;
        let builder = Builder::new(length, cutoff, n);
        let pair = PairForce {
            stiffness: law.stiffness(),
            meff_gamman: law.reduced_mass() * law.damping_per_reduced_mass(),
            sigma,
            sigma_sq: sigma * sigma,
            clamp: law.clamp(),
        };
        let x: Vec<Vector<D>> = state.positions.iter().map(|p| state.pbox.wrap(*p)).collect();
        let zeros = vec![Vector::<D>::zeros(); n];
        let mut engine = Self {
            config,
            law,
            pbox: state.pbox,
            diameter: sigma,
            mass: state.mass,
            time0: state.time,
            dt,
            dtfm: 0.5 * dt / state.mass,
            pair,
            skin,
            adaptive_skin: fixed_skin.is_none(),
            density,
            meta: state.meta.clone(),
            x_build: x.clone(),
            x_next: x.clone(),
            x,
            v: state.velocities.clone(),
            undo: Vec::new(),
            f: zeros.clone(),
            f_next: zeros,
            builder,
            pairs: Vec::new(),
            contacts: Vec::with_capacity(n / 4 + 16),
            contacts_next: Vec::with_capacity(n / 4 + 16),
            block_contacts: Vec::new(),
            touching: vec![0; n],
            particle_collisions: vec![0; n],
            collisions: 0,
            steps: 0,
            rebuilds: 0,
            overlap_sq: 0.0,
            multi: 0,
            window_overlap: 0.0,
            run_overlap: 0.0,
            failed: None,
        };
        engine.builder.build(&engine.x, &mut engine.pairs);
        engine.rebuilds = 1;
        let (mut tally, overlap_sq) = engine.evaluate_forces(false);
        if let Err(detail) = engine.check_forces(&tally, false) {
            return Err(EngineError::Unphysical { time: engine.time0, detail: format!("initial state: {detail}") });
        }
        // Open contacts of the start are not collisions of the run.
        engine.contacts_next.iter_mut().for_each(|c| c.opened = false);
        tally.opened = 0;
        engine.commit(&tally, overlap_sq);
        Ok(engine)
    }

    /// The contact law in use (`k`, `γ`, `t_c`, `r`).
    pub fn contact_law(&self) -> &ContactLaw {
        &self.law
    }
    pub fn config(&self) -> &MdConfig {
        &self.config
    }
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Steps taken since the start.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// List builds since the start (the first one included).
    pub fn neighbour_rebuilds(&self) -> u64 {
        self.rebuilds
    }
    /// Pairs in the Verlet list now.
    pub fn listed_pairs(&self) -> usize {
        self.pairs.len()
    }
    /// Skin of the Verlet list now (length units).
    pub fn skin(&self) -> f64 {
        self.skin
    }
    /// Cells per side of the grid (1 in a box narrower than 3 cutoffs).
    pub fn cells_per_side(&self) -> usize {
        self.builder.cells_per_side()
    }
    /// Elastic energy `Σ k δ²/2` over the open contacts.
    pub fn elastic_energy(&self) -> f64 {
        0.5 * self.law.stiffness() * self.overlap_sq
    }
    /// Kinetic plus elastic energy.
    pub fn total_energy(&self) -> f64 {
        self.kinetic_energy() + self.elastic_energy()
    }
    /// Open contacts (pairs) now.
    pub fn open_contacts(&self) -> usize {
        self.contacts.len()
    }
    /// Mean number of open contacts per particle now (`2 · pairs / N`).
    pub fn contacts_per_particle(&self) -> f64 {
        2.0 * self.contacts.len() as f64 / self.x.len() as f64
    }
    /// Fraction of particles in two or more contacts now.
    pub fn multi_contact_fraction(&self) -> f64 {
        self.multi as f64 / self.x.len() as f64
    }
    /// Largest overlap / σ since the last call (0 if nothing touched); resets.
    pub fn take_max_overlap(&mut self) -> f64 {
        std::mem::take(&mut self.window_overlap)
    }
    /// Largest overlap / σ over the whole run.
    pub fn max_overlap_run(&self) -> f64 {
        self.run_overlap
    }
    /// Positions at the last good step. Wrapped into the box only at list
    /// builds: between builds a coordinate may lie outside `[0, L)` by less
    /// than half the skin ([`Engine::state`] wraps).
    pub fn positions(&self) -> &[Vector<D>] {
        &self.x
    }
    /// Velocities at the last good step (full step).
    pub fn velocities(&self) -> &[Vector<D>] {
        &self.v
    }
    /// Forces at the last good step (evaluated with the half-step velocities).
    pub fn forces(&self) -> &[Vector<D>] {
        &self.f
    }

    /// Bytes the engine holds on the heap (the capacities of its buffers;
    /// the small fixed-size parts left out).
    pub fn heap_bytes(&self) -> usize {
        use hardsoft_core::heap_bytes as b;
        let blocks: usize = self.block_contacts.iter().map(|(c, _)| b(c)).sum();
        b(&self.x)
            + b(&self.v)
            + b(&self.f)
            + b(&self.x_next)
            + b(&self.f_next)
            + b(&self.x_build)
            + b(&self.undo)
            + b(&self.pairs)
            + b(&self.contacts)
            + b(&self.contacts_next)
            + b(&self.block_contacts)
            + blocks
            + b(&self.touching)
            + b(&self.particle_collisions)
            + self.builder.heap_bytes()
    }

    /// The contact search and force sum of a step at the current state,
    /// discarded; returns the open contacts found. For the kernel
    /// benchmarks (`benches/kernels.rs`); changes nothing the engine shows.
    #[doc(hidden)]
    pub fn kernel_forces(&mut self) -> usize {
        self.evaluate_forces(false);
        for c in &self.contacts_next {
            self.f_next[c.i as usize] = Vector::<D>::zeros();
            self.f_next[c.j as usize] = Vector::<D>::zeros();
        }
        self.contacts_next.len()
    }

    /// A list rebuild at the current positions (wrapped into the box, which
    /// changes later steps by round-off only); returns the listed pairs.
    /// For the kernel benchmarks (`benches/kernels.rs`).
    #[doc(hidden)]
    pub fn kernel_rebuild(&mut self) -> usize {
        self.x_next.copy_from_slice(&self.x);
        self.rebuild();
        self.x.copy_from_slice(&self.x_next);
        self.pairs.len()
    }

    /// One step; on a guard's error the engine keeps the last good step and
    /// refuses further steps.
    pub fn step(&mut self) -> Result<(), EngineError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        match self.try_step() {
            Ok(()) => Ok(()),
            Err(detail) => {
                let e = EngineError::Unphysical { time: self.time_at(self.steps + 1), detail };
                self.failed = Some(e.clone());
                Err(e)
            }
        }
    }

    fn time_at(&self, steps: u64) -> f64 {
        self.time0 + steps as f64 * self.dt
    }

    fn try_step(&mut self) -> Result<(), String> {
        self.undo.clear();
        let result = self.try_step_inner();
        if result.is_err() {
            // Back to the last good step: positions went to `x_next`, and
            // every velocity that changed is in the log.
            for &(p, v) in self.undo.iter().rev() {
                self.v[p as usize] = v;
            }
        }
        result
    }

    fn try_step_inner(&mut self) -> Result<(), String> {
        let n = self.x.len();
        // 1. initial_integrate: v += dtfm·f; x += dtv·v. Only particles in
        // contact at the last step feel a force; the others keep v (v +
        // dtfm·0 = v, up to the sign of a zero component).
        let dtfm = self.dtfm;
        let bad_kick = kick(&self.contacts, &mut self.touching, &mut self.v, &self.f, dtfm, &mut self.undo);
        let flags = self.initial_integrate(0.25 * self.skin * self.skin);
        if flags.bad || bad_kick {
            if let Some(i) = (0..n).find(|&i| !(finite(&self.x_next[i]) && finite(&self.v[i]))) {
                return Err(self.diagnose_nonfinite(i, "position", &self.x_next[i], &self.v[i]));
            }
        }
        // 2. Rebuild when a particle may have crossed half the skin.
        if flags.far {
            self.rebuild();
        }
        // 3. Forces from x(t+h) and v(t+h/2).
        let (tally, overlap_sq) = self.evaluate_forces(true);
        self.check_forces(&tally, true)?;
        // 4. final_integrate: v += dtfm·f, again only where a force acts.
        // Forces were checked finite, so only an overflow can make a
        // velocity non-finite.
        if kick(&self.contacts_next, &mut self.touching, &mut self.v, &self.f_next, dtfm, &mut self.undo) {
            if let Some(i) = (0..n).find(|&i| !finite(&self.v[i])) {
                return Err(self.diagnose_nonfinite(i, "velocity", &self.x_next[i], &self.v[i]));
            }
        }
        std::mem::swap(&mut self.x, &mut self.x_next);
        self.steps += 1;
        self.commit(&tally, overlap_sq);
        Ok(())
    }

    /// Step 1's drift into `x_next`, in blocks of particles (on the
    /// current rayon pool when there are several).
    fn initial_integrate(&mut self, far_sq: f64) -> Flags {
        let n = self.x.len();
        let dt = self.dt;
        let (x, v, xb) = (&self.x[..n], &self.v[..n], &self.x_build[..n]);
        let xn = &mut self.x_next[..n];
        let b = PARTICLE_BLOCK;
        if parallel(n.div_ceil(b)) {
            xn.par_chunks_mut(b)
                .enumerate()
                .map(|(k, xn)| {
                    let r = k * b..k * b + xn.len();
                    drift(&x[r.clone()], &v[r.clone()], &xb[r], xn, dt, far_sq)
                })
                .reduce(Flags::default, Flags::or)
        } else {
            drift(x, v, xb, xn, dt, far_sq)
        }
    }

    /// Wraps the new positions, builds the list, and renumbers the open
    /// contacts of the last step to the new list, so that a contact open
    /// across a rebuild is not counted twice.
    fn rebuild(&mut self) {
        let pbox = self.pbox;
        let b = PARTICLE_BLOCK;
        let wrap = |xn: &mut [Vector<D>], xb: &mut [Vector<D>], vn: &[Vector<D>]| {
            let mut v_max_sq = 0.0f64;
            for ((xn, xb), v) in xn.iter_mut().zip(xb.iter_mut()).zip(vn) {
                *xn = pbox.wrap(*xn);
                *xb = *xn;
                v_max_sq = v_max_sq.max(dot(v, v));
            }
            v_max_sq
        };
        let (xn, xb, vn) = (&mut self.x_next, &mut self.x_build, &self.v);
        // A maximum is the same in any grouping.
        let v_max_sq = if parallel(xn.len().div_ceil(b)) {
            xn.par_chunks_mut(b)
                .zip(xb.par_chunks_mut(b))
                .zip(vn.par_chunks(b))
                .map(|((xn, xb), vn)| wrap(xn, xb, vn))
                .reduce(|| 0.0, f64::max)
        } else {
            wrap(xn, xb, vn)
        };
        if self.adaptive_skin {
            let skin = optimal_skin::<D>(self.density, self.diameter, v_max_sq.sqrt(), self.dt);
            self.builder.set_cutoff(self.diameter + skin);
            self.skin = self.builder.cutoff() - self.diameter;
        }
        self.builder.build(&self.x_next, &mut self.pairs);
        // An open contact is always listed (it is closer than σ); the
        // contact search merges by pair index, so re-sort.
        let (pairs, rows) = (&self.pairs, &self.builder.row_start);
        self.contacts.retain_mut(|c| match find_pair(pairs, rows, c.i, c.j) {
            Some(p) => {
                c.pair = p as u32;
                true
            }
            None => {
                debug_assert!(false, "open contact {}–{} missing from the new list", c.i, c.j);
                false
            }
        });
        self.contacts.sort_unstable_by_key(|c| c.pair);
        self.rebuilds += 1;
    }

    /// Contacts and forces (`f_next`, all zero on entry) from `x_next`,
    /// `v_next` (or from `x`, `v` at the start).
    fn evaluate_forces(&mut self, stepping: bool) -> (Tally, f64) {
        let (x, v) = (if stepping { &self.x_next } else { &self.x }, &self.v);
        let blocks = self.pairs.len().div_ceil(PAIR_BLOCK);
        let tally = if parallel(blocks) {
            // Each block into its own buffer, concatenated in block order:
            // the same contact list as the serial search.
            self.block_contacts.resize_with(blocks, Default::default);
            let (pf, shifts, prev) = (&self.pair, &self.builder.shifts, &self.contacts);
            self.block_contacts.par_iter_mut().zip(self.pairs.par_chunks(PAIR_BLOCK)).enumerate().for_each(
                |(k, ((out, tally), chunk))| {
                    out.clear();
                    *tally = find_contacts(pf, shifts, chunk, k * PAIR_BLOCK, x, v, prev, out);
                },
            );
            self.contacts_next.clear();
            let mut tally = Tally::EMPTY;
            for (out, t) in &self.block_contacts {
                self.contacts_next.extend_from_slice(out);
                tally.absorb(t);
            }
            tally
        } else {
            search_contacts(
                &self.pair,
                &self.builder.shifts,
                &self.pairs,
                x,
                v,
                &self.contacts,
                &mut self.contacts_next,
                PAIR_BLOCK,
            )
        };
        // Newton's third law and Σ δ², in contact order: the same sums for
        // any split of the contact search.
        let mut overlap_sq = 0.0;
        for c in &self.contacts_next {
            self.f_next[c.i as usize] += c.force;
            self.f_next[c.j as usize] -= c.force;
            overlap_sq += c.overlap * c.overlap;
        }
        (tally, overlap_sq)
    }

    /// Makes the step in progress the current one: forces, contacts,
    /// collision counts, statistics.
    fn commit(&mut self, t: &Tally, overlap_sq: f64) {
        std::mem::swap(&mut self.f, &mut self.f_next);
        std::mem::swap(&mut self.contacts, &mut self.contacts_next);
        // The spare force buffer is zero except where the previous step's
        // contacts acted: clear just those.
        for c in &self.contacts_next {
            self.f_next[c.i as usize] = Vector::<D>::zeros();
            self.f_next[c.j as usize] = Vector::<D>::zeros();
        }
        let mut multi = 0;
        for c in &self.contacts {
            for p in [c.i as usize, c.j as usize] {
                self.touching[p] += 1;
                multi += u64::from(self.touching[p] == 2);
                self.particle_collisions[p] += u64::from(c.opened);
            }
        }
        for c in &self.contacts {
            self.touching[c.i as usize] = 0;
            self.touching[c.j as usize] = 0;
        }
        self.collisions += t.opened;
        self.multi = multi;
        self.overlap_sq = overlap_sq;
        let worst = (t.worst / self.diameter).max(0.0);
        self.window_overlap = self.window_overlap.max(worst);
        self.run_overlap = self.run_overlap.max(worst);
    }

    fn check_forces(&self, t: &Tally, stepping: bool) -> Result<(), String> {
        let (x, v) = (if stepping { &self.x_next } else { &self.x }, &self.v);
        if let Some((i, j)) = t.bad_force {
            let d = self.pbox.minimum_image(x[i as usize] - x[j as usize]);
            return Err(format!(
                "non-finite contact force between particles {i} and {j} (distance {:.6e}, overlap {:.4} σ). {}",
                d.norm(),
                (self.diameter - d.norm()) / self.diameter,
                self.likely_cause()
            ));
        }
        let worst = t.worst / self.diameter;
        if worst > self.config.max_overlap {
            let (i, j) = (t.worst_pair.0 as usize, t.worst_pair.1 as usize);
            let d = self.pbox.minimum_image(x[i] - x[j]);
            let nhat = d / d.norm();
            let vn = (v[i] - v[j]).dot(&nhat);
            let delta = t.worst;
            // Normal speed that carries the pair's present kinetic plus
            // elastic energy: a binary contact entered at that speed peaks
            // at about u t_c/π (undamped estimate, physics.md).
            let w0 = self.law.natural_frequency();
            let u = (vn * vn + w0 * w0 * delta * delta).sqrt();
            let u_max = self.config.max_overlap * self.diameter * w0;
            return Err(format!(
                "particles {i} and {j} overlap by {worst:.4} σ, beyond max_overlap = {} σ (normal relative \
                 velocity {vn:.4e}; the pair's energy equals a head-on impact at u ≈ {u:.4e}, and a binary \
                 contact stays below max_overlap only for u < {u_max:.4e} with this stiffness k = {:.4e}). {}",
                self.config.max_overlap,
                self.law.stiffness(),
                self.likely_cause()
            ));
        }
        Ok(())
    }

    fn diagnose_nonfinite(&self, i: usize, what: &str, x: &Vector<D>, v: &Vector<D>) -> String {
        format!(
            "non-finite {what} of particle {i} (position {:?}, velocity {:?}); the last good step is kept. {}",
            x.as_slice(),
            v.as_slice(),
            self.likely_cause()
        )
    }

    /// Which of the two usual causes the numbers point to.
    fn likely_cause(&self) -> String {
        let tc = self.law.contact_time();
        let limit = self.law.stability_limit();
        let rms = (2.0 * self.kinetic_energy() / (self.mass * self.x.len() as f64)).sqrt();
        let step = format!(
            "dt = {:.3e} = t_c/{:.1}; one contact is stable up to t_c/{:.2}, several simultaneous contacts \
             lower that",
            self.dt,
            tc / self.dt,
            tc / limit
        );
        let speed = format!(
            "rms speed {rms:.3e} gives binary peak overlaps ≈ rms·t_c/π = {:.3e} σ",
            rms * tc / std::f64::consts::PI / self.diameter
        );
        if self.dt > 0.5 * limit {
            format!("Likely cause: the step is too large ({step}); {speed}")
        } else {
            format!(
                "Likely cause: velocities too high for this stiffness ({speed}; shorten contact_time for a \
                 stiffer contact or raise max_overlap), or a step too large for a many-particle contact ({step})"
            )
        }
    }

    fn steps_for_time(&self, t: f64) -> u64 {
        let n = ((t - self.time0) / self.dt - TIME_SLACK).ceil();
        if n > 0.0 {
            n as u64
        } else {
            0
        }
    }
}

impl<const D: usize> Engine<D> for MdEngine<D> {
    fn name(&self) -> &'static str {
        "md"
    }

    /// `time0 + steps·dt`, not accumulated.
    fn time(&self) -> f64 {
        self.time_at(self.steps)
    }

    /// A time target stops at the first step boundary at or after it; a
    /// collision target once that many contacts have begun.
    fn advance(&mut self, target: Target) -> Result<(), EngineError> {
        while !self.advance_some(target, u64::MAX)? {}
        Ok(())
    }

    fn advance_some(&mut self, target: Target, budget: u64) -> Result<bool, EngineError> {
        match target {
            Target::Time(t) => {
                if !t.is_finite() {
                    return Err(EngineError::Config(format!("time target {t} is not finite")));
                }
                let n = self.steps_for_time(t);
                for _ in 0..budget {
                    if self.steps >= n {
                        return Ok(true);
                    }
                    self.step()?;
                }
                Ok(self.steps >= n)
            }
            Target::Collisions(c) => {
                if self.collisions < c && self.contacts.is_empty() && self.kinetic_energy() == 0.0 {
                    return Err(EngineError::Config(format!(
                        "collision target {c} cannot be reached: nothing moves and nothing touches"
                    )));
                }
                for _ in 0..budget {
                    if self.collisions >= c {
                        return Ok(true);
                    }
                    self.step()?;
                }
                Ok(self.collisions >= c)
            }
        }
    }

    fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.v.iter().map(|v| dot(v, v)).sum::<f64>()
    }

    fn momentum(&self) -> Vector<D> {
        self.v.iter().fold(Vector::<D>::zeros(), |s, v| s + v) * self.mass
    }

    fn collisions(&self) -> u64 {
        self.collisions
    }

    fn particle_collisions(&self) -> Vec<u64> {
        self.particle_collisions.clone()
    }

    fn state(&self) -> State<D> {
        State {
            pbox: self.pbox,
            diameter: self.diameter,
            mass: self.mass,
            time: self.time(),
            positions: self.x.iter().map(|x| self.pbox.wrap(*x)).collect(),
            velocities: self.v.clone(),
            meta: self.meta.clone(),
        }
    }
}

fn save_contact<const D: usize>(e: &mut Enc, c: &Contact<D>) {
    e.u32(c.pair);
    e.u32(c.i);
    e.u32(c.j);
    e.vector(&c.force);
    e.f64(c.overlap);
    e.bool(c.opened);
}

fn load_contact<const D: usize>(d: &mut Dec) -> Result<Contact<D>, CheckpointError> {
    Ok(Contact { pair: d.u32()?, i: d.u32()?, j: d.u32()?, force: d.vector()?, overlap: d.f64()?, opened: d.bool()? })
}

impl<const D: usize> Checkpoint for MdEngine<D> {
    /// The state between two steps: positions, velocities, forces, the list
    /// with its build positions and rows, the open contacts, the counters.
    /// The rest (the step in progress, the per-block buffers) is scratch
    /// that every step fills before reading it.
    fn save(&self, e: &mut Enc) {
        let c = &self.config;
        e.str("md");
        e.usize(D);
        for x in [c.contact_time, c.restitution, c.dt, c.max_overlap] {
            e.f64(x);
        }
        e.bool(c.clamp);
        for x in [self.pbox.length, self.diameter, self.mass, self.time0, self.skin, self.density] {
            e.f64(x);
        }
        e.bool(self.adaptive_skin);
        e.strings(&self.meta);
        e.vectors(&self.x);
        e.vectors(&self.v);
        e.vectors(&self.f);
        e.vectors(&self.x_build);
        self.builder.save(e, self.x.len());
        e.seq(&self.pairs, |e, p| p.save(e));
        e.seq(&self.contacts, save_contact);
        e.u64s(&self.particle_collisions);
        for x in [self.collisions, self.steps, self.rebuilds, self.multi] {
            e.u64(x);
        }
        for x in [self.overlap_sq, self.window_overlap, self.run_overlap] {
            e.f64(x);
        }
    }

    fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        let tag = d.string()?;
        if tag != "md" {
            return Err(CheckpointError::Invalid(format!("a snapshot of the `{tag}` engine, read as MD")));
        }
        let dim = d.usize()?;
        if dim != D {
            return Err(CheckpointError::Invalid(format!("an MD engine of dimension {dim}, read as {D}")));
        }
        let config = MdConfig {
            contact_time: d.f64()?,
            restitution: d.f64()?,
            dt: d.f64()?,
            max_overlap: d.f64()?,
            clamp: d.bool()?,
        };
        let (length, diameter, mass, time0, skin, density) =
            (d.f64()?, d.f64()?, d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let adaptive_skin = d.bool()?;
        let bad = |what: String| CheckpointError::Invalid(what);
        let law = ContactLaw::new(config.contact_time, config.restitution, mass, config.clamp)
            .map_err(|e| bad(format!("contact law: {e}")))?;
        let pair = PairForce {
            stiffness: law.stiffness(),
            meff_gamman: law.reduced_mass() * law.damping_per_reduced_mass(),
            sigma: diameter,
            sigma_sq: diameter * diameter,
            clamp: law.clamp(),
        };
        let meta = d.strings()?;
        let (x, v, f, x_build) = (d.vectors()?, d.vectors()?, d.vectors()?, d.vectors()?);
        let builder = Builder::load(d)?;
        let pairs = d.seq(8, Pair::load)?;
        let contacts = d.seq(12 + 8 * D + 9, load_contact)?;
        let particle_collisions = d.u64s()?;
        let (collisions, steps, rebuilds, multi) = (d.u64()?, d.u64()?, d.u64()?, d.u64()?);
        let (overlap_sq, window_overlap, run_overlap) = (d.f64()?, d.f64()?, d.f64()?);
        let n = x.len();
        if n < 2 || [v.len(), f.len(), x_build.len(), particle_collisions.len()].iter().any(|&l| l != n) {
            return Err(bad(format!("MD arrays do not fit {n} particles")));
        }
        if builder.row_start.len() != n + 1
            || pairs.iter().any(|p| p.i as usize >= n || p.j() as usize >= n || p.shift() >= builder.shifts.len())
            || contacts.iter().any(|c| c.pair as usize >= pairs.len())
        {
            return Err(bad("MD neighbour list or contacts index beyond the particles".into()));
        }
        let zeros = vec![Vector::<D>::zeros(); n];
        Ok(Self {
            config,
            law,
            pbox: PeriodicBox { length },
            diameter,
            mass,
            time0,
            dt: config.dt,
            dtfm: 0.5 * config.dt / mass,
            pair,
            skin,
            adaptive_skin,
            density,
            meta,
            x_next: x.clone(),
            x,
            v,
            f,
            f_next: zeros,
            undo: Vec::new(),
            x_build,
            builder,
            pairs,
            contacts_next: Vec::with_capacity(contacts.capacity()),
            contacts,
            block_contacts: Vec::new(),
            touching: vec![0; n],
            particle_collisions,
            collisions,
            steps,
            rebuilds,
            overlap_sq,
            multi,
            window_overlap,
            run_overlap,
            failed: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hardsoft_core::lattice;

    #[test]
    fn the_contact_search_gives_the_same_bits_for_any_split() {
        // What a parallel search would do: blocks into separate buffers,
        // concatenated in order, tallies combined in order.
        let n = 400;
        let state = lattice::lattice_start::<3>(n, 0.35, 4);
        let cfg = MdConfig { contact_time: 0.1, restitution: 0.7, dt: 0.002, clamp: false, max_overlap: 0.5 };
        let mut md = MdEngine::new(&state, cfg).unwrap();
        md.advance(Target::Time(2.0)).unwrap();
        assert!(md.open_contacts() > 20);
        let search = |block: usize| {
            let mut out = Vec::new();
            let t =
                search_contacts(&md.pair, &md.builder.shifts, &md.pairs, &md.x, &md.v, &md.contacts, &mut out, block);
            let mut parts: Vec<Contact<3>> = Vec::new();
            let mut combined = Tally::EMPTY;
            for (b, chunk) in md.pairs.chunks(block).enumerate() {
                let mut own = Vec::new();
                combined.absorb(&find_contacts(
                    &md.pair,
                    &md.builder.shifts,
                    chunk,
                    b * block,
                    &md.x,
                    &md.v,
                    &md.contacts,
                    &mut own,
                ));
                parts.extend(own);
            }
            let bits = |c: &[Contact<3>]| -> Vec<(u32, u32, u32, [u64; 3], u64, bool)> {
                c.iter()
                    .map(|c| {
                        let f = [c.force[0].to_bits(), c.force[1].to_bits(), c.force[2].to_bits()];
                        (c.pair, c.i, c.j, f, c.overlap.to_bits(), c.opened)
                    })
                    .collect()
            };
            assert_eq!(bits(&out), bits(&parts));
            assert_eq!(
                (t.opened, t.worst.to_bits(), t.worst_pair),
                (combined.opened, combined.worst.to_bits(), combined.worst_pair)
            );
            (bits(&out), t.opened, t.worst.to_bits(), t.worst_pair)
        };
        let whole = search(usize::MAX);
        for block in [1, 7, 64, PAIR_BLOCK] {
            assert_eq!(search(block), whole, "block {block}");
        }
    }
}
