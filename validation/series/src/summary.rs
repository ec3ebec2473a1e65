//! `summary.json` of a run folder, typed: written and read back through
//! serde. Fields are declared in alphabetical order, the order the file
//! has always had (it is written through a `serde_json::Value`, whose maps
//! are sorted, so the order holds for the open-ended parts too).

use crate::output::Table;
use anyhow::Context;
use hardsoft_core::Scene;
use serde::{Deserialize, Serialize, Serializer};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// The version of the layout of `summary.json` and `provenance.json`.
/// Files written before it was introduced have none (read as 0, same
/// layout).
pub const FORMAT_VERSION: u32 = 1;

/// Whether a run, a case or an engine finished.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    #[default]
    Ok,
    Failed,
}

impl Status {
    /// `Failed` when any of `failed` is true.
    pub fn from_failed(failed: bool) -> Self {
        if failed {
            Status::Failed
        } else {
            Status::Ok
        }
    }

    pub fn is_ok(self) -> bool {
        self == Status::Ok
    }

    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Failed => "failed",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The last row of a series (`final` of an engine's summary); an empty
/// series is written as `{}`. A missing or non-finite value is `null`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(default)]
pub struct Final {
    #[serde(rename = "E")]
    pub e: Option<f64>,
    pub collisions_per_particle: Option<f64>,
    pub rows: usize,
    pub t: Option<f64>,
    pub tau: Option<f64>,
}

impl Final {
    /// The final values of a series.
    pub fn of(table: &Table) -> Self {
        Self {
            e: table.last_f64("E"),
            collisions_per_particle: table.last_f64("collisions_per_particle"),
            rows: table.rows.len(),
            t: table.last_f64("t"),
            tau: table.last_f64("tau"),
        }
    }
}

impl Serialize for Final {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::{SerializeMap, SerializeStruct};
        if self.rows == 0 {
            return s.serialize_map(Some(0))?.end();
        }
        let mut m = s.serialize_struct("Final", 5)?;
        m.serialize_field("E", &self.e)?;
        m.serialize_field("collisions_per_particle", &self.collisions_per_particle)?;
        m.serialize_field("rows", &self.rows)?;
        m.serialize_field("t", &self.t)?;
        m.serialize_field("tau", &self.tau)?;
        m.end()
    }
}

/// One engine's summary: for one replica what the engine reports (its own
/// figures in `extra`), with replicas the mean's final values and each
/// replica's summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EngineSummary {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(rename = "final", default)]
    pub final_values: Final,
    /// A reference code's run (LAMMPS, LIGGGHTS).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<crate::provenance::ReferenceProvenance>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub replicas: Vec<EngineSummary>,
    #[serde(default)]
    pub status: Status,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_s: Option<f64>,
    /// The engine's own figures (contact law, counters, rates, spatial
    /// observables), read by no code.
    #[serde(flatten)]
    pub extra: BTreeMap<String, Value>,
}

impl EngineSummary {
    /// The final values of `table` and the figures of `extra` (an object).
    pub fn new(table: &Table, extra: Value) -> Self {
        let extra = match extra {
            Value::Object(m) => m.into_iter().collect(),
            Value::Null => BTreeMap::new(),
            other => BTreeMap::from([("value".to_string(), other)]),
        };
        Self { final_values: Final::of(table), extra, ..Self::default() }
    }

    /// Wall times of the runs: each replica's, or the one run's.
    pub fn wall_times(&self) -> Vec<f64> {
        if self.replicas.is_empty() {
            self.wall_s.into_iter().collect()
        } else {
            self.replicas.iter().filter_map(|r| r.wall_s).collect()
        }
    }
}

/// The summary of one case (the whole run without a sweep).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseSummary {
    pub case: String,
    /// The CPU (as in `provenance.json`; only on the summary of a whole
    /// run, like `wall_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<String>,
    pub dim: usize,
    pub engines: BTreeMap<String, EngineSummary>,
    pub enskog_time0: f64,
    #[serde(default)]
    pub format_version: u32,
    pub initial_state_sha256: Vec<String>,
    pub particles: usize,
    pub replicas: usize,
    pub restitution: f64,
    pub scene: String,
    /// The SIMD path the engines ran (only on the summary of a whole run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simd: Option<String>,
    pub status: Status,
    pub volume_fraction: f64,
    /// The run's wall time (only on the summary of a whole run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_s: Option<f64>,
}

/// The summary of a sweep: every case's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    pub cases: Vec<CaseSummary>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<String>,
    #[serde(default)]
    pub format_version: u32,
    pub scene: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simd: Option<String>,
    pub status: Status,
    pub swept: Vec<String>,
    pub wall_s: f64,
}

/// `summary.json` of a run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Summary {
    Sweep(SweepSummary),
    Case(CaseSummary),
}

impl Summary {
    pub fn status(&self) -> Status {
        match self {
            Summary::Sweep(s) => s.status,
            Summary::Case(c) => c.status,
        }
    }

    pub fn format_version(&self) -> u32 {
        match self {
            Summary::Sweep(s) => s.format_version,
            Summary::Case(c) => c.format_version,
        }
    }

    /// The cases, in order (one without a sweep).
    pub fn cases(&self) -> &[CaseSummary] {
        match self {
            Summary::Sweep(s) => &s.cases,
            Summary::Case(c) => std::slice::from_ref(c),
        }
    }

    pub fn wall_s(&self) -> Option<f64> {
        match self {
            Summary::Sweep(s) => Some(s.wall_s),
            Summary::Case(c) => c.wall_s,
        }
    }
}

/// Writes a record as pretty JSON (atomically), its keys sorted.
pub fn write_record<T: Serialize>(path: &Path, record: &T) -> anyhow::Result<()> {
    crate::output::write_json(path, &serde_json::to_value(record)?)
}

/// Reads a JSON record of a run folder, refusing a newer format.
pub(crate) fn read_record<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let value: Value = serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let version = value.get("format_version").and_then(Value::as_u64).unwrap_or(0);
    if version > u64::from(FORMAT_VERSION) {
        anyhow::bail!(
            "{} has format_version {version}, newer than this build reads ({FORMAT_VERSION})",
            path.display()
        );
    }
    serde_json::from_value(value).with_context(|| format!("{} is not a {what}", path.display()))
}

/// `dir/summary.json`.
pub fn read_summary(dir: &Path) -> anyhow::Result<Summary> {
    read_record(&dir.join("summary.json"), "run summary")
}

/// `dir/provenance.json`.
pub fn read_provenance(dir: &Path) -> anyhow::Result<crate::provenance::Provenance> {
    read_record(&dir.join("provenance.json"), "run provenance")
}

/// Whether `dir` holds a finished run of exactly `scene` (same resolved TOML).
pub fn finished_run_of(dir: &Path, scene: &Scene) -> bool {
    let same = std::fs::read_to_string(dir.join("scene.toml")).is_ok_and(|t| t == scene.to_toml());
    same && read_summary(dir).is_ok_and(|s| s.status().is_ok())
}

/// The first engine error of a run of exactly `scene` in `dir` that
/// stopped (a guard's diagnosis kept in `summary.json`); `None` when there
/// is no such run or it finished.
pub fn failed_run_of(dir: &Path, scene: &Scene) -> Option<String> {
    let same = std::fs::read_to_string(dir.join("scene.toml")).is_ok_and(|t| t == scene.to_toml());
    let summary = read_summary(dir).ok().filter(|s| same && !s.status().is_ok())?;
    let errors = summary
        .cases()
        .iter()
        .flat_map(|c| c.engines.values())
        .flat_map(|e| std::iter::once(e.error.clone()).chain(e.replicas.iter().map(|r| r.error.clone())).flatten());
    Some(errors.into_iter().next().unwrap_or_else(|| "the run stopped".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A finished engine's summary is kept in its checkpoint record as JSON
    /// text and read back on resume, so every figure must come back as the
    /// f64 that was written: round-off-sized figures such as
    /// `final_momentum_per_particle` (about 1e-17) came back 1 ulp off for
    /// a third of all values with serde_json's default parser (this one
    /// did), which made resumed runs differ from uninterrupted ones; the
    /// workspace enables `float_roundtrip`.
    #[test]
    fn a_summary_read_back_from_json_keeps_every_bit() {
        let mut x: u64 = 7;
        let mut values = vec![1.1095786059854947e-17];
        values.extend((0..10_000).map(|_| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (1.0 + (x >> 11) as f64 / (1u64 << 53) as f64) * 1e-17
        }));
        for v in values {
            let summary = EngineSummary {
                extra: BTreeMap::from([("final_momentum_per_particle".to_string(), Value::from(v))]),
                ..EngineSummary::default()
            };
            let back: EngineSummary = serde_json::from_str(&serde_json::to_string(&summary).unwrap()).unwrap();
            let w = back.extra["final_momentum_per_particle"].as_f64().unwrap();
            assert_eq!(w.to_bits(), v.to_bits(), "{v:e} read back as {w:e}");
        }
    }
}
