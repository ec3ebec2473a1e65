//! End-to-end tests of the `hardsoft` program.
mod common;

use common::hardsoft;
use std::process::Command;

/// 3D, N = 300, ED to τ = 2.
fn small() -> String {
    let rest = r#"[init]
thermalize_collisions = 20
[stop]
tau = 2.0
[ed]
tau_c0 = 0.1
[output]
samples = 30
"#;
    common::scene(3, 300, 0.25, 0.9, 4, rest)
}

#[test]
fn builtin_3d_scene_runs_from_an_empty_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = hardsoft(dir.path(), &["run", "elastic-3d", "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let run = dir.path().join("runs/elastic-3d");
    for f in ["scene.toml", "initial_state.txt", "ed.csv", "summary.json", "provenance.json"] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(run.join("ed.csv")).unwrap();
    assert!(csv.starts_with("t,tau,E,fc,collisions_per_particle"), "{csv:.80}");
    // r = 1: no τ; the energy stays 1 to round-off; the run stops at 1000
    // collisions per particle.
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    assert_eq!(last[1], "");
    assert!((last[2].parse::<f64>().unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(last[4].parse::<f64>().unwrap(), 1000.0);
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("provenance.json")).unwrap()).unwrap();
    let sha = prov["initial_state"]["sha256"].as_str().unwrap();
    let text = std::fs::read(run.join("initial_state.txt")).unwrap();
    assert_eq!(sha.len(), 64);
    // The hash is of the file as written.
    assert_eq!(sha, hardsoft_sha(&text));
    // A second run into the same folder is refused unless forced.
    let again = hardsoft(dir.path(), &["run", "elastic-3d", "--quiet"]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
}

fn hardsoft_sha(bytes: &[u8]) -> String {
    // sha256 via the state file's own checksum line is over the body only;
    // recompute with the system tool to stay independent of the program.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f");
    std::fs::write(&p, bytes).unwrap();
    let out = Command::new("sha256sum").arg(&p).output().unwrap();
    String::from_utf8_lossy(&out.stdout).split_whitespace().next().unwrap().to_string()
}

#[test]
fn same_scene_and_seed_give_byte_identical_series_and_state_files_restart_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("small.toml"), small()).unwrap();
    for out in ["a", "b"] {
        let o = hardsoft(dir.path(), &["run", "small.toml", "--out", out, "--quiet"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let read = |p: &str| std::fs::read(dir.path().join(p)).unwrap();
    assert_eq!(read("a/ed.csv"), read("b/ed.csv"));
    assert_eq!(read("a/initial_state.txt"), read("b/initial_state.txt"));
    // `init` writes the same state; `run --state` from it gives the same series.
    let o = hardsoft(dir.path(), &["init", "small.toml", "--out", "s.txt", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read("s.txt"), read("a/initial_state.txt"));
    let o = hardsoft(dir.path(), &["run", "small.toml", "--out", "c", "--state", "s.txt", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read("c/ed.csv"), read("a/ed.csv"));
    // A state edited by hand is refused by its checksum.
    let text = String::from_utf8(read("s.txt")).unwrap().replacen("e-1 ", "e-2 ", 1);
    std::fs::write(dir.path().join("bad.txt"), text).unwrap();
    let o = hardsoft(dir.path(), &["run", "small.toml", "--out", "d", "--state", "bad.txt", "--quiet"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("checksum mismatch"));
}

#[test]
fn bad_scene_file_names_the_field() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.toml"), small().replace("restitution = 0.9", "restitution = 1.5")).unwrap();
    let o = hardsoft(dir.path(), &["run", "bad.toml", "--quiet"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("`restitution = 1.5` must lie in [0, 1]"), "{err}");
    assert!(!dir.path().join("runs").exists(), "nothing may be written for a refused scene");
    let o = hardsoft(dir.path(), &["run", "no-such-scene"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("built-in scenes: hcs-3d"));
}

#[test]
fn help_documents_every_subcommand_and_option() {
    let dir = tempfile::tempdir().unwrap();
    let top = String::from_utf8(hardsoft(dir.path(), &["--help"]).stdout).unwrap();
    for sub in ["run", "scenes", "init", "bench", "reference", "export", "validate"] {
        assert!(top.contains(sub), "{sub} missing from --help");
    }
    let run = String::from_utf8(hardsoft(dir.path(), &["run", "--help"]).stdout).unwrap();
    for opt in ["--out", "--state", "--force", "--quiet", "SCENE"] {
        assert!(run.contains(opt), "{opt} missing from run --help");
    }
    let init = String::from_utf8(hardsoft(dir.path(), &["init", "--help"]).stdout).unwrap();
    assert!(init.contains("--out"));
    let scenes = String::from_utf8(hardsoft(dir.path(), &["scenes"]).stdout).unwrap();
    assert!(scenes.lines().count() >= 4 && scenes.contains("hcs-3d"));
}

#[test]
fn ed_and_md_run_from_one_initial_state() {
    let dir = tempfile::tempdir().unwrap();
    let scene = small()
        .replace("[ed]", "engines = [\"ed\", \"md\"]\n[md]\ntau_c0 = 0.01\n[ed]")
        .replace("tau = 2.0", "tau = 0.3");
    // engines must come before the first table: put it at the top.
    let scene = format!("engines = [\"ed\", \"md\"]\n{}", scene.replace("engines = [\"ed\", \"md\"]\n", ""));
    std::fs::write(dir.path().join("both.toml"), scene).unwrap();
    let o = hardsoft(dir.path(), &["run", "both.toml", "--out", "r", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = dir.path().join("r");
    let ed = std::fs::read_to_string(r.join("ed.csv")).unwrap();
    let md = std::fs::read_to_string(r.join("md.csv")).unwrap();
    assert!(md.starts_with("t,tau,E,fc,collisions_per_particle"));
    assert!(md.lines().next().unwrap().ends_with("contacts_per_particle,multi_contact_fraction,max_overlap,E_total"));
    assert_eq!(ed.lines().count(), md.lines().count());
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(r.join("provenance.json")).unwrap()).unwrap();
    assert_eq!(
        prov["initial_state"]["sha256"].as_str().unwrap(),
        hardsoft_sha(&std::fs::read(r.join("initial_state.txt")).unwrap())
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(r.join("summary.json")).unwrap()).unwrap();
    for key in ["k", "gamma", "dt", "atom_steps_per_s", "max_overlap"] {
        assert!(summary["engines"]["md"][key].is_number(), "summary lacks md.{key}");
    }
}

#[test]
fn sweep_with_replicas_writes_cases_index_and_intervals_whatever_the_threads() {
    let dir = tempfile::tempdir().unwrap();
    let scene = format!("replicas = 4\n{}", small().replace("tau_c0 = 0.1", "tau_c0 = [0.1, 0.3, 1.0]"));
    std::fs::write(dir.path().join("sweep.toml"), scene).unwrap();
    for (out, threads) in [("one", "1"), ("two", "2")] {
        let env = [("RAYON_NUM_THREADS", threads.to_string())];
        let o = common::hardsoft_with(dir.path(), &["run", "sweep.toml", "--out", out, "--quiet"], &env);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let root = dir.path().join("one");
    let index = std::fs::read_to_string(root.join("sweep.csv")).unwrap();
    assert!(index.starts_with("case,folder,status,ed.tau_c0,E_final_ed"), "{index}");
    assert_eq!(index.lines().count(), 4);
    for case in ["tau_c0=0.1", "tau_c0=0.3", "tau_c0=1"] {
        let c = root.join(case);
        let mean = std::fs::read_to_string(c.join("ed.csv")).unwrap();
        assert!(mean.lines().next().unwrap().ends_with("E_se,E_lo,E_hi"), "{case}");
        for k in 0..4 {
            assert!(c.join(format!("replicas/{k}/ed.csv")).is_file(), "{case} replica {k}");
        }
        // Bit-identical whatever the number of threads.
        let other = std::fs::read(dir.path().join("two").join(case).join("ed.csv")).unwrap();
        assert_eq!(mean.as_bytes(), &other[..], "{case}");
        // The interval holds the mean; later rows have a positive spread.
        let last: Vec<f64> = mean.lines().last().unwrap().split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        let n = last.len();
        assert!(last[n - 3] > 0.0 && last[n - 2] < last[2] && last[2] < last[n - 1]);
    }
    // All cases start from the same four initial states.
    for k in 0..4 {
        assert!(root.join(format!("replicas/{k}/initial_state.txt")).is_file());
    }
    // The longer contact time cools slower (TC model): E rises with τ_c0.
    let e: Vec<f64> = index.lines().skip(1).map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    assert!(e[0] < e[1] && e[1] < e[2], "{e:?}");
}

fn bench_json(args: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let o = hardsoft(dir.path(), args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{args:?}: not one JSON object ({e})"))
}

/// `hardsoft bench` prints its figures (docs/performance.md); the work it reports
/// is the work asked for (so the rates are of that work).
#[test]
fn bench_reports_work_time_rates_and_memory() {
    let ed = bench_json(&["bench", "ed", "--n", "500", "--collisions", "20000", "--repeats", "2", "--json"]);
    assert_eq!(ed["collisions"], 20000);
    for k in ["wall_s", "cpu_s", "collisions_per_cpu_s", "collisions_per_s", "peak_rss_bytes"] {
        assert!(ed[k].as_f64().is_some_and(|x| x > 0.0), "{k}: {ed}");
    }
    // Elastic: the timed run conserves the energy (round-off only).
    assert!((ed["final_kinetic_energy_ratio"].as_f64().unwrap() - 1.0).abs() < 1e-10, "{ed}");
    // The engine's own arrays: at least the 64-byte body of each particle,
    // and (elastic, cells) none of the collision history.
    let heap = ed["engine_heap_bytes_per_particle"].as_f64().unwrap();
    assert!((64.0..200.0).contains(&heap), "{ed}");
    // A quick preparation: half an elastic collision per particle.
    let quick = bench_json(&["bench", "ed", "--n", "500", "--collisions", "1000", "--thermalize", "0.5", "--json"]);
    assert_eq!(quick["thermalize_binary_collisions"], 125, "{quick}");
    let md = bench_json(&["bench", "md", "--n", "343", "--steps", "300", "--threads", "2", "--json"]);
    assert_eq!(md["atom_steps"], 343 * 300);
    for k in ["wall_s", "cpu_s", "atom_steps_per_s", "atom_steps_per_cpu_s", "peak_rss_bytes"] {
        assert!(md[k].as_f64().is_some_and(|x| x > 0.0), "{k}: {md}");
    }
    assert_eq!(md["threads"], 2);
    // A cooling run to τ = 1 timed by tenths.
    let cool =
        bench_json(&["bench", "ed", "--n", "500", "--restitution", "0.9", "--tau-c0", "0.01", "--tau", "1", "--json"]);
    assert_eq!(cool["collisions_per_cpu_s_by_tenth"][0].as_array().unwrap().len(), 10);
    assert!(cool["final_kinetic_energy_ratio"].as_f64().unwrap() < 0.9, "{cool}");
}

/// `bench md --vs lammps` on one state: both rates, their ratio, and the
/// same final kinetic energy (same state, law and step; 300 steps is far
/// inside the round-off parity horizon of the trajectory tests).
#[test]
fn bench_md_vs_lammps_prints_the_ratio() {
    let available = Command::new("sh").args(["-c", "command -v lmp"]).output().is_ok_and(|o| o.status.success());
    if !available {
        assert_ne!(std::env::var("HARDSOFT_REQUIRE_REFERENCES").as_deref(), Ok("1"), "lmp is not installed");
        eprintln!("SKIPPED bench --vs lammps: lmp not installed");
        return;
    }
    let v = bench_json(&[
        "bench",
        "md",
        "--n",
        "343",
        "--steps",
        "300",
        "--restitution",
        "0.9",
        "--vs",
        "lammps",
        "--json",
    ]);
    let ours = v["atom_steps_per_s"].as_f64().unwrap();
    let theirs = v["vs"]["atom_steps_per_s"].as_f64().unwrap();
    assert!(ours > 0.0 && theirs > 0.0);
    assert!((v["ratio"].as_f64().unwrap() - ours / theirs).abs() <= 1e-12 * ours / theirs);
    assert!(v["vs"]["version"].as_str().unwrap().starts_with("LAMMPS"));
    assert!(v["vs"]["final_kinetic_energy_rel_diff"].as_f64().unwrap() < 1e-9, "{v}");
    let text = {
        let dir = tempfile::tempdir().unwrap();
        let o = hardsoft(dir.path(), &["bench", "md", "--n", "343", "--steps", "100", "--vs", "lammps"]);
        String::from_utf8(o.stdout).unwrap()
    };
    assert!(text.contains("ratio hardsoft / lammps"), "{text}");
}

#[test]
fn bench_refuses_bad_flags_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (args, want) in [
        (&["bench", "ed", "--nu", "0.9"][..], "volume_fraction"),
        (&["bench", "ed", "--steps", "10"][..], "--steps is for `bench md`"),
        (&["bench", "md", "--collisions", "10"][..], "--collisions and --tau are for `bench ed`"),
        (&["bench", "md", "--vs", "gromacs"][..], "invalid value 'gromacs' for '--vs <VS>'"),
        (&["bench", "xx"][..], "invalid value 'xx' for '<ENGINE>'"),
        (&["bench", "md", "--threads", "0"][..], "--threads = 0"),
        (&["bench", "ed", "--thermalize=-1"][..], "thermalize_collisions"),
    ] {
        let o = hardsoft(dir.path(), args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    }
}

/// Resource guards: a scene that cannot fit in memory, or is estimated far
/// beyond its `[limits] wall_minutes`, is refused before anything is
/// written, with the estimate.
#[test]
fn runs_beyond_memory_or_budget_are_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let big = "dim = 3\nparticles = 90000000\nvolume_fraction = 0.25\nrestitution = 0.9\n[stop]\ntau = 10.0\n";
    // 5 minutes for ED and MD of 8000 particles to τ = 100 at τ_c(0) = 0.01:
    // 1.2e12 MD atom-steps (2D·τ·50/(λ τ_c(0)) steps), hours on any machine.
    let slow = "dim = 3\nparticles = 8000\nvolume_fraction = 0.25\nrestitution = 0.99\nengines = [\"ed\", \"md\"]\n\
                [stop]\ntau = 100.0\n[md]\ntau_c0 = 0.01\n[limits]\nwall_minutes = 5\n";
    for (name, text, want) in
        [("big", big, "GB of memory"), ("slow", slow, "`limits.wall_minutes = 5`: the run is estimated at")]
    {
        let scene = dir.path().join(format!("{name}.toml"));
        std::fs::write(&scene, text).unwrap();
        let o = hardsoft(dir.path(), &["run", scene.to_str().unwrap(), "--out", name]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{name}: {err}");
        assert!(!dir.path().join(name).exists(), "{name}: nothing may be written");
    }
}
