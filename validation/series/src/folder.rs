//! File and column names of a run folder (the public contract), and the
//! summary values read from a series.

use crate::output::{Cell, Table};
use crate::stats::{mean, mean_se, t_quantile};
use anyhow::Context;

/// Columns every engine's time series starts with (the public contract).
pub const BASE_COLUMNS: [&str; 5] = ["t", "tau", "E", "fc", "collisions_per_particle"];

/// The shared initial state of a run (or of replica 0 of several).
pub const STATE_FILE: &str = "initial_state.txt";
/// The soft spheres' own start (`[md] start = "soft-thermalized"`), in the
/// folder of each case and replica: MD, LAMMPS and LIGGGHTS start from it.
pub const MD_START_STATE_FILE: &str = "md_start_state.txt";

pub const CLUSTER_COLUMNS: [&str; 9] =
    ["t", "tau", "n_clusters", "M1", "M2", "M1_reduced", "M2_reduced", "m_x", "largest"];

/// Columns of the replica mean that get a standard error and a 95 %
/// Student-t interval (`<col>_se,<col>_lo,<col>_hi`).
pub const INTERVAL_COLUMNS: [&str; 3] = ["M1", "M2", "m_x"];

pub const CLUSTERS_FILE: &str = "clusters.csv";
pub const SIZES_FILE: &str = "cluster_sizes.csv";
pub const SNAPSHOT_DIR: &str = "snapshots";

/// Columns of `contacts-<engine>.csv` (`[observe] contacts`): one row per
/// bin of a quantity; the edges are times over `t_c`, or contact counts.
pub const CONTACTS_COLUMNS: [&str; 4] = ["quantity", "bin_lo", "bin_hi", "count"];
/// ED: the time between a particle's successive collisions; MD: between
/// its successive contact openings.
pub const INTERCOLLISION_TIME: &str = "intercollision_time";
/// MD: how long a contact lasts.
pub const CONTACT_DURATION: &str = "contact_duration";
/// MD: the contacts a particle is in at a sample time (0, 1, 2, 3 or more),
/// counted over particles and samples.
pub const CONTACTS_PER_PARTICLE: &str = "contacts_per_particle";

/// `contacts-<engine>.csv`.
pub fn contacts_file(engine: &str) -> String {
    format!("contacts-{engine}.csv")
}

/// The mean over replicas of a series (`ed.csv`, `md.csv`, …), row by row on
/// their common grid, with `E_se,E_lo,E_hi`: the standard error of `E` and
/// its 95 % Student-t interval.
pub fn mean_table(tables: &[&Table]) -> anyhow::Result<Table> {
    replica_mean(tables, &["E"])
}

/// The mean over replicas, row by row on their common grid (rows beyond
/// the shortest replica are left out, a cell empty where any replica's is),
/// and after the columns `<col>_se,<col>_lo,<col>_hi` for each of
/// `interval`: the standard error of its mean and the 95 % Student-t
/// interval.
pub fn replica_mean(tables: &[&Table], interval: &[&str]) -> anyhow::Result<Table> {
    let m = tables.len();
    anyhow::ensure!(m >= 2, "a mean over replicas needs at least two");
    let columns = &tables[0].header;
    let mut header: Vec<String> = columns.clone();
    let mut picked = Vec::with_capacity(interval.len());
    for name in interval {
        picked.push(tables[0].column(name).with_context(|| format!("series lacks a {name} column"))?);
        header.extend([format!("{name}_se"), format!("{name}_lo"), format!("{name}_hi")]);
    }
    let mut out = Table { header, rows: Vec::new() };
    let rows = tables.iter().map(|t| t.rows.len()).min().unwrap_or(0);
    let t975 = t_quantile(0.975, m - 1);
    for r in 0..rows {
        let column = |c: usize| -> Option<Vec<f64>> { tables.iter().map(|t| t.rows[r][c].as_f64()).collect() };
        let mut row: Vec<Cell> = (0..columns.len()).map(|c| Cell::from(column(c).map(|v| mean(&v)))).collect();
        for &c in &picked {
            match column(c) {
                Some(v) => {
                    let (mean, se) = mean_se(&v);
                    row.extend([se, mean - t975 * se, mean + t975 * se].map(Cell::Num));
                }
                None => row.extend([Cell::Missing, Cell::Missing, Cell::Missing]),
            }
        }
        out.rows.push(row);
    }
    Ok(out)
}
