//! The runner's spatial observables: cluster statistics on the
//! sampling grid (`clusters.csv`), the cluster-size distribution at the
//! snapshot times and at the end (`cluster_sizes.csv`), and snapshots
//! (`snapshots/tau_<τ>.xyz`, `.png` and `_zoom.png`; in 3D the PNG shows
//! a slab about the mid-plane).
//!
//! Taken from one engine: the first of `ed`, `md` in the scene's `engines`.
//! Computed only when the scene asks (`[observe] clusters`,
//! `[output] snapshots`). The collision rate of a particle in a snapshot is
//! its collisions (each collision counts for both partners; contacts begun
//! for MD) over the interval since the previous sample, divided by that
//! interval (`rate_window=` in the file; 0 at t = 0, where no interval
//! exists yet).

use crate::checkpoint::{load_row, load_table, save_row, save_table};
use anyhow::Context;
use hardsoft_core::clusters::find_clusters;
use hardsoft_core::scene::EngineKind;
use hardsoft_core::scene::SnapshotXyz;
use hardsoft_core::xyz::Snapshot;
use hardsoft_core::{CheckpointError, Dec, Enc, Engine, Scene};
use hardsoft_reports::snapshot::{render_png, Slab, View};
use hardsoft_series::folder::replica_mean;
use hardsoft_series::{num, write_atomic, Cell, Table};
use hardsoft_series::{snapshot_times, Grid};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Columns of `clusters.csv` (per replica).
pub use hardsoft_series::folder::{CLUSTERS_FILE, CLUSTER_COLUMNS, INTERVAL_COLUMNS, SIZES_FILE, SNAPSHOT_DIR};

/// The engine the spatial observables are taken from, if any is asked for.
pub fn observed_engine(scene: &Scene) -> Option<EngineKind> {
    if !scene.observe.clusters && scene.output.snapshots.is_empty() {
        return None;
    }
    scene.engines.iter().copied().find(|e| matches!(e, EngineKind::Ed | EngineKind::Md))
}

/// Collects the spatial observables of one engine run into `dir`.
pub struct SpatialObserver {
    gap: Option<f64>,
    /// Grid index → snapshot τ.
    snapshot_at: Vec<Option<f64>>,
    zoom: Option<View>,
    dir: PathBuf,
    clusters: Table,
    sizes: Table,
    last_sizes: Vec<Vec<Cell>>,
    prev_counts: Vec<u64>,
    prev_t: f64,
    sample: usize,
    files: Vec<String>,
    wall: f64,
    error: Option<anyhow::Error>,
    last_row: Option<Vec<Cell>>,
}

impl SpatialObserver {
    /// `None` when `engine` is not the one observed or nothing is asked.
    pub fn new(scene: &Scene, grid: &Grid, dir: &Path, engine: EngineKind) -> Option<Self> {
        if observed_engine(scene) != Some(engine) {
            return None;
        }
        let mut snapshot_at = vec![None; grid_len(grid)];
        if let Grid::Times(g) = grid {
            let t_stop = g.last().copied().unwrap_or(0.0);
            for (tau, t) in scene.output.snapshots.iter().zip(snapshot_times(scene, t_stop)) {
                if let Some(k) = g.iter().position(|&x| x == t) {
                    snapshot_at[k] = Some(*tau);
                }
            }
        }
        Some(Self {
            gap: scene.observe.clusters.then(|| scene.observe.cluster_gap()),
            snapshot_at,
            zoom: scene.output.snapshot_zoom.as_ref().map(|z| View { x0: z[0], y0: z[1], side: z[2] }),
            dir: dir.to_path_buf(),
            clusters: Table::new(&CLUSTER_COLUMNS),
            sizes: Table::new(&["t", "tau", "size", "count"]),
            last_sizes: Vec::new(),
            prev_counts: Vec::new(),
            prev_t: 0.0,
            sample: 0,
            files: Vec::new(),
            wall: 0.0,
            error: None,
            last_row: None,
        })
    }

    /// What carries from sample to sample (a checkpoint); the rest follows
    /// from the scene and the grid.
    pub fn save(&self, e: &mut Enc) {
        save_table(e, &self.clusters);
        save_table(e, &self.sizes);
        e.seq(&self.last_sizes, |e, r| save_row(e, r));
        e.u64s(&self.prev_counts);
        e.f64(self.prev_t);
        e.usize(self.sample);
        e.strings(&self.files);
        e.f64(self.wall);
        e.str(&self.error.as_ref().map(|e| format!("{e:#}")).unwrap_or_default());
        e.bool(self.last_row.is_some());
        save_row(e, self.last_row.as_deref().unwrap_or(&[]));
    }

    pub fn load(&mut self, d: &mut Dec) -> Result<(), CheckpointError> {
        self.clusters = load_table(d)?;
        self.sizes = load_table(d)?;
        self.last_sizes = d.seq(8, load_row)?;
        self.prev_counts = d.u64s()?;
        self.prev_t = d.f64()?;
        self.sample = d.usize()?;
        self.files = d.strings()?;
        self.wall = d.f64()?;
        let error = d.string()?;
        self.error = (!error.is_empty()).then(|| anyhow::anyhow!(error));
        let has_row = d.bool()?;
        let row = load_row(d)?;
        self.last_row = has_row.then_some(row);
        Ok(())
    }

    /// Called at every sample, after the engine reached it.
    pub fn observe<const D: usize, E: Engine<D>>(&mut self, engine: &E, scene: &Scene) {
        if self.error.is_some() {
            return;
        }
        let started = Instant::now();
        if let Err(e) = self.observe_inner::<D, E>(engine, scene) {
            self.error = Some(e);
        }
        self.sample += 1;
        self.wall += started.elapsed().as_secs_f64();
    }

    fn observe_inner<const D: usize, E: Engine<D>>(&mut self, engine: &E, scene: &Scene) -> anyhow::Result<()> {
        let t = engine.time();
        let snapshot = self.snapshot_at.get(self.sample).copied().flatten();
        if self.gap.is_none() && self.snapshot_at.iter().all(Option::is_none) {
            return Ok(());
        }
        // The positions are copied only where they are used.
        let state = (self.gap.is_some() || snapshot.is_some()).then(|| engine.state());
        let tau = scene.scaled_time(t);
        if let (Some(gap), Some(state)) = (self.gap, &state) {
            let c = find_clusters(&state.positions, &state.pbox, state.diameter, gap);
            let s = c.stats();
            let row = vec![
                Cell::from(t),
                Cell::from(tau),
                Cell::from(s.n_clusters),
                Cell::from(s.m1),
                Cell::from(s.m2),
                Cell::from(s.m1_reduced),
                Cell::from(s.m2_reduced),
                Cell::from(s.largest_fraction),
                Cell::from(s.largest),
            ];
            self.clusters.push(row.clone());
            self.last_row = Some(row);
            let dist: Vec<Vec<Cell>> = s
                .distribution
                .iter()
                .map(|&(size, count)| vec![Cell::from(t), Cell::from(tau), Cell::from(size), Cell::from(count)])
                .collect();
            if snapshot.is_some() {
                self.sizes.rows.extend(dist);
                self.last_sizes.clear();
            } else {
                self.last_sizes = dist;
            }
        }
        let counts = engine.particle_collisions();
        if self.snapshot_at.iter().any(Option::is_some) {
            if let (Some(tau_snap), Some(state)) = (snapshot, &state) {
                let window = t - self.prev_t;
                let rates: Vec<f64> = if self.sample > 0 && window > 0.0 && self.prev_counts.len() == counts.len() {
                    counts.iter().zip(&self.prev_counts).map(|(c, p)| (c - p) as f64 / window).collect()
                } else {
                    vec![0.0; counts.len()]
                };
                self.write_snapshot::<D>(state, tau_snap, window.max(0.0), &rates, scene)?;
            }
            self.prev_counts.clear();
            self.prev_counts.extend_from_slice(&counts);
        }
        self.prev_t = t;
        Ok(())
    }

    fn write_snapshot<const D: usize>(
        &mut self,
        state: &hardsoft_core::State<D>,
        tau: f64,
        window: f64,
        rates: &[f64],
        scene: &Scene,
    ) -> anyhow::Result<()> {
        let dir = self.dir.join(SNAPSHOT_DIR);
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let snap = Snapshot::from_state(state, tau, rates, &[("rate_window", num(window)), ("dim", D.to_string())]);
        let stem = format!("tau_{tau}");
        let last = scene.output.snapshots.last() == Some(&tau);
        if scene.output.snapshot_xyz == SnapshotXyz::All || last {
            let xyz = dir.join(format!("{stem}.xyz"));
            write_atomic(&xyz, snap.to_text().as_bytes())?;
            self.files.push(format!("{SNAPSHOT_DIR}/{stem}.xyz"));
        }
        // 3D: a slab about the mid-plane, seen along z.
        let slab = (D == 3).then(|| Slab::mid_plane(&snap, scene.output.slab() * scene.diameter));
        let what = if slab.is_some() { format!(", slab {} σ thick", scene.output.slab()) } else { String::new() };
        let title = format!(
            "τ = {tau}, t = {:.4}, N = {}, r = {}{what}: collision rate over the last {:.3}",
            state.time,
            state.len(),
            scene.restitution,
            window
        );
        let mut views = vec![(format!("{stem}.png"), View::WHOLE, title.clone())];
        if let Some(z) = self.zoom {
            views.push((format!("{stem}_zoom.png"), z, format!("zoom, {title}")));
        }
        for (name, view, title) in views {
            // Drawn to a temporary name and renamed: atomic like every output.
            let tmp = dir.join(format!(".{name}.{}.tmp.png", std::process::id()));
            render_png(&tmp, &snap, &title, view, slab)?;
            std::fs::rename(&tmp, dir.join(&name)).with_context(|| format!("cannot write {name}"))?;
            self.files.push(format!("{SNAPSHOT_DIR}/{name}"));
        }
        Ok(())
    }

    /// Writes the tables and returns the summary entry (or the first error).
    pub fn finish(mut self) -> anyhow::Result<Value> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let mut summary = json!({ "files": self.files, "wall_s": self.wall });
        if self.gap.is_some() {
            self.clusters.write(&self.dir.join(CLUSTERS_FILE))?;
            self.sizes.rows.extend(std::mem::take(&mut self.last_sizes));
            self.sizes.write(&self.dir.join(SIZES_FILE))?;
            summary["gap"] = json!(self.gap);
            if let Some(row) = &self.last_row {
                let obj: serde_json::Map<String, Value> = CLUSTER_COLUMNS
                    .iter()
                    .zip(row)
                    .map(|(k, v)| (k.to_string(), v.as_f64().map_or(Value::Null, Value::from)))
                    .collect();
                summary["final"] = Value::Object(obj);
            }
        }
        Ok(summary)
    }
}

fn grid_len(grid: &Grid) -> usize {
    match grid {
        Grid::Times(g) => g.len(),
        Grid::Collisions(g) => g.len(),
    }
}

/// With replicas: the top-level `clusters.csv` is the mean over the
/// replicas' files row by row (rows beyond the shortest left out, a cell
/// empty where any replica's is), with `<col>_se,<col>_lo,<col>_hi` for
/// [`INTERVAL_COLUMNS`] as in `ed.csv`.
pub fn write_replica_mean(case_dir: &Path, replicas: usize) -> anyhow::Result<()> {
    let mut tables = Vec::new();
    for k in 0..replicas {
        let path = case_dir.join("replicas").join(k.to_string()).join(CLUSTERS_FILE);
        if !path.exists() {
            return Ok(());
        }
        tables.push(Table::read(&path)?);
    }
    let tables: Vec<&Table> = tables.iter().collect();
    replica_mean(&tables, &INTERVAL_COLUMNS)?.write(&case_dir.join(CLUSTERS_FILE))
}
