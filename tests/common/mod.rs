//! What the integration tests of the program share: running it in a
//! folder, and the 2D gas that forms clusters. Each test file uses a part.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// `hardsoft args…` run in `dir`.
pub fn hardsoft(dir: &Path, args: &[&str]) -> Output {
    hardsoft_with(dir, args, &[])
}

/// [`hardsoft`] with the environment variables `env` set.
pub fn hardsoft_with(dir: &Path, args: &[&str], env: &[(&str, String)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hardsoft"));
    c.current_dir(dir).args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("program starts")
}

/// Whether `bin` is on `PATH`.
pub fn available(bin: &str) -> bool {
    Command::new("sh").args(["-c", &format!("command -v {bin}")]).output().is_ok_and(|o| o.status.success())
}

/// Whether every one of `bins` is on `PATH`; if not, the notice of a skip
/// of `what`, or a failure under `HARDSOFT_REQUIRE_REFERENCES=1` (the test
/// command sets it where it installs the reference codes).
pub fn references(bins: &[&str], what: &str) -> bool {
    let missing: Vec<&str> = bins.iter().copied().filter(|b| !available(b)).collect();
    if missing.is_empty() {
        return true;
    }
    assert_ne!(std::env::var("HARDSOFT_REQUIRE_REFERENCES").as_deref(), Ok("1"), "{missing:?} missing");
    eprintln!("SKIPPED {what}: {missing:?} not installed");
    false
}

/// The exported deck run by hand in its folder, as a user on a cluster
/// would: `lmp -in in.hardsoft -log log.lammps`, through `mpirun -np
/// ranks` when `ranks > 1`.
pub fn lmp_by_hand(deck: &Path, ranks: usize) {
    let lmp = ["lmp", "-in", "in.hardsoft", "-log", "log.lammps", "-nocite"];
    let ranks = ranks.to_string();
    let argv: Vec<&str> = if ranks == "1" { lmp.to_vec() } else { [&["mpirun", "-np", &ranks][..], &lmp].concat() };
    let o = Command::new(argv[0])
        .args(&argv[1..])
        .current_dir(deck)
        .env("OMP_NUM_THREADS", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .output()
        .expect("the code starts");
    assert!(o.status.success(), "{argv:?}: {}", text(&o));
}

/// What the program wrote to stdout and stderr.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A scene file: its gas (`dim`, `particles`, `volume_fraction`,
/// `restitution`, `seed`), then `rest`, the other keys and sections.
pub fn scene(dim: usize, particles: usize, nu: f64, r: f64, seed: u64, rest: &str) -> String {
    format!("dim = {dim}\nparticles = {particles}\nvolume_fraction = {nu}\nrestitution = {r}\nseed = {seed}\n{rest}")
}

/// 3D (ν = 0.25, r = 0.9), ED and MD from shared states, two replicas, and a
/// two-case sweep of the MD contact time: 8 tasks. `particles` to `tau`,
/// on `samples` samples; `output` adds keys to `[output]`.
pub fn ed_md(particles: usize, seed: u64, tau: f64, samples: usize, output: &str) -> String {
    let rest = format!(
        r#"engines = ["ed", "md"]
replicas = 2
[init]
thermalize_collisions = 20
[stop]
tau = {tau:?}
[ed]
tau_c0 = 0.05
[md]
tau_c0 = [0.05, 0.1]
steps_per_contact = 20
[output]
samples = {samples}
{output}"#
    );
    scene(3, particles, 0.25, 0.9, seed, &rest)
}

/// 2D and strongly dissipative (ν = 0.25, r = 0.8): `particles` leave the
/// HCS early and form clusters. ED with τ_c(0) = 0.01 to `tau`, clusters on
/// 60 samples, snapshots at `snapshots` (a TOML list of τ) with the middle
/// half zoomed.
pub fn clusters_2d(particles: usize, seed: u64, tau: f64, snapshots: &str) -> String {
    let rest = format!(
        r#"engines = ["ed"]
[init]
thermalize_collisions = 20
[stop]
tau = {tau:?}
[ed]
tau_c0 = 0.01
[observe]
clusters = true
[output]
samples = 60
snapshots = {snapshots}
snapshot_zoom = [0.5, 0.0, 0.5]
"#
    );
    scene(2, particles, 0.25, 0.8, seed, &rest)
}

/// Every file below `root`, by its path relative to `root`.
pub fn files(root: &Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut std::collections::BTreeMap<std::path::PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(root, root, &mut out);
    out
}

/// `v` without its timing fields (`*wall*`, `*_per_s`) and the keys
/// `ignore`, at every depth.
pub fn untimed(v: &mut serde_json::Value, ignore: &[&str]) {
    match v {
        serde_json::Value::Object(m) => {
            m.retain(|k, _| !(k.contains("wall") || k.ends_with("_per_s") || ignore.contains(&k.as_str())));
            m.values_mut().for_each(|v| untimed(v, ignore));
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(|v| untimed(v, ignore)),
        _ => {}
    }
}

/// Asserts that the folders `a` and `b` hold the same files, each
/// byte-identical except the JSON ones, which must agree but for their
/// timing fields and the keys `ignore`; returns how many files were
/// compared byte for byte.
pub fn assert_same_folders(a: &Path, b: &Path, what: &str, ignore: &[&str]) -> usize {
    let (a, b) = (files(a), files(b));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "{what}: the files differ");
    let mut compared = 0;
    for (name, bytes) in &a {
        if name.extension().and_then(|e| e.to_str()) == Some("json") {
            let parse = |bytes: &[u8]| {
                let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap();
                untimed(&mut v, ignore);
                v
            };
            assert_eq!(parse(bytes), parse(&b[name]), "{what}: {} differs beyond timing fields", name.display());
        } else {
            assert!(bytes == &b[name], "{what}: {} is not byte-identical", name.display());
            compared += 1;
        }
    }
    compared
}
