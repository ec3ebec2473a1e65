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

use crate::output::{write_atomic, Table};
use anyhow::{bail, Context};
use hardsoft_core::{CheckpointError, Dec, Enc};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The folder of a run's checkpoint files.
pub const DIR: &str = "checkpoint";
/// The run's identity: scene, name, options, build.
const RUN_FILE: &str = "run.ckpt";

static STOP: AtomicBool = AtomicBool::new(false);
static POLLS: AtomicU64 = AtomicU64::new(0);
static WRITTEN: AtomicU64 = AtomicU64::new(0);

/// The run stopped on request after writing its checkpoint.
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted: the checkpoint is in {}; continue with `hardsoft run --resume {}`",
    dir.join(DIR).display(),
    dir.display()
)]
pub struct Interrupted {
    pub dir: PathBuf,
}

/// Whether `err` (anywhere in its chain) is a stop on request.
pub fn is_interrupted(err: &anyhow::Error) -> bool {
    err.chain().any(|e| e.is::<Interrupted>())
}

extern "C" fn on_signal(_: libc::c_int) {
    // A second signal ends the process at once (nothing else here is
    // async-signal-safe but the atomic and `_exit`).
    if STOP.swap(true, Ordering::SeqCst) {
        unsafe { libc::_exit(130) };
    }
}

/// SIGINT and SIGTERM ask running tasks to write their checkpoint and stop.
pub fn install_signal_handlers() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Test hooks, read once from the environment: `HARDSOFT_STOP_AFTER_POLLS=k`
/// acts as a signal at the k-th check of the run (during thermalization,
/// an engine run or between tasks); `HARDSOFT_ABORT_AFTER_CHECKPOINTS=k`
/// aborts the process right after the k-th checkpoint file, as a power cut
/// or `kill -9` would.
struct Hooks {
    stop_after_polls: Option<u64>,
    abort_after_checkpoints: Option<u64>,
}

fn hooks() -> &'static Hooks {
    static H: OnceLock<Hooks> = OnceLock::new();
    H.get_or_init(|| {
        let var = |k: &str| std::env::var(k).ok().and_then(|v| v.parse().ok());
        Hooks {
            stop_after_polls: var("HARDSOFT_STOP_AFTER_POLLS"),
            abort_after_checkpoints: var("HARDSOFT_ABORT_AFTER_CHECKPOINTS"),
        }
    })
}

/// Whether a stop was asked for; counts as one check for the test hook.
pub fn stop_requested() -> bool {
    let polls = POLLS.fetch_add(1, Ordering::Relaxed) + 1;
    if hooks().stop_after_polls.is_some_and(|k| polls >= k) {
        request_stop();
    }
    STOP.load(Ordering::SeqCst)
}

/// `Err(Interrupted)` once a stop was asked for.
pub fn check_stop(out: &Path) -> anyhow::Result<()> {
    if stop_requested() {
        return Err(Interrupted { dir: out.to_path_buf() }.into());
    }
    Ok(())
}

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
    pub build: String,
    /// The command that started the run (provenance of a resumed run).
    pub command_line: Vec<String>,
}

impl RunIdentity {
    pub fn this_build() -> String {
        format!("hardsoft {} {}", env!("CARGO_PKG_VERSION"), env!("HARDSOFT_GIT_COMMIT"))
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
        let bytes = read_sealed(&path)?;
        let mut d = Dec::unseal(&bytes).map_err(refused(&path))?;
        let err = refused(&path);
        let build = d.string().map_err(&err)?;
        let name = d.string().map_err(&err)?;
        let scene_toml = d.string().map_err(&err)?;
        let rerun_references = d.bool().map_err(&err)?;
        let break_tc_rule = d.bool().map_err(&err)?;
        let state = d.string().map_err(&err)?;
        let command_line = d.strings().map_err(&err)?;
        d.finish().map_err(&err)?;
        Ok(Self {
            name,
            scene_toml,
            rerun_references,
            break_tc_rule,
            state: (!state.is_empty()).then(|| PathBuf::from(state)),
            build,
            command_line,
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
    /// The finished task's record, when resuming one.
    pub fn finished(&self) -> anyhow::Result<Option<Vec<u8>>> {
        if !(self.resume && self.done.exists()) {
            return Ok(None);
        }
        read_sealed(&self.done).map(Some)
    }

    /// The snapshot of the task in progress, when resuming one.
    pub fn in_progress(&self) -> anyhow::Result<Option<Vec<u8>>> {
        if !(self.resume && self.progress.exists()) {
            return Ok(None);
        }
        read_sealed(&self.progress).map(Some)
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

    /// Reads the record of a finished task.
    pub fn decode_done<T>(
        &self,
        bytes: &[u8],
        f: impl FnOnce(&mut Dec) -> Result<T, CheckpointError>,
    ) -> anyhow::Result<T> {
        decode_at(&self.done, bytes, f)
    }

    /// Reads the snapshot of a task in progress.
    pub fn decode_progress<T>(
        &self,
        bytes: &[u8],
        f: impl FnOnce(&mut Dec) -> Result<T, CheckpointError>,
    ) -> anyhow::Result<T> {
        decode_at(&self.progress, bytes, f)
    }
}

fn decode_at<T>(
    path: &Path,
    bytes: &[u8],
    f: impl FnOnce(&mut Dec) -> Result<T, CheckpointError>,
) -> anyhow::Result<T> {
    let mut d = Dec::unseal(bytes).map_err(refused(path))?;
    let v = f(&mut d).map_err(refused(path))?;
    d.finish().map_err(refused(path))?;
    Ok(v)
}

pub fn save_table(e: &mut Enc, t: &Table) {
    e.strings(&t.header);
    e.seq(&t.rows, |e, r| e.strings(r));
}

pub fn load_table(d: &mut Dec) -> Result<Table, CheckpointError> {
    let header = d.strings()?;
    let rows = d.seq(8, |d| d.strings())?;
    if rows.iter().any(|r| r.len() != header.len()) {
        return Err(CheckpointError::Invalid("a table row of the wrong width".into()));
    }
    Ok(Table { header, rows })
}
