//! The scene: what to simulate, described in TOML. Unknown keys are refused;
//! every value is checked with a message that names the field, the value and
//! the allowed range.

use crate::{lattice, theory, PeriodicBox};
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

fn one() -> f64 {
    1.0
}
fn one_usize() -> usize {
    1
}
fn one_u64() -> u64 {
    1
}
fn ed_only() -> Vec<EngineKind> {
    vec![EngineKind::Ed]
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// One line shown by `hardsoft scenes`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    pub dim: usize,
    pub particles: usize,
    pub volume_fraction: f64,
    /// Normal restitution `r`, `0 ≤ r ≤ 1`.
    pub restitution: f64,
    #[serde(default = "one_u64")]
    pub seed: u64,
    /// Initial granular temperature `T0`.
    #[serde(default = "one")]
    pub temperature: f64,
    /// Particle diameter `σ`.
    #[serde(default = "one")]
    pub diameter: f64,
    /// Particle mass `m`.
    #[serde(default = "one")]
    pub mass: f64,
    #[serde(default = "ed_only")]
    pub engines: Vec<EngineKind>,
    /// Independent replicas (seeds derived from `seed`), run in parallel.
    #[serde(default = "one_usize")]
    pub replicas: usize,
    #[serde(default)]
    pub init: Init,
    pub stop: Stop,
    #[serde(default)]
    pub ed: EdSection,
    #[serde(default)]
    pub md: MdSection,
    #[serde(default)]
    pub lammps: LammpsSection,
    #[serde(default)]
    pub liggghts: LiggghtsSection,
    #[serde(default)]
    pub observe: Observe,
    #[serde(default)]
    pub output: Output,
    /// Resource budget: a run whose estimate is far beyond it is refused.
    #[serde(default, skip_serializing_if = "Limits::is_empty")]
    pub limits: Limits,
    /// `hardsoft calibrate`: the ED contact-time factor grid and fit window.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibrate: Option<Calibrate>,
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
}

fn default_alpha() -> Vec<f64> {
    // Measured: α ≈ 0.2–0.3 at τ_c(0) = 0.3–1 (3D, ν = 0.25, r = 0.99), far
    // below the seed's 0.7, so the grid reaches down to 0.05.
    vec![0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.7, 1.0]
}
impl Default for Calibrate {
    fn default() -> Self {
        Self { alpha: default_alpha(), tau_window: None, volume_fraction: Vec::new(), restitution: Vec::new() }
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
    /// The seed's `s`: particles whose surfaces are closer than `s σ` share
    /// a cluster (default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cluster_gap: Option<f64>,
}

/// Default of `observe.cluster_gap`, the seed's `s = 0.1`.
pub const DEFAULT_CLUSTER_GAP: f64 = 0.1;

/// Most snapshot times a scene may ask for.
pub const MAX_SNAPSHOTS: usize = 100;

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
}
fn default_thermalize() -> f64 {
    100.0
}
impl Default for Init {
    fn default() -> Self {
        Self { thermalize_collisions: default_thermalize() }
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
}
fn default_max_overlap() -> f64 {
    0.5
}
impl Default for MdSection {
    fn default() -> Self {
        Self { contact_time: None, tau_c0: None, steps_per_contact: None, dt: None, clamp: false, max_overlap: 0.5 }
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
    /// Wall-clock minutes between checkpoints of a run in progress (also
    /// written on SIGINT/SIGTERM; `hardsoft run --resume DIR` continues).
    #[serde(default = "default_checkpoint_minutes", skip_serializing_if = "is_default_checkpoint_minutes")]
    pub checkpoint_minutes: f64,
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
            checkpoint_minutes: default_checkpoint_minutes(),
        }
    }
}

/// A scene that cannot run: which field, its value, and what is allowed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("scene file: {0}")]
    Parse(String),
    #[error("`{field} = {value}` {reason}")]
    Invalid { field: String, value: String, reason: String },
}

fn invalid(field: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> SceneError {
    SceneError::Invalid { field: field.into(), value: value.to_string(), reason: reason.into() }
}

/// Densest volume fractions reached by compressing a lattice start that
/// does not fit (Lubachevsky–Stillinger growth); kept below random close
/// packing (≈ 0.84 in 2D, ≈ 0.64 in 3D) so the growth does not jam.
pub const COMPRESSION_CAP_2D: f64 = 0.82;
pub const COMPRESSION_CAP_3D: f64 = 0.62;

/// Largest ensemble a scene may ask for.
pub const MAX_REPLICAS: usize = 10_000;

/// One case of a sweep: its folder name, the swept values, the scene with
/// those values in place of the lists.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// `<key>=<value>` (joined by `,` when several keys are swept); empty
    /// when nothing is swept.
    pub label: String,
    pub values: Vec<(&'static str, f64)>,
    pub scene: Scene,
}

/// Largest particle count a scene may ask for (memory of one state file).
pub const MAX_PARTICLES: usize = 100_000_000;

impl Scene {
    /// Parses and checks a scene.
    pub fn from_toml(text: &str) -> Result<Self, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string().trim_end().to_string()))?;
        scene.validate()?;
        Ok(scene)
    }

    /// The resolved scene, defaults filled in, as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    pub fn validate(&self) -> Result<(), SceneError> {
        let finite = |field: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(invalid(field, v, "must be a finite number"))
            }
        };
        if self.dim != 2 && self.dim != 3 {
            return Err(invalid("dim", self.dim, "must be 2 or 3"));
        }
        if self.particles < 2 {
            return Err(invalid("particles", self.particles, "must be at least 2"));
        }
        if self.particles > MAX_PARTICLES {
            return Err(invalid(
                "particles",
                self.particles,
                format!("is above the supported maximum ({MAX_PARTICLES})"),
            ));
        }
        for (field, v) in [("temperature", self.temperature), ("diameter", self.diameter), ("mass", self.mass)] {
            finite(field, v)?;
            if v <= 0.0 {
                return Err(invalid(field, v, "must be positive"));
            }
        }
        finite("restitution", self.restitution)?;
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(invalid("restitution", self.restitution, "must lie in [0, 1]"));
        }
        finite("volume_fraction", self.volume_fraction)?;
        let nu_cap = if self.dim == 2 { 0.9069 } else { 0.7405 };
        if self.volume_fraction <= 0.0 {
            return Err(invalid("volume_fraction", self.volume_fraction, "must be positive"));
        }
        if self.volume_fraction >= nu_cap {
            return Err(invalid(
                "volume_fraction",
                self.volume_fraction,
                format!(
                    "is above the densest start this generator can make in {}D ({nu_cap:.2}, close packing)",
                    self.dim
                ),
            ));
        }
        let compression_cap = if self.dim == 2 { COMPRESSION_CAP_2D } else { COMPRESSION_CAP_3D };
        match lattice::choose(self.dim, self.particles, self.diameter, &self.pbox()) {
            Err(e) if self.volume_fraction > compression_cap.max(e.densest_volume_fraction) => {
                return Err(invalid(
                "volume_fraction",
                self.volume_fraction,
                format!(
                    "is above the densest start this generator can make in {}D for {} particles ({:.3}; no lattice fits, best {}, and compression goes to {compression_cap})",
                    self.dim,
                    self.particles,
                    compression_cap.max(e.densest_volume_fraction),
                    e.best.describe(self.particles)
                ),
            ));
            }
            _ => {}
        }
        if self.pbox().length <= self.diameter {
            return Err(invalid("volume_fraction", self.volume_fraction, "leaves a box no wider than one particle"));
        }
        if self.engines.is_empty() {
            return Err(invalid("engines", "[]", "must name at least one of \"ed\", \"md\", \"lammps\", \"liggghts\""));
        }
        for (i, e) in self.engines.iter().enumerate() {
            if self.engines[..i].contains(e) {
                return Err(invalid(
                    "engines",
                    format!("{:?}", self.engine_names()),
                    format!("names \"{}\" twice", e.name()),
                ));
            }
        }
        let t = self.init.thermalize_collisions;
        finite("init.thermalize_collisions", t)?;
        if t < 0.0 {
            return Err(invalid("init.thermalize_collisions", t, "must be zero or positive"));
        }
        if self.replicas == 0 || self.replicas > MAX_REPLICAS {
            return Err(invalid("replicas", self.replicas, format!("must lie in [1, {MAX_REPLICAS}]")));
        }
        self.validate_sweep()?;
        self.validate_stop()?;
        self.validate_ed()?;
        self.validate_md()?;
        self.validate_references()?;
        self.validate_calibrate()?;
        if let Some(w) = self.limits.wall_minutes {
            if !(w.is_finite() && w > 0.0) {
                return Err(invalid("limits.wall_minutes", w, "must be a positive number of minutes"));
            }
        }
        self.validate_clusters_and_snapshots()?;
        if self.output.samples < 2 || self.output.samples > 1_000_000 {
            return Err(invalid(
                "output.samples",
                self.output.samples,
                "must lie in [2, 1000000] (start and stop are always sampled)",
            ));
        }
        let m = self.output.checkpoint_minutes;
        if !(m.is_finite() && m > 0.0) {
            return Err(invalid("output.checkpoint_minutes", m, "must be a positive number of minutes"));
        }
        Ok(())
    }

    /// The swept keys (full name, values).
    pub fn swept(&self) -> Vec<(&'static str, Vec<f64>)> {
        let keys: [(&'static str, &Option<Param>); 5] = [
            ("ed.contact_time", &self.ed.contact_time),
            ("ed.tau_c0", &self.ed.tau_c0),
            ("md.contact_time", &self.md.contact_time),
            ("md.tau_c0", &self.md.tau_c0),
            ("md.steps_per_contact", &self.md.steps_per_contact),
        ];
        keys.iter().filter_map(|(k, p)| p.as_ref().filter(|p| p.is_sweep()).map(|p| (*k, p.values()))).collect()
    }

    pub fn is_sweep(&self) -> bool {
        !self.swept().is_empty()
    }

    fn validate_sweep(&self) -> Result<(), SceneError> {
        let swept = self.swept();
        for (k, v) in &swept {
            if v.is_empty() {
                return Err(invalid(k, "[]", "a sweep needs at least one value"));
            }
            if v.len() > 1000 {
                return Err(invalid(k, format!("[{} values]", v.len()), "a sweep may have at most 1000 values"));
            }
        }
        if let Some((k0, v0)) = swept.first() {
            for (k, v) in &swept[1..] {
                if v.len() != v0.len() {
                    return Err(invalid(
                        k,
                        format!("{v:?}"),
                        format!(
                            "is swept together with `{k0}` ({} values) and must have as many values, not {}",
                            v0.len(),
                            v.len()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The cases of a sweep (swept keys go together, value by value); one
    /// case with an empty label when nothing is swept.
    pub fn cases(&self) -> Vec<Case> {
        let swept = self.swept();
        let n = swept.first().map(|(_, v)| v.len()).unwrap_or(1);
        (0..n)
            .map(|i| {
                let values: Vec<(&'static str, f64)> = swept.iter().map(|(k, v)| (*k, v[i])).collect();
                let mut scene = self.clone();
                for (k, x) in &values {
                    let slot = match *k {
                        "ed.contact_time" => &mut scene.ed.contact_time,
                        "ed.tau_c0" => &mut scene.ed.tau_c0,
                        "md.contact_time" => &mut scene.md.contact_time,
                        "md.tau_c0" => &mut scene.md.tau_c0,
                        _ => &mut scene.md.steps_per_contact,
                    };
                    *slot = Some(Param::One(*x));
                }
                Case { label: case_label(&values), values, scene }
            })
            .collect()
    }

    /// Seed of replica `k`: the scene's seed for replica 0, then
    /// independent streams derived from it (SplitMix64).
    pub fn replica_seed(&self, k: usize) -> u64 {
        if k == 0 {
            return self.seed;
        }
        let mut z = self.seed.wrapping_add((k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn validate_stop(&self) -> Result<(), SceneError> {
        let s = &self.stop;
        let given: Vec<&str> = [("tau", s.tau), ("collisions", s.collisions), ("time", s.time)]
            .iter()
            .filter_map(|(k, v)| v.map(|_| *k))
            .collect();
        if given.len() != 1 {
            return Err(invalid(
                "stop",
                format!("{{{}}}", given.join(", ")),
                "must give exactly one of `tau`, `collisions`, `time`",
            ));
        }
        for (field, v) in [("stop.tau", s.tau), ("stop.collisions", s.collisions), ("stop.time", s.time)] {
            if let Some(v) = v {
                if !v.is_finite() || v <= 0.0 {
                    return Err(invalid(field, v, "must be a positive finite number"));
                }
            }
        }
        if let Some(tau) = s.tau {
            if self.restitution == 1.0 {
                return Err(invalid(
                    "stop.tau",
                    tau,
                    "is not defined for restitution = 1 (λ = 1 − r² = 0): stop by `time` or `collisions`",
                ));
            }
        }
        Ok(())
    }

    fn validate_ed(&self) -> Result<(), SceneError> {
        let e = &self.ed;
        if e.contact_time.is_some() && e.tau_c0.is_some() {
            return Err(invalid("ed", "{contact_time, tau_c0}", "give `contact_time` or `tau_c0`, not both"));
        }
        for (field, p) in [("ed.contact_time", &e.contact_time), ("ed.tau_c0", &e.tau_c0)] {
            for v in p.iter().flat_map(|p| p.values()) {
                if !v.is_finite() || v < 0.0 {
                    return Err(invalid(field, v, "must be zero or a positive finite number"));
                }
            }
        }
        Ok(())
    }

    fn validate_md(&self) -> Result<(), SceneError> {
        let m = &self.md;
        let needs_md = self.engines.iter().any(|e| *e != EngineKind::Ed);
        if m.contact_time.is_some() && m.tau_c0.is_some() {
            return Err(invalid("md", "{contact_time, tau_c0}", "give `contact_time` or `tau_c0`, not both"));
        }
        if m.steps_per_contact.is_some() && m.dt.is_some() {
            return Err(invalid("md", "{steps_per_contact, dt}", "give `steps_per_contact` or `dt`, not both"));
        }
        for (field, p) in [
            ("md.contact_time", m.contact_time.clone()),
            ("md.tau_c0", m.tau_c0.clone()),
            ("md.steps_per_contact", m.steps_per_contact.clone()),
            ("md.dt", m.dt.map(Param::One)),
        ] {
            for v in p.iter().flat_map(|p| p.values()) {
                if !v.is_finite() || v <= 0.0 {
                    return Err(invalid(field, v, "must be a positive finite number"));
                }
            }
        }
        if !m.max_overlap.is_finite() || m.max_overlap <= 0.0 || m.max_overlap >= 1.0 {
            return Err(invalid("md.max_overlap", m.max_overlap, "must lie in (0, 1) (a fraction of σ)"));
        }
        if needs_md {
            if m.contact_time.is_none() && m.tau_c0.is_none() {
                return Err(invalid(
                    "md",
                    "{}",
                    "soft spheres need a contact duration: give `contact_time` or `tau_c0`",
                ));
            }
            let l = self.pbox().length;
            if l <= 2.0 * self.diameter {
                return Err(invalid(
                    "particles",
                    self.particles,
                    format!(
                        "gives a box of side {l:.4} σ at volume_fraction = {}: soft spheres need a box wider than two diameters (one pair could touch through two images)",
                        self.volume_fraction
                    ),
                ));
            }
            if self.restitution == 0.0 {
                return Err(invalid(
                    "restitution",
                    0.0,
                    "cannot be used with soft spheres: r = 0 is overdamped, no finite contact time exists (k and γ grow with ln² r); use r > 0",
                ));
            }
        }
        Ok(())
    }

    fn validate_calibrate(&self) -> Result<(), SceneError> {
        let Some(c) = &self.calibrate else { return Ok(()) };
        let list = |v: &[f64]| format!("{v:?}");
        if c.alpha.len() < 4 || c.alpha.len() > 64 {
            return Err(invalid(
                "calibrate.alpha",
                list(&c.alpha),
                "must give 4 to 64 factors (the fit interpolates between them)",
            ));
        }
        if c.alpha.iter().any(|a| !(a.is_finite() && *a > 0.0)) || c.alpha.windows(2).any(|w| w[1] <= w[0]) {
            return Err(invalid("calibrate.alpha", list(&c.alpha), "must be positive, finite and increasing"));
        }
        if let Some([lo, hi]) = c.tau_window {
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
                return Err(invalid("calibrate.tau_window", list(&[lo, hi]), "must be [lo, hi] with 0 <= lo < hi"));
            }
        }
        if self.replicas < 4 {
            return Err(invalid(
                "replicas",
                self.replicas,
                "must be at least 4 for calibrate (the interval of α comes from the spread over replicas)",
            ));
        }
        if !self.has_engine(EngineKind::Md) || self.md_contact_time().is_none() {
            return Err(invalid(
                "engines",
                format!("{:?}", self.engine_names()),
                "must include \"md\" with an [md] contact time for calibrate",
            ));
        }
        for (field, values) in
            [("calibrate.volume_fraction", &c.volume_fraction), ("calibrate.restitution", &c.restitution)]
        {
            for &v in values {
                let mut s = self.clone();
                s.calibrate = None;
                if field.ends_with("volume_fraction") {
                    s.volume_fraction = v;
                } else {
                    s.restitution = v;
                }
                if let Err(e) = s.validate() {
                    return Err(invalid(field, v, format!("makes an invalid scene: {e}")));
                }
            }
        }
        Ok(())
    }

    fn validate_references(&self) -> Result<(), SceneError> {
        if !["gran/hooke", "granular"].contains(&self.lammps.pair_style.as_str()) {
            return Err(invalid(
                "lammps.pair_style",
                format!("{:?}", self.lammps.pair_style),
                "must be \"gran/hooke\" or \"granular\"",
            ));
        }
        for (field, ranks) in
            [("lammps.mpi_ranks", self.lammps.mpi_ranks), ("liggghts.mpi_ranks", self.liggghts.mpi_ranks)]
        {
            if ranks == 0 || ranks > 4096 {
                return Err(invalid(field, ranks, "must lie in [1, 4096]"));
            }
        }
        let references = self.engines.iter().any(|e| matches!(e, EngineKind::Lammps | EngineKind::Liggghts));
        if references {
            if let Some(c) = self.stop.collisions {
                return Err(invalid(
                    "stop.collisions",
                    c,
                    "cannot be used with the \"lammps\" or \"liggghts\" engines (they do not count collisions): stop by `tau` or `time`",
                ));
            }
        }
        Ok(())
    }

    fn validate_clusters_and_snapshots(&self) -> Result<(), SceneError> {
        let o = &self.observe;
        let own_engine = self.has_engine(EngineKind::Ed) || self.has_engine(EngineKind::Md);
        if let Some(s) = o.cluster_gap {
            if !s.is_finite() || s <= 0.0 || s > 1.0 {
                return Err(invalid(
                    "observe.cluster_gap",
                    s,
                    "must lie in (0, 1] (the gap between surfaces below which two particles share a cluster, in units of σ; the seed uses 0.1)",
                ));
            }
            if !o.clusters {
                return Err(invalid("observe.cluster_gap", s, "has no effect without `observe.clusters = true`"));
            }
        }
        if o.clusters && !own_engine {
            return Err(invalid(
                "observe.clusters",
                true,
                "needs the \"ed\" or \"md\" engine (the reference codes' particle states are not read back)",
            ));
        }
        let snaps = &self.output.snapshots;
        if let Some(z) = &self.output.snapshot_zoom {
            let ok = z.len() == 3
                && z.iter().all(|x| x.is_finite())
                && (0.0..1.0).contains(&z[0])
                && (0.0..1.0).contains(&z[1])
                && z[2] > 0.0
                && z[2] <= 1.0;
            if !ok {
                return Err(invalid(
                    "output.snapshot_zoom",
                    format!("{z:?}"),
                    "must be [x0, y0, side]: fractions of the box side with 0 ≤ x0, y0 < 1 and 0 < side ≤ 1",
                ));
            }
            if snaps.is_empty() {
                return Err(invalid(
                    "output.snapshot_zoom",
                    format!("{z:?}"),
                    "has no effect without `output.snapshots`",
                ));
            }
        }
        if snaps.is_empty() {
            return Ok(());
        }
        let list = format!("{snaps:?}");
        if snaps.len() > MAX_SNAPSHOTS {
            return Err(invalid(
                "output.snapshots",
                format!("[{} values]", snaps.len()),
                format!("may hold at most {MAX_SNAPSHOTS} times"),
            ));
        }
        if !own_engine {
            return Err(invalid("output.snapshots", &list, "needs the \"ed\" or \"md\" engine"));
        }
        if self.restitution == 1.0 {
            return Err(invalid("output.snapshots", &list, "are scaled times τ, not defined for restitution = 1"));
        }
        let tau_stop = match self.stop_at() {
            StopAt::Time(t) => self.scaled_time(t).unwrap_or(f64::NAN),
            StopAt::Collisions(_) => {
                return Err(invalid(
                    "output.snapshots",
                    &list,
                    "are scaled times τ: stop by `tau` or `time`, not `collisions`",
                ))
            }
        };
        for (k, &tau) in snaps.iter().enumerate() {
            if !tau.is_finite() || tau < 0.0 || tau > tau_stop * (1.0 + 1e-12) {
                return Err(invalid(
                    "output.snapshots",
                    &list,
                    format!("must be τ values in [0, {tau_stop}] (the stop), not {tau}"),
                ));
            }
            if k > 0 && tau <= snaps[k - 1] {
                return Err(invalid("output.snapshots", &list, "must be increasing, each τ once"));
            }
        }
        Ok(())
    }

    pub fn engine_names(&self) -> Vec<&'static str> {
        self.engines.iter().map(|e| e.name()).collect()
    }

    pub fn has_engine(&self, kind: EngineKind) -> bool {
        self.engines.contains(&kind)
    }

    pub fn pbox(&self) -> PeriodicBox {
        PeriodicBox::for_volume_fraction(self.dim, self.particles, self.diameter, self.volume_fraction)
    }

    /// `t_E(0)` of Eq. (5) at the start.
    pub fn enskog_time0(&self) -> f64 {
        theory::enskog_time(self.dim, self.volume_fraction, self.diameter, self.temperature, self.mass)
    }

    /// `t_c` of the TC model (0 when not given).
    pub fn ed_contact_time(&self) -> f64 {
        let e = &self.ed;
        e.contact_time
            .as_ref()
            .map(Param::first)
            .or(e.tau_c0.as_ref().map(|x| x.first() * self.enskog_time0()))
            .unwrap_or(0.0)
    }

    /// Soft-sphere contact duration, when the scene gives one.
    pub fn md_contact_time(&self) -> Option<f64> {
        let m = &self.md;
        m.contact_time.as_ref().map(Param::first).or(m.tau_c0.as_ref().map(|x| x.first() * self.enskog_time0()))
    }

    /// Soft-sphere step: `dt`, or `t_c / steps_per_contact` (default 50).
    pub fn md_dt(&self) -> Option<f64> {
        let spc = self.md.steps_per_contact.as_ref().map(Param::first).unwrap_or(50.0);
        self.md.dt.or(self.md_contact_time().map(|tc| tc / spc))
    }

    /// Scaled time τ at simulated time `t` (None for r = 1).
    pub fn scaled_time(&self, t: f64) -> Option<f64> {
        theory::scaled_time(self.dim, self.restitution, self.enskog_time0(), t)
    }

    pub fn stop_at(&self) -> StopAt {
        let s = &self.stop;
        if let Some(t) = s.time {
            StopAt::Time(t)
        } else if let Some(tau) = s.tau {
            StopAt::Time(theory::time_from_scaled(self.dim, self.restitution, self.enskog_time0(), tau))
        } else {
            let c = s.collisions.expect("validated: one stop condition");
            StopAt::Collisions(self.collisions_total(c))
        }
    }

    /// Binary collisions for `per_particle` collisions per particle: `C = c N / 2`.
    pub fn collisions_total(&self, per_particle: f64) -> u64 {
        (per_particle * self.particles as f64 / 2.0).round() as u64
    }
}

/// `tau_c0=0.3` when the swept keys share a name and a value (ED and MD at
/// the same `τ_c(0)`), else the full keys: `ed.tau_c0=0.1,md.tau_c0=0.3`.
fn case_label(values: &[(&'static str, f64)]) -> String {
    let bare = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    let same = values.windows(2).all(|w| bare(w[0].0) == bare(w[1].0) && w[0].1 == w[1].1);
    if same {
        values.first().map(|(k, x)| format!("{}={x}", bare(k))).unwrap_or_default()
    } else {
        values.iter().map(|(k, x)| format!("{k}={x}")).collect::<Vec<_>>().join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_expand_into_labelled_cases() {
        let s = Scene::from_toml(&format!(
            "{GOOD}engines = [\"ed\", \"md\"]\n[ed]\ntau_c0 = [0.1, 0.3, 1.0]\n[md]\ntau_c0 = [0.1, 0.3, 1.0]\n"
        ));
        // engines after a table belongs to the table: expect the error, then fix the order.
        assert!(s.is_err());
        let text = format!("engines = [\"ed\", \"md\"]\nreplicas = 4\n{GOOD}[ed]\ntau_c0 = [0.1, 0.3, 1]\n[md]\ntau_c0 = [0.1, 0.3, 1]\n");
        let s = Scene::from_toml(&text).unwrap();
        let cases = s.cases();
        let labels: Vec<&str> = cases.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(labels, ["tau_c0=0.1", "tau_c0=0.3", "tau_c0=1"]);
        assert_eq!(cases[1].scene.md_contact_time(), Some(0.3 * s.enskog_time0()));
        assert!(!cases[2].scene.is_sweep());
        let mixed =
            text.replace("[md]\ntau_c0 = [0.1, 0.3, 1]", "[md]\ntau_c0 = 0.01\nsteps_per_contact = [20, 50, 100]");
        let labels: Vec<String> = Scene::from_toml(&mixed).unwrap().cases().into_iter().map(|c| c.label).collect();
        assert_eq!(labels[0], "ed.tau_c0=0.1,md.steps_per_contact=20");
        let uneven = text.replace("[md]\ntau_c0 = [0.1, 0.3, 1]", "[md]\ntau_c0 = [0.1, 0.3]");
        let e = Scene::from_toml(&uneven).unwrap_err().to_string();
        assert!(e.contains("must have as many values"), "{e}");
        // Replica seeds: reproducible, distinct, replica 0 keeps the seed.
        assert_eq!(s.replica_seed(0), s.seed);
        let seeds: std::collections::HashSet<u64> = (0..4).map(|k| s.replica_seed(k)).collect();
        assert_eq!(seeds.len(), 4);
        assert_eq!(Scene::from_toml(&s.to_toml()).unwrap(), s);
    }

    const GOOD: &str = r#"
dim = 3
particles = 1000
volume_fraction = 0.25
restitution = 0.99
[stop]
tau = 10.0
"#;

    #[test]
    fn minimal_scene_gets_defaults() {
        let s = Scene::from_toml(GOOD).unwrap();
        assert_eq!(s.seed, 1);
        assert_eq!(s.temperature, 1.0);
        assert_eq!(s.engines, vec![EngineKind::Ed]);
        assert_eq!(s.init.thermalize_collisions, 100.0);
        assert_eq!(s.output.samples, 200);
        assert_eq!(s.ed_contact_time(), 0.0);
        // the resolved form parses back to the same scene
        assert_eq!(Scene::from_toml(&s.to_toml()).unwrap(), s);
    }
}
