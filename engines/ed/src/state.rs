//! The engine's state and its public parameter types; the engine's
//! methods are spread over the other modules by role.

use crate::grid::Divisor;
use crate::queue::Calendar;
use crate::types::{Body, Events, List};
use hardsoft_core::{PeriodicBox, SimdPath, Vector};

/// How the engine finds the possible partners of a particle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// Cells of width ≥ σ with cell-crossing events; scans `3^D` cells.
    Cells,
    /// Per-particle neighbour lists with a shell, rebuilt from cells of
    /// width ≥ σ(1 + shell) when the particle leaves its shell; scans only
    /// the list. Cheaper in dense gases, where particles rarely leave it.
    NeighbourLists,
}

/// Parameters of the collision rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdConfig {
    /// Normal restitution `r` of Eq. (1).
    pub restitution: f64,
    /// `t_c` of the TC model: a collision is elastic if either partner
    /// collided less than `t_c` before (Sec. 2.4). Zero switches TC off.
    pub contact_time: f64,
    /// Keep the statistics of the time between a particle's successive
    /// collisions, in units of this time (`t_c` of the run; the runner
    /// gives another scale when TC is off). They change no bit of the
    /// trajectory. `None`: not kept.
    pub contact_stats: Option<f64>,
}

/// Event counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EdCounters {
    /// Binary collisions.
    pub collisions: u64,
    /// Collisions made elastic by the TC rule.
    pub tc_elastic: u64,
    /// Cell crossings (cells) or neighbour-list rebuilds (lists).
    pub crossings: u64,
    /// Events found outdated when they came due.
    pub stale: u64,
}

/// The event-driven engine in `D` dimensions: hard spheres with the TC
/// model in a periodic box (see the `engine` module).
pub struct EdEngine<const D: usize> {
    pub(crate) pbox: PeriodicBox,
    pub(crate) length: f64,
    pub(crate) mass: f64,
    pub(crate) config: EdConfig,
    /// Contact diameter `σ(t) = sigma_ref + growth (t − t_ref)`; growth is
    /// non-zero only while the initial-state generator compresses.
    pub(crate) sigma_ref: f64,
    pub(crate) growth: f64,
    pub(crate) t_ref: f64,

    // Per particle, struct of arrays, in the engine's own order (particles
    // are re-sorted in space now and then); `id` maps back to the caller's.
    pub(crate) body: Vec<Body<D>>,
    /// Collisions of this particle (wrapping at 2^32): the validity stamp
    /// of predictions, and the per-particle collision count.
    pub(crate) stamp: Vec<u32>,
    /// The best predicted collision and the second best of the same scan
    /// (one cache line holds both, read and written together): when the
    /// best goes stale and the runner-up's partner has not collided since,
    /// it is the next event without a new scan (every pair with a partner
    /// that did collide was seen by that partner's own scan).
    pub(crate) events: Vec<Events>,
    // The next cell crossing (or shell exit) is not kept: the calendar holds
    // the earlier of it and the pending collision, and `crossing` gives it
    // again to the last bit from the unchanged body.
    /// Whether the run needs each particle's collision history: the TC
    /// model, collapse detection and jamming only exist with `r < 1`,
    /// `t_c > 0` or growing diameters. Without, the two arrays are empty
    /// (`last_collision` is kept for the contact statistics all the same).
    pub(crate) history: bool,
    /// Time of the last collision and the count of rapid recollisions in a
    /// row (TC model, collapse detection).
    pub(crate) last_collision: Vec<f64>,
    pub(crate) rapid: Vec<u16>,
    pub(crate) id: Vec<u32>,
    pub(crate) next_resort: u64,

    pub(crate) strategy: Strategy,
    /// The kernels the scans use (`scan.rs`).
    pub(crate) simd: SimdPath,
    pub(crate) sigma_max: f64,
    /// Neighbour-list shell in diameters (see `lists::LIST_MEMBERS`).
    pub(crate) shell: f64,
    /// Neighbour lists (empty with cells).
    pub(crate) lists: Vec<List<D>>,

    // Cells: singly linked lists through `Body::next`.
    pub(crate) ncell: usize,
    /// `ncell` as a multiply-and-shift divisor for `cell_coords`.
    pub(crate) cell_divisor: Divisor,
    pub(crate) cell_width: f64,
    pub(crate) head: Vec<u32>,
    /// Image shifts checked per pair in a one-cell box (all `3^D`; empty
    /// otherwise, where each neighbour cell lies at one image).
    pub(crate) images: Vec<Vector<D>>,

    pub(crate) queue: Calendar,
    pub(crate) time: f64,
    pub(crate) counters: EdCounters,
    /// Collisional virial `Σ r_ij · Δp_j` over all collisions (pressure).
    pub(crate) virial: f64,
    pub(crate) rapid_dt: f64,
    /// Times between a particle's successive collisions over
    /// `config.contact_stats` (`[observe] contacts`); boxed, so that a run
    /// without keeps one pointer.
    pub(crate) intervals: Option<Box<hardsoft_core::TimeHistogram>>,
}

impl<const D: usize> EdEngine<D> {
    #[inline(always)]
    pub(crate) fn sigma_at(&self, t: f64) -> f64 {
        self.sigma_ref + self.growth * (t - self.t_ref)
    }

    /// Moves particle `i` along its straight path to time `t`.
    #[inline(always)]
    pub(crate) fn advance_particle(&mut self, i: usize, t: f64) {
        let b = &mut self.body[i];
        b.x += b.v * (t - b.t);
        b.t = t;
    }

    #[inline(always)]
    pub(crate) fn position_at(&self, i: usize, t: f64) -> Vector<D> {
        let b = &self.body[i];
        b.x + b.v * (t - b.t)
    }
}
