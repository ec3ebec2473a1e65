//! Every SIMD path gives the same run to the last bit: the same scenes run
//! with `HARDSOFT_SIMD` forced to each path this CPU has (the portable one
//! always among them) write byte-identical data files, and JSON files that
//! differ only in timing fields and the `simd` field.

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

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

fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Timing fields and the SIMD path removed (the CPU is the same).
fn untimed(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|k, _| !(k.contains("wall") || k.ends_with("_per_s") || k == "simd" || k == "command_line"));
            m.values_mut().for_each(untimed);
        }
        Value::Array(a) => a.iter_mut().for_each(untimed),
        _ => {}
    }
}

fn run(dir: &Path, scene: &str, path: &str) -> PathBuf {
    let out = dir.join(format!("{scene}-{path}"));
    let s = Command::new(env!("CARGO_BIN_EXE_hardsoft"))
        .current_dir(dir)
        .env("HARDSOFT_SIMD", path)
        .args(["run", &format!("{scene}.toml"), "--quiet", "--out"])
        .arg(&out)
        .output()
        .expect("program starts");
    assert!(s.status.success(), "{scene} on {path}: {}", String::from_utf8_lossy(&s.stderr));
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
        let reference = files(&run(dir.path(), name, "portable"));
        assert!(reference.keys().any(|k| k.ends_with("ed.csv")), "{name}: no ed.csv");
        for path in paths.iter().filter(|&&p| p != "portable") {
            let other = files(&run(dir.path(), name, path));
            assert_eq!(reference.keys().collect::<Vec<_>>(), other.keys().collect::<Vec<_>>(), "{name}: files");
            for (file, bytes) in &reference {
                if file.extension().and_then(|e| e.to_str()) == Some("json") {
                    let parse = |b: &[u8]| -> Value {
                        let mut v = serde_json::from_slice(b).unwrap();
                        untimed(&mut v);
                        v
                    };
                    assert_eq!(parse(bytes), parse(&other[file]), "{name}: {} on {path}", file.display());
                } else {
                    assert!(bytes == &other[file], "{name}: {} differs on {path} from portable", file.display());
                }
            }
        }
    }
}

#[test]
fn a_path_the_cpu_lacks_or_an_unknown_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let refuse = |value: &str, expect: &str| {
        let s = Command::new(env!("CARGO_BIN_EXE_hardsoft"))
            .current_dir(dir.path())
            .env("HARDSOFT_SIMD", value)
            .args(["run", "elastic-3d", "--quiet"])
            .output()
            .expect("program starts");
        let err = String::from_utf8_lossy(&s.stderr);
        assert!(!s.status.success() && err.contains("HARDSOFT_SIMD") && err.contains(expect), "{value}: {err}");
        assert!(!dir.path().join("runs").exists(), "{value}: something was written");
    };
    refuse("neon9", "allowed: portable, avx2, avx512");
    for p in hardsoft_core::SimdPath::ALL.into_iter().filter(|p| !p.supported()) {
        refuse(p.name(), "cannot run it");
    }
}
