//! The driver: runs one engine over the sampling grid, row by row, with
//! checkpoints between chunks of work, and the spatial observables when
//! the scene asks for them of this engine; the engine adapters give it
//! their own columns.

use crate::checkpoint::{load_table, save_table, Task};
use crate::clusters::SpatialObserver;
use crate::trajectory::TrajectoryWriter;
use hardsoft_core::scene::EngineKind;
use hardsoft_core::Scene;
use hardsoft_core::{Checkpoint, CheckpointError, Dec, Enc, Engine, EngineError, Target};
use hardsoft_series::{Cell, Grid, Table, BASE_COLUMNS};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

pub fn progress_bar(show: bool, len: u64, what: &str) -> ProgressBar {
    if !show || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    pb.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// Engine-specific columns of a series: their names, one row's values, and
/// whatever they carry from row to row (saved with a checkpoint).
pub trait Columns<E> {
    fn names(&self) -> Vec<&'static str>;
    /// Called once on a fresh engine, before the first row.
    fn start(&mut self, _engine: &E) {}
    fn row(&mut self, engine: &mut E) -> Vec<Cell>;
    /// The work done so far for the progress lines, and its unit, when it
    /// is not the engine's collisions (MD: steps).
    fn work(&self, _engine: &E) -> Option<(&'static str, u64)> {
        None
    }
    fn save(&self, _e: &mut Enc) {}
    fn load(&mut self, _d: &mut Dec) -> Result<(), CheckpointError> {
        Ok(())
    }
}

/// Where a series stands: the next sampling target, the rows so far, and
/// what the next row is measured against.
struct Progress {
    next: usize,
    table: Table,
    k0: f64,
    t_prev: f64,
    c_prev: u64,
}

impl Progress {
    fn save(&self, e: &mut Enc) {
        e.usize(self.next);
        save_table(e, &self.table);
        e.f64(self.k0);
        e.f64(self.t_prev);
        e.u64(self.c_prev);
    }
    fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        Ok(Self { next: d.usize()?, table: load_table(d)?, k0: d.f64()?, t_prev: d.f64()?, c_prev: d.u64()? })
    }
}

/// What [`sample_series`] gives back: the engine and columns at the end,
/// the series (written to `<engine>.csv`), the error that stopped the run
/// if any (the rows before it are kept), the wall time spent, over all
/// resumptions, and the summary entry of the spatial observables (their
/// files written) when they were taken from this engine.
pub struct Sampled<E, C> {
    pub engine: E,
    pub columns: C,
    pub table: Table,
    pub error: Option<EngineError>,
    pub wall_s: f64,
    pub spatial: Option<serde_json::Value>,
    /// The summary entry of the trajectory, when the scene asks for one.
    pub trajectory: Option<serde_json::Value>,
}

/// Drives an engine (`kind`) over the sampling grid and collects the base
/// columns plus the engine's own into `dir/<engine>.csv`. The engine is
/// made by `make`, or read from the task's checkpoint when resuming;
/// between chunks of `budget` events or steps the task may write a
/// checkpoint, and on a stop the rows so far go to the file before the run
/// stops.
#[allow(clippy::too_many_arguments)]
pub fn sample_series<const D: usize, E: Engine<D> + Checkpoint, C: Columns<E>>(
    make: impl FnOnce() -> anyhow::Result<E>,
    mut columns: C,
    kind: EngineKind,
    scene: &Scene,
    grid: &Grid,
    budget: u64,
    progress: bool,
    task: &mut Task,
    dir: &Path,
) -> anyhow::Result<Sampled<E, C>> {
    let t0 = Instant::now();
    let pb = progress_bar(progress, scene.output.samples as u64, kind.name());
    let csv = &dir.join(format!("{}.csv", kind.name()));
    let mut spatial = SpatialObserver::new(scene, grid, dir, kind);
    let mut traj = match grid {
        Grid::Times(ts) => TrajectoryWriter::new(scene, ts.last().copied().unwrap_or(0.0), dir, kind)?,
        Grid::Collisions(_) => None,
    };
    let resumed = task.in_progress(|d| {
        let engine = E::load(d)?;
        let p = Progress::load(d)?;
        columns.load(d)?;
        if let Some(o) = spatial.as_mut() {
            o.load(d)?;
        }
        if let Some(t) = traj.as_mut() {
            t.load(d)?;
        }
        Ok((engine, p, d.f64()?))
    })?;
    if let Some(t) = &traj {
        if resumed.is_some() {
            t.restore_file()?;
        } else {
            t.start()?;
        }
    }
    let (mut engine, mut p, wall_before) = match resumed {
        Some(resumed) => resumed,
        None => {
            let engine = make()?;
            columns.start(&engine);
            let mut header: Vec<&str> = BASE_COLUMNS.to_vec();
            header.extend_from_slice(&ENGINE_COLUMNS);
            header.extend(columns.names());
            let p = Progress {
                next: 0,
                table: Table::new(&header),
                k0: engine.kinetic_energy(),
                t_prev: engine.time(),
                c_prev: engine.collisions(),
            };
            (engine, p, 0.0)
        }
    };
    let n = scene.particles as f64;
    let targets: Vec<Target> = match grid {
        Grid::Times(ts) => ts.iter().map(|&t| Target::Time(t)).collect(),
        Grid::Collisions(cs) => cs.iter().map(|&c| Target::Collisions(c)).collect(),
    };
    let mut lines = crate::progress::Lines::new(format!("{} {}", dir.display(), kind.name()));
    let end = match grid {
        Grid::Times(ts) => ts.last().copied().unwrap_or(0.0),
        Grid::Collisions(cs) => cs.last().copied().unwrap_or(0) as f64,
    };
    let mut tick = |engine: &E, columns: &C| {
        let (unit, count) = columns.work(engine).unwrap_or(("collisions", engine.collisions()));
        let at = match grid {
            Grid::Times(_) => engine.time(),
            Grid::Collisions(_) => engine.collisions() as f64,
        };
        let t = engine.time();
        lines.tick(scene.scaled_time(t), t, unit, count, if end > 0.0 { at / end } else { 0.0 });
    };
    let snapshot =
        |engine: &E, p: &Progress, columns: &C, spatial: &Option<SpatialObserver>, traj: &Option<TrajectoryWriter>| {
            let mut e = Enc::new();
            engine.save(&mut e);
            p.save(&mut e);
            columns.save(&mut e);
            if let Some(o) = spatial {
                o.save(&mut e);
            }
            if let Some(t) = traj {
                t.save(&mut e);
            }
            e.f64(wall_before + t0.elapsed().as_secs_f64());
            e
        };
    let mut error = None;
    'grid: while p.next < targets.len() {
        let k = p.next;
        loop {
            // A trajectory frame due before (or at) this sample is reached first.
            let frame = traj.as_ref().and_then(TrajectoryWriter::next_time).filter(|&f| match targets[k] {
                Target::Time(tk) => f <= tk,
                Target::Collisions(_) => false,
            });
            match engine.advance_some(frame.map_or(targets[k], Target::Time), budget) {
                Ok(true) if frame.is_some() => {
                    if let Some(t) = traj.as_mut() {
                        t.write_frame::<D, E>(&engine, scene)?;
                    }
                }
                Ok(true) => break,
                Ok(false) => {
                    tick(&engine, &columns);
                    if let Err(stop) = task.poll(|| snapshot(&engine, &p, &columns, &spatial, &traj)) {
                        p.table.write(csv)?;
                        return Err(stop);
                    }
                }
                Err(e) => {
                    error = Some(e);
                    break 'grid;
                }
            }
        }
        let (t, c) = (engine.time(), engine.collisions());
        let fc = (k > 0 && t > p.t_prev).then(|| 2.0 * (c - p.c_prev) as f64 / (n * (t - p.t_prev)));
        let ke = engine.kinetic_energy();
        let mut row = vec![
            Cell::from(t),
            Cell::from(scene.scaled_time(t)),
            Cell::from(ke / p.k0),
            Cell::from(fc),
            Cell::from(2.0 * c as f64 / n),
            Cell::from(ke),
            Cell::from(c),
            Cell::from(engine.momentum().norm() / n),
        ];
        if let Some(o) = spatial.as_mut() {
            o.observe::<D, _>(&engine, scene);
        }
        row.extend(columns.row(&mut engine));
        p.table.push(row);
        (p.t_prev, p.c_prev) = (t, c);
        p.next = k + 1;
        pb.set_position(p.next as u64);
        tick(&engine, &columns);
        if p.next < targets.len() {
            if let Err(stop) = task.poll(|| snapshot(&engine, &p, &columns, &spatial, &traj)) {
                p.table.write(csv)?;
                return Err(stop);
            }
        }
    }
    let wall_s = wall_before + t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    p.table.write(csv)?;
    let spatial = spatial.map(SpatialObserver::finish).transpose()?;
    let trajectory = traj.map(TrajectoryWriter::finish).transpose()?;
    Ok(Sampled { engine, columns, table: p.table, error, wall_s, spatial, trajectory })
}

/// An engine's summary, its series, and the error that stopped it, if any.
/// The columns every engine of ours writes after the base columns.
pub const ENGINE_COLUMNS: [&str; 3] = ["kinetic_energy", "collisions", "momentum_per_particle"];

pub type EngineRun = anyhow::Result<(hardsoft_series::summary::EngineSummary, Table, Option<EngineError>)>;
