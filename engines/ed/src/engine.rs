//! The event-driven engine: hard spheres in a periodic box; partners found
//! either in cells with cell-crossing events (dilute gases) or in
//! neighbour lists with a shell (dense gases, see [`Strategy`]); one pending
//! event per particle (and a runner-up) kept in an event calendar, lazy
//! invalidation by collision counters, particle-local clocks, particles
//! re-sorted in space now and then (the caller's order is kept outside).

use crate::cells::fewest_cells_per_side;
use crate::collision::{collide, CollisionOutcome};
use crate::grid::{Divisor, MAX_CELLS_PER_SIDE};
use crate::lists::{LISTS_FROM_VOLUME_FRACTION, LIST_MEMBERS, SHELL_2D, SHELL_RANGE};
use crate::queue::Calendar;
pub use crate::state::{EdConfig, EdCounters, EdEngine, Strategy};
use crate::types::{Body, Events, List, Pending, MAX_NEIGHBOURS, NONE, NO_EVENTS};
use hardsoft_core::{Engine, EngineError, SimdError, SimdPath, State, Target, Vector};

/// How many back-to-back collisions of one particle, each following the
/// previous within [`RAPID_FRACTION`] of the mean free time, count as
/// inelastic collapse. A gas never shows this: a recollision that soon has a
/// probability of order `RAPID_FRACTION` per collision.
const RAPID_LIMIT: u16 = 1000;
const RAPID_FRACTION: f64 = 1e-10;
/// Collisions between updates of the collapse guard's time scale (at least).
const RAPID_UPDATE: u64 = 4096;

impl<const D: usize> EdEngine<D> {
    pub fn new(state: &State<D>, config: EdConfig) -> Result<Self, EngineError> {
        Self::with_growth(state, config, state.diameter, 0.0)
    }

    /// An engine whose diameters grow from `diameter0` at rate `growth`
    /// (Lubachevsky–Stillinger compression); cells are sized for the
    /// state's final diameter.
    pub fn with_growth(state: &State<D>, config: EdConfig, diameter0: f64, growth: f64) -> Result<Self, EngineError> {
        Self::build(Self::bodies(state), state, config, diameter0, growth)
    }

    /// [`Self::new`] consuming the state: its arrays are freed before the
    /// engine's own are allocated, so a large gas is never held twice.
    pub fn from_state(state: State<D>, config: EdConfig) -> Result<Self, EngineError> {
        let diameter = state.diameter;
        Self::from_state_with_growth(state, config, diameter, 0.0)
    }

    /// [`Self::with_growth`] consuming the state (see [`Self::from_state`]).
    pub fn from_state_with_growth(
        mut state: State<D>,
        config: EdConfig,
        diameter0: f64,
        growth: f64,
    ) -> Result<Self, EngineError> {
        let body = Self::bodies(&state);
        state.positions = Vec::new();
        state.velocities = Vec::new();
        Self::build(body, &state, config, diameter0, growth)
    }

    /// The engine's state, freeing the event data before the state's arrays
    /// are allocated (see [`Self::from_state`]).
    pub fn into_state(mut self) -> State<D> {
        self.events = Vec::new();
        self.stamp = Vec::new();
        self.last_collision = Vec::new();
        self.rapid = Vec::new();
        self.lists = Vec::new();
        self.head = Vec::new();
        self.queue = Calendar::new(0);
        self.state()
    }

    /// Bytes the engine holds on the heap (capacities), for the benchmark's
    /// memory per particle.
    pub fn heap_bytes(&self) -> usize {
        use hardsoft_core::heap_bytes as b;
        b(&self.body)
            + b(&self.stamp)
            + b(&self.events)
            + b(&self.last_collision)
            + b(&self.rapid)
            + b(&self.id)
            + b(&self.lists)
            + b(&self.head)
            + b(&self.images)
            + self.queue.heap_bytes()
    }

    fn bodies(state: &State<D>) -> Vec<Body<D>> {
        let wrap = |x: &Vector<D>| state.pbox.wrap(*x);
        state
            .positions
            .iter()
            .zip(&state.velocities)
            .map(|(x, v)| Body { x: wrap(x), v: *v, t: state.time, next: NONE, cell: 0 })
            .collect()
    }

    /// The engine for `body` in the box, with the mass, clock and final
    /// diameter of `frame` (whose particle arrays are not read).
    fn build(
        body: Vec<Body<D>>,
        frame: &State<D>,
        config: EdConfig,
        diameter0: f64,
        growth: f64,
    ) -> Result<Self, EngineError> {
        let n = body.len();
        if n < 2 {
            return Err(EngineError::Config(format!("need at least 2 particles, got {n}")));
        }
        if !(0.0..=1.0).contains(&config.restitution) {
            return Err(EngineError::Config(format!("restitution = {} must lie in [0, 1]", config.restitution)));
        }
        if !(config.contact_time >= 0.0 && config.contact_time.is_finite()) {
            return Err(EngineError::Config(format!("contact_time = {} must be ≥ 0", config.contact_time)));
        }
        let length = frame.pbox.length;
        let sigma_max = frame.diameter.max(diameter0);
        if length <= sigma_max {
            return Err(EngineError::Config(format!("box length {length} must exceed the diameter {sigma_max}")));
        }
        if let Some(unit) = config.contact_stats {
            if !(unit.is_finite() && unit > 0.0) {
                return Err(EngineError::Config(format!("contact_stats unit = {unit} must be positive and finite")));
            }
        }
        let history = config.restitution < 1.0 || config.contact_time > 0.0 || growth != 0.0;
        let per_particle = |k: usize| if history { k } else { 0 };
        let stats = config.contact_stats.is_some();
        let mut e = Self {
            pbox: frame.pbox,
            length,
            mass: frame.mass,
            config,
            sigma_ref: diameter0,
            growth,
            t_ref: frame.time,
            body,
            stamp: vec![0; n],
            events: vec![NO_EVENTS; n],
            history,
            last_collision: vec![f64::NEG_INFINITY; if history || stats { n } else { 0 }],
            rapid: vec![0; per_particle(n)],
            id: (0..n as u32).collect(),
            next_resort: 0,
            strategy: Strategy::Cells,
            simd: SimdPath::chosen().map_err(|e| EngineError::Config(e.to_string()))?,
            sigma_max,
            shell: SHELL_2D,
            lists: Vec::new(),
            // The cells are sized and filled by `setup`.
            ncell: 1,
            cell_divisor: Divisor::new(1),
            cell_width: length,
            head: Vec::new(),
            images: Vec::new(),
            queue: Calendar::new(n),
            time: frame.time,
            counters: EdCounters::default(),
            virial: 0.0,
            rapid_dt: 0.0,
            intervals: stats.then(Box::default),
        };
        e.update_rapid_dt();
        let nu = n as f64 * hardsoft_core::geometry::particle_volume(D, frame.diameter) / frame.pbox.volume(D);
        if D == 3 {
            let shell = (LIST_MEMBERS / (8.0 * nu)).cbrt() - 1.0;
            e.shell = shell.clamp(SHELL_RANGE.0, SHELL_RANGE.1);
        }
        let lists = growth == 0.0 && nu >= LISTS_FROM_VOLUME_FRACTION;
        e.setup(if lists { Strategy::NeighbourLists } else { Strategy::Cells });
        Ok(e)
    }

    /// The partner search in use.
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    /// The SIMD path of the pair scans: the widest the CPU has, or the one
    /// `HARDSOFT_SIMD` forces (see [`SimdPath::chosen`]).
    pub fn simd(&self) -> SimdPath {
        self.simd
    }

    /// Switches the SIMD path (every path gives the same events to the last
    /// bit); refused if the CPU lacks it.
    pub fn set_simd(&mut self, path: SimdPath) -> Result<(), SimdError> {
        self.simd = SimdPath::forced(path.name())?;
        Ok(())
    }

    /// Switches the partner search (for benchmarks; the engine chooses by
    /// density). Lists need a box of at least three list cells per side and
    /// constant diameters; otherwise cells stay.
    pub fn set_strategy(&mut self, strategy: Strategy) {
        self.setup(strategy);
    }

    /// Brings every particle to now inside the box, sizes and fills the
    /// cells for `strategy`, builds the lists, sorts, and predicts anew.
    fn setup(&mut self, strategy: Strategy) {
        let t = self.time;
        for b in &mut self.body {
            b.x += b.v * (t - b.t);
            b.t = t;
            b.x = self.pbox.wrap(b.x);
        }
        let reach = self.sigma_max * (1.0 + self.shell);
        // Lists: a pair of list members, each within σ shell/2 of its
        // centre, lies within σ (1 + 2 shell) at the image its list was
        // built through; `scan_list` takes the minimum image, which is that
        // image (and the one the pair collides through) only while this is
        // below L/2. The list cells see each member at its one image when
        // there are at least three per side (their reach ≤ one width). With
        // shell < 1 the second implies the first; both are kept explicit.
        let lists_fit = (self.length / reach).floor() >= 3.0
            && self.length > 2.0 * self.sigma_max * (1.0 + 2.0 * self.shell)
            && self.growth == 0.0;
        let strategy = if lists_fit { strategy } else { Strategy::Cells };
        let width = if strategy == Strategy::Cells { self.sigma_max } else { reach };
        let ncell = (self.length / width).floor() as usize;
        // Cells (of width ≥ σ): the neighbour cells reach 2 widths; only
        // below L/2 does that stay within the minimum image, so that a pair
        // coming into reach is found by a crossing event through the image
        // it will collide through. With 3 cells (3σ ≤ L < 4σ) it does not:
        // a pair could switch images without any event and collide unseen
        // (measured: overlaps up to 0.87σ in 10^5 collisions at N = 3–5,
        // ν = 0.05). Such boxes use one cell. The cell scan also takes each
        // neighbour's image from its position (see `Kernels::lane_times`),
        // which needs five cells per side (list cells keep four).
        self.ncell = if ncell < fewest_cells_per_side(strategy) { 1 } else { ncell.min(MAX_CELLS_PER_SIDE) };
        self.cell_divisor = Divisor::new(self.ncell);
        self.cell_width = self.length / self.ncell as f64;
        self.head = vec![NONE; self.ncell.pow(D as u32)];
        self.images = self.one_cell_images();
        self.strategy = strategy;
        let n = self.body.len();
        // Linked in the cells, which `resort` walks.
        for i in (0..n).rev() {
            let c = self.cell_of(&self.body[i].x);
            self.insert(i, c);
        }
        self.lists = if strategy == Strategy::NeighbourLists {
            (0..n).map(|i| List { centre: self.body[i].x, len: 0, members: [i as u32; MAX_NEIGHBOURS] }).collect()
        } else {
            Vec::new()
        };
        // Sorts and links the cells; then the lists and every prediction.
        self.resort();
        if strategy == Strategy::NeighbourLists {
            for i in 0..n {
                if !self.gather_neighbours(i, true) {
                    return self.setup(Strategy::Cells);
                }
            }
        }
        self.predict_all();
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

    /// The times between a particle's successive collisions in units of
    /// `config.contact_stats`, both partners of each collision counted
    /// (`None` unless kept).
    pub fn intercollision_times(&self) -> Option<&hardsoft_core::TimeHistogram> {
        self.intervals.as_deref()
    }

    /// A per-particle quantity in the caller's particle order.
    fn by_id<T: Copy>(&self, f: impl Fn(usize) -> T) -> Vec<T> {
        let mut out = vec![f(0); self.id.len()];
        for (i, &id) in self.id.iter().enumerate() {
            out[id as usize] = f(i);
        }
        out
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

    /// Brings every particle's clock to now and wraps positions into the box.
    fn synchronise(&mut self) {
        let t = self.time;
        for i in 0..self.body.len() {
            self.advance_particle(i, t);
            if self.ncell == 1 && self.strategy == Strategy::Cells {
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
        self.events.fill(NO_EVENTS);
        for i in 0..n {
            let (cross, _) = self.crossing(i);
            self.scan(i, None, cross);
            self.queue.set_key(i, self.events[i].0[0].time.min(cross));
        }
        // Bucket width from the new event times.
        self.queue.rebucket(self.time);
    }

    /// Puts `i`'s next event in the calendar: its pending collision or its
    /// next crossing `cross`, whichever comes first.
    #[inline(always)]
    fn schedule(&mut self, i: usize, cross: f64) {
        let t = self.events[i].0[0].time.min(cross);
        self.queue.update(i, t);
    }

    /// Time and direction (`2·axis + (1 if +)`) of the next cell crossing
    /// of `i`, or its shell exit with lists (from its clock). A function of
    /// `i`'s body alone, so the same bits each time until `i` moves.
    fn crossing(&self, i: usize) -> (f64, u8) {
        if self.strategy == Strategy::NeighbourLists {
            return (self.shell_exit(i), 0);
        }
        self.cell_exit(i)
    }

    /// Forgets `i`'s collision prediction and finds its next events anew.
    fn repredict(&mut self, i: usize) {
        self.events[i] = NO_EVENTS;
        self.advance_particle(i, self.time);
        let (cross, _) = self.crossing(i);
        self.scan(i, None, cross);
        self.schedule(i, cross);
    }

    /// Processes the next event if it is due by `t_max`; returns false when
    /// the next event lies beyond.
    fn step(&mut self, t_max: f64) -> Result<bool, EngineError> {
        let (i, t) = self.queue.min();
        // No event at all (`∞`: every particle at rest) is never due, not
        // even by `t_max = ∞`, whose caller then says why it stopped.
        if t > t_max || t == f64::INFINITY {
            return Ok(false);
        }
        self.queue.taken();
        self.prefetch_upcoming();
        let Events([ev, next]) = self.events[i];
        // Earlier than the pending collision (or none): the crossing. At a
        // tie the collision goes first; its repredictions find the crossing
        // due at once.
        if t < ev.time || ev.partner == NONE {
            self.time = t;
            match self.strategy {
                Strategy::Cells => self.cell_crossing(i, t),
                Strategy::NeighbourLists => self.shell_crossing(i, t),
            }
            return Ok(true);
        }
        let j = ev.partner as usize;
        if ev.stamp != self.stamp[j] {
            self.counters.stale += 1;
            // Nothing is due before `t`, so the reprediction scans from
            // there: from the time of the last stop instead, it would
            // depend on where a caller stopped the run.
            self.time = t;
            // The runner-up, if its partner has not collided since: every
            // other pair of `i` whose partner has not either comes no
            // sooner (the rest were seen by their partners' own scans).
            // Its time stays the bound for what a crossing's scan may add,
            // as a runner-up without a partner: a later event kept there
            // would be handed over in turn with the pairs in between
            // unseen (the oracle test found such misses with cells, about
            // one in 3·10^5 collisions at ν ≥ 0.2).
            if next.partner != NONE && next.stamp == self.stamp[next.partner as usize] {
                self.events[i] = Events([next, Pending { time: next.time, partner: NONE, stamp: 0 }]);
                let (cross, _) = self.crossing(i);
                self.schedule(i, cross);
            } else {
                self.repredict(i);
            }
            return Ok(true);
        }
        self.time = t;
        self.binary_collision(i, j, t)?;
        if self.counters.collisions >= self.next_resort {
            self.resort();
        }
        Ok(true)
    }

    fn cell_crossing(&mut self, i: usize, t: f64) {
        self.counters.crossings += 1;
        // The direction it was predicted with: the body has not changed.
        let (_, dir) = self.crossing(i);
        self.advance_particle(i, t);
        if self.ncell == 1 {
            // A rescan event of a one-cell box (see `cell_exit`): predicted
            // anew, as the latest scan of either partner before a collision
            // always finds it (and keeping the old events would only list
            // them twice).
            self.body[i].x = self.pbox.wrap(self.body[i].x);
            return self.repredict(i);
        }
        let dir = dir as usize;
        self.move_across(i, dir);
        let (cross, _) = self.crossing(i);
        self.scan(i, Some(dir), cross);
        self.schedule(i, cross);
    }

    /// `i` has left its shell: a new list, and its events anew.
    fn shell_crossing(&mut self, i: usize, t: f64) {
        if !self.rebuild_list(i, t) {
            return self.setup(Strategy::Cells);
        }
        self.repredict(i);
    }

    fn binary_collision(&mut self, i: usize, j: usize, t: f64) -> Result<(), EngineError> {
        self.advance_particle(i, t);
        self.advance_particle(j, t);
        // Eq. (1) with k̂ from i to j; the TC rule of Sec. 2.4.
        let tc = self.config.contact_time;
        let elastic = tc > 0.0 && self.history && (t - self.last_collision[i] < tc || t - self.last_collision[j] < tc);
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
        self.stamp[i] = self.stamp[i].wrapping_add(1);
        self.stamp[j] = self.stamp[j].wrapping_add(1);
        if let Some(h) = &mut self.intervals {
            // Before the history below moves on; a first collision (no
            // previous one, −∞) contributes nothing.
            let unit = self.config.contact_stats.expect("kept with a unit");
            for p in [i, j] {
                if self.last_collision[p] > f64::NEG_INFINITY {
                    h.add((t - self.last_collision[p]) / unit);
                }
            }
            if !self.history {
                self.last_collision[i] = t;
                self.last_collision[j] = t;
            }
        }
        if self.history {
            for p in [i, j] {
                if t - self.last_collision[p] < self.rapid_dt {
                    self.rapid[p] += 1;
                } else {
                    self.rapid[p] = 0;
                }
                self.last_collision[p] = t;
            }
            if self.rapid[i] >= RAPID_LIMIT || self.rapid[j] >= RAPID_LIMIT {
                return Err(self.collapse_error(i, j, t));
            }
        }
        // The free time behind `rapid_dt` (a sum over all particles) anew
        // every 4096 collisions, or every N/2 (one per particle) in a large
        // gas: it changes by a fraction per collision per particle, and at
        // N = 256000 the sum every 4096 took 11 % of the run. Only the
        // collapse guard reads it.
        let every = RAPID_UPDATE.max(self.body.len() as u64 / 2);
        if self.history && self.counters.collisions.is_multiple_of(every) {
            self.update_rapid_dt();
        }
        if self.ncell == 1 && self.strategy == Strategy::Cells {
            // A one-cell box with cells keeps its coordinates bounded
            // (see `cell_exit`); lists wrap at rebuilds, with the list
            // centre, as `shell_exit` needs the two in the same image.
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
            .map(|p| self.id[p].to_string())
            .collect();
        let free = self.rapid_dt / RAPID_FRACTION;
        EngineError::InelasticCollapse {
            time: t,
            detail: format!(
                "particles {} and {} (and {} in all: {}) collided {RAPID_LIMIT} times in a row, each within {:.1e} of \
                 the previous (the free time is about {:.3e}); without the TC model the inelastic hard-sphere gas \
                 collapses at restitution {}. Switch the TC model on, e.g. `[ed] contact_time = {:.1e}` \
                 (about 1e-4 of the free time), or raise the restitution",
                self.id[i],
                self.id[j],
                involved.len(),
                involved.join(" "),
                self.rapid_dt,
                free,
                self.config.restitution,
                1e-4 * free,
            ),
        }
    }

    /// Runs until the `c`-th binary collision has happened (not beyond),
    /// at most `budget` events; true once it has.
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
    /// again continues exactly as one call would; so does stopping at any
    /// time: a stop moves no particle, and what is predicted after it
    /// starts from the event's own time (see the stale events in `step`).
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

    /// Summed in the caller's particle order, as [`Self::momentum`].
    fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.by_id(|i| self.body[i].v.norm_squared()).iter().sum::<f64>()
    }

    /// Summed in the caller's particle order, not the engine's own, which
    /// the re-sorts change: the same velocities give the same bits however
    /// the particles were last sorted, and those of `state().momentum()`.
    /// (A total momentum is round-off, so any other order changes it.)
    fn momentum(&self) -> Vector<D> {
        self.by_id(|i| self.body[i].v).iter().fold(Vector::<D>::zeros(), |s, v| s + v) * self.mass
    }

    fn collisions(&self) -> u64 {
        self.counters.collisions
    }

    fn particle_collisions(&self) -> Vec<u64> {
        self.by_id(|i| u64::from(self.stamp[i]))
    }

    fn state(&self) -> State<D> {
        let t = self.time;
        State {
            pbox: self.pbox,
            diameter: self.sigma_at(t),
            mass: self.mass,
            time: t,
            positions: self.by_id(|i| self.pbox.wrap(self.position_at(i, t))),
            velocities: self.by_id(|i| self.body[i].v),
            meta: Vec::new(),
        }
    }
}
