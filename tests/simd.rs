//! Every SIMD path gives the same run to the last bit: the same scenes run
//! with `HARDSOFT_SIMD` forced to each path this CPU has (the portable one
//! always among them) write byte-identical data files, and JSON files that
//! differ only in timing fields and the `simd` field.

mod common;

use std::path::{Path, PathBuf};

/// 3D, ED (cells, ν = 0.25) and MD, TC, from a generated state.
const DILUTE_3D: &str = r#"
dim = 3
particles = 500
volume_fraction = 0.25
restitution = 0.9
seed = 21
engines = ["ed", "md"]
[init]
thermalize_collisions = 20
[stop]
tau = 3.0
[ed]
tau_c0 = 0.05
[md]
tau_c0 = 0.05
steps_per_contact = 20
[output]
samples = 30
"#;

/// 3D, ED with neighbour lists (ν = 0.5, compressed to it), TC.
const DENSE_3D: &str = r#"
dim = 3
particles = 864
volume_fraction = 0.5
restitution = 0.95
seed = 22
engines = ["ed"]
[init]
thermalize_collisions = 20
[stop]
tau = 1.0
[ed]
tau_c0 = 0.01
[output]
samples = 20
"#;

/// 2D, ED with cells, clusters and snapshots.
const CLUSTERS_2D: &str = r#"
dim = 2
particles = 2000
volume_fraction = 0.25
restitution = 0.8
seed = 23
engines = ["ed"]
[init]
thermalize_collisions = 20
[stop]
tau = 10.0
[ed]
tau_c0 = 0.01
[observe]
clusters = true
[output]
samples = 30
snapshots = [5, 10]
"#;

/// 2D, dense (ν = 0.6, lists), elastic.
const DENSE_2D: &str = r#"
dim = 2
particles = 1600
volume_fraction = 0.6
restitution = 1.0
seed = 24
engines = ["ed"]
[init]
thermalize_collisions = 10
[stop]
collisions = 30
[output]
samples = 20
"#;

fn run(dir: &Path, scene: &str, path: &str) -> PathBuf {
    let out = dir.join(format!("{scene}-{path}"));
    let args = ["run", &format!("{scene}.toml"), "--quiet", "--out", out.to_str().unwrap()];
    let s = common::hardsoft_with(dir, &args, &[("HARDSOFT_SIMD", path.to_string())]);
    assert!(s.status.success(), "{scene} on {path}: {}", common::text(&s));
    out
}

#[test]
fn every_path_gives_the_same_bits() {
    let paths: Vec<&str> = hardsoft_core::SimdPath::available().iter().map(|p| p.name()).collect();
    assert!(paths.contains(&"portable"));
    let dir = tempfile::tempdir().unwrap();
    for (name, scene) in
        [("dilute-3d", DILUTE_3D), ("dense-3d", DENSE_3D), ("clusters-2d", CLUSTERS_2D), ("dense-2d", DENSE_2D)]
    {
        std::fs::write(dir.path().join(format!("{name}.toml")), scene).unwrap();
        let reference = run(dir.path(), name, "portable");
        assert!(reference.join("ed.csv").is_file(), "{name}: no ed.csv");
        for path in paths.iter().filter(|&&p| p != "portable") {
            let other = run(dir.path(), name, path);
            // The command lines differ in --out.
            let what = format!("{name} on {path} against portable");
            let compared = common::assert_same_folders(&reference, &other, &what, &["simd", "command_line"]);
            assert!(compared >= 3, "{what}: only {compared} data files compared");
        }
    }
}

#[test]
fn a_path_the_cpu_lacks_or_an_unknown_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let refuse = |value: &str, expect: &str| {
        let s =
            common::hardsoft_with(dir.path(), &["run", "elastic-3d", "--quiet"], &[("HARDSOFT_SIMD", value.into())]);
        let err = common::text(&s);
        assert!(!s.status.success() && err.contains("HARDSOFT_SIMD") && err.contains(expect), "{value}: {err}");
        assert!(!dir.path().join("runs").exists(), "{value}: something was written");
    };
    refuse("neon9", "allowed: portable, avx2, avx512");
    for p in hardsoft_core::SimdPath::ALL.into_iter().filter(|p| !p.supported()) {
        refuse(p.name(), "cannot run it");
    }
}
