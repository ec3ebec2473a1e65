//! Validation gates: `hardsoft validate`. The gates are a table of data in
//! [`hardsoft_checks::gates`] (id, scenes, suites, tolerance and reason, and
//! the evaluation of the finished run folders); this command runs each
//! distinct scene once through the ordinary runner, measures the binary MD
//! contacts the table asks for, evaluates every gate and writes the reports.

use anyhow::{bail, Context};
use chrono::{DateTime, Utc};
use hardsoft_checks::gates::{self, BinaryContact, Gate, Input, Needs};
pub use hardsoft_checks::gates::{Faults, Suite};
use hardsoft_core::Scene;
use hardsoft_md::{phase_sweep, ContactLaw};
use hardsoft_runner::checkpoint::is_interrupted;
use hardsoft_runner::run::{self, RunOptions};
pub use hardsoft_series::{GateResult, Series};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Runs gate scenes once each, into `out/<name>`, or takes an earlier
/// identical run from `reuse_from/<name>` (same resolved scene, finished).
struct Runner {
    out: PathBuf,
    faults: Faults,
    reuse_from: Option<PathBuf>,
    done: HashMap<String, PathBuf>,
    /// Scenes whose run failed, with the error: not run again for the
    /// next gate that reads them.
    failed: HashMap<String, String>,
}

impl Runner {
    fn run(&mut self, name: &str, toml: &str) -> anyhow::Result<PathBuf> {
        if let Some(p) = self.done.get(name) {
            return Ok(p.clone());
        }
        if let Some(e) = self.failed.get(name) {
            bail!("{e}");
        }
        let result = self.run_once(name, toml);
        if let Err(e) = &result {
            if !is_interrupted(e) {
                self.failed.insert(name.to_string(), format!("{e:#}"));
            }
        }
        result
    }

    fn run_once(&mut self, name: &str, toml: &str) -> anyhow::Result<PathBuf> {
        if self.faults.fail_scene == Some(name) {
            bail!("the run of gate scene {name} was made to fail (test fault)");
        }
        let mut scene = Scene::from_toml(toml).with_context(|| format!("gate scene {name}"))?;
        if let Some(spc) = self.faults.md_steps_per_contact {
            scene.md.steps_per_contact = Some(hardsoft_core::scene::Param::One(spc));
        }
        if let Some(prev) = self.reuse_from.as_ref().map(|r| r.join(name)) {
            let same = std::fs::read_to_string(prev.join("scene.toml")).is_ok_and(|t| t == scene.to_toml());
            let finished = hardsoft_series::read_summary(&prev).is_ok_and(|s| s.status().is_ok());
            // A broken TC rule changes every run that uses TC.
            let uses_tc = scene.cases().iter().any(|c| c.scene.ed_contact_time() > 0.0);
            if same && finished && !(self.faults.break_tc_rule && uses_tc) {
                self.done.insert(name.to_string(), prev.clone());
                return Ok(prev);
            }
        }
        let dir = self.out.join(name);
        let opts = RunOptions { force: true, break_tc_rule: self.faults.break_tc_rule, ..RunOptions::new(dir.clone()) };
        run::run(name, &scene, &opts)?;
        self.done.insert(name.to_string(), dir.clone());
        Ok(dir)
    }
}

/// Head-on binary contacts at each (restitution, steps per contact) swept
/// over `phases` contact phases: the worst relative error of restitution
/// and contact time. The fault replaces the steps per contact.
fn binary_contacts(cases: &[(f64, f64)], phases: usize, faults: Faults) -> anyhow::Result<Vec<BinaryContact>> {
    cases
        .iter()
        .map(|&(r, spc)| {
            let spc = faults.md_steps_per_contact.unwrap_or(spc);
            let law = ContactLaw::new(1.0, r, 1.0, false)?;
            let sweep = phase_sweep::<3>(&law, 1.0 / spc, 1.0, 0.01 * std::f64::consts::PI, 0.0, phases)?;
            let worst_error = sweep.worst_restitution_error(r).max(sweep.worst_duration_error(1.0));
            Ok(BinaryContact { restitution: r, steps_per_contact: spc, worst_error })
        })
        .collect()
}

/// A validate run: every gate's result and when each was started.
#[derive(Clone, Debug)]
pub struct Validation {
    pub results: Vec<GateResult>,
    /// When each result's gate was started (UTC), one per result.
    pub started: Vec<DateTime<Utc>>,
    pub suite_started: DateTime<Utc>,
}

/// Runs the suite into `out` and returns every gate's result. With
/// `reuse_from` (the `out` of an earlier validate), finished runs of
/// identical scenes are read from there instead of being run again.
pub fn validate(
    suite: Suite,
    out: &Path,
    faults: Faults,
    reuse_from: Option<&Path>,
) -> anyhow::Result<Vec<GateResult>> {
    Ok(validate_with(suite, out, faults, reuse_from, &mut |_| {})?.results)
}

/// [`validate`], calling `on_gate` with each result as its gate finishes.
/// A gate whose run or evaluation fails is an error (its `error` says
/// why) and the other gates still run; only a stop on request ends the
/// suite early.
pub fn validate_with(
    suite: Suite,
    out: &Path,
    faults: Faults,
    reuse_from: Option<&Path>,
    on_gate: &mut dyn FnMut(&GateResult),
) -> anyhow::Result<Validation> {
    let _lock = hardsoft_series::FolderLock::take(out)?;
    let suite_started = Utc::now();
    if suite == Suite::Stress {
        let results = hardsoft_runner::stress::run_suite();
        results.iter().for_each(&mut *on_gate);
        let started = vec![suite_started; results.len()];
        return Ok(Validation { results, started, suite_started });
    }
    let reuse_from = reuse_from.map(|p| p.join("runs"));
    let mut runner = Runner { out: out.join("runs"), faults, reuse_from, done: HashMap::new(), failed: HashMap::new() };
    let table = gates::suite(suite);
    // A scene's wall time is shared out among the gates that read it.
    let mut readers: HashMap<&str, usize> = HashMap::new();
    for s in table.iter().flat_map(Gate::scenes) {
        *readers.entry(s.name.as_str()).or_default() += 1;
    }
    let (mut results, mut started) = (Vec::new(), Vec::new());
    let mut wall: HashMap<String, f64> = HashMap::new();
    for g in &table {
        let (t0, at) = (Instant::now(), Utc::now());
        let measured = measure(g, &mut runner, &mut wall, &readers, faults);
        let gate_results = match measured {
            Ok(r) => r,
            Err(e) if is_interrupted(&e) => return Err(e),
            Err(e) => vec![errored(g, &e, t0.elapsed().as_secs_f64())],
        };
        for r in gate_results {
            on_gate(&r);
            results.push(r);
            started.push(at);
        }
    }
    Ok(Validation { results, started, suite_started })
}

/// Runs what gate `g` reads and evaluates it.
fn measure(
    g: &Gate,
    runner: &mut Runner,
    wall: &mut HashMap<String, f64>,
    readers: &HashMap<&str, usize>,
    faults: Faults,
) -> anyhow::Result<Vec<GateResult>> {
    let t0 = Instant::now();
    let mut dirs = Vec::new();
    let mut run_wall = 0.0;
    for s in g.scenes() {
        let t = Instant::now();
        dirs.push(runner.run(&s.name, &s.toml)?);
        let w = *wall.entry(s.name.clone()).or_insert_with(|| t.elapsed().as_secs_f64());
        run_wall += w / readers[s.name.as_str()] as f64;
    }
    let contacts = match &g.needs {
        Needs::BinaryContacts { cases, phases } => binary_contacts(cases, *phases, faults)?,
        Needs::Runs(_) => Vec::new(),
    };
    if !contacts.is_empty() {
        run_wall = t0.elapsed().as_secs_f64();
    }
    g.evaluate(&Input { dirs: &dirs, contacts: &contacts, faults }, run_wall)
}

/// The result of a gate that could not be measured: an error, not a pass
/// or a failure.
fn errored(g: &Gate, e: &anyhow::Error, wall_s: f64) -> GateResult {
    let msg = format!("{e:#}");
    GateResult {
        detail: serde_json::json!({ "error": msg }),
        error: Some(msg),
        id: g.id.clone(),
        metric: g.metric.clone(),
        passed: false,
        reason: g.reason.clone(),
        tolerance: g.tolerance,
        value: f64::NAN,
        wall_s,
    }
}

/// Writes `summary.json` and the JUnit file; returns whether all passed.
pub fn write_reports(v: &Validation, out: &Path, junit: Option<&Path>) -> anyhow::Result<bool> {
    let summary = hardsoft_series::checks::GateSummary::new(&v.results);
    hardsoft_series::summary::write_record(&out.join("summary.json"), &summary)?;
    if let Some(path) = junit {
        hardsoft_series::write_atomic(path, junit_xml(v)?.as_bytes())?;
    }
    Ok(summary.passed)
}

/// A time as the JUnit schema asks for it: UTC, to the second, no zone.
fn junit_time(t: &DateTime<Utc>) -> String {
    t.format("%Y-%m-%dT%H:%M:%S").to_string()
}

/// The JUnit file: one test suite, one test case per gate (a failed gate a
/// `failure`, a gate that could not be measured an `error`), times per
/// gate, and the start of each gate as a property (the Ant schema,
/// `tests/data/junit/JUnit.xsd`, has no timestamp on a test case).
pub fn junit_xml(v: &Validation) -> anyhow::Result<String> {
    use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
    let mut suite = TestSuite::new("hardsoft-validate");
    let host = hardsoft_series::provenance::Machine::this().hostname.filter(|h| !h.is_empty());
    for (k, val) in [
        ("timestamp", junit_time(&v.suite_started)),
        ("hostname", host.unwrap_or_else(|| "localhost".into())),
        ("package", "hardsoft".into()),
        ("id", "0".into()),
    ] {
        suite.extra.insert(k.into(), val.into());
    }
    suite.set_time(Duration::from_secs_f64(v.results.iter().map(|g| g.wall_s.max(0.0)).sum()));
    suite.add_property(("version", env!("CARGO_PKG_VERSION")));
    suite.add_property(("git_commit", hardsoft_series::provenance::GIT_COMMIT));
    let mut errors = String::new();
    for (g, at) in v.results.iter().zip(&v.started) {
        suite.add_property((format!("{}.timestamp", g.id), junit_time(at)));
        let text = format!("{}: value {:.6e}, tolerance {:.6e} ({})", g.metric, g.value, g.tolerance, g.reason);
        let status = match (&g.error, g.passed) {
            (Some(e), _) => {
                errors.push_str(&format!("{}: {e}\n", g.id));
                let mut s = TestCaseStatus::non_success(NonSuccessKind::Error);
                s.set_message(e.as_str()).set_type("run error").set_description(e.as_str());
                s
            }
            (None, true) => TestCaseStatus::success(),
            (None, false) => {
                let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
                s.set_message(text.as_str()).set_type("gate").set_description(text.as_str());
                s
            }
        };
        let mut case = TestCase::new(g.id.as_str(), status);
        case.set_classname("hardsoft.gates").set_time(Duration::from_secs_f64(g.wall_s.max(0.0)));
        suite.add_test_case(case);
    }
    suite.set_system_out(table(&v.results));
    suite.set_system_err(errors);
    let mut report = Report::new("hardsoft-validate");
    report.add_test_suite(suite);
    let xml = report.to_string()?;
    // The schema's `testsuites` carries no attributes (the totals are on the
    // test suite): the aggregate's opening tag is written bare.
    let open = xml.find("<testsuites").context("a JUnit report has a testsuites element")?;
    let close = open + xml[open..].find('>').context("the testsuites tag is closed")?;
    Ok(format!("{}<testsuites>{}", &xml[..open], &xml[close + 1..]))
}

/// One gate's line for the terminal.
pub fn line(g: &GateResult) -> String {
    match &g.error {
        Some(e) => format!("ERROR {:<16} ({:.1} s): {e}\n", g.id, g.wall_s),
        None => format!(
            "{:<4} {:<16} value {:>10.3e}  tolerance {:>10.3e}  ({:.1} s)\n",
            if g.passed { "PASS" } else { "FAIL" },
            g.id,
            g.value,
            g.tolerance,
            g.wall_s
        ),
    }
}

/// The gates of `suite` without running them, as `--list` prints them:
/// per gate its id, metric, the measured part of its tolerance and the
/// scenes it runs, then the reason for the tolerance (`{…}` marks a number
/// a run fills in); for the stress suite its rows.
pub fn list(suite: Suite) -> String {
    let mut s = String::new();
    if suite == Suite::Stress {
        let rows = hardsoft_runner::stress::rows();
        for r in &rows {
            let expect = match &r.expect {
                hardsoft_runner::stress::Expect::Pass { bound } => format!("passes with its value ≤ {bound:.3e}"),
                hardsoft_runner::stress::Expect::Refuse { fragment } => format!("is refused (\"{fragment}\")"),
            };
            s.push_str(&format!("{:<28} {} {}: {expect}\n    {}\n", r.id, r.engine, r.metric, r.reason));
        }
        s.push_str(&format!("{} rows\n", rows.len()));
        return s;
    }
    let table = gates::suite(suite);
    for g in &table {
        let runs = match &g.needs {
            Needs::Runs(scenes) => {
                format!("runs {}", scenes.iter().map(|x| x.name.as_str()).collect::<Vec<_>>().join(", "))
            }
            Needs::BinaryContacts { cases, phases } => {
                format!("{} binary contacts over {phases} phases", cases.len())
            }
        };
        s.push_str(&format!("{:<20} {}; tolerance {:.3e}; {runs}\n    {}\n", g.id, g.metric, g.tolerance, g.reason));
    }
    s.push_str(&format!("{} gates\n", table.len()));
    s
}

/// The closing line: how many gates passed, failed and could not be
/// measured.
pub fn totals(results: &[GateResult]) -> String {
    let errors = results.iter().filter(|g| g.error.is_some()).count();
    let failed = results.iter().filter(|g| !g.passed).count() - errors;
    let passed = results.len() - failed - errors;
    if errors == 0 {
        format!("{passed} passed, {failed} failed\n")
    } else {
        format!("{passed} passed, {failed} failed, {errors} errors\n")
    }
}

/// One line per gate for the terminal, and the totals.
pub fn table(results: &[GateResult]) -> String {
    let mut s: String = results.iter().map(line).collect();
    s.push_str(&totals(results));
    s
}

pub fn parse_suite(s: &str) -> anyhow::Result<Suite> {
    match s {
        "ci" => Ok(Suite::Ci),
        "full" => Ok(Suite::Full),
        "stress" => Ok(Suite::Stress),
        _ => Err(hardsoft_series::refuse(format_args!("--suite {s}: must be `ci`, `full` or `stress`"))),
    }
}
