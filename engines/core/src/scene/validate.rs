//! The checks of a scene: every value against its allowed range, with a
//! message that names the field, the value and the range.

use super::model::Scene;
use super::sections::{EngineKind, Param, StopAt};
use crate::lattice;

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

/// `field = v` must be finite.
fn finite(field: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, v, "must be a finite number"))
    }
}

/// `field = v` must be finite, then positive (two messages).
fn finite_and_positive(field: &str, v: f64) -> Result<(), SceneError> {
    finite(field, v)?;
    if v <= 0.0 {
        return Err(invalid(field, v, "must be positive"));
    }
    Ok(())
}

/// `field = v` must be positive and finite (one message, `reason`).
fn positive_finite(field: &str, v: f64, reason: &str) -> Result<(), SceneError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, v, reason))
    }
}

/// Keys `a` and `b` of `[section]` are alternatives: at most one is given.
fn not_both(section: &str, (a, has_a): (&str, bool), (b, has_b): (&str, bool)) -> Result<(), SceneError> {
    if has_a && has_b {
        return Err(invalid(section, format!("{{{a}, {b}}}"), format!("give `{a}` or `{b}`, not both")));
    }
    Ok(())
}

/// `check` on every value of every given key (each value of a sweep), in order.
fn each_value(
    keys: &[(&str, Option<Param>)],
    check: impl Fn(&str, f64) -> Result<(), SceneError>,
) -> Result<(), SceneError> {
    for (field, p) in keys {
        for v in p.iter().flat_map(|p| p.values()) {
            check(field, v)?;
        }
    }
    Ok(())
}

/// Densest volume fractions reached by compressing a lattice start that
/// does not fit (Lubachevsky–Stillinger growth); kept below random close
/// packing (≈ 0.84 in 2D, ≈ 0.64 in 3D) so the growth does not jam.
pub const COMPRESSION_CAP_2D: f64 = 0.82;
pub const COMPRESSION_CAP_3D: f64 = 0.62;

/// Largest ensemble a scene may ask for.
pub const MAX_REPLICAS: usize = 10_000;

/// Largest particle count a scene may ask for (memory of one state file).
pub const MAX_PARTICLES: usize = 100_000_000;

/// Most frames a trajectory may hold (the file of a large gas grows by
/// about 150 bytes per particle and frame).
pub const MAX_TRAJECTORY_FRAMES: usize = 10_000;

/// Most snapshot times a scene may ask for.
pub const MAX_SNAPSHOTS: usize = 100;

impl Scene {
    pub fn validate(&self) -> Result<(), SceneError> {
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
            finite_and_positive(field, v)?;
        }
        finite("restitution", self.restitution)?;
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(invalid("restitution", self.restitution, "must lie in [0, 1]"));
        }
        finite_and_positive("volume_fraction", self.volume_fraction)?;
        let nu_cap = if self.dim == 2 { 0.9069 } else { 0.7405 };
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
        if self.init.lattice == super::StartLattice::Compressed && self.volume_fraction > compression_cap {
            return Err(invalid(
                "volume_fraction",
                self.volume_fraction,
                format!(
                    "is above what a compressed start reaches in {}D ({compression_cap}; `[init] lattice = \"compressed\"`)",
                    self.dim
                ),
            ));
        }
        let crystal = self.init.lattice == super::StartLattice::Crystal;
        match lattice::choose_kind(self.dim, self.particles, self.diameter, &self.pbox(), crystal) {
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
            positive_finite("limits.wall_minutes", w, "must be a positive number of minutes")?;
        }
        self.validate_clusters_and_snapshots()?;
        self.validate_trajectory()?;
        if self.output.samples < 2 || self.output.samples > 1_000_000 {
            return Err(invalid(
                "output.samples",
                self.output.samples,
                "must lie in [2, 1000000] (start and stop are always sampled)",
            ));
        }
        let m = self.output.checkpoint_minutes;
        positive_finite("output.checkpoint_minutes", m, "must be a positive number of minutes")?;
        Ok(())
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
                positive_finite(field, v, "must be a positive finite number")?;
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
        not_both("ed", ("contact_time", e.contact_time.is_some()), ("tau_c0", e.tau_c0.is_some()))?;
        let keys = [("ed.contact_time", e.contact_time.clone()), ("ed.tau_c0", e.tau_c0.clone())];
        each_value(&keys, |field, v| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(field, v, "must be zero or a positive finite number"))
            }
        })
    }

    fn validate_md(&self) -> Result<(), SceneError> {
        let m = &self.md;
        let needs_md = self.engines.iter().any(|e| *e != EngineKind::Ed);
        not_both("md", ("contact_time", m.contact_time.is_some()), ("tau_c0", m.tau_c0.is_some()))?;
        not_both("md", ("steps_per_contact", m.steps_per_contact.is_some()), ("dt", m.dt.is_some()))?;
        let keys = [
            ("md.contact_time", m.contact_time.clone()),
            ("md.tau_c0", m.tau_c0.clone()),
            ("md.steps_per_contact", m.steps_per_contact.clone()),
            ("md.dt", m.dt.map(Param::One)),
        ];
        each_value(&keys, |field, v| positive_finite(field, v, "must be a positive finite number"))?;
        if !m.max_overlap.is_finite() || m.max_overlap <= 0.0 || m.max_overlap >= 1.0 {
            return Err(invalid("md.max_overlap", m.max_overlap, "must lie in (0, 1) (a fraction of σ)"));
        }
        if !m.start.is_shared() && !needs_md {
            return Err(invalid(
                "md.start",
                format!("\"{}\"", m.start.name()),
                "starts the soft spheres, LAMMPS and LIGGGHTS, and the scene runs none of them (ED always starts \
                 from the shared state); use \"shared\" or add an engine",
            ));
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
        for (field, n) in
            [("calibrate.energy", c.energy.0.len()), ("calibrate.start", c.start.as_ref().map_or(1, |s| s.0.len()))]
        {
            if n == 0 {
                return Err(invalid(field, "[]", "must name at least one"));
            }
        }
        let duplicate = |v: &[&str]| v.iter().enumerate().any(|(i, a)| v[..i].contains(a));
        if duplicate(&c.energy.0.iter().map(|e| e.name()).collect::<Vec<_>>()) {
            return Err(invalid("calibrate.energy", format!("{:?}", c.energy.0), "must name each energy once"));
        }
        if let Some(starts) = &c.start {
            if duplicate(&starts.0.iter().map(|e| e.name()).collect::<Vec<_>>()) {
                return Err(invalid("calibrate.start", format!("{:?}", starts.0), "must name each start once"));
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

    fn validate_trajectory(&self) -> Result<(), SceneError> {
        let Some(tr) = &self.output.trajectory else { return Ok(()) };
        let (key, every) = match (tr.every_tau, tr.every_t) {
            (Some(x), None) => ("output.trajectory.every_tau", x),
            (None, Some(x)) => ("output.trajectory.every_t", x),
            (a, b) => {
                return Err(invalid(
                    "output.trajectory",
                    format!("{{ every_tau = {a:?}, every_t = {b:?} }}"),
                    "needs exactly one of `every_tau` (scaled time) and `every_t` (simulated time)",
                ))
            }
        };
        positive_finite(key, every, "must be a positive interval")?;
        if !(self.has_engine(EngineKind::Ed) || self.has_engine(EngineKind::Md)) {
            return Err(invalid(
                key,
                every,
                "needs the \"ed\" or \"md\" engine (the reference codes write their own dumps)",
            ));
        }
        let t_stop = match self.stop_at() {
            StopAt::Time(t) => t,
            StopAt::Collisions(_) => {
                return Err(invalid(key, every, "frames are taken in time: stop by `tau` or `time`, not `collisions`"))
            }
        };
        let span = if tr.every_tau.is_some() {
            if self.restitution == 1.0 {
                return Err(invalid(key, every, "τ is not defined for restitution = 1: use `every_t`"));
            }
            self.scaled_time(t_stop).unwrap_or(f64::NAN)
        } else {
            t_stop
        };
        let frames = (span / every).floor() + 1.0;
        if frames.is_nan() || frames > MAX_TRAJECTORY_FRAMES as f64 {
            return Err(invalid(
                key,
                every,
                format!("gives {frames} frames to the stop ({span}); at most {MAX_TRAJECTORY_FRAMES} are written"),
            ));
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
                    "must lie in (0, 1] (the gap between surfaces below which two particles share a cluster, in units of σ; the paper uses 0.1)",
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
        if o.contacts && !own_engine {
            return Err(invalid(
                "observe.contacts",
                true,
                "needs the \"ed\" or \"md\" engine (only they report their collisions and contacts)",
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
        if let Some(w) = self.output.snapshot_slab {
            let side = self.pbox().length / self.diameter;
            if self.dim != 3 {
                return Err(invalid("output.snapshot_slab", w, "is the slab of a 3D snapshot's PNG; dim is 2"));
            }
            if !w.is_finite() || w <= 0.0 || w > side {
                return Err(invalid(
                    "output.snapshot_slab",
                    w,
                    format!("must lie in (0, {side:.4}] (diameters; the box side is {side:.4} of them)"),
                ));
            }
        }
        for (key, set) in [
            ("output.snapshot_slab", self.output.snapshot_slab.is_some()),
            ("output.snapshot_xyz", self.output.snapshot_xyz != super::SnapshotXyz::All),
        ] {
            if set && snaps.is_empty() {
                return Err(invalid(key, "(set)", "has no effect without `output.snapshots`"));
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
}
