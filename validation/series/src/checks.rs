//! One check's result: what `checks.json`, the gate summary and the
//! reports hold for each gate, stress row or scene check.

use anyhow::Context;
use serde_json::Value;
use std::path::Path;

/// A measured value against a tolerance with its reason: one gate, as the
/// `summary.json` of `hardsoft validate` holds it. Fields in alphabetical
/// order, the order the file has always had.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GateResult {
    pub detail: Value,
    /// Why the gate could not be measured (its run or its evaluation
    /// failed): an error, not a failed gate. Absent when it was measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    pub id: String,
    pub metric: String,
    pub passed: bool,
    pub reason: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub tolerance: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub wall_s: f64,
}

/// A row that has not finished after this long is a failure ("hung").
pub const STRESS_ROW_SECONDS: u64 = 600;

/// Reads a number that a non-finite value was written as (`null`) back as
/// NaN, for `#[serde(deserialize_with = "nan_if_null")]`.
pub fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The `summary.json` of `hardsoft validate`: every gate, and whether all
/// passed.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GateSummary {
    pub gates: Vec<GateResult>,
    pub passed: bool,
}

impl GateSummary {
    pub fn new(results: &[GateResult]) -> Self {
        Self { gates: results.to_vec(), passed: results.iter().all(|g| g.passed) }
    }

    /// `dir/summary.json` of a validate run.
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{} is not a validate summary", path.display()))
    }
}

/// The `detail` of a stress-suite row: the engine, and the outcome expected
/// and observed (`pass`, `refused`, `failed`, …).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StressDetail {
    pub engine: String,
    pub expected: String,
    pub observed: String,
}

/// One entry of a report's `checks.json` (an array of these). Fields in
/// alphabetical order: the order the file has always had.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckRecord {
    pub detail: Value,
    pub id: String,
    pub metric: String,
    pub passed: bool,
    pub reason: String,
    pub scene: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub tolerance: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
}

impl CheckRecord {
    pub fn new(scene: &str, g: &GateResult) -> Self {
        Self {
            detail: g.detail.clone(),
            id: g.id.clone(),
            metric: g.metric.clone(),
            passed: g.passed,
            reason: g.reason.clone(),
            scene: scene.to_string(),
            tolerance: g.tolerance,
            value: g.value,
        }
    }
}

/// Writes `checks.json` (atomically).
pub fn write_checks(path: &Path, records: &[CheckRecord]) -> anyhow::Result<()> {
    let mut text = serde_json::to_string_pretty(records)?;
    text.push('\n');
    crate::output::write_atomic(path, text.as_bytes())
}

/// Reads `checks.json`.
pub fn read_checks(path: &Path) -> anyhow::Result<Vec<CheckRecord>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a checks file", path.display()))
}
