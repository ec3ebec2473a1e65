//! `hardsoft report` end to end: a report of a small ED + MD sweep, every
//! image the page references exists and decodes, the page needs no network,
//! and headless Chromium renders it to a screenshot.
//!
//! The Chromium check needs Debian's `chromium` (`.ci/test` installs it and
//! sets `HARDSOFT_REQUIRE_CHROMIUM=1`, which turns the skip into a failure).

mod common;

use base64::Engine as _;
use common::{clusters_2d, hardsoft};
use std::path::{Path, PathBuf};
use std::process::Command;

/// 3D, N = 300, two contact times, ED and MD, 2 replicas, to τ = 1: a few
/// seconds; enough for every section except LAMMPS.
const SMALL: &str = r#"
description = "report test: small ED + MD sweep"
dim = 3
particles = 300
volume_fraction = 0.25
restitution = 0.99
seed = 3
engines = ["ed", "md"]
replicas = 2
[init]
thermalize_collisions = 20
[stop]
tau = 1.0
[ed]
tau_c0 = [0.1, 0.3]
[md]
tau_c0 = [0.1, 0.3]
steps_per_contact = 20
[output]
samples = 20
"#;

/// `dir/<file>`, which must hold every one of `texts`.
fn page_with(dir: &Path, file: &str, texts: &[&str]) -> String {
    let page = std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    for s in texts {
        assert!(page.contains(s), "`{s}` missing from {file}");
    }
    page
}

/// Every value of `attr="…"` in the page.
fn attribute_values(html: &str, attr: &str) -> Vec<String> {
    let key = format!("{attr}=\"");
    html.match_indices(&key)
        .map(|(i, _)| {
            let rest = &html[i + key.len()..];
            rest[..rest.find('"').expect("closed attribute")].to_string()
        })
        .collect()
}

/// Decodes a PNG; returns (width, height, number of distinct pixel values, up to 3).
fn decode_png(path: &Path) -> (u32, u32, usize) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())));
    let mut reader = decoder.read_info().unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
    let bytes = &buf[..info.buffer_size()];
    let px = info.color_type.samples();
    let mut distinct: Vec<&[u8]> = Vec::new();
    for p in bytes.chunks(px) {
        if !distinct.contains(&p) {
            distinct.push(p);
            if distinct.len() == 3 {
                break;
            }
        }
    }
    (info.width, info.height, distinct.len())
}

fn chromium() -> Option<PathBuf> {
    for name in ["chromium", "chromium-browser"] {
        if let Ok(out) = Command::new("sh").args(["-c", &format!("command -v {name}")]).output() {
            if out.status.success() {
                return Some(PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()));
            }
        }
    }
    None
}

#[test]
fn report_of_a_small_run_has_every_image_and_renders_in_chromium() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("small.toml"), SMALL).unwrap();
    let out = hardsoft(
        dir.path(),
        &["report", "small.toml", "--out", "rep", "--quiet", "--quick", "--work-precision", "true"],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep = dir.path().join("rep");
    // Sections the data supports are there, and the quick notice.
    let sections = [
        "energy against Haff",
        "Fig. 2 left",
        "Fig. 2 right",
        "collision frequency against Eq. (6)",
        "work against precision: MD step",
        "work against precision: ED statistics",
        "work against precision: binary collision",
        "Checks run for this report",
        "provenance",
        "Quick report",
    ];
    let html = page_with(&rep, "report.html", &sections);
    let md = page_with(&rep, "report.md", &sections);
    // The checks table has a verdict per check.
    assert!(html.contains("<td>PASS</td>") || html.contains("<td>FAIL</td>"));

    // Self-contained: nothing from the network, every image and link local.
    assert!(!html.contains("http://") && !html.contains("https://"), "the page must not reach the network");
    assert!(!html.contains("<script"), "no scripts");
    let images = attribute_values(&html, "src");
    assert!(images.len() >= 7, "expected the cooling and work-precision figures, got {images:?}");
    for src in &images {
        assert!(src.starts_with("plots/") && src.ends_with(".png"), "{src}");
        let (w, h, distinct) = decode_png(&rep.join(src));
        assert!(w >= 400 && h >= 300, "{src}: {w}×{h}");
        assert!(distinct >= 3, "{src} is blank");
        // The SVG twin exists and is well-formed XML.
        let svg = rep.join(src.replace(".png", ".svg"));
        let text = std::fs::read_to_string(&svg).unwrap_or_else(|e| panic!("{}: {e}", svg.display()));
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{} is not XML: {e}", svg.display()));
        assert!(md.contains(src.as_str()), "report.md lacks {src}");
    }
    for href in attribute_values(&html, "href").iter().filter(|h| !h.starts_with('#')) {
        assert!(rep.join(href).is_file(), "link {href} points nowhere");
    }

    // A second report of the same run folder reuses it (nothing is run again).
    let run_dir = rep.join("runs/small");
    let before = std::fs::read(run_dir.join("summary.json")).unwrap();
    let again = hardsoft(dir.path(), &["report", run_dir.to_str().unwrap(), "--quiet"]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(before, std::fs::read(run_dir.join("summary.json")).unwrap(), "the run was not reused");
    assert!(run_dir.join("report.html").is_file());

    // Headless Chromium renders the page to a screenshot.
    let Some(chromium) = chromium() else {
        if std::env::var("HARDSOFT_REQUIRE_CHROMIUM").as_deref() == Ok("1") {
            panic!("HARDSOFT_REQUIRE_CHROMIUM=1 but no chromium in PATH (apt-get install chromium)");
        }
        eprintln!("SKIPPED Chromium rendering: no chromium in PATH (apt-get install chromium)");
        return;
    };
    let shot = dir.path().join("screenshot.png");
    screenshot(&chromium, &rep.join("report.html"), &shot, &dir.path().join("chromium-profile"));
    let (w, h, distinct) = decode_png(&shot);
    assert_eq!((w, h), (1200, 3000), "screenshot size");
    assert!(distinct >= 3, "the screenshot is blank");

    // --single-file: the page alone, in a folder of its own, shows its plots.
    let single =
        hardsoft(dir.path(), &["report", run_dir.to_str().unwrap(), "--out", "single", "--single-file", "--quiet"]);
    assert!(single.status.success(), "{}", String::from_utf8_lossy(&single.stderr));
    let alone = dir.path().join("alone");
    std::fs::create_dir_all(&alone).unwrap();
    std::fs::copy(dir.path().join("single/report.html"), alone.join("report.html")).unwrap();
    let page = std::fs::read_to_string(alone.join("report.html")).unwrap();
    let images = attribute_values(&page, "src");
    assert!(images.len() >= 4, "{} images", images.len());
    for (k, src) in images.iter().enumerate() {
        let b64 = src.strip_prefix("data:image/png;base64,").unwrap_or_else(|| panic!("not embedded: {src:.60}"));
        let png = base64::engine::general_purpose::STANDARD.decode(b64).expect("base64");
        let file = dir.path().join(format!("embedded-{k}.png"));
        std::fs::write(&file, png).unwrap();
        let (w, h, distinct) = decode_png(&file);
        assert!(w >= 400 && h >= 300 && distinct >= 3, "embedded image {k}: {w}×{h}");
    }
    assert!(attribute_values(&page, "href").iter().all(|h| h.starts_with('#')), "a link to a file beside the page");
    assert_eq!(std::fs::read_dir(&alone).unwrap().count(), 1, "nothing beside the page");
    // Rendered alone, and against the same page with its images broken:
    // the plots are what differs.
    let broken = alone.join("broken.html");
    let mut cut = page.clone();
    for src in &images {
        cut = cut.replace(src.as_str(), "data:image/png;base64,AAAA");
    }
    std::fs::write(&broken, cut).unwrap();
    let (shot_alone, shot_broken) = (dir.path().join("alone.png"), dir.path().join("broken.png"));
    screenshot(&chromium, &alone.join("report.html"), &shot_alone, &dir.path().join("profile-alone"));
    screenshot(&chromium, &broken, &shot_broken, &dir.path().join("profile-broken"));
    let (a, b) = (pixels(&shot_alone), pixels(&shot_broken));
    let differing = a.chunks(4).zip(b.chunks(4)).filter(|(p, q)| p != q).count();
    println!("single file: {} images embedded; {differing} of 1200×3000 pixels differ with them broken", images.len());
    // The first plot alone is at least 400×300 of the 1200×3000 window.
    assert!(differing > 400 * 300, "only {differing} pixels differ: the embedded images did not render");
}

/// A headless Chromium screenshot of `page`, 1200×3000.
fn screenshot(chromium: &Path, page: &Path, shot: &Path, profile: &Path) {
    std::fs::create_dir_all(profile).unwrap();
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let status = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            &format!("--user-data-dir={}", profile.display()),
            &format!("--screenshot={}", shot.display()),
            "--window-size=1200,3000",
            &url,
        ])
        .output()
        .expect("chromium starts");
    assert!(status.status.success(), "chromium failed: {}", String::from_utf8_lossy(&status.stderr));
}

/// The pixels of a PNG as RGBA bytes.
fn pixels(path: &Path) -> Vec<u8> {
    let mut decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::ALPHA);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

#[test]
fn report_of_an_unknown_scene_or_an_empty_folder_says_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let out = hardsoft(dir.path(), &["report", "no-such-scene"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such-scene") && err.contains("fig2"), "{err}");
    std::fs::create_dir_all(dir.path().join("empty")).unwrap();
    let out = hardsoft(dir.path(), &["report", "empty"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("empty") && err.contains("no run"), "{err}");
    // A folder that shares a built-in scene's name does not hide the scene.
    std::fs::create_dir_all(dir.path().join("ed-md-3d")).unwrap();
    let out = hardsoft(dir.path(), &["report", "ed-md-3d", "--out", "rep", "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A replicated cluster run gets the saturation section: every replica's
/// exponents over the last decade, and their mean against the paper's laws.
#[test]
fn replicated_cluster_runs_are_measured_replica_by_replica() {
    let dir = tempfile::tempdir().unwrap();
    let scene = format!("replicas = 4\n{}", clusters_2d(900, 2, 50.0, "[1, 50]"));
    std::fs::write(dir.path().join("sat.toml"), scene).unwrap();
    let run = hardsoft(dir.path(), &["run", "sat.toml", "--out", "run", "--quiet"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let out = hardsoft(dir.path(), &["report", "run", "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let texts = ["Saturation regime over replicas (run)", "E exponent", "f_c exponent", "the paper's -2"];
    let html = page_with(&dir.path().join("run"), "report.html", &texts);
    // One row per replica, numbered 0 … 3.
    for k in 0..4 {
        assert!(html.contains(&format!("<tr><td>{k}</td><td>-")), "no row for replica {k}");
    }
    let (w, h, distinct) = decode_png(&dir.path().join("run/plots/growth-saturation-run.png"));
    assert!(w >= 300 && h >= 300 && distinct >= 3, "{w}×{h}, {distinct} colours");
}

#[test]
fn cluster_growth_report_has_figs_1_3_4_5_and_the_regime_table() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("clusters.toml"), clusters_2d(2500, 2, 50.0, "[1, 50]")).unwrap();
    let run = hardsoft(dir.path(), &["run", "clusters.toml", "--out", "run", "--quiet"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let out = hardsoft(dir.path(), &["report", "run", "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep = dir.path().join("run");
    let html = page_with(
        &rep,
        "report.html",
        &[
            "Cluster growth: energy and collision frequency (Fig. 1)",
            "Cluster growth: cluster moments (Fig. 4)",
            "Cluster growth: the three regimes measured",
            "Cluster growth: snapshots (Figs. 3, 5)",
            "cluster-growth exponent",
            "m_x plateau",
        ],
    );
    // The regime table has the run's row: r, and the τ at which it left the HCS.
    assert!(html.contains("<tr><td>0.8</td><td>"), "no regime row for r = 0.8");
    let images = attribute_values(&html, "src");
    let snapshots: Vec<&String> = images.iter().filter(|s| s.contains("tau_")).collect();
    assert_eq!(snapshots.len(), 4, "two snapshots, each whole and zoomed: {images:?}");
    for src in &images {
        let (w, h, distinct) = decode_png(&rep.join(src));
        assert!(w >= 300 && h >= 300 && distinct >= 3, "{src}: {w}×{h}, {distinct} colours");
        if src.contains("growth-") {
            assert!(rep.join(src.replace(".png", ".svg")).is_file(), "{src} has no SVG twin");
        }
    }
}

#[test]
fn stress_report_has_the_stability_matrix_table_and_heat_map() {
    let dir = tempfile::tempdir().unwrap();
    // Steps per contact across the stability limit: refusals and passes.
    let env = [("HARDSOFT_STRESS_FILTER", "md-steps-per-contact".to_string())];
    let v = common::hardsoft_with(dir.path(), &["validate", "--suite", "stress", "--out", "st"], &env);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let out = hardsoft(dir.path(), &["report", "st", "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let html = std::fs::read_to_string(dir.path().join("st/report.html")).unwrap();
    assert!(html.contains("Stability matrix (hardsoft validate --suite stress)"));
    assert!(html.contains("were refused as they must be") && html.contains("0 failed"), "the summary line");
    assert!(html.contains("md-steps-per-contact-200.000"), "a row of the table");
    assert!(html.matches("<td>PASS</td>").count() >= 5);
    let (w, h, distinct) = decode_png(&dir.path().join("st/plots/stress-matrix.png"));
    assert!(w >= 400 && h >= 200 && distinct >= 3, "{w}×{h}");
    let svg = std::fs::read_to_string(dir.path().join("st/plots/stress-matrix.svg")).unwrap();
    roxmltree::Document::parse(&svg).expect("the heat map's SVG is XML");
}

/// `report fig1 --quick` (a few seconds): the snapshots past the quick stop
/// τ = 10 are left out and the page says so; the replicated saturation run
/// is not counted as a fifth single run, and its section says why it
/// measures nothing (2 replicas).
#[test]
fn quick_fig1_report_says_what_it_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let t = std::time::Instant::now();
    let out = hardsoft(dir.path(), &["report", "fig1", "--quick", "--out", "rep", "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let md = page_with(
        &dir.path().join("rep"),
        "report.md",
        &[
            "snapshots at τ = 100, 1000, 3000 left out (past the stop)",
            "Saturation regime over replicas (fig1-saturation)",
            "the saturation regime is not measured: 2 replicas",
            "no cluster-growth window within τ ≤ 10",
        ],
    );
    // The regime table: one row per restitution of the four single runs.
    for r in ["0.99", "0.95", "0.9", "0.8"] {
        assert_eq!(md.matches(&format!("\n| {r} | ")).count(), 1, "rows of r = {r}:\n{md}");
    }
    for r in ["0.99", "0.95", "0.9", "0.8"] {
        let snap = dir.path().join(format!("rep/runs/fig1-r{r}/snapshots/tau_10.xyz"));
        assert!(snap.is_file(), "{} missing", snap.display());
    }
    assert!(t.elapsed().as_secs() < 60, "report fig1 --quick took {:?}", t.elapsed());
}

/// A 3D snapshot: every snapshot time gets a PNG of the slab about the
/// mid-plane, and with `snapshot_xyz = "last"` only the last gets its
/// extended-XYZ frame (which holds the whole box).
#[test]
fn a_3d_snapshot_is_a_slab_png_and_its_frame_only_at_the_last() {
    let dir = tempfile::tempdir().unwrap();
    let rest = "engines = [\"ed\"]\n[init]\nthermalize_collisions = 20\n[stop]\ntau = 2.0\n[ed]\ntau_c0 = 0.01\n\
                [output]\nsamples = 10\nsnapshots = [1.0, 2.0]\nsnapshot_xyz = \"last\"\nsnapshot_slab = 2.0\n";
    std::fs::write(dir.path().join("s.toml"), common::scene(3, 1000, 0.25, 0.9, 4, rest)).unwrap();
    let run = hardsoft(dir.path(), &["run", "s.toml", "--out", "run", "--quiet"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let snaps = dir.path().join("run/snapshots");
    assert!(!snaps.join("tau_1.xyz").exists(), "a frame before the last snapshot");
    let xyz = std::fs::read_to_string(snaps.join("tau_2.xyz")).unwrap();
    assert_eq!(xyz.lines().next(), Some("1000"), "the last frame holds every particle");
    for tau in [1, 2] {
        let (w, h, distinct) = decode_png(&snaps.join(format!("tau_{tau}.png")));
        assert!(w >= 900 && h >= 900 && distinct >= 3, "tau_{tau}.png: {w}×{h}, {distinct} colours");
    }
    // The slab is 2 σ of a box 12.8 σ deep: about 2/12.8 of the 1000 spheres.
    let summary = std::fs::read_to_string(dir.path().join("run/summary.json")).unwrap();
    assert!(summary.contains("snapshots/tau_2.xyz") && !summary.contains("snapshots/tau_1.xyz"), "{summary}");
}

/// `report fig1-3d --quick`: the 3D runs are measured replica by replica
/// (with replica 0's slab snapshots), and the 2D and 3D growth exponents
/// are set side by side; a quick run (τ ≤ 10) has no growth window, and
/// the table says so instead of leaving a row out.
#[test]
fn quick_fig1_3d_report_sets_2d_beside_3d() {
    let dir = tempfile::tempdir().unwrap();
    let out = hardsoft(dir.path(), &["report", "fig1-3d", "--quick", "--out", "rep", "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep = dir.path().join("rep");
    let md = page_with(
        &rep,
        "report.md",
        &[
            "Cluster growth over replicas (fig1-3d-r0.9)",
            "Cluster growth over replicas (fig1-3d-r0.8)",
            "Cluster growth: 2D beside 3D",
            "independently of r and D",
            "no growth window",
            "one run each, 2D,",
        ],
    );
    // One row per run in the comparison: 2D and 3D at r = 0.9 and 0.8.
    for (r, d) in [("0.9", 2), ("0.9", 3), ("0.8", 2), ("0.8", 3)] {
        assert_eq!(md.matches(&format!("\n| {r} | {d}D | ")).count(), 1, "rows of r = {r}, {d}D:\n{md}");
    }
    let slab = rep.join("plots/fig1-3d-r0.9-replica0-tau_10.png");
    let (w, h, distinct) = decode_png(&slab);
    assert!(w >= 900 && h >= 900 && distinct >= 3, "{}: {w}×{h}", slab.display());
    // The 3D frame at the (quick) stop, in replica 0's folder.
    assert!(rep.join("runs/fig1-3d-r0.9/replicas/0/snapshots/tau_10.xyz").is_file());
}
