//! Checkpoints of `hardsoft run` and `hardsoft run --resume DIR`.
//!
//! A run is a set of tasks: one initial state per replica, then one engine
//! run per (case, replica, engine). Each task keeps its own files under
//! `DIR/checkpoint/`:
//!
//! - `<task>.done`: the outcome of a finished task (for a state, its SHA-256
//!   and how it was made; for an engine, its summary, series and error);
//! - `<task>.ckpt`: a task in progress: the engine's exact snapshot
//!   ([`hardsoft_core::Checkpoint`]), the rows sampled so far and the
//!   observers' state, written every `[output] checkpoint_minutes` and when
//!   a stop is asked for (SIGINT, SIGTERM).
//!
//! Every file is sealed with its length and SHA-256 and written atomically
//! (temporary file, then rename), so a file is either whole or absent, and
//! a damaged one is refused. Resuming loads finished tasks, continues those
//! in progress from their snapshot and starts the rest; every data file of
//! the result is byte-identical to an uninterrupted run's. A thermalization
//! that was interrupted is redone (it is a bounded ED run of
//! `thermalize_collisions` per particle, deterministic from the seed), as
//! is an interrupted LAMMPS/LIGGGHTS run. The folder is removed once the
//! run has written its summary.

use anyhow::{bail, Context};
use hardsoft_core::{CheckpointError, Dec, Enc};
use hardsoft_series::interrupt::hooks;
pub use hardsoft_series::interrupt::{
    check_stop, is_interrupted, request_stop, request_stop_by_signal, stop_requested, stop_signal, Interrupted,
};
use hardsoft_series::{write_atomic, Cell, Table};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static WRITTEN: AtomicU64 = AtomicU64::new(0);
use std::time::{Duration, Instant};

/// The folder of a run's checkpoint files.
pub const DIR: &str = hardsoft_series::interrupt::CHECKPOINT_DIR;
/// The run's identity: scene, name, options, build.
const RUN_FILE: &str = "run.ckpt";

fn write_sealed(path: &Path, enc: Enc) -> anyhow::Result<()> {
    write_atomic(path, &enc.seal())?;
    let n = WRITTEN.fetch_add(1, Ordering::SeqCst) + 1;
    if hooks().abort_after_checkpoints.is_some_and(|k| n >= k) {
        eprintln!("HARDSOFT_ABORT_AFTER_CHECKPOINTS: aborting after {}", path.display());
        std::process::abort();
    }
    Ok(())
}

/// The bytes of a sealed file; its frame and checksum are checked where it
/// is decoded ([`Dec::unseal`]).
fn read_sealed(path: &Path) -> anyhow::Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))
}

fn refused(path: &Path) -> impl Fn(CheckpointError) -> anyhow::Error + '_ {
    move |e| anyhow::Error::new(e).context(format!("{} is refused", path.display()))
}

/// What a run is, so that `--resume` can rebuild it and refuse a
/// checkpoint made by another build (its numbers would differ).
#[derive(Clone, Debug, PartialEq)]
pub struct RunIdentity {
    pub name: String,
    pub scene_toml: String,
    pub rerun_references: bool,
    pub break_tc_rule: bool,
    pub state: Option<PathBuf>,
    /// The frame taken from a multi-frame `state` file.
    pub frame: Option<usize>,
    pub build: String,
    /// The command that started the run (provenance of a resumed run).
    pub command_line: Vec<String>,
    /// The slice of the run's tasks this process runs (`--shard K/M`).
    pub shard: Option<crate::shard::Shard>,
    /// The shard's tasks when dealt over several runs.
    pub shard_deal: Option<crate::shard::Deal>,
}

impl RunIdentity {
    pub fn this_build() -> String {
        format!("hardsoft {} {}", env!("CARGO_PKG_VERSION"), hardsoft_series::provenance::GIT_COMMIT)
    }

    fn encode(&self) -> Enc {
        let mut e = Enc::new();
        e.str(&self.build);
        e.str(&self.name);
        e.str(&self.scene_toml);
        e.bool(self.rerun_references);
        e.bool(self.break_tc_rule);
        e.str(&self.state.as_ref().map(|p| p.display().to_string()).unwrap_or_default());
        e.strings(&self.command_line);
        let (k, m) = self.shard.map_or((0, 0), |s| (s.k, s.m));
        e.usize(k);
        e.usize(m);
        let deal = self.shard_deal.clone().unwrap_or(crate::shard::Deal { tasks: Vec::new(), holders: Vec::new() });
        e.strings(&deal.tasks);
        e.seq(&deal.holders, |e, k| e.usize(*k));
        // Last and only when given, so a checkpoint without it reads as before.
        if let Some(k) = self.frame {
            e.usize(k);
        }
        e
    }

    /// Equal as runs: the same scene, options and build (the command line
    /// may differ).
    fn same_run(&self, other: &Self) -> bool {
        let strip = |r: &Self| Self { command_line: Vec::new(), ..r.clone() };
        strip(self) == strip(other)
    }

    /// The identity stored in `out`'s checkpoint folder.
    pub fn read(out: &Path) -> anyhow::Result<Self> {
        let path = out.join(DIR).join(RUN_FILE);
        if !path.exists() {
            bail!(
                "{} holds no checkpoint ({} is missing): nothing to resume; start the run with `hardsoft run`",
                out.display(),
                path.display()
            );
        }
        Self::read_file(&path)
    }

    /// The identity kept with a finished shard's task records.
    pub fn read_shard(dir: &Path) -> anyhow::Result<Self> {
        Self::read_file(&dir.join(hardsoft_series::shard::TASKS_DIR).join(RUN_FILE))
    }

    fn read_file(path: &Path) -> anyhow::Result<Self> {
        let bytes = read_sealed(path)?;
        let mut d = Dec::unseal(&bytes).map_err(refused(path))?;
        let build = d.string().map_err(refused(path))?;
        let decoded = Self::decode_rest(&mut d, build.clone()).and_then(|id| d.finish().map(|()| id));
        match decoded {
            Ok(id) => Ok(id),
            // Another build may lay the file out otherwise: say so.
            Err(e) if build != Self::this_build() => Err(anyhow::Error::new(e).context(format!(
                "{} was written by {build}, this is {}; resume with that build, or start over with --force",
                path.display(),
                Self::this_build()
            ))),
            Err(e) => Err(refused(path)(e)),
        }
    }

    fn decode_rest(d: &mut Dec, build: String) -> Result<Self, CheckpointError> {
        let name = d.string()?;
        let scene_toml = d.string()?;
        let rerun_references = d.bool()?;
        let break_tc_rule = d.bool()?;
        let state = d.string()?;
        let command_line = d.strings()?;
        let (k, m) = (d.usize()?, d.usize()?);
        let tasks = d.strings()?;
        let holders = d.seq(8, |d| d.usize())?;
        let frame = if d.finish().is_ok() { None } else { Some(d.usize()?) };
        Ok(Self {
            name,
            scene_toml,
            rerun_references,
            break_tc_rule,
            state: (!state.is_empty()).then(|| PathBuf::from(state)),
            frame,
            build,
            command_line,
            shard: (m > 0).then_some(crate::shard::Shard { k, m }),
            shard_deal: (!tasks.is_empty()).then_some(crate::shard::Deal { tasks, holders }),
        })
    }
}

/// The checkpoint folder of one run.
#[derive(Clone, Debug)]
pub struct Checkpoints {
    out: PathBuf,
    dir: PathBuf,
    interval: Duration,
    /// Whether finished and started tasks may be taken from the folder.
    resume: bool,
    /// The run as it was started.
    pub identity: RunIdentity,
}

impl Checkpoints {
    /// Starts a run's checkpoint folder (emptying any earlier one), or, to
    /// resume, checks that it belongs to `id` and this build.
    pub fn open(out: &Path, id: &RunIdentity, minutes: f64, resume: bool) -> anyhow::Result<Self> {
        let dir = out.join(DIR);
        let identity = if resume {
            let stored = RunIdentity::read(out)?;
            if stored.build != id.build {
                bail!(
                    "the checkpoint in {} was written by {}, this is {}: a resumed run would not reproduce the \
                     uninterrupted one bit for bit; resume with that build, or start over with --force",
                    dir.display(),
                    stored.build,
                    id.build
                );
            }
            if !stored.same_run(id) {
                bail!("the checkpoint in {} is of another run (scene or options differ)", dir.display());
            }
            stored
        } else {
            if dir.exists() {
                std::fs::remove_dir_all(&dir).with_context(|| format!("cannot remove {}", dir.display()))?;
            }
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            write_sealed(&dir.join(RUN_FILE), id.encode())?;
            id.clone()
        };
        let interval = Duration::from_secs_f64(60.0 * minutes);
        Ok(Self { out: out.to_path_buf(), dir, interval, resume, identity })
    }

    pub fn out(&self) -> &Path {
        &self.out
    }

    /// The run is over (its summary is written): the folder goes.
    pub fn finish(self) -> anyhow::Result<()> {
        std::fs::remove_dir_all(&self.dir).with_context(|| format!("cannot remove {}", self.dir.display()))
    }

    /// A shard is over: its task records stay, as the shard's
    /// ([`hardsoft_series::shard::TASKS_DIR`]), for `hardsoft merge`.
    pub fn keep_for_merge(&self) -> anyhow::Result<PathBuf> {
        let kept = self.out.join(hardsoft_series::shard::TASKS_DIR);
        std::fs::rename(&self.dir, &kept)
            .with_context(|| format!("cannot rename {} to {}", self.dir.display(), kept.display()))?;
        Ok(kept)
    }

    /// Opens the records of finished tasks gathered in `out`'s checkpoint
    /// folder (by `hardsoft merge`) under the identity `id`, stored there.
    pub fn gathered(out: &Path, id: &RunIdentity) -> anyhow::Result<Self> {
        let dir = out.join(DIR);
        write_sealed(&dir.join(RUN_FILE), id.encode())?;
        Self::open(out, id, 0.0, true)
    }

    pub fn task(&self, key: &str) -> Task {
        Task {
            done: self.dir.join(format!("{key}.done")),
            progress: self.dir.join(format!("{key}.ckpt")),
            out: self.out.clone(),
            interval: self.interval,
            last: Instant::now(),
            resume: self.resume,
        }
    }
}

/// One task's checkpoint files.
#[derive(Debug)]
pub struct Task {
    done: PathBuf,
    progress: PathBuf,
    out: PathBuf,
    interval: Duration,
    last: Instant,
    resume: bool,
}

impl Task {
    /// The finished task's record, read by `f`, when resuming one.
    pub fn finished<T>(&self, f: impl FnOnce(&mut Dec) -> Result<T, CheckpointError>) -> anyhow::Result<Option<T>> {
        self.resumed(&self.done, f)
    }

    /// The snapshot of the task in progress, read by `f`, when resuming one.
    pub fn in_progress<T>(&self, f: impl FnOnce(&mut Dec) -> Result<T, CheckpointError>) -> anyhow::Result<Option<T>> {
        self.resumed(&self.progress, f)
    }

    /// The file at `path` read by `f` (every byte of it), when resuming
    /// and the file is there.
    fn resumed<T>(
        &self,
        path: &Path,
        f: impl FnOnce(&mut Dec) -> Result<T, CheckpointError>,
    ) -> anyhow::Result<Option<T>> {
        if !(self.resume && path.exists()) {
            return Ok(None);
        }
        let bytes = read_sealed(path)?;
        let mut d = Dec::unseal(&bytes).map_err(refused(path))?;
        let v = f(&mut d).map_err(refused(path))?;
        d.finish().map_err(refused(path))?;
        Ok(Some(v))
    }

    /// `Err(Interrupted)` once a stop was asked for (before starting).
    pub fn check_stop(&self) -> anyhow::Result<()> {
        check_stop(&self.out)
    }

    /// Records the outcome; the snapshot in progress is no longer needed.
    pub fn complete(&self, record: Enc) -> anyhow::Result<()> {
        write_sealed(&self.done, record)?;
        let _ = std::fs::remove_file(&self.progress);
        Ok(())
    }

    /// Between two chunks of work: writes `snapshot()` when the interval
    /// has passed or a stop was asked for, and then stops the task.
    pub fn poll(&mut self, snapshot: impl FnOnce() -> Enc) -> anyhow::Result<()> {
        let stop = stop_requested();
        if stop || self.last.elapsed() >= self.interval {
            write_sealed(&self.progress, snapshot())?;
            self.last = Instant::now();
        }
        if stop {
            return Err(Interrupted { dir: self.out.clone() }.into());
        }
        Ok(())
    }
}

/// The encoding of a table in a checkpoint: typed cells (a tag, then the
/// value). A table in another encoding is refused.
const TABLE_FORMAT: u8 = 2;

pub fn save_table(e: &mut Enc, t: &Table) {
    e.u8(TABLE_FORMAT);
    e.strings(&t.header);
    e.seq(&t.rows, |e, r| save_row(e, r));
}

pub fn load_table(d: &mut Dec) -> Result<Table, CheckpointError> {
    let format = d.u8()?;
    if format != TABLE_FORMAT {
        return Err(CheckpointError::Invalid(format!("a table in encoding {format}, not {TABLE_FORMAT}")));
    }
    let header = d.strings()?;
    let rows = d.seq(8, load_row)?;
    if rows.iter().any(|r| r.len() != header.len()) {
        return Err(CheckpointError::Invalid("a table row of the wrong width".into()));
    }
    Ok(Table { header, rows })
}

/// One table row: per cell a tag (0 missing, 1 float, 2 count, 3 text,
/// 4 yes/no) and
/// its value, exact.
pub fn save_row(e: &mut Enc, row: &[Cell]) {
    e.seq(row, |e, c| match c {
        Cell::Missing => e.u8(0),
        Cell::Num(x) => {
            e.u8(1);
            e.f64(*x);
        }
        Cell::Int(n) => {
            e.u8(2);
            e.u64(*n);
        }
        Cell::Text(s) => {
            e.u8(3);
            e.str(s);
        }
        Cell::Bool(b) => {
            e.u8(4);
            e.bool(*b);
        }
    });
}

pub fn load_row(d: &mut Dec) -> Result<Vec<Cell>, CheckpointError> {
    d.seq(1, |d| {
        Ok(match d.u8()? {
            0 => Cell::Missing,
            1 => Cell::Num(d.f64()?),
            2 => Cell::Int(d.u64()?),
            3 => Cell::Text(d.string()?),
            4 => Cell::Bool(d.bool()?),
            tag => return Err(CheckpointError::Invalid(format!("a table cell of kind {tag}"))),
        })
    })
}
