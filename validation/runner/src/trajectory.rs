//! Trajectories (`[output] trajectory`): one multi-frame file per engine
//! and replica, `trajectory-<engine>.xyz` (extended XYZ, the columns of a
//! snapshot, `Time=` and `tau=` per frame) or `trajectory-<engine>.lammpstrj`
//! (a LAMMPS `dump custom` text file: `id type x y z vx vy vz radius
//! collision_rate`, the time as `ITEM: TIME`).
//!
//! Frames are appended to a hidden part file while the run goes on and
//! renamed to the final name when it ends, so the file that bears the name
//! is always complete. A checkpoint records how many bytes the part file
//! held; a resumed run cuts it back to that length and goes on, so its
//! trajectory is byte-identical to an uninterrupted run's.
//!
//! The collision rate of a particle in a frame is its collisions since the
//! previous frame over that interval (0 in the first frame), as in a
//! snapshot.

use anyhow::Context;
use hardsoft_core::scene::{EngineKind, TrajectoryFormat};
use hardsoft_core::xyz::Snapshot;
use hardsoft_core::{CheckpointError, Dec, Enc, Engine, Scene, State};
use hardsoft_series::{num, trajectory_times};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The trajectory file name of an engine.
pub fn file_name(engine: EngineKind, format: TrajectoryFormat) -> String {
    format!("trajectory-{}.{}", engine.name(), format.extension())
}

/// Writes one engine's trajectory.
pub struct TrajectoryWriter {
    format: TrajectoryFormat,
    times: Vec<f64>,
    next: usize,
    path: PathBuf,
    part: PathBuf,
    bytes: u64,
    prev_counts: Vec<u64>,
    prev_t: f64,
}

impl TrajectoryWriter {
    /// `None` when the scene asks for no trajectory or `engine` is not
    /// one of hardsoft's own.
    pub fn new(scene: &Scene, t_stop: f64, dir: &Path, engine: EngineKind) -> anyhow::Result<Option<Self>> {
        let Some(tr) = &scene.output.trajectory else { return Ok(None) };
        if !matches!(engine, EngineKind::Ed | EngineKind::Md) {
            return Ok(None);
        }
        let name = file_name(engine, tr.format);
        let part = dir.join(format!(".{name}.part"));
        Ok(Some(Self {
            format: tr.format,
            times: trajectory_times(scene, t_stop),
            next: 0,
            path: dir.join(name),
            part,
            bytes: 0,
            prev_counts: Vec::new(),
            prev_t: 0.0,
        }))
    }

    /// A fresh start: an empty part file.
    pub fn start(&self) -> anyhow::Result<()> {
        std::fs::File::create(&self.part).with_context(|| format!("cannot create {}", self.part.display()))?;
        Ok(())
    }

    /// The time of the next frame, if any is left.
    pub fn next_time(&self) -> Option<f64> {
        self.times.get(self.next).copied()
    }

    /// Appends the frame of `engine` now (the next frame's time reached).
    pub fn write_frame<const D: usize, E: Engine<D>>(&mut self, engine: &E, scene: &Scene) -> anyhow::Result<()> {
        let state = engine.state();
        let counts = engine.particle_collisions();
        let window = state.time - self.prev_t;
        let rates: Vec<f64> = if self.next > 0 && window > 0.0 && self.prev_counts.len() == counts.len() {
            counts.iter().zip(&self.prev_counts).map(|(c, p)| (c - p) as f64 / window).collect()
        } else {
            vec![0.0; counts.len()]
        };
        let tau = scene.scaled_time(state.time).unwrap_or(f64::NAN);
        let text = match self.format {
            TrajectoryFormat::Extxyz => {
                let info = [("rate_window", num(window.max(0.0))), ("dim", D.to_string())];
                Snapshot::from_state(&state, tau, &rates, &info).to_text_with_time_key("Time")
            }
            TrajectoryFormat::LammpsDump => dump_frame(&state, self.next, &rates),
        };
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.part)
            .with_context(|| format!("cannot open {}", self.part.display()))?;
        f.write_all(text.as_bytes()).with_context(|| format!("cannot write {}", self.part.display()))?;
        self.bytes += text.len() as u64;
        self.prev_counts = counts;
        self.prev_t = state.time;
        self.next += 1;
        Ok(())
    }

    pub fn save(&self, e: &mut Enc) {
        e.usize(self.next);
        e.u64(self.bytes);
        e.u64s(&self.prev_counts);
        e.f64(self.prev_t);
    }

    /// Where a checkpoint left the trajectory; the part file is cut back
    /// to the bytes it held then.
    pub fn load(&mut self, d: &mut Dec) -> Result<(), CheckpointError> {
        self.next = d.usize()?;
        self.bytes = d.u64()?;
        self.prev_counts = d.u64s()?;
        self.prev_t = d.f64()?;
        Ok(())
    }

    /// After [`Self::load`]: the part file cut back to the checkpoint's length.
    pub fn restore_file(&self) -> anyhow::Result<()> {
        // Stopped between `finish` (the rename) and the task's finished
        // record: the whole file is under its name, and begins with the
        // bytes the checkpoint counted. Take it back as the part file.
        if !self.part.exists() && self.path.exists() {
            std::fs::rename(&self.path, &self.part)
                .with_context(|| format!("cannot rename {} back to {}", self.path.display(), self.part.display()))?;
        }
        let f = std::fs::OpenOptions::new().write(true).open(&self.part).with_context(|| {
            format!("the trajectory part file {} of the checkpoint is missing", self.part.display())
        })?;
        let len = f.metadata()?.len();
        if len < self.bytes {
            anyhow::bail!(
                "the trajectory part file {} holds {len} bytes, the checkpoint recorded {}: it was changed",
                self.part.display(),
                self.bytes
            );
        }
        f.set_len(self.bytes)?;
        Ok(())
    }

    /// Renames the part file to its name; the summary entry.
    pub fn finish(self) -> anyhow::Result<Value> {
        std::fs::File::open(&self.part)
            .and_then(|f| f.sync_all())
            .with_context(|| format!("cannot sync {}", self.part.display()))?;
        std::fs::rename(&self.part, &self.path).with_context(|| format!("cannot write {}", self.path.display()))?;
        let file = self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        Ok(json!({ "file": file, "frames": self.next, "bytes": self.bytes }))
    }
}

/// One `dump custom` frame: the time as `ITEM: TIME`, the frame index as
/// the timestep, box bounds as the data file's (2D: a slab −σ/2 < z < σ/2),
/// positions wrapped into the box, 17 significant digits.
fn dump_frame<const D: usize>(state: &State<D>, index: usize, rates: &[f64]) -> String {
    let l = state.pbox.length;
    let mut s = String::with_capacity(256 + state.len() * 200);
    // LAMMPS' order (`dump_modify time yes`): the time before the timestep.
    let _ = writeln!(s, "ITEM: TIME\n{:?}\nITEM: TIMESTEP\n{index}", state.time);
    let _ = writeln!(s, "ITEM: NUMBER OF ATOMS\n{}", state.len());
    let _ = writeln!(s, "ITEM: BOX BOUNDS pp pp pp");
    for k in 0..3 {
        if k < D {
            let _ = writeln!(s, "{:?} {l:?}", 0.0);
        } else {
            let _ = writeln!(s, "{:?} {:?}", -0.5 * state.diameter, 0.5 * state.diameter);
        }
    }
    let _ = writeln!(s, "ITEM: ATOMS id type x y z vx vy vz radius collision_rate");
    let radius = 0.5 * state.diameter;
    for (i, (x, v)) in state.positions.iter().zip(&state.velocities).enumerate() {
        let x = state.pbox.wrap(*x);
        let c = |a: &hardsoft_core::Vector<D>, k: usize| if k < D { a[k] } else { 0.0 };
        let _ = writeln!(
            s,
            "{} 1 {:?} {:?} {:?} {:?} {:?} {:?} {radius:?} {:?}",
            i + 1,
            c(&x, 0),
            c(&x, 1),
            c(&x, 2),
            c(v, 0),
            c(v, 1),
            c(v, 2),
            rates[i]
        );
    }
    s
}
