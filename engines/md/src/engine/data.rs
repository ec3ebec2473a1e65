//! The engine's fields: configuration, the particles as a struct of
//! arrays, the neighbour list, the open contacts, counters and contact
//! statistics. The files next to this one add the methods by role.

use super::config::MdConfig;
use super::contact_log::ContactLog;
use super::kernels::{dot, Contact, PairForce, Tally};
use crate::law::ContactLaw;
use crate::neighbour::{Builder, Pair};
use hardsoft_core::{EngineError, PeriodicBox, SimdPath, Vector};

/// Soft frictionless spheres (3D) or disks (2D) with the linear
/// spring-dashpot of [`ContactLaw`], integrated by velocity Verlet.
#[derive(Clone)]
pub struct MdEngine<const D: usize> {
    pub(super) config: MdConfig,
    pub(super) law: ContactLaw,
    pub(super) pbox: PeriodicBox,
    pub(super) diameter: f64,
    pub(super) mass: f64,
    pub(super) time0: f64,
    pub(super) dt: f64,
    /// `dtf/m` of `fix nve` (`dtf = dt/2`).
    pub(super) dtfm: f64,
    pub(super) pair: PairForce,
    pub(super) skin: f64,
    pub(super) adaptive_skin: bool,
    pub(super) density: f64,
    pub(super) meta: Vec<String>,
    /// The instructions the step's loops are compiled for (see
    /// [`SimdPath::run`]).
    pub(super) simd: SimdPath,

    // Struct of arrays; `*_next` hold the step in progress.
    pub(super) x: Vec<Vector<D>>,
    pub(super) v: Vec<Vector<D>>,
    pub(super) f: Vec<Vector<D>>,
    pub(super) x_next: Vec<Vector<D>>,
    pub(super) f_next: Vec<Vector<D>>,
    /// Velocities before the kicks of the step in progress (a step that
    /// fails restores them).
    pub(super) undo: Vec<(u32, Vector<D>)>,
    /// Positions at the last list build.
    pub(super) x_build: Vec<Vector<D>>,

    pub(super) builder: Builder<D>,
    pub(super) pairs: Vec<Pair>,
    /// Open contacts of the last good step (sorted by pair), and of the
    /// step in progress.
    pub(super) contacts: Vec<Contact<D>>,
    pub(super) contacts_next: Vec<Contact<D>>,
    /// Per-block output of a parallel contact search.
    pub(super) block_contacts: Vec<(Vec<Contact<D>>, Tally)>,
    /// Contacts per particle, scratch (zero between steps).
    pub(super) touching: Vec<u32>,

    pub(super) particle_collisions: Vec<u64>,
    pub(super) collisions: u64,
    pub(super) steps: u64,
    pub(super) rebuilds: u64,

    // Contact statistics of the last good step.
    pub(super) overlap_sq: f64,
    pub(super) multi: u64,
    /// Largest overlap / σ since [`MdEngine::take_max_overlap`], and over the run.
    pub(super) window_overlap: f64,
    pub(super) run_overlap: f64,
    /// Contact durations and times between openings, when asked for
    /// (boxed: a run without keeps one pointer).
    pub(super) contact_log: Option<Box<ContactLog>>,

    pub(super) failed: Option<EngineError>,
}

impl<const D: usize> MdEngine<D> {
    /// The SIMD path of the step's loops: the widest the CPU has, or the
    /// one `HARDSOFT_SIMD` forces (see [`SimdPath::chosen`]).
    pub fn simd(&self) -> SimdPath {
        self.simd
    }

    /// `time0 + steps·dt`, not accumulated.
    pub(super) fn time_at(&self, steps: u64) -> f64 {
        self.time0 + steps as f64 * self.dt
    }

    /// `Σ m v²/2` in particle order ([`hardsoft_core::Engine::kinetic_energy`]).
    pub(super) fn kinetic(&self) -> f64 {
        0.5 * self.mass * self.v.iter().map(|v| dot(v, v)).sum::<f64>()
    }
}
