//! A calibration with both MD starts and both energies, a point the soft
//! spheres cannot run, and the report of a map folder made of it: every
//! fitted (point, contact time, start, energy) is a row, the stopped point
//! is listed with its diagnosis and not fitted, the law is fitted on the
//! training volume fractions and predicts the others, and the paper's
//! factor is tested.

mod common;

use common::{hardsoft, text};
use std::path::Path;

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = hardsoft(dir, args);
    assert!(o.status.success(), "hardsoft {}: {}", args.join(" "), text(&o));
    text(&o)
}

/// 3D, N = 200, r = 0.9, 4 replicas to τ = 1; ν = 0.25 and the training
/// volume fractions 0.1 … 0.4, and 0.05, where τ_c(0) = 0.3 makes the
/// spring so soft that a fast pair overlaps beyond 0.5 σ.
const TINY: &str = r#"description = "a tiny map member"
dim = 3
particles = 200
volume_fraction = 0.25
restitution = 0.9
seed = 3
replicas = 4
engines = ["ed", "md"]
[stop]
tau = 1.0
[md]
tau_c0 = [0.1, 0.3]
steps_per_contact = 20
[output]
samples = 12
[calibrate]
alpha = [0.1, 0.2, 0.3, 0.5, 0.7, 1.0]
volume_fraction = [0.05, 0.1, 0.2, 0.3, 0.4]
start = ["shared", "soft-thermalized"]
energy = ["kinetic", "total"]
"#;

#[test]
fn a_map_folder_reports_its_points_its_law_and_its_stopped_points() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("tiny.toml"), TINY).unwrap();
    let printed = ok(d, &["calibrate", "tiny.toml", "--out", "map/tiny", "--quiet"]);
    assert!(printed.contains("not fitted: nu = 0.05"), "{printed}");
    let cal: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("map/tiny/calibration.json")).unwrap()).unwrap();
    // 5 volume fractions × 2 contact times × 2 starts × 2 energies.
    assert_eq!(cal["points"].as_array().unwrap().len(), 40);
    let skipped = cal["skipped"].as_array().unwrap();
    assert!(!skipped.is_empty() && skipped.iter().all(|s| s["volume_fraction"] == 0.05), "{skipped:?}");
    assert!(skipped[0]["reason"].as_str().unwrap().contains("max_overlap"), "{skipped:?}");
    let csv = std::fs::read_to_string(d.join("map/tiny/calibration.csv")).unwrap();
    assert!(csv.lines().any(|l| l.ends_with(",soft-thermalized,total")), "{csv}");

    // The map: this calibration as its one member.
    let scene = hardsoft_core::Scene::from_toml(TINY).unwrap();
    let record = serde_json::json!({
        "format_version": 1,
        "name": "tiny-map",
        "members": [{ "name": "tiny", "scene_toml": scene.to_toml() }],
    });
    std::fs::write(d.join("map/calibration-map.json"), record.to_string()).unwrap();
    ok(d, &["report", "map", "--quiet"]);
    let md = std::fs::read_to_string(d.join("map/report.md")).unwrap();
    assert!(md.contains("The map of α"), "{md}");
    assert!(md.contains("Fitted: 40"), "{md}");
    // The law per start and energy, fitted on ν = 0.1 … 0.4 (8 points),
    // predicting ν = 0.25 (2 points).
    assert_eq!(md.matches("8 points, χ²/dof").count(), 4, "{md}");
    assert!(md.contains("of 2 within 2σ"), "{md}");
    assert!(md.contains("paper's"), "{md}");
    assert!(md.contains("Points the soft spheres cannot run"), "{md}");
    assert!(d.join("map/plots/calibration-map-nu.png").is_file());
}
