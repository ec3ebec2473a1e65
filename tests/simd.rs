//! Every SIMD path gives the same run to the last bit: the same scenes run
//! with `HARDSOFT_SIMD` forced to each path this CPU has (the portable one
//! always among them) write byte-identical data files, and JSON files that
//! differ only in timing fields and the `simd` field.

mod common;

use std::path::{Path, PathBuf};

/// The scenes: 3D ED (cells, ν = 0.25) and MD with TC; 3D ED with
/// neighbour lists (ν = 0.5, compressed to it) with TC; 2D ED with cells,
/// clusters and snapshots; 2D dense (ν = 0.6, lists) and elastic.
fn scenes() -> [(&'static str, String); 4] {
    let dilute_3d = r#"engines = ["ed", "md"]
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
    let dense_3d = r#"engines = ["ed"]
[init]
thermalize_collisions = 20
[stop]
tau = 1.0
[ed]
tau_c0 = 0.01
[output]
samples = 20
"#;
    let dense_2d = r#"engines = ["ed"]
[init]
thermalize_collisions = 10
[stop]
collisions = 30
[output]
samples = 20
"#;
    [
        ("dilute-3d", common::scene(3, 500, 0.25, 0.9, 21, dilute_3d)),
        ("dense-3d", common::scene(3, 864, 0.5, 0.95, 22, dense_3d)),
        ("clusters-2d", common::clusters_2d(2000, 23, 10.0, "[5, 10]")),
        ("dense-2d", common::scene(2, 1600, 0.6, 1.0, 24, dense_2d)),
    ]
}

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
    for (name, scene) in scenes() {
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
