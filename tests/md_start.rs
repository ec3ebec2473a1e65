//! `[md] start = "soft-thermalized"` through the program: the soft start
//! is written per case and replica with its SHA-256, MD, LAMMPS and
//! LIGGGHTS start from it (their first samples agree with our MD to
//! round-off), ED keeps the shared state (its series unchanged), the
//! springs hold energy at t = 0, and shards of such a run merge to the
//! single run byte for byte.

mod common;

use common::{hardsoft, text};
use std::path::Path;

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = hardsoft(dir, args);
    assert!(o.status.success(), "hardsoft {}: {}", args.join(" "), text(&o));
    text(&o)
}

/// 3D, N = 300, ν = 0.25, r = 0.9, τ_c(0) = 0.05 for both engines, `rest`
/// the engines and further keys.
fn gas(start: &str, rest: &str) -> String {
    common::scene(
        3,
        300,
        0.25,
        0.9,
        5,
        &format!(
            "{rest}\n[init]\nthermalize_collisions = 20\n[stop]\ntau = 0.5\n[ed]\ntau_c0 = 0.05\n[md]\ntau_c0 = 0.05\n\
             steps_per_contact = 20\nstart = \"{start}\"\n[output]\nsamples = 11\nspacing = \"linear\"\n"
        ),
    )
}

fn column(path: &Path, name: &str) -> Vec<f64> {
    let t = std::fs::read_to_string(path).unwrap();
    let mut lines = t.lines();
    let k = lines.next().unwrap().split(',').position(|h| h == name).unwrap_or_else(|| panic!("{name}"));
    lines.map(|l| l.split(',').nth(k).unwrap().parse().unwrap()).collect()
}

#[test]
fn md_and_the_reference_codes_start_from_the_soft_start_and_ed_from_the_shared_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let codes: Vec<&str> = ["lammps", "liggghts"].into_iter().filter(|c| common::available(c)).collect();
    let engines = std::iter::once("\"ed\", \"md\"".to_string())
        .chain(codes.iter().map(|c| format!("\"{c}\"")))
        .collect::<Vec<_>>()
        .join(", ");
    std::fs::write(d.join("soft.toml"), gas("soft-thermalized", &format!("engines = [{engines}]"))).unwrap();
    std::fs::write(d.join("shared.toml"), gas("shared", "engines = [\"ed\", \"md\"]")).unwrap();
    ok(d, &["run", "soft.toml", "--out", "soft", "--quiet"]);
    ok(d, &["run", "shared.toml", "--out", "shared", "--quiet"]);
    let (soft, shared) = (d.join("soft"), d.join("shared"));

    // The soft start: a state file whose last line is its SHA-256, named
    // with that hash in every engine's summary entry that starts from it.
    let text = std::fs::read(soft.join("md_start_state.txt")).unwrap();
    let sha = hardsoft_core::state::sha256_hex(&text);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(soft.join("summary.json")).unwrap()).unwrap();
    for e in std::iter::once("md").chain(codes.iter().copied()) {
        let start = &summary["engines"][e]["start"];
        assert_eq!(start["kind"], "soft-thermalized", "{e}");
        assert_eq!(start["sha256"], sha.as_str(), "{e}");
    }
    assert!(summary["engines"]["ed"].get("start").is_none(), "ED starts from the shared state");
    // Reading checks the file's own SHA-256 line.
    let state = hardsoft_core::State::<3>::read(&soft.join("md_start_state.txt")).unwrap();
    assert!(state.meta.iter().any(|m| m == "md_start=soft-thermalized"));
    assert_eq!(state.time, 0.0);

    // ED is untouched by the MD start: the same series to the byte.
    assert_eq!(std::fs::read(soft.join("ed.csv")).unwrap(), std::fs::read(shared.join("ed.csv")).unwrap());
    assert!(!shared.join("md_start_state.txt").exists());

    // Contacts are open at t = 0: E_total(0) = 1 + U/K > 1, while the
    // shared start (no overlaps) has E_total(0) = 1 exactly.
    let u_over_k = summary["engines"]["md"]["start"]["elastic_over_kinetic"].as_f64().unwrap();
    assert!(u_over_k > 0.0);
    let et_soft = column(&soft.join("md.csv"), "E_total");
    assert!((et_soft[0] - (1.0 + u_over_k)).abs() < 1e-12, "{} against 1 + {u_over_k}", et_soft[0]);
    assert_eq!(column(&shared.join("md.csv"), "E_total")[0], 1.0);

    // The codes start from the same soft state: their kinetic energy
    // follows our MD to round-off up to 6 collisions per particle, the
    // bound and range of the parity tests (the gas is chaotic: beyond about
    // 12 collisions per particle the round-off has grown past 1e-9).
    let md = column(&soft.join("md.csv"), "kinetic_energy");
    let cpp = column(&soft.join("md.csv"), "collisions_per_particle");
    let gated = cpp.iter().take_while(|&&c| c <= 6.0).count();
    assert!(gated >= 4, "only {gated} samples within 6 collisions per particle");
    for c in &codes {
        let k = column(&soft.join(format!("{c}.csv")), "kinetic_energy");
        for (a, b) in md.iter().zip(&k).take(gated) {
            assert!((a / b - 1.0).abs() < 1e-9, "{c}: K {b} against our MD {a}");
        }
        // And E_total, its U from the overlaps the code dumped: the same
        // open contacts at t = 0, the same positions after.
        let et = column(&soft.join(format!("{c}.csv")), "E_total");
        assert!((et[0] / et_soft[0] - 1.0).abs() < 1e-14, "{c}: E_total(0) {} against {}", et[0], et_soft[0]);
        for (a, b) in et_soft.iter().zip(&et).take(gated) {
            assert!((a / b - 1.0).abs() < 1e-9, "{c}: E_total {b} against our MD {a}");
        }
    }
}

#[test]
fn shards_of_a_soft_started_run_merge_to_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = gas("soft-thermalized", "engines = [\"ed\", \"md\"]\nreplicas = 2")
        .replace("tau_c0 = 0.05\nsteps_per_contact", "tau_c0 = [0.05, 0.1]\nsteps_per_contact");
    std::fs::write(d.join("scene.toml"), scene).unwrap();
    ok(d, &["run", "scene.toml", "--out", "full", "--quiet"]);
    for k in 1..=3 {
        ok(d, &["run", "scene.toml", "--shard", &format!("{k}/3"), "--out", &format!("s{k}"), "--quiet"]);
    }
    ok(d, &["merge", "merged", "s1", "s2", "s3"]);
    let fields = ["cpu", "simd", "command_line", "merged_from"];
    let compared = common::assert_same_folders(&d.join("full"), &d.join("merged"), "soft start, merged", &fields);
    // Per replica its shared state; per case and replica the soft state
    // and two series; per case the two replica means; sweep.csv and
    // scene.toml.
    assert_eq!(compared, 2 + 2 * (2 * 3 + 2) + 2, "files compared");
    for case in ["tau_c0=0.05", "tau_c0=0.1"] {
        for k in 0..2 {
            assert!(d.join(format!("merged/{case}/replicas/{k}/md_start_state.txt")).is_file());
        }
    }
}

/// `hardsoft export` of a soft-started scene writes the deck of the soft
/// start, as an in-process run of the code starts: run by hand and
/// imported `--into` a run of the scene, it is that run's `lammps.csv` to
/// the byte, `E_total` included.
#[test]
fn an_exported_deck_starts_from_the_soft_start_and_imports_into_its_run() {
    if !common::references(&["lmp"], "soft-start export") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("with.toml"), gas("soft-thermalized", "engines = [\"md\", \"lammps\"]")).unwrap();
    std::fs::write(d.join("without.toml"), gas("soft-thermalized", "engines = [\"md\"]")).unwrap();
    ok(d, &["run", "with.toml", "--out", "with", "--quiet"]);
    ok(d, &["run", "without.toml", "--out", "without", "--quiet"]);
    let said = ok(d, &["export", "lammps", "without.toml", "--out", "deck", "--quiet"]);
    assert!(said.contains("soft-thermalized start"), "{said}");
    assert_eq!(
        std::fs::read(d.join("deck/md_start_state.txt")).unwrap(),
        std::fs::read(d.join("without/md_start_state.txt")).unwrap()
    );
    common::lmp_by_hand(&d.join("deck"), 1);
    ok(d, &["import", "lammps", "deck/log.lammps", "--into", "without"]);
    let imported = std::fs::read_to_string(d.join("without/lammps.csv")).unwrap();
    assert_eq!(imported, std::fs::read_to_string(d.join("with/lammps.csv")).unwrap());
    assert!(column(&d.join("without/lammps.csv"), "E_total")[0] > 1.0, "springs loaded at t = 0");
}
