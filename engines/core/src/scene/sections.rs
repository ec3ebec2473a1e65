//! The section types of a scene file (`[init]`, `[stop]`, `[ed]`, `[md]`,
//! `[lammps]`, `[liggghts]`, `[observe]`, `[output]`, `[limits]`,
//! `[calibrate]`), the engine names and the sweepable number [`Param`],
//! with their defaults.

use serde::{Deserialize, Serialize};

/// An engine a scene can ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EngineKind {
    Ed,
    Md,
    Lammps,
    Liggghts,
}

impl EngineKind {
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Ed => "ed",
            EngineKind::Md => "md",
            EngineKind::Lammps => "lammps",
            EngineKind::Liggghts => "liggghts",
        }
    }
}

/// A number, or a list of numbers for a sweep (one case per value).
#[derive(Clone, Debug, PartialEq)]
pub enum Param {
    One(f64),
    Many(Vec<f64>),
}

impl Param {
    /// The value of a single case (the first value of a list).
    pub fn first(&self) -> f64 {
        match self {
            Param::One(x) => *x,
            Param::Many(v) => v.first().copied().unwrap_or(f64::NAN),
        }
    }

    pub fn values(&self) -> Vec<f64> {
        match self {
            Param::One(x) => vec![*x],
            Param::Many(v) => v.clone(),
        }
    }

    pub fn is_sweep(&self) -> bool {
        matches!(self, Param::Many(_))
    }
}

impl Serialize for Param {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Param::One(x) => s.serialize_f64(*x),
            Param::Many(v) => v.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Param {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Param;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or a list of numbers (a sweep)")
            }
            fn visit_f64<E>(self, x: f64) -> Result<Param, E> {
                Ok(Param::One(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<Param, E> {
                Ok(Param::One(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<Param, E> {
                Ok(Param::One(x as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Param, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Param::Many(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// What a run may cost (`[limits]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Wall-clock budget in minutes; a run estimated at more than three
    /// times it is refused before it starts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_minutes: Option<f64>,
}

impl Limits {
    pub fn is_empty(&self) -> bool {
        self.wall_minutes.is_none()
    }
}

/// How `hardsoft calibrate` finds the factor `α` for which ED with `α t_c`
/// matches MD with `t_c` (one fit per `[md]` contact time of the sweep).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibrate {
    /// The grid of factors `α` run in ED, increasing; the fit interpolates
    /// between them, so the optimum must lie inside.
    #[serde(default = "default_alpha")]
    pub alpha: Vec<f64>,
    /// The τ window `[lo, hi]` of the least-squares objective on
    /// `ln(E/E_τ)`; default: from the first sample after the start to the stop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_window: Option<[f64; 2]>,
    /// Further volume fractions to calibrate at (the scene's own comes first).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub volume_fraction: Vec<f64>,
    /// Further restitutions to calibrate at (the scene's own comes first).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub restitution: Vec<f64>,
    /// The MD energy ED's `E` is fitted to: `E` (kinetic, the default) or
    /// `E_total` (kinetic plus the springs' elastic energy); a list fits
    /// each, from the same runs.
    #[serde(default, skip_serializing_if = "OneOrList::is_default")]
    pub energy: OneOrList<CalibrateEnergy>,
    /// The MD starts to calibrate, each its own MD runs against the same
    /// ED runs; default: the scene's own `[md] start`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<OneOrList<MdStart>>,
    /// Also run, per point and contact time, ED and MD at the same `t_c`
    /// from replica 0's state with `[observe] contacts`: why the two
    /// models cool differently, side by side in the report.
    #[serde(default, skip_serializing_if = "is_false")]
    pub contacts: bool,
}

/// A key that takes one value or a list of them (written back as it was
/// given in kind: one value as a value).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OneOrList<T>(pub Vec<T>);

impl<T: Default + PartialEq> OneOrList<T> {
    fn is_default(&self) -> bool {
        self.0.len() == 1 && self.0[0] == T::default()
    }
}

impl<T: Default> Default for OneOrList<T> {
    fn default() -> Self {
        Self(vec![T::default()])
    }
}

impl<T: Serialize> Serialize for OneOrList<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0.as_slice() {
            [one] => one.serialize(s),
            many => many.serialize(s),
        }
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for OneOrList<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // By hand rather than an untagged enum, so that a wrong word keeps
        // serde's "unknown variant …, expected …" message.
        struct Visit<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> serde::de::Visitor<'de> for Visit<T> {
            type Value = OneOrList<T>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a word or a list of words")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                T::deserialize(serde::de::value::StrDeserializer::new(v)).map(|t| OneOrList(vec![t]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut v = Vec::new();
                while let Some(t) = seq.next_element()? {
                    v.push(t);
                }
                Ok(OneOrList(v))
            }
        }
        d.deserialize_any(Visit(std::marker::PhantomData))
    }
}

/// `[calibrate] energy`: which MD column `calibrate` fits on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CalibrateEnergy {
    /// `E = K/K(0)`.
    #[default]
    Kinetic,
    /// `E_total = (K + U)/K(0)`.
    Total,
}

impl CalibrateEnergy {
    /// The word of the scene key and of `calibration.csv`.
    pub fn name(self) -> &'static str {
        match self {
            CalibrateEnergy::Kinetic => "kinetic",
            CalibrateEnergy::Total => "total",
        }
    }

    /// The `md.csv` column fitted on.
    pub fn md_column(self) -> &'static str {
        match self {
            CalibrateEnergy::Kinetic => "E",
            CalibrateEnergy::Total => "E_total",
        }
    }
}

fn default_alpha() -> Vec<f64> {
    // Measured: α ≈ 0.2–0.3 at τ_c(0) = 0.3–1 (3D, ν = 0.25, r = 0.99), far
    // below the 0.7 of the paper's TC contact time "about 30 % smaller"
    // than the soft one, so the grid reaches down to 0.05.
    vec![0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.7, 1.0]
}
impl Default for Calibrate {
    fn default() -> Self {
        Self {
            alpha: default_alpha(),
            tau_window: None,
            volume_fraction: Vec::new(),
            restitution: Vec::new(),
            energy: OneOrList::default(),
            start: None,
            contacts: false,
        }
    }
}

fn one_rank() -> usize {
    1
}

/// The LAMMPS reference engine (same `[md]` contact law and step).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LammpsSection {
    /// `gran/hooke` (default) or `granular` (hooke, damping mass_velocity).
    #[serde(default = "default_pair_style")]
    pub pair_style: String,
    /// Path of the `lmp` binary (default: `lmp` on PATH).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub binary: Option<std::path::PathBuf>,
    /// MPI ranks (`mpirun -np P`); 1 runs the binary directly.
    #[serde(default = "one_rank")]
    pub mpi_ranks: usize,
}
fn default_pair_style() -> String {
    "gran/hooke".into()
}
impl Default for LammpsSection {
    fn default() -> Self {
        Self { pair_style: default_pair_style(), binary: None, mpi_ranks: 1 }
    }
}

/// The LIGGGHTS reference engine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiggghtsSection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub binary: Option<std::path::PathBuf>,
    #[serde(default = "one_rank")]
    pub mpi_ranks: usize,
}
impl Default for LiggghtsSection {
    fn default() -> Self {
        Self { binary: None, mpi_ranks: 1 }
    }
}

/// Observables beyond the basic series, computed only when asked for.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Observe {
    /// Reduced pressure `P = p/(nT) − 1` from the collisional virial (ED),
    /// column `pressure`.
    #[serde(default)]
    pub pressure: bool,
    /// Cluster analysis of Sec. 3.3 on the sampling grid (`clusters.csv`).
    #[serde(default)]
    pub clusters: bool,
    /// `s` of the paper's cluster definition (Sec. 3.3): particles whose
    /// surfaces are closer than `s σ` share a cluster (default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cluster_gap: Option<f64>,
    /// Contact statistics (`contacts-<engine>.csv`): ED's time between a
    /// particle's collisions, MD's contact durations, contacts per particle
    /// and time between a particle's contact openings, in units of `t_c`.
    /// Left out of a written scene when off, so older scenes keep their bytes.
    #[serde(default, skip_serializing_if = "is_false")]
    pub contacts: bool,
}

/// Default of `observe.cluster_gap`, `s = 0.1`: surfaces closer than a
/// tenth of a diameter share a cluster.
pub const DEFAULT_CLUSTER_GAP: f64 = 0.1;

impl Observe {
    /// `s` of the cluster definition.
    pub fn cluster_gap(&self) -> f64 {
        self.cluster_gap.unwrap_or(DEFAULT_CLUSTER_GAP)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Init {
    /// Elastic collisions per particle before the run (Sec. 2.1).
    #[serde(default = "default_thermalize")]
    pub thermalize_collisions: f64,
    /// An imported state whose particles overlap is relaxed by an elastic
    /// ED growth run (the diameters grow from the closest pair distance to
    /// σ) instead of being refused when an ED engine is to run.
    #[serde(default, skip_serializing_if = "is_false")]
    pub relax_overlaps: bool,
    /// The lattice of the start: the sparsest that fits (`"auto"`), or the
    /// close-packed one of the dimension (`"crystal"`: hexagonal in 2D,
    /// fcc in 3D) even where a square or simple cubic lattice fits, for a
    /// crystal at densities where that is the stable phase.
    #[serde(default, skip_serializing_if = "StartLattice::is_auto")]
    pub lattice: StartLattice,
}
fn default_thermalize() -> f64 {
    100.0
}

/// `[init] lattice`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartLattice {
    /// Square (2D) or simple cubic (3D) where it fits, else hexagonal or
    /// fcc, else the best of those compressed (Lubachevsky–Stillinger).
    #[default]
    Auto,
    /// Hexagonal (2D) or fcc (3D) always. With N = nx·ny sites in rows that
    /// match the square box (`ny/nx ≈ 2/√3`, e.g. 97 × 112) or N = 4 m³ in
    /// 3D the crystal is unstrained.
    Crystal,
    /// A fluid at any density below jamming: the auto lattice with the
    /// diameters shrunk to `ν = COMPRESSED_FROM` (or the target, when
    /// lower), grown back to σ by Lubachevsky–Stillinger compression.
    Compressed,
}

/// Volume fraction a `lattice = "compressed"` start grows from: a fluid
/// well below freezing in 2D (ν ≈ 0.70) and 3D (0.494).
pub const COMPRESSED_FROM: f64 = 0.3;

impl StartLattice {
    pub fn is_auto(&self) -> bool {
        *self == StartLattice::Auto
    }
}
fn is_false(b: &bool) -> bool {
    !*b
}
impl Default for Init {
    fn default() -> Self {
        Self { thermalize_collisions: default_thermalize(), relax_overlaps: false, lattice: StartLattice::Auto }
    }
}

/// Exactly one stop condition.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stop {
    /// Scaled time of Eq. (4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// Collisions per particle, `2C/N`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collisions: Option<f64>,
    /// Simulated time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<f64>,
}

/// The resolved stop condition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StopAt {
    /// Simulated time (from `time` or `tau`).
    Time(f64),
    /// Total binary collisions.
    Collisions(u64),
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdSection {
    /// `t_c` of the TC model (Sec. 2.4); a list sweeps it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_time: Option<Param>,
    /// `t_c / t_E(0)`; a list sweeps it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_c0: Option<Param>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MdSection {
    /// Duration `t_c` of one binary contact; a list sweeps it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_time: Option<Param>,
    /// `t_c / t_E(0)`; a list sweeps it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_c0: Option<Param>,
    /// Steps per contact duration (default 50 when `dt` is not given); a
    /// list sweeps it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps_per_contact: Option<Param>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Clamp the contact force to `F ≥ 0` (no attraction at the end of a contact).
    #[serde(default)]
    pub clamp: bool,
    /// Largest overlap, in σ, before a run is stopped as unphysical.
    #[serde(default = "default_max_overlap")]
    pub max_overlap: f64,
    /// Where the soft spheres (and LAMMPS, LIGGGHTS) start: the shared
    /// hard-sphere state, or that state thermalized as soft spheres.
    #[serde(default, skip_serializing_if = "MdStart::is_shared")]
    pub start: MdStart,
}
fn default_max_overlap() -> f64 {
    0.5
}
impl Default for MdSection {
    fn default() -> Self {
        Self {
            contact_time: None,
            tau_c0: None,
            steps_per_contact: None,
            dt: None,
            clamp: false,
            max_overlap: 0.5,
            start: MdStart::Shared,
        }
    }
}

/// `[md] start`: the soft spheres' initial state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MdStart {
    /// The shared initial state of every engine (no overlaps at t = 0).
    #[default]
    Shared,
    /// The shared state run elastically as soft spheres (r = 1, the same
    /// spring constant k) for `[init] thermalize_collisions` contacts per
    /// particle and rescaled to the scene's temperature: contacts are open
    /// at t = 0, as in a gas prepared by a DEM user.
    SoftThermalized,
}

impl MdStart {
    pub fn is_shared(&self) -> bool {
        *self == MdStart::Shared
    }

    /// The word of the scene key and of `calibration.csv`.
    pub fn name(self) -> &'static str {
        match self {
            MdStart::Shared => "shared",
            MdStart::SoftThermalized => "soft-thermalized",
        }
    }

    /// The folder of a calibration point's MD runs with this start.
    pub fn md_dir_name(self) -> &'static str {
        match self {
            MdStart::Shared => "md",
            MdStart::SoftThermalized => "md-soft-thermalized",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spacing {
    Log,
    Linear,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Rows in the time series, start and stop included.
    #[serde(default = "default_samples")]
    pub samples: usize,
    /// `log`: log-spaced in `1 + τ` (in `1 + t/t_E(0)` when r = 1, in
    /// `1 + collisions per particle` for a collision stop); `linear`.
    #[serde(default = "default_spacing")]
    pub spacing: Spacing,
    /// Scaled times τ of snapshots (`snapshots/tau_<τ>.xyz`, and a PNG in
    /// 2D); each is a sampling time, so clusters are sampled there too.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub snapshots: Vec<f64>,
    /// A zoomed PNG of each snapshot: `[x0, y0, side]`, fractions of the
    /// box side (the square `[x0, x0 + side] × [y0, y0 + side]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub snapshot_zoom: Option<Vec<f64>>,
    /// Which snapshots also get their extended-XYZ frame: `all` (default)
    /// or `last` (only the last snapshot time; a 3D frame of 10^6
    /// particles is ~170 MB, while its slab PNG is small).
    #[serde(default, skip_serializing_if = "SnapshotXyz::is_default")]
    pub snapshot_xyz: SnapshotXyz,
    /// 3D: thickness, in diameters, of the slab the PNG of a snapshot
    /// shows (centred on the box's mid-plane z = L/2; default
    /// [`DEFAULT_SNAPSHOT_SLAB`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub snapshot_slab: Option<f64>,
    /// Wall-clock minutes between checkpoints of a run in progress (also
    /// written on SIGINT/SIGTERM; `hardsoft run --resume DIR` continues).
    #[serde(default = "default_checkpoint_minutes", skip_serializing_if = "is_default_checkpoint_minutes")]
    pub checkpoint_minutes: f64,
    /// A multi-frame trajectory per engine and replica
    /// (`trajectory-<engine>.xyz` or `.lammpstrj`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<Trajectory>,
}

/// Which snapshot times write an extended-XYZ frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SnapshotXyz {
    #[default]
    All,
    Last,
}

impl SnapshotXyz {
    fn is_default(&self) -> bool {
        *self == SnapshotXyz::All
    }
}

/// Slab thickness of a 3D snapshot's PNG, in diameters: a few layers, so
/// that a cluster reads as a dense patch and the gas between as sparse.
pub const DEFAULT_SNAPSHOT_SLAB: f64 = 3.0;

impl Output {
    /// The slab thickness of a 3D snapshot's PNG, in diameters.
    pub fn slab(&self) -> f64 {
        self.snapshot_slab.unwrap_or(DEFAULT_SNAPSHOT_SLAB)
    }
}

/// The file format of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryFormat {
    /// Extended XYZ (ASE, OVITO): `trajectory-<engine>.xyz`.
    Extxyz,
    /// LAMMPS `dump custom` text: `trajectory-<engine>.lammpstrj`.
    LammpsDump,
}

impl TrajectoryFormat {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            TrajectoryFormat::Extxyz => "xyz",
            TrajectoryFormat::LammpsDump => "lammpstrj",
        }
    }
}

/// `[output] trajectory = { every_tau = …, format = … }`: a frame every
/// `every_tau` of scaled time (or `every_t` of simulated time, for r = 1
/// where τ is undefined), from the start to the stop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every_tau: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every_t: Option<f64>,
    #[serde(default = "default_trajectory_format")]
    pub format: TrajectoryFormat,
}
fn default_trajectory_format() -> TrajectoryFormat {
    TrajectoryFormat::Extxyz
}
fn default_checkpoint_minutes() -> f64 {
    10.0
}
fn is_default_checkpoint_minutes(m: &f64) -> bool {
    *m == default_checkpoint_minutes()
}
fn default_samples() -> usize {
    200
}
fn default_spacing() -> Spacing {
    Spacing::Log
}
impl Default for Output {
    fn default() -> Self {
        Self {
            samples: default_samples(),
            spacing: default_spacing(),
            snapshots: Vec::new(),
            snapshot_zoom: None,
            snapshot_xyz: SnapshotXyz::All,
            snapshot_slab: None,
            checkpoint_minutes: default_checkpoint_minutes(),
            trajectory: None,
        }
    }
}
