//! `hardsoft import`: a deck exported, run by hand on 2 MPI ranks
//! (`mpirun -np 2 lmp`), and its log brought back, against the same run
//! made in-process (`engines = ["lammps"]`). Skipped when `lmp` or
//! `mpirun` is missing, unless `HARDSOFT_REQUIRE_REFERENCES=1`.

mod common;

use common::{hardsoft, scene, text};
use std::path::Path;

/// 2D, N = 400, r = 0.9, τ_c(0) = 0.1 (10^4 steps of 400 atoms, a second
/// or two per run) with `engines`; `extra` appended.
fn small(engines: &str, extra: &str) -> String {
    let rest = format!(
        "engines = {engines}\n[init]\nthermalize_collisions = 20\n[stop]\ntau = 1.0\n[ed]\ntau_c0 = 0.1\n\
         [md]\ntau_c0 = 0.1\n[output]\nsamples = 30\n{extra}"
    );
    scene(2, 400, 0.25, 0.9, 3, &rest)
}

fn run_ok(dir: &Path, args: &[&str]) -> String {
    let o = hardsoft(dir, args);
    assert!(o.status.success(), "hardsoft {args:?}: {}", text(&o));
    text(&o)
}

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let k = lines.next().unwrap().split(',').position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    lines.map(|l| l.split(',').nth(k).unwrap().parse().unwrap()).collect()
}

/// Exported, run on 2 ranks by hand and imported: `lammps.csv` is the
/// in-process 2-rank run's byte for byte (same parser, same columns), and
/// within 1e-12 relative of the 1-rank run (the ranks change only the order
/// of the force and energy sums: measured 2e-15 here). The momentum per
/// particle is a sum that cancels to round-off (about 1e-16), so it is held
/// to 1e-12 of the thermal speed instead. `--into` the ED run adds it
/// beside ED, and the report shows both in the Fig. 2 (right) section.
#[test]
fn a_two_rank_log_imports_as_the_in_process_run() {
    if !common::references(&["lmp", "mpirun"], "import") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("gas.toml"), small("[\"ed\"]", "")).unwrap();
    std::fs::write(d.join("one.toml"), small("[\"lammps\"]", "")).unwrap();
    std::fs::write(d.join("two.toml"), small("[\"lammps\"]", "[lammps]\nmpi_ranks = 2\n")).unwrap();
    run_ok(d, &["run", "gas.toml", "--out", "ed", "--quiet"]);
    run_ok(d, &["run", "one.toml", "--out", "one", "--quiet"]);
    run_ok(d, &["run", "two.toml", "--out", "two", "--quiet"]);
    run_ok(d, &["export", "lammps", "gas.toml", "--out", "deck", "--quiet"]);
    common::lmp_by_hand(&d.join("deck"), 2);
    let said = run_ok(d, &["import", "lammps", "deck/log.lammps", "--out", "imported"]);
    assert!(said.contains("2 MPI ranks"), "{said}");
    let imported = std::fs::read_to_string(d.join("imported/lammps.csv")).unwrap();
    assert_eq!(imported, std::fs::read_to_string(d.join("two/lammps.csv")).unwrap(), "2 ranks in-process");
    let one = std::fs::read_to_string(d.join("one/lammps.csv")).unwrap();
    for c in ["t", "tau", "step", "contacts_per_particle", "multi_contact_fraction"] {
        assert_eq!(column(&imported, c), column(&one, c), "column {c}");
    }
    for c in ["E", "kinetic_energy", "E_total"] {
        let worst =
            column(&imported, c).iter().zip(column(&one, c)).map(|(a, b)| (a - b).abs() / b.abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-12, "{c}: 2 ranks and 1 rank differ by {worst:e} relative");
    }
    // Thermal speed sqrt(2K/(N m)) of each row, m = 1.
    let speed: Vec<f64> = column(&one, "kinetic_energy").iter().map(|k| (2.0 * k / 400.0).sqrt()).collect();
    for ((a, b), v) in
        column(&imported, "momentum_per_particle").iter().zip(column(&one, "momentum_per_particle")).zip(speed)
    {
        assert!((a - b).abs() <= 1e-12 * v, "momentum per particle {a:e} against {b:e}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("imported/summary.json")).unwrap()).unwrap();
    let p = &summary["engines"]["lammps"]["provenance"];
    assert_eq!(p["source"], "imported", "{p}");
    assert_eq!(p["mpi_ranks"], 2, "{p}");
    assert!(p["version"].as_str().unwrap().starts_with("LAMMPS ("), "{p}");

    // E_total from the overlaps the deck dumped beside the log, which the
    // import keeps; without the dump (a deck from before it) the column
    // stays empty and the rest is the same.
    assert!(column(&imported, "E_total").iter().zip(column(&imported, "E")).any(|(t, e)| t > &e), "U > 0 in a row");
    assert!(d.join("imported").join("overlaps.dump").exists());
    std::fs::create_dir(d.join("bare")).unwrap();
    std::fs::copy(d.join("deck/log.lammps"), d.join("bare/log.lammps")).unwrap();
    run_ok(d, &["import", "lammps", "bare/log.lammps", "--out", "nodump"]);
    let bare = std::fs::read_to_string(d.join("nodump/lammps.csv")).unwrap();
    let strip = |csv: &str| csv.lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect::<Vec<_>>();
    assert_eq!(strip(&bare), strip(&imported));
    assert!(bare.lines().skip(1).all(|l| l.ends_with(',')), "E_total empty without the dump");
    // A dump that lost two contacts (the last block two entries short) no
    // longer matches contact/atom's count (one pair at contact to round-off
    // may differ), and is refused.
    let dump = std::fs::read_to_string(d.join("deck/overlaps.dump")).unwrap();
    let last = dump.rfind("ITEM: NUMBER OF ENTRIES\n").unwrap() + "ITEM: NUMBER OF ENTRIES\n".len();
    let n: usize = dump[last..].lines().next().unwrap().parse().unwrap();
    assert!(n >= 2, "contacts open at the last sample");
    let mut short = format!("{}{}{}", &dump[..last], n - 2, &dump[last + n.to_string().len()..]);
    for _ in 0..2 {
        short.truncate(short.trim_end().rfind('\n').unwrap() + 1);
    }
    std::fs::write(d.join("bare/overlaps.dump"), short).unwrap();
    let o = hardsoft(d, &["import", "lammps", "bare/log.lammps", "--out", "short"]);
    assert!(!o.status.success() && text(&o).contains("open contacts but contact/atom counts"), "{}", text(&o));
    assert!(!d.join("short").exists(), "a refused import left a folder");

    run_ok(d, &["import", "lammps", "deck/log.lammps", "--into", "ed"]);
    assert_eq!(std::fs::read_to_string(d.join("ed/lammps.csv")).unwrap(), imported);
    run_ok(d, &["report", "ed", "--quiet"]);
    let md = std::fs::read_to_string(d.join("ed/report.md")).unwrap();
    let right = md.split("## engines at the same t_c (Fig. 2 right)").nth(1).expect("the Fig. 2 (right) section");
    let right = right.split("\n## ").next().unwrap();
    assert!(right.contains("| ED |") && right.contains("| LAMMPS |"), "{right}");
}

/// What does not fit is refused, naming why, and nothing is written: a run
/// or a scene that differs, the wrong code, a run from another initial
/// state, a second import into the same run.
#[test]
fn a_log_that_does_not_fit_is_refused() {
    if !common::references(&["lmp"], "import refusals") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("gas.toml"), small("[\"ed\"]", "")).unwrap();
    std::fs::write(d.join("other-seed.toml"), small("[\"ed\"]", "").replace("seed = 3", "seed = 4")).unwrap();
    std::fs::write(d.join("other-r.toml"), small("[\"ed\"]", "").replace("restitution = 0.9", "restitution = 0.8"))
        .unwrap();
    run_ok(d, &["export", "lammps", "gas.toml", "--out", "deck", "--quiet"]);
    common::lmp_by_hand(&d.join("deck"), 1);
    run_ok(d, &["run", "other-seed.toml", "--out", "seed4", "--quiet"]);
    let before = common::files(&d.join("seed4"));
    let refused = |args: &[&str], why: &str| {
        let o = hardsoft(d, args);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(text(&o).contains(why), "{args:?}: expected `{why}` in: {}", text(&o));
    };
    refused(&["import", "lammps", "deck/log.lammps", "--into", "seed4"], "another scene than the run in seed4");
    refused(&["import", "lammps", "deck/log.lammps", "--scene", "other-r.toml", "--out", "x"], "another scene");
    refused(&["import", "liggghts", "deck/log.lammps", "--out", "x"], "not LIGGGHTS");
    assert_eq!(common::files(&d.join("seed4")), before, "a refused import changed the run");
    assert!(!d.join("x").exists(), "a refused import left a folder");
    // The same scene, but the run started from another state.
    run_ok(d, &["run", "gas.toml", "--out", "state4", "--state", "seed4/initial_state.txt", "--quiet"]);
    refused(&["import", "lammps", "deck/log.lammps", "--into", "state4"], "export the deck with --state");
    run_ok(d, &["run", "gas.toml", "--out", "ed", "--quiet"]);
    run_ok(d, &["import", "lammps", "deck/log.lammps", "--into", "ed"]);
    refused(&["import", "lammps", "deck/log.lammps", "--into", "ed"], "already has LAMMPS");
}
