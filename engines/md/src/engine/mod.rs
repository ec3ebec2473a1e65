//! The time-stepped engine: velocity Verlet as LAMMPS `fix nve` with the
//! pair force of `pair_style gran/hooke` (docs/physics.md, "LAMMPS and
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
//! current rayon pool over blocks of fixed size, combined in block order,
//! so the results are bit-identical for any number of threads (see
//! `threads.rs` for how).
//!
//! The files, by role:
//! - `config.rs`: [`MdConfig`];
//! - `data.rs`: the fields of [`MdEngine`];
//! - `kernels.rs`: the pair force, the contact search over a block of pairs,
//!   the drift and the kick, over plain slices;
//! - `threads.rs`: block sizes and the blocked (parallel) loops;
//! - `integrator.rs`: one step, and undoing a failed one;
//! - `forces.rs`: the force evaluation of a step;
//! - `list.rs`: the adaptive skin and the list rebuild;
//! - `guards.rs`: the checks of a step and their diagnoses;
//! - `stats.rs`: committing a step, and the contact statistics;
//! - `contact_log.rs`: contact durations and the time between openings
//!   (`[observe] contacts`);
//! - `checkpoint.rs`: save and load;
//! - this file: construction, accessors and [`Engine`].

mod checkpoint;
mod config;
mod contact_log;
mod data;
mod forces;
mod guards;
mod integrator;
mod kernels;
mod list;
mod stats;
mod threads;

pub use config::MdConfig;
pub use data::MdEngine;

use crate::law::ContactLaw;
use crate::neighbour::Builder;
use contact_log::ContactLog;
use hardsoft_core::{Engine, EngineError, State, Target, Vector};
use kernels::{finite, PairForce};
use list::optimal_skin;

/// `t` within this fraction of a step of a step boundary counts as that
/// boundary (a time target computed as `n·dt` must not cost a step more):
/// `MdEngine::advance(Target::Time(t))` stops after
/// `ceil((t − t0)/dt − TIME_SLACK)` steps. Exported so that other codes run
/// on the same step grid can sample at the same steps.
pub const TIME_SLACK: f64 = 1e-9;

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
        let pair = PairForce::new(&law, sigma);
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
            simd: hardsoft_core::SimdPath::chosen().map_err(|e| EngineError::Config(e.to_string()))?,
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
            contact_log: config.contact_stats.then(|| Box::new(ContactLog::new(n, dt, config.contact_time))),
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

    fn steps_for_time(&self, t: f64) -> u64 {
        let n = ((t - self.time0) / self.dt - TIME_SLACK).ceil();
        if n > 0.0 {
            n as u64
        } else {
            0
        }
    }
}

impl<const D: usize> MdEngine<D> {
    /// [`Engine::advance_some`] on the current threads.
    fn advance_serving(&mut self, target: Target, budget: u64) -> Result<bool, EngineError> {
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
                if self.collisions < c && self.contacts.is_empty() && self.kinetic() == 0.0 {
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
        // Threads that wait spinning between the step's loops, for a
        // system of several blocks (see `crate::team`).
        let threads = rayon::current_num_threads();
        let blocks = self.x.len().div_ceil(threads::PARTICLE_BLOCK).max(self.pairs.len().div_ceil(threads::PAIR_BLOCK));
        if threads > 1 && blocks > 1 && budget > 1 {
            crate::team::with_team(threads, || self.advance_serving(target, budget))
        } else {
            self.advance_serving(target, budget)
        }
    }

    fn kinetic_energy(&self) -> f64 {
        self.kinetic()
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

#[cfg(test)]
mod tests {
    use super::kernels::{Contact, Search, Tally};
    use super::threads::PAIR_BLOCK;
    use super::*;
    use hardsoft_core::lattice;

    #[test]
    fn the_contact_search_gives_the_same_bits_for_any_split() {
        // What a parallel search would do: blocks into separate buffers,
        // concatenated in order, tallies combined in order.
        let n = 400;
        let state = lattice::lattice_start::<3>(n, 0.35, 4);
        let cfg = MdConfig {
            contact_time: 0.1,
            restitution: 0.7,
            dt: 0.002,
            clamp: false,
            max_overlap: 0.5,
            contact_stats: false,
        };
        let mut md = MdEngine::new(&state, cfg).unwrap();
        md.advance(Target::Time(2.0)).unwrap();
        assert!(md.open_contacts() > 20);
        let s =
            Search { simd: md.simd, pf: &md.pair, shifts: &md.builder.shifts, x: &md.x, v: &md.v, prev: &md.contacts };
        let search = |block: usize| {
            let mut out = Vec::new();
            let t = s.serial(&md.pairs, &mut out, block);
            let mut parts: Vec<Contact<3>> = Vec::new();
            let mut combined = Tally::EMPTY;
            for (b, chunk) in md.pairs.chunks(block).enumerate() {
                let mut own = Vec::new();
                combined.absorb(&s.block(chunk, b * block, &mut own));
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
