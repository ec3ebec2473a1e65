//! One command at a time in a folder: a lock file holding the process id,
//! taken atomically (created only if absent) and removed on every way out
//! (its guard's `Drop`, and [`release_all`] before a forced exit). A lock
//! left by a process that no longer exists (killed, power cut) is stale
//! and taken over.

use crate::refusal::refuse;
use anyhow::Context;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The lock file in a folder in use.
pub const LOCK_FILE: &str = ".hardsoft.lock";

/// Every lock this process holds, for [`release_all`].
static HELD: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// A held lock of a folder; dropping it releases the folder.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    /// False when this process held the folder already (an outer command
    /// locked it): the outer guard releases it.
    owned: bool,
}

/// Who holds a lock file.
enum Holder {
    ThisProcess,
    Alive(u32),
    /// Gone (or never finished writing its id): the lock is stale.
    Stale,
}

impl FolderLock {
    /// Locks `dir` (creating it) for this process, or says which process
    /// has it.
    pub fn take(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let path = dir.join(LOCK_FILE);
        // Twice at most: a stale lock is removed once, then taken.
        for _ in 0..3 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    HELD.lock().unwrap_or_else(|e| e.into_inner()).push(path.clone());
                    let lock = Self { path, owned: true };
                    writeln!(f, "{}", std::process::id())
                        .and_then(|()| f.sync_all())
                        .with_context(|| format!("cannot write the lock file {}", lock.path.display()))?;
                    return Ok(lock);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => match holder(&path) {
                    Holder::ThisProcess => return Ok(Self { path, owned: false }),
                    Holder::Alive(pid) => {
                        return Err(refuse(format!(
                            "{} is in use by process {pid} (lock file {}): wait for it to end, or choose another \
                             folder",
                            dir.display(),
                            path.display()
                        )))
                    }
                    Holder::Stale => {
                        let _ = std::fs::remove_file(&path);
                    }
                },
                Err(e) => {
                    return Err(anyhow::Error::new(e).context(format!("cannot create the lock file {}", path.display())))
                }
            }
        }
        anyhow::bail!("cannot take the lock file {}: it keeps coming back", path.display())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        if self.owned {
            let _ = std::fs::remove_file(&self.path);
            HELD.lock().unwrap_or_else(|e| e.into_inner()).retain(|p| p != &self.path);
        }
    }
}

/// Removes every lock file this process holds: for an exit that skips the
/// guards' `Drop` (a second signal ends the process at once).
pub fn release_all() {
    for p in HELD.lock().unwrap_or_else(|e| e.into_inner()).drain(..) {
        let _ = std::fs::remove_file(p);
    }
}

fn holder(path: &Path) -> Holder {
    let read = || std::fs::read_to_string(path).ok().and_then(|t| t.trim().parse::<u32>().ok());
    // An empty file: its process is between creating and writing it.
    let pid = read().or_else(|| {
        std::thread::sleep(std::time::Duration::from_millis(100));
        read()
    });
    match pid {
        None => Holder::Stale,
        Some(pid) if pid == std::process::id() => Holder::ThisProcess,
        Some(pid) if process_exists(pid) => Holder::Alive(pid),
        Some(_) => Holder::Stale,
    }
}

/// Whether process `pid` exists. Where `/proc` is missing every holder
/// counts as alive: a stale lock is then removed by hand.
fn process_exists(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lock_is_exclusive_released_on_drop_and_a_dead_holder_is_stale() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        let lock = FolderLock::take(&run).unwrap();
        let file = run.join(LOCK_FILE);
        assert_eq!(std::fs::read_to_string(&file).unwrap().trim(), std::process::id().to_string());
        // The same process again: allowed, and the inner guard keeps the file.
        drop(FolderLock::take(&run).unwrap());
        assert!(file.is_file());
        drop(lock);
        assert!(!file.exists(), "released on drop");
        // Another live process (pid 1 always exists) holds it.
        std::fs::write(&file, "1\n").unwrap();
        let e = FolderLock::take(&run).unwrap_err();
        assert!(format!("{e:#}").contains("in use by process 1"), "{e:#}");
        assert!(crate::refusal::is_bad_input(&e));
        // A process id that cannot exist (above the kernel's pid_max of 2^22).
        std::fs::write(&file, "4194305\n").unwrap();
        let lock = FolderLock::take(&run).unwrap();
        assert_eq!(std::fs::read_to_string(&file).unwrap().trim(), std::process::id().to_string());
        drop(lock);
        release_all();
        assert!(!file.exists());
    }
}
