//! The event-driven engine: hard spheres in a periodic box, cell lists with
//! cell-crossing events, one pending event per particle kept in a tournament
//! tree, lazy invalidation by collision counters, particle-local clocks.

use crate::collision::{collide, pair_time, pair_time_within, CollisionOutcome};
use crate::queue::Tournament;
use hardsoft_core::{Checkpoint, CheckpointError, Dec, Enc, Engine, EngineError, PeriodicBox, State, Target, Vector};

/// No partner: the pending event is a cell crossing (or nothing).
const NONE: u32 = u32::MAX;

/// How many back-to-back collisions of one particle, each following the
/// previous within [`RAPID_FRACTION`] of the mean free time, count as
/// inelastic collapse. A gas never shows this: a recollision that soon has a
/// probability of order `RAPID_FRACTION` per collision.
const RAPID_LIMIT: u32 = 1000;
const RAPID_FRACTION: f64 = 1e-10;

/// One particle's delayed state: position `x` at its own time `t`, velocity `v`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Body<const D: usize> {
    x: Vector<D>,
    v: Vector<D>,
    t: f64,
}

/// Parameters of the collision rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdConfig {
    /// Normal restitution `r` of Eq. (1).
    pub restitution: f64,
    /// `t_c` of the TC model: a collision is elastic if either partner
    /// collided less than `t_c` before (Sec. 2.4). Zero switches TC off.
    pub contact_time: f64,
}

/// Event counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EdCounters {
    /// Binary collisions.
    pub collisions: u64,
    /// Collisions made elastic by the TC rule.
    pub tc_elastic: u64,
    /// Cell crossings.
    pub crossings: u64,
    /// Events found outdated when they came due.
    pub stale: u64,
}

pub struct EdEngine<const D: usize> {
    pbox: PeriodicBox,
    length: f64,
    mass: f64,
    config: EdConfig,
    /// Contact diameter `σ(t) = sigma_ref + growth (t − t_ref)`; growth is
    /// non-zero only while the initial-state generator compresses.
    sigma_ref: f64,
    growth: f64,
    t_ref: f64,

    // Per particle, struct of arrays.
    /// Position, velocity and own clock together: a neighbour check reads
    /// one cache line.
    body: Vec<Body<D>>,
    /// Collisions of this particle; also the validity stamp of predictions.
    count: Vec<u64>,
    /// Time of the last collision (TC model, collapse detection).
    last_collision: Vec<f64>,
    rapid: Vec<u32>,
    cell: Vec<u32>,
    /// Best predicted collision: time, partner, partner's count then.
    coll_time: Vec<f64>,
    coll_partner: Vec<u32>,
    coll_stamp: Vec<u64>,
    /// Next cell crossing: time and direction (`2·axis + (1 if +)`).
    cross_time: Vec<f64>,
    cross_dir: Vec<u8>,

    // Cells: doubly linked lists.
    ncell: usize,
    cell_width: f64,
    head: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
    /// Neighbour cells as digits 0, 1, 2 (offset −1, 0, +1) per axis: all
    /// `3^D`, and per crossing direction the slab that comes into reach.
    stencil: Vec<[u8; D]>,
    slabs: Vec<Vec<[u8; D]>>,
    /// Image shifts checked per pair: only the minimum image unless the box
    /// is narrower than two diameters.
    images: Vec<Vector<D>>,

    queue: Tournament,
    time: f64,
    counters: EdCounters,
    /// Collisional virial `Σ r_ij · Δp_j` over all collisions (pressure).
    virial: f64,
    rapid_dt: f64,
}

impl<const D: usize> EdEngine<D> {
    pub fn new(state: &State<D>, config: EdConfig) -> Result<Self, EngineError> {
        Self::with_growth(state, config, state.diameter, 0.0)
    }

    /// An engine whose diameters grow from `diameter0` at rate `growth`
    /// (Lubachevsky–Stillinger compression); cells are sized for the
    /// state's final diameter.
    pub fn with_growth(state: &State<D>, config: EdConfig, diameter0: f64, growth: f64) -> Result<Self, EngineError> {
        let n = state.len();
        if n < 2 {
            return Err(EngineError::Config(format!("need at least 2 particles, got {n}")));
        }
        if !(0.0..=1.0).contains(&config.restitution) {
            return Err(EngineError::Config(format!("restitution = {} must lie in [0, 1]", config.restitution)));
        }
        if !(config.contact_time >= 0.0 && config.contact_time.is_finite()) {
            return Err(EngineError::Config(format!("contact_time = {} must be ≥ 0", config.contact_time)));
        }
        let length = state.pbox.length;
        let sigma_max = state.diameter.max(diameter0);
        if length <= sigma_max {
            return Err(EngineError::Config(format!("box length {length} must exceed the diameter {sigma_max}")));
        }
        let ncell = (length / sigma_max).floor() as usize;
        // The neighbour cells reach 2 cell widths; only below L/2 is that
        // the minimum image, so that a pair coming into reach is found by a
        // crossing event through the image it will collide through. With 3
        // cells (3σ ≤ L < 4σ) it is not: a pair could switch images without
        // any event and collide unseen (measured: overlaps up to 0.87σ in
        // 10^5 collisions at N = 3–5, ν = 0.05). Such boxes use one cell.
        let ncell = if ncell < 4 { 1 } else { ncell.min(1 << 10) };
        let ncells = ncell.pow(D as u32);
        let mut e = Self {
            pbox: state.pbox,
            length,
            mass: state.mass,
            config,
            sigma_ref: diameter0,
            growth,
            t_ref: state.time,
            body: state
                .positions
                .iter()
                .zip(&state.velocities)
                .map(|(x, v)| Body { x: state.pbox.wrap(*x), v: *v, t: state.time })
                .collect(),
            count: vec![0; n],
            last_collision: vec![f64::NEG_INFINITY; n],
            rapid: vec![0; n],
            cell: vec![0; n],
            coll_time: vec![f64::INFINITY; n],
            coll_partner: vec![NONE; n],
            coll_stamp: vec![0; n],
            cross_time: vec![f64::INFINITY; n],
            cross_dir: vec![0; n],
            ncell,
            cell_width: length / ncell as f64,
            head: vec![NONE; ncells],
            next: vec![NONE; n],
            prev: vec![NONE; n],
            stencil: Vec::new(),
            slabs: Vec::new(),
            images: Vec::new(),
            queue: Tournament::new(n),
            time: state.time,
            counters: EdCounters::default(),
            virial: 0.0,
            rapid_dt: 0.0,
        };
        e.derive_geometry();
        for i in 0..n {
            let c = e.cell_of(&e.body[i].x);
            e.cell[i] = c as u32;
            e.insert(i, c);
        }
        e.update_rapid_dt();
        e.predict_all();
        Ok(e)
    }

    /// The stencils and image shifts, which follow from `ncell` and `length`.
    fn derive_geometry(&mut self) {
        let (ncell, length) = (self.ncell, self.length);
        let digits = |o: &[isize; D]| -> [u8; D] { std::array::from_fn(|k| (o[k] + 1) as u8) };
        self.stencil = hardsoft_core::state::neighbour_offsets::<D>(ncell).iter().map(digits).collect();
        self.slabs = (0..2 * D)
            .map(|dir| {
                let (axis, digit) = (dir / 2, if dir % 2 == 1 { 2 } else { 0 });
                self.stencil.iter().copied().filter(|d| d[axis] == digit).collect()
            })
            .collect();
        // One cell: every pair is checked at all 3^D images, and particles
        // are rescanned as they move (see `crossing`).
        self.images = if ncell == 1 {
            hardsoft_core::state::neighbour_offsets::<D>(3)
                .into_iter()
                .map(|o| Vector::<D>::from_fn(|k, _| o[k] as f64 * length))
                .collect()
        } else {
            vec![Vector::<D>::zeros()]
        };
    }

    pub fn config(&self) -> EdConfig {
        self.config
    }

    pub fn counters(&self) -> EdCounters {
        self.counters
    }

    /// Collisional virial `Σ r_ij · Δp_j` since the start: over an interval
    /// Δt, the reduced pressure is `P = p/(nT) − 1 = ΔW / (D N T̄ Δt)`.
    pub fn virial(&self) -> f64 {
        self.virial
    }

    /// Time of each particle's last collision (−∞ if none).
    pub fn last_collision_times(&self) -> &[f64] {
        &self.last_collision
    }

    /// Contact diameter now.
    pub fn diameter(&self) -> f64 {
        self.sigma_at(self.time)
    }

    /// Largest overlap over σ among all pairs now (negative if none touch).
    pub fn max_overlap(&self) -> f64 {
        self.state().max_overlap()
    }

    /// Multiplies every velocity by `factor` (e.g. to restore `T0` after a
    /// compression) and predicts every event anew.
    pub fn scale_velocities(&mut self, factor: f64) {
        self.synchronise();
        for b in &mut self.body {
            b.v *= factor;
        }
        self.predict_all();
    }

    /// Stops the diameter growth at the current diameter.
    pub fn stop_growth(&mut self) {
        self.synchronise();
        self.sigma_ref = self.sigma_at(self.time);
        self.t_ref = self.time;
        self.growth = 0.0;
        self.predict_all();
    }

    #[inline(always)]
    fn sigma_at(&self, t: f64) -> f64 {
        self.sigma_ref + self.growth * (t - self.t_ref)
    }

    fn cell_of(&self, x: &Vector<D>) -> usize {
        let mut c = 0;
        for k in (0..D).rev() {
            let ck = ((x[k] / self.cell_width) as usize).min(self.ncell - 1);
            c = c * self.ncell + ck;
        }
        c
    }

    fn cell_coords(&self, c: usize) -> [usize; D] {
        let mut out = [0; D];
        let mut rest = c;
        for o in out.iter_mut() {
            *o = rest % self.ncell;
            rest /= self.ncell;
        }
        out
    }

    fn cell_index(&self, coords: &[usize; D]) -> usize {
        coords.iter().rev().fold(0, |c, &ck| c * self.ncell + ck)
    }

    fn insert(&mut self, i: usize, c: usize) {
        let h = self.head[c];
        self.next[i] = h;
        self.prev[i] = NONE;
        if h != NONE {
            self.prev[h as usize] = i as u32;
        }
        self.head[c] = i as u32;
    }

    fn remove(&mut self, i: usize, c: usize) {
        let (p, n) = (self.prev[i], self.next[i]);
        if p != NONE {
            self.next[p as usize] = n;
        } else {
            self.head[c] = n;
        }
        if n != NONE {
            self.prev[n as usize] = p;
        }
    }

    /// Moves particle `i` along its straight path to time `t`.
    #[inline(always)]
    fn advance_particle(&mut self, i: usize, t: f64) {
        let b = &mut self.body[i];
        b.x += b.v * (t - b.t);
        b.t = t;
    }

    #[inline(always)]
    fn position_at(&self, i: usize, t: f64) -> Vector<D> {
        let b = &self.body[i];
        b.x + b.v * (t - b.t)
    }

    /// Brings every particle's clock to now and wraps positions into the box.
    fn synchronise(&mut self) {
        let t = self.time;
        for i in 0..self.body.len() {
            self.advance_particle(i, t);
            if self.ncell == 1 {
                self.body[i].x = self.pbox.wrap(self.body[i].x);
            }
        }
    }

    fn update_rapid_dt(&mut self) {
        let n = self.body.len() as f64;
        let t = 2.0 * self.kinetic_energy() / (D as f64 * n);
        let free = if t > 0.0 { self.sigma_at(self.time) / (t / self.mass).sqrt() } else { f64::INFINITY };
        self.rapid_dt = RAPID_FRACTION * free;
    }

    fn predict_all(&mut self) {
        let n = self.body.len();
        for i in 0..n {
            self.coll_time[i] = f64::INFINITY;
            self.coll_partner[i] = NONE;
        }
        for i in 0..n {
            self.cross_time[i] = self.crossing(i);
            self.scan(i, None);
            self.schedule(i);
        }
    }

    #[inline(always)]
    fn schedule(&mut self, i: usize) {
        let t = self.coll_time[i].min(self.cross_time[i]);
        self.queue.update(i, t);
    }

    /// Time and direction of the next cell crossing of `i` (from its clock).
    fn crossing(&mut self, i: usize) -> f64 {
        if self.ncell == 1 {
            // One cell: the scan covers the 3^D nearest images only, so a
            // particle is rescanned each time it has moved L/4 along an
            // axis. Between two rescans of a pair (either partner's) their
            // separation changes by at most L/2 per axis, so the colliding
            // image is always among those checked; without this a collision
            // with a farther image was missed and, once no event was left,
            // the run never ended.
            let v = self.body[i].v;
            let vmax = (0..D).map(|k| v[k].abs()).fold(0.0, f64::max);
            return if vmax > 0.0 { self.body[i].t + 0.25 * self.length / vmax } else { f64::INFINITY };
        }
        let coords = self.cell_coords(self.cell[i] as usize);
        let (x, v) = (self.body[i].x, self.body[i].v);
        let mut best = f64::INFINITY;
        let mut dir = 0u8;
        for k in 0..D {
            let t = if v[k] > 0.0 {
                ((coords[k] + 1) as f64 * self.cell_width - x[k]) / v[k]
            } else if v[k] < 0.0 {
                (coords[k] as f64 * self.cell_width - x[k]) / v[k]
            } else {
                f64::INFINITY
            };
            if t < best {
                best = t;
                dir = (2 * k + usize::from(v[k] > 0.0)) as u8;
            }
        }
        self.cross_dir[i] = dir;
        self.body[i].t + best.max(0.0)
    }

    /// Looks for the earliest collision of `i` with the particles of the
    /// neighbour cells (all `3^D`, or only the slab entered along `entered`
    /// after a crossing), from the current time; keeps the best in `i`'s
    /// slot and tells the partner if it beats the partner's own.
    fn scan(&mut self, i: usize, entered: Option<usize>) {
        let now = self.time;
        let xi = self.position_at(i, now);
        let vi = self.body[i].v;
        let sigma = self.sigma_at(now);
        let coords = self.cell_coords(self.cell[i] as usize);
        let mut best = self.coll_time[i];
        let mut partner = NONE;
        let (ncell, half, length) = (self.ncell, 0.5 * self.length, self.length);
        let single_image = self.images.len() == 1;
        // Cell index contribution of digit m along axis k, periodic wrap
        // done once here instead of per neighbour cell.
        let mut part = [[0usize; 3]; D];
        let mut stride = 1;
        for k in 0..D {
            let c = coords[k];
            let below = if c == 0 { ncell - 1 } else { c - 1 };
            let above = if c + 1 == ncell { 0 } else { c + 1 };
            part[k] = [below * stride, c * stride, above * stride];
            stride *= ncell;
        }
        let cells = match entered {
            None => &self.stencil,
            Some(dir) => &self.slabs[dir],
        };
        for d in cells {
            let mut c = 0usize;
            for k in 0..D {
                c += part[k][d[k] as usize];
            }
            let mut j = self.head[c];
            while j != NONE {
                let ju = j as usize;
                j = self.next[ju];
                if ju == i {
                    continue;
                }
                // Minimum image: neighbour cells lie within one box length.
                let bj = &self.body[ju];
                let mut r12 = bj.x + bj.v * (now - bj.t) - xi;
                for k in 0..D {
                    if r12[k] > half {
                        r12[k] -= length;
                    } else if r12[k] < -half {
                        r12[k] += length;
                    }
                }
                let v12 = bj.v - vi;
                let horizon = best - now;
                if single_image {
                    if let Some(dt) = pair_time_within(&r12, &v12, sigma, self.growth, horizon) {
                        best = now + dt;
                        partner = ju as u32;
                    }
                } else {
                    for shift in &self.images {
                        if let Some(dt) = pair_time(&(r12 + shift), &v12, sigma, self.growth) {
                            if now + dt < best {
                                best = now + dt;
                                partner = ju as u32;
                            }
                        }
                    }
                }
            }
        }
        if partner != NONE {
            let p = partner as usize;
            self.coll_time[i] = best;
            self.coll_partner[i] = partner;
            self.coll_stamp[i] = self.count[p];
            if best < self.coll_time[p] {
                self.coll_time[p] = best;
                self.coll_partner[p] = i as u32;
                self.coll_stamp[p] = self.count[i];
                self.schedule(p);
            }
        }
    }

    /// Forgets `i`'s collision prediction and finds its next events anew.
    fn repredict(&mut self, i: usize) {
        self.coll_time[i] = f64::INFINITY;
        self.coll_partner[i] = NONE;
        self.advance_particle(i, self.time);
        self.cross_time[i] = self.crossing(i);
        self.scan(i, None);
        self.schedule(i);
    }

    /// Processes the next event if it is due by `t_max`; returns false when
    /// the next event lies beyond.
    fn step(&mut self, t_max: f64) -> Result<bool, EngineError> {
        let (i, t) = self.queue.min();
        if t > t_max {
            return Ok(false);
        }
        if self.cross_time[i] <= self.coll_time[i] {
            self.time = t;
            self.cell_crossing(i, t);
            return Ok(true);
        }
        let j = self.coll_partner[i] as usize;
        if self.coll_stamp[i] != self.count[j] {
            self.counters.stale += 1;
            self.repredict(i);
            return Ok(true);
        }
        self.time = t;
        self.binary_collision(i, j, t)?;
        Ok(true)
    }

    fn cell_crossing(&mut self, i: usize, t: f64) {
        self.counters.crossings += 1;
        self.advance_particle(i, t);
        if self.ncell == 1 {
            // A rescan event of a one-cell box (see `crossing`).
            self.body[i].x = self.pbox.wrap(self.body[i].x);
            self.cross_time[i] = self.crossing(i);
            self.scan(i, None);
            self.schedule(i);
            return;
        }
        let dir = self.cross_dir[i] as usize;
        let (axis, up) = (dir / 2, dir % 2 == 1);
        let mut coords = self.cell_coords(self.cell[i] as usize);
        let old = self.cell[i] as usize;
        // Put the particle exactly on the boundary it crosses; wrap at the box.
        if up {
            if coords[axis] + 1 == self.ncell {
                coords[axis] = 0;
                self.body[i].x[axis] = 0.0;
            } else {
                coords[axis] += 1;
                self.body[i].x[axis] = coords[axis] as f64 * self.cell_width;
            }
        } else if coords[axis] == 0 {
            coords[axis] = self.ncell - 1;
            // Stay inside [0, L): the upper boundary belongs to the next image.
            self.body[i].x[axis] = f64::from_bits(self.length.to_bits() - 1);
        } else {
            self.body[i].x[axis] = coords[axis] as f64 * self.cell_width;
            coords[axis] -= 1;
        }
        let new = self.cell_index(&coords);
        self.remove(i, old);
        self.insert(i, new);
        self.cell[i] = new as u32;
        self.cross_time[i] = self.crossing(i);
        self.scan(i, Some(dir));
        self.schedule(i);
    }

    fn binary_collision(&mut self, i: usize, j: usize, t: f64) -> Result<(), EngineError> {
        self.advance_particle(i, t);
        self.advance_particle(j, t);
        // Eq. (1) with k̂ from i to j; the TC rule of Sec. 2.4.
        let tc = self.config.contact_time;
        let elastic = tc > 0.0 && (t - self.last_collision[i] < tc || t - self.last_collision[j] < tc);
        let r = if elastic { 1.0 } else { self.config.restitution };
        let r12 = self.pbox.minimum_image(self.body[j].x - self.body[i].x);
        let CollisionOutcome { dv } = collide(&r12, &self.body[i].v, &self.body[j].v, r, self.growth);
        self.body[i].v -= dv;
        self.body[j].v += dv;
        // r_ij · Δp_j: the momentum transfer at contact distance.
        self.virial += self.mass * r12.dot(&dv);
        if elastic {
            self.counters.tc_elastic += 1;
        }
        self.counters.collisions += 1;
        for p in [i, j] {
            if t - self.last_collision[p] < self.rapid_dt {
                self.rapid[p] += 1;
            } else {
                self.rapid[p] = 0;
            }
            self.last_collision[p] = t;
            self.count[p] += 1;
        }
        if self.rapid[i] >= RAPID_LIMIT || self.rapid[j] >= RAPID_LIMIT {
            return Err(self.collapse_error(i, j, t));
        }
        if self.counters.collisions.is_multiple_of(4096) {
            self.update_rapid_dt();
        }
        if self.ncell == 1 {
            self.body[i].x = self.pbox.wrap(self.body[i].x);
            self.body[j].x = self.pbox.wrap(self.body[j].x);
        }
        self.repredict(i);
        self.repredict(j);
        Ok(())
    }

    fn collapse_error(&self, i: usize, j: usize, t: f64) -> EngineError {
        let involved: Vec<String> = (0..self.rapid.len())
            .filter(|&p| self.rapid[p] >= RAPID_LIMIT / 2)
            .take(12)
            .map(|p| p.to_string())
            .collect();
        let free = self.rapid_dt / RAPID_FRACTION;
        EngineError::InelasticCollapse {
            time: t,
            detail: format!(
                "particles {i} and {j} (and {} in all: {}) collided {RAPID_LIMIT} times in a row, each within {:.1e} of \
                 the previous (the free time is about {:.3e}); without the TC model the inelastic hard-sphere gas \
                 collapses at restitution {}. Switch the TC model on, e.g. `[ed] contact_time = {:.1e}` \
                 (about 1e-4 of the free time), or raise the restitution",
                involved.len(),
                involved.join(" "),
                self.rapid_dt,
                free,
                self.config.restitution,
                1e-4 * free,
            ),
        }
    }

    /// Runs until the `c`-th binary collision has happened (not beyond).
    fn run_to_collisions(&mut self, c: u64, budget: u64) -> Result<bool, EngineError> {
        for _ in 0..budget {
            if self.counters.collisions >= c {
                return Ok(true);
            }
            if !self.step(f64::INFINITY)? {
                return Err(EngineError::Unphysical {
                    time: self.time,
                    detail: "no further event: every particle is at rest".into(),
                });
            }
        }
        Ok(self.counters.collisions >= c)
    }
}

impl<const D: usize> Engine<D> for EdEngine<D> {
    fn name(&self) -> &'static str {
        "ed"
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn advance(&mut self, target: Target) -> Result<(), EngineError> {
        while !self.advance_some(target, u64::MAX)? {}
        Ok(())
    }

    /// Events one at a time, so stopping after any of them and calling
    /// again continues exactly as one call would.
    fn advance_some(&mut self, target: Target, budget: u64) -> Result<bool, EngineError> {
        match target {
            Target::Time(t) => {
                for _ in 0..budget {
                    if !self.step(t)? {
                        if t > self.time {
                            self.time = t;
                        }
                        return Ok(true);
                    }
                }
                Ok(false)
            }
            Target::Collisions(c) => self.run_to_collisions(c, budget),
        }
    }

    fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.body.iter().map(|b| b.v.norm_squared()).sum::<f64>()
    }

    fn momentum(&self) -> Vector<D> {
        self.body.iter().fold(Vector::<D>::zeros(), |s, b| s + b.v) * self.mass
    }

    fn collisions(&self) -> u64 {
        self.counters.collisions
    }

    fn particle_collisions(&self) -> &[u64] {
        &self.count
    }

    fn state(&self) -> State<D> {
        let t = self.time;
        State {
            pbox: self.pbox,
            diameter: self.sigma_at(t),
            mass: self.mass,
            time: t,
            positions: (0..self.body.len()).map(|i| self.pbox.wrap(self.position_at(i, t))).collect(),
            velocities: self.body.iter().map(|b| b.v).collect(),
            meta: Vec::new(),
        }
    }
}

impl<const D: usize> Checkpoint for EdEngine<D> {
    /// Every field as it is, the calendar and the cell lists' order
    /// included (both decide which of two equal times is taken first).
    fn save(&self, e: &mut Enc) {
        e.str("ed");
        e.usize(D);
        for x in [self.length, self.mass, self.config.restitution, self.config.contact_time] {
            e.f64(x);
        }
        for x in [self.sigma_ref, self.growth, self.t_ref, self.cell_width, self.time, self.virial, self.rapid_dt] {
            e.f64(x);
        }
        e.usize(self.ncell);
        let c = self.counters;
        for x in [c.collisions, c.tc_elastic, c.crossings, c.stale] {
            e.u64(x);
        }
        e.seq(&self.body, |e, b| {
            e.vector(&b.x);
            e.vector(&b.v);
            e.f64(b.t);
        });
        e.u64s(&self.count);
        e.f64s(&self.last_collision);
        e.u32s(&self.rapid);
        e.u32s(&self.cell);
        e.f64s(&self.coll_time);
        e.u32s(&self.coll_partner);
        e.u64s(&self.coll_stamp);
        e.f64s(&self.cross_time);
        e.bytes(&self.cross_dir);
        e.u32s(&self.head);
        e.u32s(&self.next);
        e.u32s(&self.prev);
        self.queue.save(e);
    }

    fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        let tag = d.string()?;
        if tag != "ed" {
            return Err(CheckpointError::Invalid(format!("a snapshot of the `{tag}` engine, read as ED")));
        }
        let dim = d.usize()?;
        if dim != D {
            return Err(CheckpointError::Invalid(format!("an ED engine of dimension {dim}, read as {D}")));
        }
        let (length, mass, restitution, contact_time) = (d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let (sigma_ref, growth, t_ref, cell_width) = (d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let (time, virial, rapid_dt) = (d.f64()?, d.f64()?, d.f64()?);
        let ncell = d.usize()?;
        let counters = EdCounters { collisions: d.u64()?, tc_elastic: d.u64()?, crossings: d.u64()?, stale: d.u64()? };
        let body = d.seq(8 * (2 * D + 1), |d| Ok(Body { x: d.vector()?, v: d.vector()?, t: d.f64()? }))?;
        let mut e = Self {
            pbox: PeriodicBox { length },
            length,
            mass,
            config: EdConfig { restitution, contact_time },
            sigma_ref,
            growth,
            t_ref,
            body,
            count: d.u64s()?,
            last_collision: d.f64s()?,
            rapid: d.u32s()?,
            cell: d.u32s()?,
            coll_time: d.f64s()?,
            coll_partner: d.u32s()?,
            coll_stamp: d.u64s()?,
            cross_time: d.f64s()?,
            cross_dir: d.bytes()?.to_vec(),
            ncell,
            cell_width,
            head: d.u32s()?,
            next: d.u32s()?,
            prev: d.u32s()?,
            stencil: Vec::new(),
            slabs: Vec::new(),
            images: Vec::new(),
            queue: Tournament::load(d)?,
            time,
            counters,
            virial,
            rapid_dt,
        };
        let n = e.body.len();
        let per_particle = [
            e.count.len(),
            e.last_collision.len(),
            e.rapid.len(),
            e.cell.len(),
            e.coll_time.len(),
            e.coll_partner.len(),
            e.coll_stamp.len(),
            e.cross_time.len(),
            e.cross_dir.len(),
            e.next.len(),
            e.prev.len(),
        ];
        let ncells = u32::try_from(ncell).ok().and_then(|c| c.checked_pow(D as u32)).map(|c| c as usize);
        if n < 2 || per_particle.iter().any(|&l| l != n) || ncells != Some(e.head.len()) || e.queue.min().0 >= n {
            return Err(CheckpointError::Invalid(format!("ED arrays do not fit {n} particles in {ncell}^{D} cells")));
        }
        e.derive_geometry();
        Ok(e)
    }
}
