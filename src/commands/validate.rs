//! Validation gates: `hardsoft validate`. The gates are a table of data in
//! [`hardsoft_checks::gates`] (id, scenes, suites, tolerance and reason, and
//! the evaluation of the finished run folders); this command runs each
//! distinct scene once through the ordinary runner, measures the binary MD
//! contacts the table asks for, evaluates every gate and writes the reports.

use anyhow::{bail, Context};
use hardsoft_checks::gates::{self, BinaryContact, Gate, Input, Needs};
pub use hardsoft_checks::gates::{Faults, Suite, TC_THEORY_ERROR};
use hardsoft_core::Scene;
use hardsoft_md::{phase_sweep, ContactLaw};
use hardsoft_runner::run::{self, RunOptions};
pub use hardsoft_series::{GateResult, Series};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Runs gate scenes once each, into `out/<name>`, or takes an earlier
/// identical run from `reuse_from/<name>` (same resolved scene, finished).
struct Runner {
    out: PathBuf,
    faults: Faults,
    reuse_from: Option<PathBuf>,
    done: HashMap<String, PathBuf>,
}

impl Runner {
    fn run(&mut self, name: &str, toml: &str) -> anyhow::Result<PathBuf> {
        if let Some(p) = self.done.get(name) {
            return Ok(p.clone());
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

/// Runs the suite into `out` and returns every gate's result. With
/// `reuse_from` (the `out` of an earlier validate), finished runs of
/// identical scenes are read from there instead of being run again.
pub fn validate(
    suite: Suite,
    out: &Path,
    faults: Faults,
    reuse_from: Option<&Path>,
) -> anyhow::Result<Vec<GateResult>> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    if suite == Suite::Stress {
        return Ok(hardsoft_runner::stress::run_suite());
    }
    let reuse_from = reuse_from.map(|p| p.join("runs"));
    let mut runner = Runner { out: out.join("runs"), faults, reuse_from, done: HashMap::new() };
    let table = gates::suite(suite);
    // A scene's wall time is shared out among the gates that read it.
    let mut readers: HashMap<&str, usize> = HashMap::new();
    for s in table.iter().flat_map(Gate::scenes) {
        *readers.entry(s.name.as_str()).or_default() += 1;
    }
    let mut results = Vec::new();
    let mut wall: HashMap<String, f64> = HashMap::new();
    for g in &table {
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
        results.extend(g.evaluate(&Input { dirs: &dirs, contacts: &contacts, faults }, run_wall)?);
    }
    Ok(results)
}

/// Writes `summary.json` and the JUnit file; returns whether all passed.
pub fn write_reports(results: &[GateResult], out: &Path, junit: Option<&Path>) -> anyhow::Result<bool> {
    let summary = hardsoft_series::checks::GateSummary::new(results);
    hardsoft_series::summary::write_record(&out.join("summary.json"), &summary)?;
    if let Some(path) = junit {
        hardsoft_series::write_atomic(path, junit_xml(results).as_bytes())?;
    }
    Ok(summary.passed)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

pub fn junit_xml(results: &[GateResult]) -> String {
    let failures = results.iter().filter(|g| !g.passed).count();
    let total: f64 = results.iter().map(|g| g.wall_s).sum();
    let mut s = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"hardsoft-validate\" tests=\"{}\" failures=\"{failures}\" time=\"{total:.3}\">\n",
        results.len()
    );
    for g in results {
        let text = format!("{}: value {:.6e}, tolerance {:.6e} ({})", g.metric, g.value, g.tolerance, g.reason);
        s.push_str(&format!(
            "  <testcase classname=\"hardsoft.gates\" name=\"{}\" time=\"{:.3}\">\n",
            xml_escape(&g.id),
            g.wall_s
        ));
        if g.passed {
            s.push_str(&format!("    <system-out>{}</system-out>\n", xml_escape(&text)));
        } else {
            s.push_str(&format!("    <failure message=\"{}\">{}</failure>\n", xml_escape(&text), xml_escape(&text)));
        }
        s.push_str("  </testcase>\n");
    }
    s.push_str("</testsuite>\n");
    s
}

/// One line per gate for the terminal.
pub fn table(results: &[GateResult]) -> String {
    let mut s = String::new();
    for g in results {
        s.push_str(&format!(
            "{:<4} {:<16} value {:>10.3e}  tolerance {:>10.3e}  ({:.1} s)\n",
            if g.passed { "PASS" } else { "FAIL" },
            g.id,
            g.value,
            g.tolerance,
            g.wall_s
        ));
    }
    let failed = results.iter().filter(|g| !g.passed).count();
    s.push_str(&format!("{} passed, {} failed\n", results.len() - failed, failed));
    s
}

pub fn parse_suite(s: &str) -> anyhow::Result<Suite> {
    match s {
        "ci" => Ok(Suite::Ci),
        "full" => Ok(Suite::Full),
        "stress" => Ok(Suite::Stress),
        _ => bail!("--suite {s}: must be `ci`, `full` or `stress`"),
    }
}
