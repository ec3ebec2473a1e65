//! `hardsoft validate --suite ci` passes, its JUnit file names every gate,
//! and each deliberately wrong input makes its gate fail. The
//! fault runs reuse the ci suite's simulations wherever the scene is
//! unchanged, so nothing heavy runs twice.
use hardsoft::commands::validate::{self as gates, Faults, Suite};
use std::path::Path;
use std::process::Command;

/// Checks `junit` with `xmllint --schema` against the Ant JUnit schema of
/// `tests/data/junit/` (skipped without xmllint unless `.ci/test` asks).
fn assert_valid_junit(junit: &Path) {
    let schema = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/junit/JUnit.xsd");
    let o = match Command::new("xmllint").arg("--noout").arg("--schema").arg(&schema).arg(junit).output() {
        Ok(o) => o,
        Err(e) => {
            assert_ne!(std::env::var("HARDSOFT_REQUIRE_XMLLINT").as_deref(), Ok("1"), "xmllint: {e}");
            eprintln!("SKIPPED the JUnit schema check: no xmllint (apt-get install libxml2-utils)");
            return;
        }
    };
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("validates"), "{}: {err}", junit.display());
}

const GATES: [&str; 13] = [
    "ed-enskog-2d",
    "ed-enskog-3d",
    "ed-haff-3d",
    "ed-haff-2d",
    "ed-tc-j-0.03",
    "ed-tc-j-0.1",
    "ed-tc-j-0.3",
    "md-binary",
    "md-haff",
    "ed-md",
    "ed-eos-2d",
    "ed-eos-2d-dense",
    "ed-eos-3d",
];

#[test]
fn ci_suite_passes_and_every_fault_fails_its_gate() {
    let dir = tempfile::tempdir().unwrap();
    let ci = dir.path().join("ci");
    let junit = dir.path().join("junit.xml");
    let o = Command::new(env!("CARGO_BIN_EXE_hardsoft"))
        .args(["validate", "--suite", "ci", "--out"])
        .arg(&ci)
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    println!("{stdout}");
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).expect("JUnit parses");
    let names: Vec<&str> =
        doc.descendants().filter(|n| n.has_tag_name("testcase")).filter_map(|n| n.attribute("name")).collect();
    assert_eq!(names, GATES);
    assert_eq!(doc.descendants().filter(|n| n.has_tag_name("failure")).count(), 0);
    assert_valid_junit(&junit);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ci.join("summary.json")).unwrap()).unwrap();
    for g in summary["gates"].as_array().unwrap() {
        assert!(g["reason"].as_str().unwrap().len() > 20, "gate {} has no reason", g["id"]);
    }

    let cases: [(&str, Faults, &[&str]); 4] = [
        (
            "wrong-restitution-in-theory",
            Faults { theory_restitution_offset: -0.01, ..Faults::default() },
            &["ed-haff-3d", "ed-haff-2d", "ed-tc-j-0.03", "ed-tc-j-0.1", "ed-tc-j-0.3", "md-haff"],
        ),
        ("md-step-too-large", Faults { md_steps_per_contact: Some(10.0), ..Faults::default() }, &["md-binary"]),
        (
            "broken-tc-rule",
            Faults { break_tc_rule: true, ..Faults::default() },
            &["ed-tc-j-0.03", "ed-tc-j-0.1", "ed-tc-j-0.3"],
        ),
        // Ten times C0's stated uncertainty: 0.6 % of P_AHY at ν = 0.8,
        // against a bound of about 0.2 %.
        ("wrong-ahy-constant", Faults { ahy_c0_offset: 0.1, ..Faults::default() }, &["ed-eos-2d-dense"]),
    ];
    // A gate whose run fails is an error in summary.json and the JUnit
    // file; every other gate is still measured (and passes, as above).
    let failing = Faults { fail_scene: Some("enskog-2d"), ..Faults::default() };
    let out = dir.path().join("run-error");
    let mut printed = Vec::new();
    let v = gates::validate_with(Suite::Ci, &out, failing, Some(&ci), &mut |g| printed.push(g.id.clone())).unwrap();
    let junit = dir.path().join("junit-error.xml");
    assert!(!gates::write_reports(&v, &out, Some(&junit)).unwrap());
    assert_eq!(printed, GATES, "each gate is reported as it finishes");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rows = summary["gates"].as_array().unwrap();
    assert_eq!(rows.len(), GATES.len());
    for g in rows {
        let errored = g["id"] == "ed-enskog-2d";
        assert_eq!(g["passed"], !errored, "{g}");
        assert_eq!(g["error"].as_str().is_some_and(|e| e.contains("enskog-2d was made to fail")), errored, "{g}");
    }
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).expect("JUnit parses");
    let suite = doc.descendants().find(|n| n.has_tag_name("testsuite")).unwrap();
    assert_eq!(
        (suite.attribute("tests"), suite.attribute("errors"), suite.attribute("failures")),
        (Some(GATES.len().to_string().as_str()), Some("1"), Some("0"))
    );
    let error = doc.descendants().find(|n| n.has_tag_name("error")).unwrap();
    assert_eq!(error.parent().unwrap().attribute("name"), Some("ed-enskog-2d"));
    assert!(error.attribute("message").unwrap().contains("made to fail"));
    for n in doc.descendants().filter(|n| n.has_tag_name("testcase")) {
        assert!(n.attribute("time").unwrap().parse::<f64>().unwrap() >= 0.0);
    }
    // A start time per gate, and the suite's.
    let stamps = doc.descendants().filter(|n| n.attribute("name").is_some_and(|a| a.ends_with(".timestamp")));
    assert_eq!(stamps.count(), GATES.len());
    assert!(suite.attribute("timestamp").is_some_and(|t| t.len() == 19));
    assert_valid_junit(&junit);

    for (name, faults, must_fail) in cases {
        let results = gates::validate(Suite::Ci, &dir.path().join(name), faults, Some(&ci)).unwrap();
        print!("{name}:\n{}", gates::table(&results));
        for id in must_fail {
            let g = results.iter().find(|g| g.id == *id).unwrap();
            assert!(!g.passed, "{name}: gate {id} passed ({} ≤ {})", g.value, g.tolerance);
        }
    }
}

#[test]
fn list_names_every_gate_of_the_suite_and_runs_nothing() {
    let cwd = tempfile::tempdir().unwrap();
    for (suite, s) in [("ci", Suite::Ci), ("full", Suite::Full)] {
        let o = Command::new(env!("CARGO_BIN_EXE_hardsoft"))
            .args(["validate", "--suite", suite, "--list"])
            .current_dir(cwd.path())
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
        let ids: Vec<&str> =
            stdout.lines().filter(|l| !l.starts_with(' ')).filter_map(|l| l.split_whitespace().next()).collect();
        let table: Vec<String> = hardsoft_checks::gates::suite(s).into_iter().map(|g| g.id).collect();
        assert_eq!(ids[..ids.len() - 1], table.iter().map(String::as_str).collect::<Vec<_>>()[..], "{stdout}");
        assert!(stdout.ends_with(&format!("{} gates\n", table.len())), "{stdout}");
        // Every gate is followed by its reason.
        assert_eq!(stdout.lines().filter(|l| l.starts_with("    ")).count(), table.len(), "{stdout}");
    }
    let full = hardsoft_checks::gates::suite(Suite::Full).into_iter().map(|g| g.id).collect::<Vec<_>>();
    for id in GATES.iter().chain(&["ed-haff-3d-large", "ed-haff-3d-dense"]) {
        assert!(full.iter().any(|g| g == id), "{id} missing from the full suite");
    }
    assert_eq!(std::fs::read_dir(cwd.path()).unwrap().count(), 0, "--list wrote files");
}
