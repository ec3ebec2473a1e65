//! Shards and merge: `hardsoft run SCENE --shard K/M` for K = 1..M and
//! `hardsoft merge` give the folder a single `hardsoft run` writes, every
//! data file byte-identical (JSON files apart from timing fields, the
//! CPU/SIMD fields, the command line and `merged_from`), whatever the
//! order of the shards; a shard interrupted and resumed changes nothing;
//! a missing, duplicated or foreign shard is refused, naming it, and
//! nothing is written.

mod common;

use common::{hardsoft, hardsoft_with, text};
use std::path::Path;

/// 3D, ED and MD, two replicas, a two-case sweep of the MD contact time:
/// 8 tasks.
fn scene_3d(seed: u64) -> String {
    common::ed_md(300, seed, 1.0, 20, "")
}

/// JSON keys a merged run may differ in beyond timing fields: the
/// machine's CPU and SIMD path (shards may run on other nodes), the
/// command that made the folder, and the list of shards.
const MERGE_FIELDS: [&str; 4] = ["cpu", "simd", "command_line", "merged_from"];

/// A folder holding `scene.toml` (and `other.toml`, when given).
fn workspace(scene: &str, other: Option<&str>) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.toml"), scene).unwrap();
    if let Some(o) = other {
        std::fs::write(dir.path().join("other.toml"), o).unwrap();
    }
    dir
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = hardsoft(dir, args);
    assert!(o.status.success(), "hardsoft {}: {}", args.join(" "), text(&o));
    text(&o)
}

/// `run scene.toml --shard K/M --out sK` for K = 1..M.
fn shards(dir: &Path, scene: &str, m: usize) {
    for k in 1..=m {
        let (shard, out) = (format!("{k}/{m}"), format!("s{k}"));
        ok(dir, &["run", scene, "--shard", &shard, "--out", &out, "--quiet"]);
        assert!(dir.join(&out).join("shard.json").is_file());
        assert!(!dir.join(&out).join("summary.json").exists(), "a shard writes no summary");
    }
}

/// Nothing but the inputs and the shards in `dir`: no OUT, no temporary.
fn assert_nothing_written(dir: &Path, out: &str) {
    assert!(!dir.join(out).exists(), "{out} was written");
    let stray: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(stray.is_empty(), "left behind: {stray:?}");
}

#[test]
fn shards_merged_in_any_order_are_the_single_run() {
    let dir = workspace(&scene_3d(11), None);
    let d = dir.path();
    ok(d, &["run", "scene.toml", "--out", "full", "--quiet"]);
    shards(d, "scene.toml", 3);
    // Each task in exactly one shard, the 8 of them.
    let mut keys = Vec::new();
    for k in 1..=3 {
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join(format!("s{k}/shard.json"))).unwrap()).unwrap();
        assert_eq!(r["tasks_of_run"], 8);
        keys.extend(r["tasks"].as_array().unwrap().iter().map(|t| t["key"].as_str().unwrap().to_string()));
    }
    keys.sort();
    assert_eq!(keys.len(), 8, "{keys:?}");
    keys.dedup();
    assert_eq!(keys.len(), 8, "a task in two shards: {keys:?}");
    for (i, order) in [["s1", "s2", "s3"], ["s3", "s1", "s2"], ["s2", "s3", "s1"]].iter().enumerate() {
        let out = format!("merged{i}");
        let mut args = vec!["merge", out.as_str()];
        args.extend(order.iter());
        ok(d, &args);
        // Per case, per replica: two state files, four series, and the
        // replica means of each engine: 2 + 2 * (2 * 2 + 2) + sweep.csv + scene.toml.
        let compared =
            common::assert_same_folders(&d.join("full"), &d.join(&out), &format!("order {order:?}"), &MERGE_FIELDS);
        assert_eq!(compared, 16, "order {order:?}");
        let p: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join(&out).join("provenance.json")).unwrap()).unwrap();
        let listed: Vec<&str> =
            p["merged_from"].as_array().unwrap().iter().map(|s| s["shard"].as_str().unwrap()).collect();
        assert_eq!(listed, ["1/3", "2/3", "3/3"]);
        assert!(!d.join(&out).join("checkpoint").exists());
    }
    // `report` takes a merged folder like any run folder.
    let r = hardsoft(d, &["report", "merged0", "--quiet"]);
    assert!(r.status.success(), "{}", text(&r));
    assert!(d.join("merged0/report.html").is_file());
}

#[test]
fn missing_duplicated_and_foreign_shards_are_refused_and_nothing_is_written() {
    let other = scene_3d(12);
    let dir = workspace(&scene_3d(11), Some(&other));
    let d = dir.path();
    shards(d, "scene.toml", 3);
    // The same scene name, another seed: another scene.
    std::fs::create_dir(d.join("elsewhere")).unwrap();
    std::fs::write(d.join("elsewhere/scene.toml"), &other).unwrap();
    ok(d, &["run", "elsewhere/scene.toml", "--shard", "2/3", "--out", "foreign", "--quiet"]);
    let cases: [(&[&str], &[&str]); 3] = [
        (&["s1", "s3"], &["tasks missing", "shard 2/3 not given"]),
        (&["s1", "s2", "s2", "s3"], &["shard 2/3 is given 2 times", "held 2 times"]),
        (&["s1", "foreign", "s3"], &["foreign (shard 2/3) is of another scene"]),
    ];
    for (given, says) in cases {
        let mut args = vec!["merge", "out"];
        args.extend(given);
        let o = hardsoft(d, &args);
        assert!(!o.status.success(), "{given:?} was merged");
        for s in says {
            assert!(text(&o).contains(s), "{given:?}: the message lacks `{s}`: {}", text(&o));
        }
        assert!(text(&o).contains("Nothing was written"), "{}", text(&o));
        assert_nothing_written(d, "out");
    }
    // The names of the missing tasks: those of shard 2.
    let s2: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("s2/shard.json")).unwrap()).unwrap();
    let o = hardsoft(d, &["merge", "out", "s1", "s3"]);
    for t in s2["tasks"].as_array().unwrap() {
        assert!(text(&o).contains(t["key"].as_str().unwrap()), "{}", text(&o));
    }
    // A folder with no shard in it.
    let o = hardsoft(d, &["merge", "out", "s1", "s2", "elsewhere"]);
    assert!(!o.status.success() && text(&o).contains("holds no shard"), "{}", text(&o));
    assert_nothing_written(d, "out");
}

#[test]
fn more_shards_than_tasks_and_k_outside_1_to_m_are_refused() {
    let dir = workspace(&scene_3d(11), None);
    let d = dir.path();
    let o = hardsoft(d, &["run", "scene.toml", "--shard", "1/9", "--out", "x", "--quiet"]);
    assert!(!o.status.success() && text(&o).contains("8 tasks") && text(&o).contains("at most 8"), "{}", text(&o));
    for bad in ["0/3", "4/3"] {
        let o = hardsoft(d, &["run", "scene.toml", "--shard", bad, "--out", "x", "--quiet"]);
        assert!(!o.status.success() && text(&o).contains("outside 1..3"), "{bad}: {}", text(&o));
    }
    assert!(!d.join("x").exists());
}

#[test]
fn an_interrupted_shard_resumes_and_the_merge_is_unchanged() {
    let dir = workspace(&scene_3d(11), None);
    let d = dir.path();
    ok(d, &["run", "scene.toml", "--out", "full", "--quiet"]);
    shards(d, "scene.toml", 3);
    // Shard 2 again, stopped at its k-th check, the first k past the
    // thermalization that falls inside an engine run (its snapshot is
    // written), then resumed.
    let in_engine = |k: u64| {
        let _ = std::fs::remove_dir_all(d.join("r2"));
        let o = hardsoft_with(
            d,
            &["run", "scene.toml", "--shard", "2/3", "--out", "r2", "--quiet"],
            &[("HARDSOFT_STOP_AFTER_POLLS", k.to_string())],
        );
        assert_eq!(o.status.code(), Some(130), "k = {k}: {}", text(&o));
        assert!(text(&o).contains("hardsoft run --resume r2"), "{}", text(&o));
        has_engine_snapshot(&d.join("r2"))
    };
    assert!((100..200).step_by(5).any(in_engine), "no stop inside an engine");
    assert!(!d.join("r2/shard.json").exists());
    let o = hardsoft(d, &["merge", "out", "s1", "r2", "s3"]);
    assert!(!o.status.success() && text(&o).contains("not finished"), "{}", text(&o));
    assert_nothing_written(d, "out");
    ok(d, &["run", "--resume", "r2", "--quiet"]);
    let again = hardsoft(d, &["run", "--resume", "r2", "--quiet"]);
    assert!(!again.status.success() && text(&again).contains("finished shard"), "{}", text(&again));
    ok(d, &["merge", "out", "s1", "r2", "s3"]);
    let compared =
        common::assert_same_folders(&d.join("full"), &d.join("out"), "merge with a resumed shard", &MERGE_FIELDS);
    assert_eq!(compared, 16);
}

/// Whether the checkpoint of `run` holds an engine's snapshot.
fn has_engine_snapshot(run: &Path) -> bool {
    std::fs::read_dir(run.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .any(|p| p.extension().is_some_and(|x| x == "ckpt") && !p.ends_with("run.ckpt"))
}

#[test]
fn cluster_files_and_snapshots_of_merged_shards_are_the_single_run() {
    // 2D clusters and snapshots over two replicas, in two shards.
    let scene =
        common::clusters_2d(900, 3, 5.0, "[1, 5]").replace("engines = [\"ed\"]", "engines = [\"ed\"]\nreplicas = 2");
    let dir = workspace(&scene, None);
    let d = dir.path();
    ok(d, &["run", "scene.toml", "--out", "full", "--quiet"]);
    shards(d, "scene.toml", 2);
    ok(d, &["merge", "out", "s2", "s1"]);
    let compared = common::assert_same_folders(&d.join("full"), &d.join("out"), "clusters", &MERGE_FIELDS);
    let files = common::files(&d.join("out"));
    let has = |part: &str| files.keys().any(|p| p.to_string_lossy().contains(part));
    assert!(has("clusters.csv") && has("cluster_sizes.csv") && has("snapshots/"), "{:?}", files.keys());
    assert!(compared >= 10, "{compared} files compared");
}

/// A small calibration: 3D, N = 200, 4 replicas, two MD contact times,
/// four α: one MD run (8 tasks) and two ED runs (16 tasks each).
fn calibration_scene() -> String {
    let rest = r#"replicas = 4
engines = ["ed", "md"]
[init]
thermalize_collisions = 20
[stop]
tau = 1.0
[md]
tau_c0 = [0.1, 0.3]
steps_per_contact = 20
[output]
samples = 20
[calibrate]
alpha = [0.1, 0.3, 0.5, 1.0]
"#;
    common::scene(3, 200, 0.25, 0.9, 5, rest)
}

#[test]
fn a_sharded_calibration_merged_run_by_run_fits_as_the_single_one() {
    let dir = workspace(&calibration_scene(), None);
    let d = dir.path();
    ok(d, &["calibrate", "scene.toml", "--out", "direct", "--quiet"]);
    let mut merges = Vec::new();
    for k in 1..=3 {
        let said = ok(d, &["calibrate", "scene.toml", "--out", "sh", "--shard", &format!("{k}/3"), "--quiet"]);
        assert!(!d.join("sh/calibration.csv").exists(), "a shard fits nothing");
        merges = said.lines().filter_map(|l| l.trim().strip_prefix("hardsoft merge ")).map(String::from).collect();
        assert!(said.contains("hardsoft calibrate scene.toml --out sh"), "{said}");
    }
    // The merge commands printed: one per run (the MD sweep, an ED grid
    // per MD contact time).
    assert_eq!(merges.len(), 3, "{merges:?}");
    for m in &merges {
        let mut args = vec!["merge"];
        args.extend(m.split(' '));
        ok(d, &args);
    }
    ok(d, &["calibrate", "scene.toml", "--out", "sh", "--quiet"]);
    for f in ["calibration.csv", "calibration.json"] {
        assert!(
            std::fs::read(d.join("direct").join(f)).unwrap() == std::fs::read(d.join("sh").join(f)).unwrap(),
            "{f} differs"
        );
    }
    // The fit took the merged runs as they were: nothing was run again.
    let p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("sh/nu0.25-r0.9/md/provenance.json")).unwrap()).unwrap();
    assert_eq!(p["merged_from"].as_array().map(Vec::len), Some(3));

    // The same runs fitted on E_total instead of E: nothing runs again, and
    // α grows (U ≥ 0 lifts MD's curve, and ED's E rises with α).
    let alphas = |f: &str| -> Vec<(f64, String)> {
        let text = std::fs::read_to_string(d.join("direct").join(f)).unwrap();
        let mut lines = text.lines();
        assert!(lines.next().unwrap().ends_with(",start,energy"));
        lines
            .map(|l| {
                let c: Vec<&str> = l.split(',').collect();
                (c[1].parse().unwrap(), c[c.len() - 2..].join(","))
            })
            .collect()
    };
    let kinetic = alphas("calibration.csv");
    let md_prov = std::fs::read(d.join("direct/nu0.25-r0.9/md/provenance.json")).unwrap();
    ok(d, &["calibrate", "scene.toml", "--out", "direct", "--force", "--quiet", "--set", "calibrate.energy=total"]);
    assert_eq!(std::fs::read(d.join("direct/nu0.25-r0.9/md/provenance.json")).unwrap(), md_prov, "MD ran again");
    let total = alphas("calibration.csv");
    for ((ak, wk), (at, wt)) in kinetic.iter().zip(&total) {
        assert_eq!((wk.as_str(), wt.as_str()), ("shared,kinetic", "shared,total"));
        assert!(at > ak, "α on E_total {at} against {ak} on E");
    }
}

#[test]
fn a_sharded_report_merged_renders_from_the_merged_run() {
    let dir = workspace(&scene_3d(11), None);
    let d = dir.path();
    let mut said = String::new();
    for k in 1..=2 {
        said = ok(d, &["report", "scene.toml", "--out", "rep", "--shard", &format!("{k}/2"), "--quiet"]);
        assert!(!d.join("rep/report.html").exists(), "a shard renders nothing");
    }
    let merge =
        said.lines().find_map(|l| l.trim().strip_prefix("hardsoft merge ")).expect("a merge command").to_string();
    assert_eq!(merge, "rep/runs/scene rep/shards/1/runs/scene rep/shards/2/runs/scene");
    assert!(said.contains("hardsoft report scene.toml --out rep"), "{said}");
    let mut args = vec!["merge"];
    args.extend(merge.split(' '));
    ok(d, &args);
    ok(d, &["run", "scene.toml", "--out", "full", "--quiet"]);
    common::assert_same_folders(&d.join("full"), &d.join("rep/runs/scene"), "the report's run", &MERGE_FIELDS);
    ok(d, &["report", "scene.toml", "--out", "rep", "--quiet"]);
    assert!(d.join("rep/report.html").is_file());
    // Rendered from the merged run, not a new one.
    let p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("rep/runs/scene/provenance.json")).unwrap()).unwrap();
    assert_eq!(p["merged_from"].as_array().map(Vec::len), Some(2));
}
