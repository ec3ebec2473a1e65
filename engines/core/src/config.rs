//! What each engine needs of a scene, and nothing else: the shared
//! initial-state generator (ED crate) takes an [`InitConfig`], the
//! soft-sphere engine an [`MdConfig`], never the whole scene with its
//! `[lammps]`, `[calibrate]` or `[limits]`. They are built from a scene
//! here, outside the engines.

use crate::{EngineError, PeriodicBox, Scene};

/// The parameters of the shared initial state (Sec. 2.1 of the paper).
#[derive(Clone, Debug, PartialEq)]
pub struct InitConfig {
    pub dim: usize,
    pub particles: usize,
    pub pbox: PeriodicBox,
    /// σ.
    pub diameter: f64,
    pub mass: f64,
    /// `T0`, the temperature of the start.
    pub temperature: f64,
    /// The random seed of the velocities.
    pub seed: u64,
    /// ν, for the compression's diagnostics and the state file.
    pub volume_fraction: f64,
    /// Elastic binary collisions of the thermalization run, in total.
    pub thermalize_collisions: u64,
    /// Whether the start is the close-packed lattice always (`[init]
    /// lattice = "crystal"`).
    pub crystal: bool,
    /// The volume fraction to compress from (`[init] lattice =
    /// "compressed"`): the lattice's diameters start at the ones of this ν.
    pub compress_from: Option<f64>,
}

/// What the soft-sphere engine needs beyond the particles. Build it from
/// its parts (every field is public) or with [`Scene::md_config`];
/// `hardsoft_md::MdEngine::new` checks the values.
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
    /// Keep contact statistics (durations, time between a particle's
    /// contact openings, in units of `contact_time`); they change no bit
    /// of the trajectory.
    pub contact_stats: bool,
}

impl Scene {
    /// The soft-sphere engine's configuration from the scene's `[md]` section (`contact_time | tau_c0`,
    /// `steps_per_contact | dt`, `clamp`, `max_overlap`) and its
    /// `restitution`. It reads exactly:
    /// - `contact_time`: [`Scene::md_contact_time`], the first value of
    ///   `md.contact_time`, else the first value of `md.tau_c0` times
    ///   [`Scene::enskog_time0`] (from `dim`, `volume_fraction`, `diameter`,
    ///   `temperature`, `mass`); neither given is a configuration error;
    /// - `dt`: [`Scene::md_dt`], `md.dt`, else `contact_time` divided by the
    ///   first value of `md.steps_per_contact` (50 when not given);
    /// - `restitution`, `md.clamp`, `md.max_overlap` as they are;
    /// - `contact_stats`: `observe.contacts`.
    pub fn md_config(&self) -> Result<MdConfig, EngineError> {
        let contact_time = self.md_contact_time().ok_or_else(|| {
            EngineError::Config("soft spheres need a contact duration: give [md] contact_time or tau_c0".into())
        })?;
        let dt = self.md_dt().expect("a contact time gives a step");
        Ok(MdConfig {
            contact_time,
            restitution: self.restitution,
            dt,
            clamp: self.md.clamp,
            max_overlap: self.md.max_overlap,
            contact_stats: self.observe.contacts,
        })
    }

    /// The initial-state parameters of this scene.
    pub fn init_config(&self) -> InitConfig {
        InitConfig {
            dim: self.dim,
            particles: self.particles,
            pbox: self.pbox(),
            diameter: self.diameter,
            mass: self.mass,
            temperature: self.temperature,
            seed: self.seed,
            volume_fraction: self.volume_fraction,
            thermalize_collisions: self.collisions_total(self.init.thermalize_collisions),
            crystal: self.init.lattice == crate::scene::StartLattice::Crystal,
            compress_from: (self.init.lattice == crate::scene::StartLattice::Compressed)
                .then(|| crate::scene::COMPRESSED_FROM.min(self.volume_fraction)),
        }
    }
}
