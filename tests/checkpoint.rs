//! Checkpoint and resume: a run stopped anywhere — in the
//! thermalization, inside an engine run, between tasks, by a signal, or by
//! a crash right after a checkpoint was written — and resumed gives data
//! files byte-identical to an uninterrupted run's (timing fields in
//! summary.json and provenance.json excepted). Damaged checkpoint files are
//! refused.
//!
//! The stops come from test hooks of the program: `HARDSOFT_STOP_AFTER_POLLS`
//! acts as a SIGINT at the k-th check, `HARDSOFT_ABORT_AFTER_CHECKPOINTS`
//! aborts the process after the k-th checkpoint file.

mod common;

use common::{hardsoft_with, text};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// ED and MD from shared states, two replicas, a two-case sweep, and a
/// trajectory per engine, replica and case.
fn both() -> String {
    common::ed_md(400, 11, 2.0, 40, "trajectory = { every_tau = 0.25 }\n")
}

/// [`both`] with the contact statistics, which the checkpoints carry.
fn contacts() -> String {
    common::ed_md(400, 11, 2.0, 40, "[observe]\ncontacts = true\n")
}

/// 2D clusters and snapshots (xyz and PNG).
fn clusters() -> String {
    common::clusters_2d(2500, 3, 20.0, "[1, 10, 20]")
}

/// A folder with the scene file, in which runs go to `run/`.
fn workspace(scene: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.toml"), scene).unwrap();
    dir
}

fn start(dir: &Path, env: &[(&str, String)]) -> Output {
    hardsoft_with(dir, &["run", "scene.toml", "--out", "run", "--quiet"], env)
}

fn resume(dir: &Path, env: &[(&str, String)]) -> Output {
    hardsoft_with(dir, &["run", "--resume", "run", "--quiet"], env)
}

/// The run folders `full` and `other` hold the same run, timing fields,
/// the machine's CPU and SIMD path (a resuming machine may differ) and the
/// record of the resumption apart.
fn assert_same_run(full: &Path, other: &Path, what: &str) {
    let compared = common::assert_same_folders(full, other, what, &["resumed_with", "cpu", "simd"]);
    assert!(compared >= 4, "{what}: only {compared} data files compared");
}

/// The uninterrupted run of `scene`.
fn reference(scene: &str) -> tempfile::TempDir {
    let dir = workspace(scene);
    let o = start(dir.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!dir.path().join("run/checkpoint").exists(), "a finished run leaves no checkpoint");
    dir
}

/// Stops at the k-th check for k = 1, 3, 5, 7, 10, … (about 1.15× apart)
/// until a run finishes unstopped; each stopped run is resumed and
/// compared. At least `in_engine` of the stops must fall inside an engine
/// run (its snapshot was written), the rest in thermalizations or between
/// tasks.
fn stop_anywhere(scene: &str, in_engine: usize) {
    let full = reference(scene);
    let mut k = 1u64;
    let (mut stopped, mut inside) = (0, 0);
    loop {
        let dir = workspace(scene);
        let o = start(dir.path(), &[("HARDSOFT_STOP_AFTER_POLLS", k.to_string())]);
        if o.status.success() {
            break;
        }
        assert_eq!(o.status.code(), Some(130), "k = {k}: {}", text(&o));
        assert!(text(&o).contains("hardsoft run --resume run"), "the message says how to go on: {}", text(&o));
        if engine_snapshot(dir.path()).is_some() {
            inside += 1;
        }
        let r = resume(dir.path(), &[]);
        assert!(r.status.success(), "k = {k}: {}", text(&r));
        assert_same_run(&full.path().join("run"), &dir.path().join("run"), &format!("stopped at check {k}"));
        stopped += 1;
        k = (k as f64 * 1.15).ceil() as u64 + 1;
    }
    assert!(stopped >= 10 && inside >= in_engine, "{stopped} stops, {inside} inside an engine run");
}

#[test]
fn ed_and_md_stopped_anywhere_resume_to_the_same_files() {
    stop_anywhere(&both(), 5);
}

#[test]
fn clusters_and_snapshots_stopped_anywhere_resume_to_the_same_files() {
    stop_anywhere(&clusters(), 3);
}

#[test]
fn contact_statistics_stopped_anywhere_resume_to_the_same_files() {
    stop_anywhere(&contacts(), 5);
}

#[test]
fn contact_statistics_of_the_replicas_are_summed() {
    let run = reference(&contacts());
    let case = run.path().join("run/tau_c0=0.05");
    for engine in ["ed", "md"] {
        let file = format!("contacts-{engine}.csv");
        let read = |dir: &Path| hardsoft_series::Table::read(&dir.join(&file)).unwrap();
        let (sum, a, b) = (read(&case), read(&case.join("replicas/0")), read(&case.join("replicas/1")));
        assert_eq!(sum.header, ["quantity", "bin_lo", "bin_hi", "count"]);
        assert!(sum.rows.len() > 60 && sum.rows.len() == a.rows.len());
        let count = |t: &hardsoft_series::Table, r: usize| t.rows[r][3].as_f64().unwrap();
        assert!((0..sum.rows.len()).all(|r| count(&sum, r) == count(&a, r) + count(&b, r)), "{engine}");
        let total: f64 = (0..sum.rows.len()).map(|r| count(&sum, r)).sum();
        assert!(total > 1000.0, "{engine}: {total} counted");
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(case.join("summary.json")).unwrap()).unwrap();
        let figures = &summary["engines"][engine]["contacts"]["intercollision_time"];
        assert!(figures["mean_over_tc"].as_f64().unwrap() > 1.0, "{engine}: {figures}");
    }
    // Scenes without the key write no such file.
    let plain = reference(&both());
    assert!(!plain.path().join("run/tau_c0=0.05/contacts-ed.csv").exists());
}

#[test]
fn a_run_stopped_again_and_again_still_resumes_to_the_same_files() {
    let full = reference(&both());
    let dir = workspace(&both());
    // The first process stops after its two thermalizations (100 checks
    // each), every later one after 40 checks, so each makes some progress.
    let mut o = start(dir.path(), &[("HARDSOFT_STOP_AFTER_POLLS", "250".to_string())]);
    let mut rounds = 0;
    while !o.status.success() {
        assert_eq!(o.status.code(), Some(130), "{}", text(&o));
        rounds += 1;
        assert!(rounds < 200, "no progress");
        o = resume(dir.path(), &[("HARDSOFT_STOP_AFTER_POLLS", "40".to_string())]);
    }
    assert!(rounds >= 3, "only {rounds} interruptions");
    assert_same_run(&full.path().join("run"), &dir.path().join("run"), "stopped every 300 checks");
}

#[test]
fn a_crash_right_after_any_periodic_checkpoint_resumes_to_the_same_files() {
    // A checkpoint at every check (0.6 ms interval), then a crash after the
    // k-th file, as `kill -9` or a power cut would leave it.
    let scene = both().replace("samples = 40", "samples = 40\ncheckpoint_minutes = 1e-5");
    let full = reference(&scene);
    let mut k = 1u64;
    let mut crashed = 0;
    loop {
        let dir = workspace(&scene);
        let o = start(dir.path(), &[("HARDSOFT_ABORT_AFTER_CHECKPOINTS", k.to_string())]);
        if o.status.success() {
            break;
        }
        assert!(o.status.code().is_none(), "k = {k}: the process should have aborted: {}", text(&o));
        let r = resume(dir.path(), &[]);
        assert!(r.status.success(), "k = {k}: {}", text(&r));
        assert_same_run(&full.path().join("run"), &dir.path().join("run"), &format!("crash after checkpoint {k}"));
        crashed += 1;
        k = k * 3 + 1;
    }
    assert!(crashed >= 5, "only {crashed} crash points exercised");
}

#[test]
fn sigterm_writes_a_checkpoint_and_the_run_resumes_to_the_same_files() {
    // Long enough to be caught inside the ED run.
    let scene = common::clusters_2d(4900, 3, 200.0, "[1, 10, 20]");
    let full = reference(&scene);
    let dir = workspace(&scene);
    let child = Command::new(env!("CARGO_BIN_EXE_hardsoft"))
        .current_dir(dir.path())
        .args(["run", "scene.toml", "--out", "run", "--quiet"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once the initial state is done, the engine is running.
    let done = dir.path().join("run/checkpoint/state-0.done");
    let t0 = std::time::Instant::now();
    while !done.exists() {
        assert!(t0.elapsed().as_secs() < 120, "the run did not get past its initial state");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let killed = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", text(&o));
    assert!(dir.path().join("run/checkpoint/0-0-ed.ckpt").is_file(), "the engine's snapshot is written");
    // The rows so far are flushed to the series.
    let rows = std::fs::read_to_string(dir.path().join("run/ed.csv")).unwrap().lines().count();
    assert!(rows >= 2, "{rows} lines in the flushed ed.csv");
    let r = resume(dir.path(), &[]);
    assert!(r.status.success(), "{}", text(&r));
    assert_same_run(&full.path().join("run"), &dir.path().join("run"), "SIGTERM");
}

/// A run stopped inside its ED engine (the snapshot file exists).
fn stopped_in_engine(scene: &str) -> tempfile::TempDir {
    for k in (100u64..400).step_by(7) {
        let dir = workspace(scene);
        let o = start(dir.path(), &[("HARDSOFT_STOP_AFTER_POLLS", k.to_string())]);
        assert_eq!(o.status.code(), Some(130), "the run ended before a stop inside the engine: {}", text(&o));
        if engine_snapshot(dir.path()).is_some() {
            return dir;
        }
    }
    panic!("no stop fell inside the engine run");
}

/// The snapshot of an engine run in progress, if one was written.
fn engine_snapshot(dir: &Path) -> Option<PathBuf> {
    std::fs::read_dir(dir.join("run/checkpoint"))
        .ok()?
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "ckpt") && !p.ends_with("run.ckpt"))
}

#[test]
fn a_damaged_checkpoint_is_refused_and_left_in_place() {
    for damage in ["truncate", "flip"] {
        let dir = stopped_in_engine(&clusters());
        let snap = engine_snapshot(dir.path()).unwrap();
        let mut bytes = std::fs::read(&snap).unwrap();
        match damage {
            "truncate" => bytes.truncate(bytes.len() - 100),
            _ => {
                let mid = bytes.len() / 2;
                bytes[mid] ^= 0x10;
            }
        }
        std::fs::write(&snap, &bytes).unwrap();
        let r = resume(dir.path(), &[]);
        assert!(!r.status.success(), "{damage}: a damaged checkpoint was accepted");
        let msg = text(&r);
        assert!(msg.contains("is refused") && msg.contains(snap.file_name().unwrap().to_str().unwrap()), "{msg}");
        assert!(msg.contains(if damage == "truncate" { "truncated" } else { "checksum" }), "{msg}");
        assert!(snap.is_file(), "the damaged file is kept for inspection");
        assert!(!dir.path().join("run/summary.json").exists());
    }
}

#[test]
fn a_changed_initial_state_file_is_refused_on_resume() {
    let dir = stopped_in_engine(&clusters());
    let state = dir.path().join("run/initial_state.txt");
    let mut text_state = std::fs::read_to_string(&state).unwrap();
    text_state.push('\n');
    std::fs::write(&state, text_state).unwrap();
    let r = resume(dir.path(), &[]);
    assert!(!r.status.success());
    assert!(text(&r).contains("SHA-256") && text(&r).contains("initial_state.txt"), "{}", text(&r));
}

#[test]
fn resume_and_restart_say_what_the_folder_holds() {
    let dir = stopped_in_engine(&clusters());
    // Starting over into the interrupted run's folder needs --force.
    let o = start(dir.path(), &[]);
    assert!(!o.status.success());
    assert!(text(&o).contains("interrupted run") && text(&o).contains("--resume"), "{}", text(&o));
    let r = resume(dir.path(), &[]);
    assert!(r.status.success(), "{}", text(&r));
    // Finished: nothing to resume.
    let again = resume(dir.path(), &[]);
    assert!(!again.status.success());
    assert!(text(&again).contains("finished run"), "{}", text(&again));
    // No checkpoint at all.
    let empty = tempfile::tempdir().unwrap();
    std::fs::create_dir(empty.path().join("run")).unwrap();
    let none = resume(empty.path(), &[]);
    assert!(!none.status.success());
    assert!(text(&none).contains("holds no checkpoint"), "{}", text(&none));
    // --force starts over, and the provenance keeps the first command.
    let dir = stopped_in_engine(&clusters());
    let o = common::hardsoft(dir.path(), &["run", "scene.toml", "--out", "run", "--quiet", "--force"]);
    assert!(o.status.success(), "{}", text(&o));
    let p: Value = serde_json::from_slice(&std::fs::read(dir.path().join("run/provenance.json")).unwrap()).unwrap();
    assert!(p.get("resumed_with").is_none());
}
