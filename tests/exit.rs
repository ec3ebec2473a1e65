//! The command-line conventions: exit statuses (docs/manual.md#exit-status),
//! signals, progress lines off a terminal, the folder lock, `--set`,
//! `scenes --print` and `--version`.
mod common;

use common::{hardsoft, hardsoft_with, text};
use std::io::BufRead;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// 3D, N = 300, ED with TC to τ = 2: under a second.
fn small() -> String {
    common::scene(
        3,
        300,
        0.25,
        0.9,
        4,
        "[init]\nthermalize_collisions = 20\n[stop]\ntau = 2.0\n[ed]\ntau_c0 = 0.1\n[output]\nsamples = 30\n",
    )
}

/// 3D at r = 0.5, ED and MD at τ_c(0) = 0.01: the report's check of the
/// paper's finding (ED further above E_τ than MD at the same t_c) fails, a
/// finding of the report: at so short a contact time the two peaks differ
/// by −0.012 against the 0.10 that 3 standard errors of 2 replicas ask.
/// (The ED-against-J check does not apply at r = 0.5: the measured error
/// behind it is for r = 0.99.)
fn strong_dissipation() -> String {
    common::scene(
        3,
        300,
        0.25,
        0.5,
        4,
        "engines = [\"ed\", \"md\"]\nreplicas = 2\n[init]\nthermalize_collisions = 20\n[stop]\ntau = 1.0\n\
         [ed]\ntau_c0 = 0.01\n[md]\ntau_c0 = 0.01\nsteps_per_contact = 20\n[output]\nsamples = 20\n",
    )
}

/// 2D, ν = 0.5, r = 0.2 without TC: the ED's collapse guard stops it at
/// t ≈ 0.6 (the stress row ed-collapse-no-tc).
const COLLAPSE: &str = "dim = 2\nparticles = 400\nvolume_fraction = 0.5\nrestitution = 0.2\n[init]\n\
                        thermalize_collisions = 20\n[stop]\ntau = 1000.0\n";

/// Long enough (several seconds) to be caught inside its ED run.
fn long_run() -> String {
    common::clusters_2d(4900, 3, 200.0, "[1, 10, 20]")
}

/// Starts `run scene.toml --out run` in `dir`, waits until its engine is
/// running, sends `signal` and returns the exit status.
fn signalled(dir: &Path, signal: &str) -> Option<i32> {
    let child = Command::new(env!("CARGO_BIN_EXE_hardsoft"))
        .current_dir(dir)
        .args(["run", "long.toml", "--out", "run", "--quiet"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let done = dir.join("run/checkpoint/state-0.done");
    let t0 = Instant::now();
    while !done.exists() {
        assert!(t0.elapsed().as_secs() < 120, "the run did not get past its initial state");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    let sent = Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
    assert!(sent.success());
    let o = child.wait_with_output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume run"), "{}", text(&o));
    assert!(dir.join("run/checkpoint/0-0-ed.ckpt").is_file(), "{signal}: the engine's snapshot is written first");
    assert!(!dir.join("run/.hardsoft.lock").exists(), "{signal}: the lock is released");
    o.status.code()
}

/// A row of the exit-status table: what, the arguments, the environment,
/// the status and a fragment of what the command says.
type Row<'a> = (&'a str, &'a [&'a str], &'a [(&'a str, String)], i32, &'a str);

#[test]
fn each_exit_status_says_what_ended_the_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("small.toml"), small()).unwrap();
    std::fs::write(d.join("bad.toml"), small().replace("restitution = 0.9", "restitution = 1.5")).unwrap();
    std::fs::write(d.join("strong.toml"), strong_dissipation()).unwrap();
    std::fs::write(d.join("collapse.toml"), COLLAPSE).unwrap();
    std::fs::write(d.join("long.toml"), long_run()).unwrap();
    std::fs::write(d.join("a-file"), "").unwrap();
    std::fs::create_dir_all(d.join("busy")).unwrap();
    // Process 1 always exists: the folder is in use.
    std::fs::write(d.join("busy/.hardsoft.lock"), "1\n").unwrap();
    let stop_hook = [("HARDSOFT_STOP_AFTER_POLLS", "5".to_string())];
    let table: [Row; 12] = [
        ("a run", &["run", "small.toml", "--out", "ok", "--quiet"], &[], 0, "run written to ok"),
        (
            "a failed check, --strict",
            &["report", "strong.toml", "--out", "rep", "--quiet", "--strict"],
            &[],
            1,
            "1 failed",
        ),
        ("the same check, a finding", &["report", "rep/runs/strong", "--quiet"], &[], 0, "1 failed"),
        ("a bad scene", &["run", "bad.toml", "--quiet"], &[], 2, "`restitution = 1.5` must lie in [0, 1]"),
        ("a bad --set", &["run", "small.toml", "--set", "restitution=1.5"], &[], 2, "`restitution = 1.5` must lie"),
        ("an unknown option", &["run", "small.toml", "--no-such-option"], &[], 2, "--no-such-option"),
        ("a bad value", &["validate", "--suite", "nightly"], &[], 2, "[possible values: ci, full, stress]"),
        ("a folder in use", &["run", "small.toml", "--out", "busy", "--quiet"], &[], 2, "busy is in use by process 1"),
        ("a guard", &["run", "collapse.toml", "--out", "col", "--quiet"], &[], 3, "inelastic collapse"),
        ("an I/O error", &["run", "small.toml", "--out", "a-file/run", "--quiet"], &[], 4, "cannot create a-file/run"),
        ("a stop on request", &["run", "small.toml", "--out", "hook", "--quiet"], &stop_hook, 130, "--resume hook"),
        ("nothing to resume", &["run", "--resume", "ok"], &[], 2, "finished run"),
    ];
    for (what, args, env, status, says) in table {
        let o = hardsoft_with(d, args, env);
        assert_eq!(o.status.code(), Some(status), "{what}: {args:?}\n{}", text(&o));
        assert!(text(&o).contains(says), "{what}: `{says}` missing from\n{}", text(&o));
    }
    assert!(d.join("busy/.hardsoft.lock").is_file(), "another process's lock is left alone");
    // 128 + the signal, after the checkpoint.
    assert_eq!(signalled(d, "-INT"), Some(130));
    std::fs::remove_dir_all(d.join("run")).unwrap();
    assert_eq!(signalled(d, "-TERM"), Some(143));
    // --help lists them.
    let help = String::from_utf8(hardsoft(d, &["--help"]).stdout).unwrap();
    for line in ["Exit status:", "3    a run stopped by a guard", "143  stopped by SIGTERM"] {
        assert!(help.contains(line), "--help lacks `{line}`");
    }
}

#[test]
fn a_stale_lock_is_taken_over_and_released() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("small.toml"), small()).unwrap();
    std::fs::create_dir_all(dir.path().join("r")).unwrap();
    // Above the kernel's largest process id (2^22): no such process.
    std::fs::write(dir.path().join("r/.hardsoft.lock"), "4194305\n").unwrap();
    let o = hardsoft(dir.path(), &["run", "small.toml", "--out", "r", "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!dir.path().join("r/.hardsoft.lock").exists());
    assert!(dir.path().join("r/summary.json").is_file());
}

/// 2D, N = 20000, ED to τ = 300: about 4 s on one core (8 s when the
/// machine is shared), of which 3.5 s in the engine.
fn progress_run() -> String {
    common::scene(
        2,
        20000,
        0.25,
        0.8,
        3,
        "engines = [\"ed\"]\n[init]\nthermalize_collisions = 20\n[stop]\ntau = 300.0\n[ed]\ntau_c0 = 0.01\n\
         [output]\nsamples = 60\n",
    )
}

/// The progress interval of the test: short enough that the engine's part
/// of the run (about 1.5 s on a quiet machine, 4 s on a shared one) spans
/// several intervals on any machine.
const INTERVAL: f64 = 0.3;

/// Off a terminal a run prints a progress line per task at the interval;
/// `--quiet` silences them.
#[test]
fn piped_runs_print_progress_lines_at_the_interval() {
    let every = INTERVAL.to_string();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("long.toml"), progress_run()).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hardsoft"))
        .current_dir(dir.path())
        .args(["run", "long.toml", "--out", "run", "--progress-every", &every])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let mut lines = Vec::new();
    for line in std::io::BufReader::new(child.stderr.take().unwrap()).lines() {
        lines.push((t0.elapsed().as_secs_f64(), line.unwrap()));
    }
    let total = t0.elapsed().as_secs_f64();
    assert!(child.wait().unwrap().success(), "{lines:?}");
    let ed: Vec<&(f64, String)> = lines.iter().filter(|(_, l)| l.starts_with("hardsoft: run ed: tau=")).collect();
    // Each line: task, tau, collisions, rate, time left.
    for (_, l) in &ed {
        let fields: Vec<&str> = l.split_whitespace().collect();
        assert!(fields[3].starts_with("tau=") && fields[3][4..].parse::<f64>().is_ok(), "{l}");
        assert!(fields[4].starts_with("collisions=") && fields[4][11..].parse::<u64>().is_ok(), "{l}");
        assert!(fields[5].starts_with("rate=") && fields[5].ends_with("/s"), "{l}");
        assert!(fields[6].starts_with("left="), "{l}");
        assert!(l.is_ascii(), "{l}");
    }
    // Never more often than the interval (a third of it as slack for the
    // pipe), and one per interval of the run, less the state's preparation
    // and the first and last interval.
    for w in ed.windows(2) {
        assert!(w[1].0 - w[0].0 > INTERVAL * 2.0 / 3.0, "lines {:.2} s apart: {lines:?}", w[1].0 - w[0].0);
    }
    let prepared = lines.iter().find(|(_, l)| l.contains("run ed:")).map_or(total, |(t, _)| *t - INTERVAL);
    let intervals = ((total - prepared) / INTERVAL - 2.0).floor();
    assert!(ed.len() as f64 >= intervals, "{} lines in {total:.1} s: {lines:?}", ed.len());
    assert!(ed.len() >= 2, "{lines:?}");
    // The τ of the lines grows; the collisions too.
    let tau = |l: &str| l.split("tau=").nth(1).unwrap().split(' ').next().unwrap().parse::<f64>().unwrap();
    assert!(ed.windows(2).all(|w| tau(&w[1].1) > tau(&w[0].1)));
    println!("{} progress lines of the engine in {total:.1} s", ed.len());
    let quiet = hardsoft(dir.path(), &["run", "long.toml", "--out", "q", "--quiet", "--progress-every", &every]);
    assert!(quiet.status.success());
    assert!(!String::from_utf8_lossy(&quiet.stderr).contains("tau="), "{}", text(&quiet));
}

#[test]
fn set_changes_a_key_as_the_file_would() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("small.toml"), small()).unwrap();
    std::fs::write(dir.path().join("edited.toml"), small().replace("tau_c0 = 0.1", "tau_c0 = 0.3")).unwrap();
    let o = hardsoft(dir.path(), &["run", "small.toml", "--out", "set", "--quiet", "--set", "ed.tau_c0=0.3"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = hardsoft(dir.path(), &["run", "edited.toml", "--out", "file", "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    let read = |p: &str| std::fs::read(dir.path().join(p)).unwrap();
    // The resolved scene is the one run, and the same as the edited file's.
    assert_eq!(read("set/scene.toml"), read("file/scene.toml"));
    assert!(String::from_utf8(read("set/scene.toml")).unwrap().contains("tau_c0 = 0.3"));
    assert_eq!(read("set/ed.csv"), read("file/ed.csv"));
    // An unknown key is refused as in a file, and nothing is written.
    let o = hardsoft(dir.path(), &["run", "small.toml", "--out", "x", "--set", "ed.no_such_key=1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("no_such_key"), "{}", text(&o));
    assert!(!dir.path().join("x").exists());
}

#[test]
fn scenes_print_gives_the_builtin_file_and_version_names_the_build() {
    let dir = tempfile::tempdir().unwrap();
    let o = hardsoft(dir.path(), &["scenes", "--print", "hcs-3d"]);
    assert!(o.status.success());
    assert_eq!(String::from_utf8(o.stdout).unwrap(), include_str!("../reference/scenes/hcs-3d.toml"));
    let o = hardsoft(dir.path(), &["scenes", "--print", "hcs-4d"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("built-in scenes: hcs-3d"), "{}", text(&o));
    let v = String::from_utf8(hardsoft(dir.path(), &["--version"]).stdout).unwrap();
    assert!(v.starts_with(&format!("hardsoft {} (commit ", env!("CARGO_PKG_VERSION"))), "{v}");
    let commit = v.split("commit ").nth(1).unwrap().split(',').next().unwrap();
    let hex = commit.trim_end_matches("-dirty");
    assert!(hex == "unknown" || (hex.len() == 40 && hex.bytes().all(|b| b.is_ascii_hexdigit())), "{v}");
    assert!(["portable", "avx2", "avx512"].iter().any(|p| v.contains(&format!("SIMD path {p})"))), "{v}");
    // The values of an enum-like argument are listed in its help.
    let help = String::from_utf8(hardsoft(dir.path(), &["export", "--help"]).stdout).unwrap();
    assert!(help.contains("[possible values: lammps, liggghts]"), "{help}");
    let help = String::from_utf8(hardsoft(dir.path(), &["report", "--help"]).stdout).unwrap();
    assert!(help.contains("--no-work-precision") && help.contains("--single-file"), "{help}");
}
