//! Stopping a run on request (SIGINT, SIGTERM, or the test hooks): every
//! long loop polls [`stop_requested`] and leaves with [`Interrupted`]. The
//! signals themselves are caught by the program (`src/main.rs`), which
//! calls [`request_stop_by_signal`]; no library installs a handler.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};
use std::sync::OnceLock;

/// The folder of a run's checkpoint files.
pub const CHECKPOINT_DIR: &str = "checkpoint";

static STOP: AtomicBool = AtomicBool::new(false);
static POLLS: AtomicU64 = AtomicU64::new(0);

/// The run stopped on request after writing its checkpoint.
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted: the checkpoint is in {}; continue with `hardsoft run --resume {}`",
    dir.join(CHECKPOINT_DIR).display(),
    dir.display()
)]
pub struct Interrupted {
    pub dir: PathBuf,
}

/// Whether `err` (anywhere in its chain) is a stop on request.
pub fn is_interrupted(err: &anyhow::Error) -> bool {
    err.chain().any(|e| e.is::<Interrupted>())
}

/// The signal that asked for the stop (0: none, or a test hook).
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// A stop asked for by `signal` (SIGINT, SIGTERM): the program's signal
/// handling calls this; the exit status is 128 + the signal's number.
pub fn request_stop_by_signal(signal: i32) {
    let _ = SIGNAL.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
    request_stop();
}

/// The signal that asked for the stop, if one did.
pub fn stop_signal() -> Option<i32> {
    Some(SIGNAL.load(Ordering::SeqCst)).filter(|&s| s != 0)
}

pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Withdraws a stop request, so that the next run goes on: for a process
/// that outlives one interrupted run (the Python package, after Ctrl-C).
pub fn clear_stop() {
    SIGNAL.store(0, Ordering::SeqCst);
    STOP.store(false, Ordering::SeqCst);
}

/// Test hooks, read once from the environment: `HARDSOFT_STOP_AFTER_POLLS=k`
/// acts as a signal at the k-th check of the run (during thermalization,
/// an engine run or between tasks); `HARDSOFT_ABORT_AFTER_CHECKPOINTS=k`
/// aborts the process right after the k-th checkpoint file, as a power cut
/// or `kill -9` would.
pub struct Hooks {
    pub stop_after_polls: Option<u64>,
    pub abort_after_checkpoints: Option<u64>,
}

pub fn hooks() -> &'static Hooks {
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
