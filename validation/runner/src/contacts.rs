//! `contacts-<engine>.csv` and the summary figures of `[observe] contacts`:
//! the engines' histograms of times over `t_c` (and MD's contacts per
//! particle at the sample times) as rows `quantity,bin_lo,bin_hi,count`;
//! with replicas, the case folder's file sums theirs.

use anyhow::Context;
use hardsoft_core::scene::EngineKind;
use hardsoft_core::TimeHistogram;
use hardsoft_series::folder::{contacts_file, CONTACTS_COLUMNS, CONTACTS_PER_PARTICLE};
use hardsoft_series::{Cell, Table};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// The rows of one time quantity.
pub fn push_times(table: &mut Table, quantity: &str, h: &TimeHistogram) {
    for (lo, hi, k) in h.bins() {
        table.push(vec![Cell::from(quantity), Cell::from(lo), Cell::from(hi), Cell::from(k)]);
    }
}

/// The rows of the contacts per particle: bins `[k, k + 1)`, the last `[3, ∞)`.
pub fn push_numbers(table: &mut Table, counts: &[u64; 4]) {
    for (k, &c) in counts.iter().enumerate() {
        let hi = if k == 3 { f64::INFINITY } else { (k + 1) as f64 };
        table.push(vec![Cell::from(CONTACTS_PER_PARTICLE), Cell::from(k as f64), Cell::from(hi), Cell::from(c)]);
    }
}

pub fn new_table() -> Table {
    Table::new(&CONTACTS_COLUMNS)
}

/// The summary figures of a time histogram: how many, their mean, and the
/// shares below 1 `t_c` and above [`hardsoft_core::contact_stats::LONG_CONTACT`].
pub fn time_summary(h: &TimeHistogram) -> Value {
    let n = h.count();
    let share = |k: u64| (n > 0).then(|| k as f64 / n as f64);
    json!({
        "count": n,
        "mean_over_tc": h.mean(),
        "share_below_1_tc": share(h.below_one),
        "share_above_1.1_tc": share(h.long),
    })
}

/// The share of particle-samples in each number of contacts.
pub fn numbers_summary(counts: &[u64; 4]) -> Value {
    let n: u64 = counts.iter().sum();
    let share = |k: u64| (n > 0).then(|| k as f64 / n as f64);
    json!({
        "samples": n,
        "share_0": share(counts[0]),
        "share_1": share(counts[1]),
        "share_2": share(counts[2]),
        "share_3_or_more": share(counts[3]),
    })
}

/// Writes the sum of the replicas' `contacts-<engine>.csv` into `case_dir`
/// (nothing when replica 0 has none). The replicas share the bins, row by
/// row; a mismatch means the files were not written by this program.
pub fn write_replica_sum(case_dir: &Path, replicas: usize, kind: EngineKind) -> anyhow::Result<()> {
    let name = contacts_file(kind.name());
    let mut sum: Option<Table> = None;
    for k in 0..replicas {
        let path = case_dir.join("replicas").join(k.to_string()).join(&name);
        if !path.exists() {
            // A failed replica may stop before writing it: sum those there are.
            continue;
        }
        let t = Table::read(&path)?;
        let Some(s) = sum.as_mut() else {
            sum = Some(t);
            continue;
        };
        anyhow::ensure!(s.header == t.header && s.rows.len() == t.rows.len(), "{} has other bins", path.display());
        for (a, b) in s.rows.iter_mut().zip(&t.rows) {
            anyhow::ensure!(a[..3] == b[..3], "{} has other bins", path.display());
            let (Some(x), Some(y)) = (count(&a[3]), count(&b[3])) else {
                anyhow::bail!("{} has a count that is not a whole number", path.display());
            };
            a[3] = Cell::Int(x + y);
        }
    }
    match sum {
        Some(t) => t.write(&case_dir.join(&name)).with_context(|| format!("the replica sum of {name}")),
        None => Ok(()),
    }
}

fn count(c: &Cell) -> Option<u64> {
    match *c {
        Cell::Int(n) => Some(n),
        _ => None,
    }
}

/// The `contacts` figures of a case with replicas, pooled from theirs:
/// counts summed, means and shares weighted by each replica's count.
pub fn pool(replicas: &[&BTreeMap<String, Value>]) -> Option<Value> {
    let first = replicas.first()?.get("contacts")?.as_object()?;
    let mut out = serde_json::Map::new();
    for (quantity, figures) in first {
        let Some(figures) = figures.as_object() else {
            // The unit: the same in every replica.
            out.insert(quantity.clone(), figures.clone());
            continue;
        };
        let weight_key = if figures.get("samples").is_some() { "samples" } else { "count" };
        let parts: Vec<&serde_json::Map<String, Value>> =
            replicas.iter().filter_map(|r| r.get("contacts")?.get(quantity)?.as_object()).collect();
        let weight = |p: &serde_json::Map<String, Value>| p.get(weight_key).and_then(Value::as_u64).unwrap_or(0);
        let total: u64 = parts.iter().map(|p| weight(p)).sum();
        let mut pooled = serde_json::Map::new();
        pooled.insert(weight_key.into(), json!(total));
        for key in figures.keys().filter(|k| k.as_str() != weight_key) {
            let sum: f64 = parts.iter().filter_map(|p| Some(p.get(key)?.as_f64()? * weight(p) as f64)).sum();
            pooled.insert(key.clone(), json!((total > 0).then(|| sum / total as f64)));
        }
        out.insert(quantity.clone(), Value::Object(pooled));
    }
    Some(Value::Object(out))
}
