//! `hardsoft report`: runs what a scene's report needs and is missing, then
//! renders `report.html` (self-contained: inline CSS, images beside it) and
//! `report.md`, every plot as PNG and SVG. Sections appear only when the
//! data supports them: energy against Haff's law, E/E_τ against the J
//! equation (Fig. 2 left), the engines at the same t_c (Fig. 2 right), the
//! collision frequency against Eq. (6), the checks run on this scene, work
//! against precision, and the provenance.

pub mod analysis;
pub mod calibration;
pub mod calibration_map;
pub mod contacts;
pub mod data;
pub mod growth;
pub mod growth_replicas;
pub mod html;
pub mod plot;
pub mod snapshot;
pub mod stress;
pub mod workprecision;

use analysis::{deviation, effective_tau_c0, last_ratio, peak};
use anyhow::Context;
use data::{CaseData, EngineData, RunData};
use hardsoft_checks::jcheck;
use hardsoft_checks::theory::{self, haff_energy, JSolution, Psi};
use hardsoft_series::checks::CheckRecord;
use hardsoft_series::stats::t_quantile;
use hardsoft_series::GateResult;
use html::{Doc, Section};
use plot::{Figure, Panel, Series, Shape, GREY, PALETTE};
use plotters::style::RGBColor;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to render: the run folders (made by the caller) and the folders of
/// a calibration or a stress suite.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The report's name (title, default folder).
    pub name: String,
    /// What the user asked for, as typed (for "How this report was made").
    pub spec: String,
    pub out: PathBuf,
    pub quick: bool,
    pub runs: Vec<PlannedRun>,
    pub calibration_dir: Option<PathBuf>,
    /// A folder of `hardsoft calibrate calibrate-map`.
    pub calibration_map_dir: Option<PathBuf>,
    pub stress_dir: Option<PathBuf>,
    /// Every image embedded in `report.html` (`hardsoft report --single-file`).
    pub single_file: bool,
}

/// One finished run folder of a report.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    pub name: String,
    pub dir: PathBuf,
    /// What a quick report changed in the scene.
    pub note: Option<String>,
    pub work_precision: Option<WorkPrecisionRuns>,
}

/// The finished runs of a work-precision diagram ([`workprecision::Settings::runs`]
/// below `dir`) and the binary-collision curves.
#[derive(Clone, Debug)]
pub struct WorkPrecisionRuns {
    pub settings: workprecision::Settings,
    pub dir: PathBuf,
    pub binary: Vec<(f64, workprecision::BinaryCurve)>,
}

/// What `hardsoft report` made.
#[derive(Clone, Debug)]
pub struct ReportResult {
    pub html: PathBuf,
    pub markdown: PathBuf,
    pub wall_s: f64,
    pub checks_passed: usize,
    pub checks_failed: usize,
}

/// Renders `report.html`, `report.md`, `checks.json` and the plots of the
/// plan into `plan.out`; `started` is when the command began (the page
/// says how long it took).
pub fn render(plan: &Plan, started: Instant) -> anyhow::Result<ReportResult> {
    let out = &plan.out;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let plots = out.join("plots");
    let mut doc = Doc { title: format!("hardsoft report: {}", plan.name), notes: Vec::new(), sections: Vec::new() };
    if plan.quick {
        doc.notes.push(
            "Quick report (--quick): fewer replicas, shorter τ range and smaller systems than the scene asks for; \
             the numbers below are indicative only. Run without --quick for the real report."
                .into(),
        );
    }
    let mut checks: Vec<(String, GateResult)> = Vec::new();
    let mut findings: Vec<String> = Vec::new();
    let mut body: Vec<Section> = Vec::new();
    let mut provenance: Vec<Section> = Vec::new();
    let mut loaded: Vec<RunData> = Vec::new();
    let composite = plan.runs.len() > 1;
    for planned in &plan.runs {
        let run_name = &planned.name;
        let run = data::load(run_name, &planned.dir, &[])?;
        let prefix = if composite { format!("{run_name}: ") } else { String::new() };
        let stem = |s: &str| format!("{run_name}-{s}");
        let mut sections = scene_sections(&run, &prefix, &plots, &stem, &mut findings, planned.note.clone())?;
        for g in scene_checks(&run)? {
            checks.push((run_name.clone(), g));
        }
        if let Some(w) = &planned.work_precision {
            let wp = workprecision::load(&w.settings, &w.dir, w.binary.clone())?;
            sections.extend(workprecision::sections(&wp, &w.settings, &plots, &stem("wp"), &prefix, &mut findings)?);
        }
        body.extend(sections);
        if let Some(m) = run.provenance.as_ref().and_then(|p| p.md_start.as_ref()) {
            // The engines of this run do not all start from one state.
            findings.push(format!("{prefix}MD start {m}."));
        }
        provenance.push(provenance_section(&run, &prefix));
        loaded.push(run);
    }
    // Cluster growth across the runs (Figs. 1, 3, 4, 5), first.
    let growth = growth::sections(&loaded.iter().collect::<Vec<_>>(), &plots, &mut findings)?;
    body.splice(0..0, growth);
    if let Some(dir) = &plan.calibration_dir {
        body.extend(calibration::sections(dir, &plots, &mut findings)?);
    }
    if let Some(dir) = &plan.calibration_map_dir {
        body.extend(calibration_map::sections(dir, &plots, &mut findings)?);
    }
    if let Some(dir) = &plan.stress_dir {
        body.extend(stress::sections(dir, &plots, &mut findings)?);
    }
    let mut top = Section::new("Findings");
    if findings.is_empty() {
        top.para("No section of this report has data to compare with theory.");
    }
    for f in &findings {
        top.para(f.clone());
    }
    doc.sections.push(top);
    doc.sections.extend(body);
    doc.sections.push(checks_section(&checks));
    doc.sections.extend(provenance);
    let wall = started.elapsed().as_secs_f64();
    let mut timing = Section::new("How this report was made");
    timing.para(format!(
        "`hardsoft report {}{}` on {} threads; {:.0} s from start to this page (including runs reused from \
         an earlier report, which take no time here).",
        plan.spec,
        if plan.quick { " --quick" } else { "" },
        rayon::current_num_threads(),
        wall
    ));
    doc.sections.push(timing);
    let html_path = out.join("report.html");
    let md_path = out.join("report.md");
    let html = if plan.single_file { doc.to_single_file_html(&plots)? } else { doc.to_html() };
    hardsoft_series::write_atomic(&html_path, html.as_bytes())?;
    hardsoft_series::write_atomic(&md_path, doc.to_markdown().as_bytes())?;
    let records: Vec<CheckRecord> = checks.iter().map(|(s, g)| CheckRecord::new(s, g)).collect();
    hardsoft_series::checks::write_checks(&out.join("checks.json"), &records)?;
    let failed = checks.iter().filter(|(_, g)| !g.passed).count();
    Ok(ReportResult {
        html: html_path,
        markdown: md_path,
        wall_s: wall,
        checks_passed: checks.len() - failed,
        checks_failed: failed,
    })
}

/// The table of the checks run for this report.
fn checks_section(checks: &[(String, GateResult)]) -> Section {
    let mut gates = Section::new("Checks run for this report");
    gates.para(
        "Each check compares a measured number with a tolerance whose reason is given: statistics over the \
         replicas plus a measured theory error. A failed check is a finding, not an error of the report.",
    );
    gates.table(
        &["scene", "check", "metric", "value", "tolerance", "reason", "result"],
        checks
            .iter()
            .map(|(s, g)| {
                vec![
                    s.clone(),
                    g.id.clone(),
                    g.metric.clone(),
                    format!("{:.4}", g.value),
                    format!("{:.4}", g.tolerance),
                    g.reason.clone(),
                    if g.passed { "PASS".into() } else { "FAIL".into() },
                ]
            })
            .collect(),
    );
    gates
}

// ------------------------------------------------------------------ styles

fn engine_label(e: &str) -> &'static str {
    match e {
        "ed" => "ED",
        "md" => "MD",
        "lammps" => "LAMMPS",
        "liggghts" => "LIGGGHTS",
        _ => "?",
    }
}

/// ED solid circles, the soft spheres open symbols (as in the paper).
fn engine_marker(e: &str) -> (Shape, bool) {
    match e {
        "ed" => (Shape::Circle, true),
        "md" => (Shape::Circle, false),
        "lammps" => (Shape::Triangle, false),
        _ => (Shape::Square, false),
    }
}

/// `<engine> τc(0)=<tc>`: the legend of an engine's points.
fn engine_tc_label(engine: &str, tc: f64) -> String {
    format!("{} τc(0)={}", engine_label(engine), fmt_tc(tc))
}

/// An engine's points in its marker and the case's colour: `pts` on the
/// main panel as `label`, `residual` unlabelled on the panel below.
fn engine_points(
    panels: (&mut Panel, &mut Panel),
    engine: &str,
    color: RGBColor,
    label: String,
    pts: Curve,
    residual: Curve,
) {
    let (shape, filled) = engine_marker(engine);
    panels.0.series.push(Series::markers(label, color, pts, shape, filled));
    panels.1.series.push(Series::markers("", color, residual, shape, filled).unlabelled());
}

fn case_color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// `τ_c(0)` the engine's theory uses in this case.
fn engine_tau_c0(case: &CaseData, e: &str) -> f64 {
    if e == "ed" {
        case.ed_tau_c0
    } else {
        case.md_tau_c0.unwrap_or(0.0)
    }
}

fn tau_max(run: &RunData) -> f64 {
    run.cases
        .iter()
        .flat_map(|c| &c.engines)
        .flat_map(|e| e.tau.iter().copied())
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max)
}

/// Solved J curves by (`τ_c(0)` bits, Ψ).
type JCache = Vec<((u64, Psi), std::rc::Rc<JSolution>)>;
/// `(x, y)` points of a curve.
type Curve = Vec<(f64, f64)>;
/// `(x, lo, hi)` points of a band.
type Band = Vec<(f64, f64, f64)>;

/// Third-order J solutions per `τ_c(0)`, to `τ_max`.
struct Theory {
    tau_max: f64,
    cache: std::cell::RefCell<JCache>,
}

impl Theory {
    fn new(tau_max: f64) -> Self {
        Theory { tau_max: tau_max * 1.001, cache: Default::default() }
    }
    fn j(&self, tau_c0: f64, psi: Psi) -> anyhow::Result<std::rc::Rc<JSolution>> {
        let key = (tau_c0.to_bits(), psi);
        if let Some((_, j)) = self.cache.borrow().iter().find(|(k, _)| *k == key) {
            return Ok(j.clone());
        }
        let j = std::rc::Rc::new(JSolution::solve(tau_c0, psi, self.tau_max)?);
        self.cache.borrow_mut().push((key, j.clone()));
        Ok(j)
    }
    /// The theory curve of a case: J for `τ_c(0) > 0` in 3D, Haff otherwise.
    fn energy(&self, dim: usize, tau_c0: f64, tau: f64) -> anyhow::Result<f64> {
        Ok(if dim == 3 && tau_c0 > 0.0 {
            self.j(tau_c0, Psi::ThirdOrder)?.energy(tau.min(self.tau_max))
        } else {
            haff_energy(tau)
        })
    }
}

/// Log-spaced τ for theory lines.
fn tau_grid(lo: f64, hi: f64) -> Vec<f64> {
    let n = 200;
    (0..=n).map(|k| lo * (hi / lo).powf(k as f64 / n as f64)).collect()
}

fn tau_lo(run: &RunData) -> f64 {
    run.cases
        .iter()
        .flat_map(|c| &c.engines)
        .flat_map(|e| e.tau.iter().copied())
        .filter(|t| t.is_finite() && *t > 0.0)
        .fold(f64::INFINITY, f64::min)
}

/// `(τ, E/E_ref)` points and, with replicas, the band of the 95 % interval.
fn ratio_points(s: &EngineData, reference: impl Fn(f64) -> f64) -> (Curve, Option<Band>) {
    let pts = s.rows().map(|k| (s.tau[k], s.e[k] / reference(s.tau[k]))).collect();
    let band = s.band.as_ref().map(|(lo, hi)| {
        s.rows().map(|k| (s.tau[k], lo[k] / reference(s.tau[k]), hi[k] / reference(s.tau[k]))).collect()
    });
    (pts, band)
}

/// Largest over smallest positive y of a panel's marker series.
fn ratio_span(p: &Panel) -> f64 {
    let ys: Vec<f64> = p
        .series
        .iter()
        .filter(|s| matches!(s.style, plot::Style::Markers { .. }))
        .flat_map(|s| s.points.iter().map(|q| q.1))
        .filter(|y| y.is_finite() && *y > 0.0)
        .collect();
    let (lo, hi) = ys.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &y| (a.min(y), b.max(y)));
    if lo.is_finite() {
        hi / lo
    } else {
        1.0
    }
}

fn fmt_tc(x: f64) -> String {
    plot::tick_label(x)
}

// ---------------------------------------------------------------- sections

/// Where a section's plots go and how they and its title are named.
#[derive(Clone, Copy)]
struct Where<'a> {
    /// Title prefix (the scene's name in a composite report).
    prefix: &'a str,
    plots: &'a Path,
    stem: &'a dyn Fn(&str) -> String,
    theory: &'a Theory,
}

impl Where<'_> {
    /// Draws `fig` as `<stem>-<what>` and opens the section `<prefix><title>` with it.
    fn section(&self, what: &str, fig: &Figure, title: &str, caption: &str) -> anyhow::Result<Section> {
        plot::render_section(fig, self.plots, &(self.stem)(what), format!("{}{title}", self.prefix), caption)
    }
}

fn scene_sections(
    run: &RunData,
    prefix: &str,
    plots: &Path,
    stem: &dyn Fn(&str) -> String,
    findings: &mut Vec<String>,
    note: Option<String>,
) -> anyhow::Result<Vec<Section>> {
    let mut out = Vec::new();
    let scene = &run.scene;
    let mut intro = Section::new(format!("{prefix}scene and runs"));
    if let Some(n) = note {
        intro.note(n);
    }
    if let Some(d) = &scene.description {
        intro.para(d.clone());
    }
    intro.para(format!(
        "{}D, N = {}, ν = {}, r = {}, {} replica(s), t_E(0) = {:.5}; run folder {}.",
        scene.dim,
        scene.particles,
        scene.volume_fraction,
        scene.restitution,
        scene.replicas,
        scene.enskog_time0(),
        run.dir.display()
    ));
    let mut rows = Vec::new();
    for c in &run.cases {
        for e in &c.engines {
            let (t_last, e_last) = e.rows().last().map(|k| (e.tau[k], e.e[k])).unwrap_or((f64::NAN, f64::NAN));
            rows.push(vec![
                if c.label.is_empty() { "—".into() } else { c.label.clone() },
                engine_label(&e.engine).into(),
                fmt_tc(engine_tau_c0(c, &e.engine)),
                format!("{t_last:.3}"),
                format!("{e_last:.5e}"),
                format!("{:.1}", e.wall_s),
                e.source.clone(),
            ]);
        }
    }
    intro.table(&["case", "engine", "τ_c(0)", "last τ", "E there", "wall s (sum over replicas)", "source"], rows);
    out.push(intro);

    let has_tau = run.cases.iter().flat_map(|c| &c.engines).any(|e| e.rows().next().is_some());
    if !has_tau {
        let mut s = Section::new(format!("{prefix}no cooling data"));
        s.para("The scene has no scaled time (r = 1 or a collision stop): the cooling plots do not apply.");
        out.push(s);
        return Ok(out);
    }
    let theory = Theory::new(tau_max(run));
    let at = Where { prefix, plots, stem, theory: &theory };
    out.push(energy_section(run, &at)?);
    let ed_tc: Vec<&CaseData> = run.cases.iter().filter(|c| c.ed_tau_c0 > 0.0 && c.engine("ed").is_some()).collect();
    // The J equation is the homogeneous gas's: a clustering run leaves it
    // (fc_section says so).
    if scene.dim == 3 && !ed_tc.is_empty() && !scene.observe.clusters {
        out.push(left_section(run, &ed_tc, &at, findings)?);
    }
    let multi: Vec<&CaseData> = run.cases.iter().filter(|c| c.engines.len() >= 2).collect();
    if !multi.is_empty() {
        out.push(right_section(run, &multi, &at, findings)?);
    }
    if run.cases.iter().flat_map(|c| &c.engines).any(|e| e.fc.iter().any(|x| x.is_finite())) {
        out.push(fc_section(run, &at)?);
    }
    Ok(out)
}

fn energy_section(run: &RunData, at: &Where) -> anyhow::Result<Section> {
    let theory = at.theory;
    let dim = run.scene.dim;
    let (lo, hi) = (tau_lo(run), tau_max(run));
    let mut main = Panel::new("τ", "E = K/K(0)", true, true);
    let mut res = Panel::new("τ", "E/E_theory − 1", true, false);
    res.weight = 2;
    res.legend = false;
    main.series.push(Series::line(
        "Haff E_τ = (1+τ)⁻²",
        GREY,
        tau_grid(lo, hi).iter().map(|&t| (t, haff_energy(t))).collect(),
    ));
    res.series.push(Series::line("0", GREY, vec![(lo, 0.0), (hi, 0.0)]).unlabelled());
    let mut drawn_j: Vec<u64> = Vec::new();
    for (ci, c) in run.cases.iter().enumerate() {
        let color = case_color(ci);
        for e in &c.engines {
            let tc = engine_tau_c0(c, &e.engine);
            let label = if tc > 0.0 { engine_tc_label(&e.engine, tc) } else { engine_label(&e.engine).to_string() };
            let r: Vec<(f64, f64)> = e
                .rows()
                .map(|k| Ok((e.tau[k], e.e[k] / theory.energy(dim, tc, e.tau[k])? - 1.0)))
                .collect::<anyhow::Result<_>>()?;
            let pts = e.rows().map(|k| (e.tau[k], e.e[k])).collect();
            engine_points((&mut main, &mut res), &e.engine, color, label, pts, r);
            if dim == 3 && tc > 0.0 && !drawn_j.contains(&tc.to_bits()) {
                drawn_j.push(tc.to_bits());
                let j = theory.j(tc, Psi::ThirdOrder)?;
                main.series.push(
                    Series::line("", color, tau_grid(lo, hi).iter().map(|&t| (t, j.energy(t))).collect()).unlabelled(),
                );
            }
        }
    }
    at.section(
        "energy",
        &Figure::new(format!("{}: E against τ", run.name), vec![main, res]),
        "energy against Haff's law",
        "Kinetic energy E against the scaled time τ (log–log). Grey: Haff's law E_τ = (1+τ)⁻² (Eq. 4); coloured lines: \
         the third-order J solution (Eq. 7–8) at each τ_c(0). Below: E relative to its theory (J where τ_c(0) > 0 \
         in 3D, Haff otherwise) minus 1.",
    )
}

/// The two panels of Fig. 2: E/E_τ with Haff's line, and below it the
/// residual against the theory (`residual` labels its axis) with its zero.
fn ratio_panels(lo: f64, hi: f64, residual: &str) -> (Panel, Panel) {
    let mut main = Panel::new("τ", "E/E_τ", true, false);
    main.legend_upper_left = true;
    let mut res = Panel::new("τ", residual, true, false);
    res.weight = 2;
    res.legend = false;
    main.series.push(Series::line("Haff (E/E_τ = 1)", GREY, vec![(lo, 1.0), (hi, 1.0)]));
    res.series.push(Series::line("0", GREY, vec![(lo, 0.0), (hi, 0.0)]).unlabelled());
    (main, res)
}

/// A Fig. 2 panel pair as one figure.
fn ratio_figure(title: String, mut main: Panel, res: Panel) -> Figure {
    // A strong effect (τ_c(0) ≈ 1 peaks near 8) would flatten the rest on a linear axis.
    main.y_log = ratio_span(&main) > 2.5;
    Figure::new(title, vec![main, res])
}

fn left_section(run: &RunData, cases: &[&CaseData], at: &Where, findings: &mut Vec<String>) -> anyhow::Result<Section> {
    let Where { prefix, theory, .. } = *at;
    let (lo, hi) = (tau_lo(run), tau_max(run));
    let (mut main, mut res) = ratio_panels(lo, hi, "E_ED/E_J − 1");
    let mut rows = Vec::new();
    let mut worst_text = Vec::new();
    for (k, c) in cases.iter().enumerate() {
        let color = case_color(run.cases.iter().position(|x| std::ptr::eq(x, *c)).unwrap_or(k));
        let e = c.engine("ed").expect("filtered");
        let j3 = theory.j(c.ed_tau_c0, Psi::ThirdOrder)?;
        let jlm = theory.j(c.ed_tau_c0, Psi::LudingMcNamara)?;
        let (pts, band) = ratio_points(e, haff_energy);
        if let Some(b) = &band {
            main.series.push(Series::band(color, b));
        }
        main.series.push(Series::markers(format!("ED τc(0)={}", fmt_tc(c.ed_tau_c0)), color, pts, Shape::Circle, true));
        let grid = tau_grid(lo, hi);
        main.series
            .push(Series::line("", color, grid.iter().map(|&t| (t, j3.ratio_to_haff(t))).collect()).unlabelled());
        main.series
            .push(Series::dashed("", color, grid.iter().map(|&t| (t, jlm.ratio_to_haff(t))).collect()).unlabelled());
        let (rp, rband) = ratio_points(e, |t| j3.energy(t));
        if let Some(b) = rband {
            res.series.push(Series::band(color, &b.iter().map(|&(t, l, h)| (t, l - 1.0, h - 1.0)).collect::<Vec<_>>()));
        }
        res.series.push(
            Series::markers("", color, rp.iter().map(|&(t, q)| (t, q - 1.0)).collect(), Shape::Circle, true)
                .unlabelled(),
        );
        let d3 = deviation(e, &j3);
        let dlm = deviation(e, &jlm);
        let (pt, pq, pse) = peak(e);
        let (jt, jq) = j3.peak_ratio_to_haff();
        let (lt, lq) = last_ratio(e);
        rows.push(vec![
            fmt_tc(c.ed_tau_c0),
            format!("{pq:.4} ± {:.4} at τ = {pt:.2}", 1.96 * pse),
            format!("{jq:.4} at τ = {jt:.2}"),
            format!("{:+.4} at τ = {:.2} (± {:.4})", d3.value, d3.at_tau, 1.96 * d3.se),
            format!("{:.4}", d3.rms),
            format!("{:+.4} at τ = {:.2}", dlm.value, dlm.at_tau),
            format!("{lq:.4} at τ = {lt:.1}"),
        ]);
        worst_text.push(format!("{:+.1} % (τ_c(0) = {})", 100.0 * d3.value, fmt_tc(c.ed_tau_c0)));
    }
    let mut s = at.section(
        "ratio-j",
        &ratio_figure(format!("{}: E/E_τ against τ, ED and the J equation (Fig. 2 left)", run.name), main, res),
        "E/E_τ for several τ_c(0) against the J equation (Fig. 2 left)",
        "E/E_τ against τ (log τ) for the ED with the TC model. Filled circles: simulation (replica mean, shaded: 95 % \
         interval); solid lines: third-order J solution, Eq. (7)–(8); dashed: the mean-field Ψ_LM. Below: E_ED/E_J − 1 \
         with its 95 % band.",
    )?;
    s.table(
        &[
            "τ_c(0)",
            "ED peak E/E_τ (95 %)",
            "J (third order) peak",
            "largest E_ED/E_J − 1",
            "RMS of E_ED/E_J − 1",
            "largest E_ED/E_LM − 1",
            "E/E_τ at the end",
        ],
        rows,
    );
    s.para(
        "The ED rises above E_τ (the TC model switches dissipation off in multi-particle contacts while t_E ≲ t_c) \
         and returns towards it as the gas cools. The deviation from the J curve is measured, not assumed: the table \
         gives its largest value and where it occurs.",
    );
    s.table(&window_header(), cases.iter().map(|c| window_row(run, c, theory)).collect::<anyhow::Result<_>>()?);
    s.para(format!(
        "E_ED/E_J − 1 in %, averaged replica by replica over windows of ln(1 + τ) (mean ± standard error over \
         replicas; σ√N is the spread of one replica's window mean times √N, constant if the spread goes as \
         1/√N), and the largest deviation of the replica mean over τ ≤ 10 and τ ≤ 100 (± a bootstrap over \
         replicas of that maximum, {BOOTS} resamples). The J checks use the window means (docs/physics.md, \
         \"The J expansion's error against N\"): unlike the maximum they are not pushed up by their own noise."
    ));
    // Say where there is no J check, and why.
    let mut none = Vec::new();
    for c in cases {
        let reps =
            analysis::replica_deviations(c.engine("ed").expect("filtered"), &*theory.j(c.ed_tau_c0, Psi::ThirdOrder)?);
        if let Err(why) = jcheck::check(&jcheck_setting(run, c), &reps) {
            none.push(format!("τ_c(0) = {}: {why}", fmt_tc(c.ed_tau_c0)));
        }
    }
    if !none.is_empty() {
        s.para(format!("No ED-against-J check where the measured error does not reach: {}.", none.join("; ")));
    }
    findings.push(format!(
        "{}ED (TC model) against the third-order J solution: largest deviation {}.",
        prefix,
        worst_text.join(", ")
    ));
    Ok(s)
}

/// What the J check of case `c` depends on.
fn jcheck_setting(run: &RunData, c: &CaseData) -> jcheck::Setting {
    jcheck::Setting {
        dim: run.scene.dim,
        particles: run.scene.particles,
        volume_fraction: run.scene.volume_fraction,
        restitution: run.scene.restitution,
        tau_c0: c.ed_tau_c0,
    }
}

/// Bootstrap resamples of the largest deviation in the window table.
const BOOTS: usize = 1000;

fn window_header() -> Vec<&'static str> {
    let mut h = vec!["τ_c(0)", "replicas"];
    for w in jcheck::WINDOWS {
        h.push(match w.name {
            "early" => "0.2 ≤ τ ≤ 1: % (σ√N)",
            "peak" => "1 ≤ τ ≤ 10: % (σ√N)",
            _ => "10 ≤ τ ≤ 100: % (σ√N)",
        });
    }
    h.extend(["largest, τ ≤ 10: %", "largest, τ ≤ 100: %"]);
    h
}

/// One row of the window table: the statistics `hardsoft_checks::jcheck`
/// computes, for one case's ED replicas.
fn window_row(run: &RunData, c: &CaseData, theory: &Theory) -> anyhow::Result<Vec<String>> {
    let e = c.engine("ed").context("window table without ED")?;
    let j3 = theory.j(c.ed_tau_c0, Psi::ThirdOrder)?;
    let reps = analysis::replica_deviations(e, &j3);
    let root_n = (run.scene.particles as f64).sqrt();
    let mut row = vec![fmt_tc(c.ed_tau_c0), reps.len().to_string()];
    for w in jcheck::WINDOWS {
        row.push(match jcheck::window_stat(&reps, w) {
            Some(s) if s.replicas >= 2 => {
                format!("{:+.3} ± {:.3} ({:.3})", 100.0 * s.mean, 100.0 * s.se, 100.0 * s.sd * root_n)
            }
            Some(s) => format!("{:+.3}", 100.0 * s.mean),
            None => "—".into(),
        });
    }
    let reach = reps.iter().map(|(t, _)| t.last().copied().unwrap_or(0.0)).fold(f64::INFINITY, f64::min);
    for hi in [10.0, 100.0] {
        row.push(match jcheck::max_deviation(&reps, hi, BOOTS) {
            Some(m) if reach >= hi * (1.0 - 1e-9) && reps.len() >= 2 => {
                format!("{:+.3} ± {:.3} at τ = {:.2}", 100.0 * m.value, 100.0 * m.se_bootstrap, m.at_tau)
            }
            _ => "—".into(),
        });
    }
    Ok(row)
}

fn right_section(
    run: &RunData,
    cases: &[&CaseData],
    at: &Where,
    findings: &mut Vec<String>,
) -> anyhow::Result<Section> {
    let Where { prefix, theory, .. } = *at;
    let (lo, hi) = (tau_lo(run), tau_max(run));
    let (mut main, mut res) = ratio_panels(lo, hi, "E/E_J − 1");
    let mut rows = Vec::new();
    for c in cases {
        let ci = run.cases.iter().position(|x| std::ptr::eq(x, *c)).unwrap_or(0);
        let color = case_color(ci);
        let tc_ed = c.ed_tau_c0;
        let mut fits = Vec::new();
        for e in &c.engines {
            let tc = engine_tau_c0(c, &e.engine);
            let (pts, band) = ratio_points(e, haff_energy);
            if let Some(b) = &band {
                main.series.push(Series::band(color, b));
            }
            let th = |t: f64| theory.energy(3, tc, t).unwrap_or(f64::NAN);
            let (rp, _) = ratio_points(e, th);
            let residual = rp.iter().map(|&(t, q)| (t, q - 1.0)).collect();
            engine_points((&mut main, &mut res), &e.engine, color, engine_tc_label(&e.engine, tc), pts, residual);
            let (pt, pq, pse) = peak(e);
            let (lt, lq) = last_ratio(e);
            let fit = if tc > 0.0 && run.scene.dim == 3 { effective_tau_c0(e, tc / 20.0, tc * 3.0) } else { None };
            fits.push((e.engine.clone(), fit));
            let dev = if tc > 0.0 && run.scene.dim == 3 {
                Some(deviation(e, &*theory.j(tc, Psi::ThirdOrder)?))
            } else {
                None
            };
            rows.push(vec![
                fmt_tc(tc),
                engine_label(&e.engine).into(),
                format!("{pq:.4} ± {:.4} at τ = {pt:.2}", 1.96 * pse),
                format!("{lq:.4} at τ = {lt:.1}"),
                dev.map(|d| format!("{:+.4} at τ = {:.2}", d.value, d.at_tau)).unwrap_or_default(),
                fit.map(|f| format!("{f:.4} ({:.2} × τ_c(0))", f / tc)).unwrap_or_else(|| "—".into()),
            ]);
        }
        if run.scene.dim == 3 && tc_ed > 0.0 {
            let j = theory.j(tc_ed, Psi::ThirdOrder)?;
            main.series.push(
                Series::line("", color, tau_grid(lo, hi).iter().map(|&t| (t, j.ratio_to_haff(t))).collect())
                    .unlabelled(),
            );
        }
        let ed_peak = c.engine("ed").map(peak);
        let md_peak = c.engine("md").map(peak);
        if let (Some(ed), Some(md)) = (ed_peak, md_peak) {
            let fit = |n: &str| fits.iter().find(|(e, _)| e == n).and_then(|(_, f)| *f);
            let ratio = match (fit("md"), fit("ed")) {
                (Some(m), Some(e)) => format!(
                    "; fitted through the J curve, MD behaves like the TC model at {:.0} % of its t_c (the paper: \
                     about 70 %)",
                    100.0 * m / e
                ),
                _ => String::new(),
            };
            findings.push(format!(
                "{prefix}τ_c(0) = {}: peak E/E_τ is {:.3} for ED and {:.3} for MD at the same t_c (ED {} further \
                 from E_τ, by {:.1} % of E_τ){ratio}.",
                fmt_tc(tc_ed),
                ed.1,
                md.1,
                if ed.1 > md.1 { "is" } else { "is NOT" },
                100.0 * (ed.1 - md.1)
            ));
        }
    }
    let mut s = at.section(
        "engines",
        &ratio_figure(format!("{}: E/E_τ of each engine at the same t_c (Fig. 2 right)", run.name), main, res),
        "engines at the same t_c (Fig. 2 right)",
        "E/E_τ against τ (log τ) at the same contact time t_c. Filled circles: ED with the TC model; open circles: \
         hardsoft's soft-sphere MD; open triangles: LAMMPS; open squares: LIGGGHTS (when run). Shaded: 95 % interval \
         over replicas; lines: third-order J solution. Below: E/E_J − 1.",
    )?;
    s.table(
        &["τ_c(0)", "engine", "peak E/E_τ (95 %)", "E/E_τ at the end", "largest E/E_J − 1", "fitted τ_c(0) of J"],
        rows,
    );
    s.para(
        "The fitted τ_c(0) is the contact time whose third-order J curve fits the engine's E/E_τ best (least squares \
         in ln(E/E_τ) over all samples); its ratio between MD and ED answers the paper's question of how much smaller \
         an ED t_c must be to match MD. E is the kinetic energy K/K(0) for every engine; the soft spheres also hold \
         elastic energy in open contacts (a fraction of order τ_c(0) of the particles is in contact at any time), \
         which K leaves out: part of the MD's smaller E/E_τ, most visible at early τ, is that stored energy.",
    );
    Ok(s)
}

fn fc_section(run: &RunData, at: &Where) -> anyhow::Result<Section> {
    let te = run.scene.enskog_time0();
    let mut main = Panel::new("τ", "f_c t_E(0)", true, true);
    let mut res = Panel::new("τ", "f_c / (√E / t_E(0)) − 1", true, false);
    res.weight = 2;
    res.legend = false;
    let (lo, hi) = (tau_lo(run), tau_max(run));
    main.series.push(Series::line(
        "Haff: f_c t_E(0) = (1+τ)⁻¹",
        GREY,
        tau_grid(lo, hi).iter().map(|&t| (t, theory::haff_collision_frequency(t, te) * te)).collect(),
    ));
    res.series.push(Series::line("0", GREY, vec![(lo, 0.0), (hi, 0.0)]).unlabelled());
    for (ci, c) in run.cases.iter().enumerate() {
        for e in c.engines.iter().filter(|e| e.fc.iter().any(|x| x.is_finite())) {
            let (pts, r) = fc_points(e, te);
            let label = engine_tc_label(&e.engine, engine_tau_c0(c, &e.engine));
            engine_points((&mut main, &mut res), &e.engine, case_color(ci), label, pts, r);
        }
    }
    let note = if run.scene.observe.clusters {
        " This run observes clusters: it is made to leave the homogeneous state that Eq. (6) and the J equation \
         (Eqs. 7–8) describe, so Eq. (6) is shown but neither is checked on it (shear modes carry part of E as \
         collective flow and lower f_c below √E/t_E(0) first, clusters raise it later)."
    } else {
        ""
    };
    at.section(
        "fc",
        &Figure::new(format!("{}: collision frequency against τ", run.name), vec![main, res]),
        "collision frequency against Eq. (6)",
        &format!(
            "Collision frequency per particle f_c (ED: collisions; MD: contacts begun), in units of 1/t_E(0), \
             against τ. Grey: Haff's f_c = (1+τ)⁻¹/t_E(0); below: f_c against Eq. (6), f_c = √E/t_E(0), evaluated \
             with the measured E (mean of √E over each interval).{note}"
        ),
    )
}

/// Per interval ending at row `k`: `(k, τ_mid, f_c t_E(0), f_c/(√E/t_E(0)) − 1)`.
fn fc_rows(e: &EngineData, te: f64) -> Vec<(usize, f64, f64, f64)> {
    let mut out = Vec::new();
    for k in 1..e.tau.len().min(e.fc.len()) {
        let (t0, t1, f) = (e.tau[k - 1], e.tau[k], e.fc[k]);
        if !(f.is_finite() && t0 > 0.0 && t1 > t0) {
            continue;
        }
        let tm = (t0 * t1).sqrt();
        let sqrt_e = 0.5 * (e.e[k - 1].sqrt() + e.e[k].sqrt());
        out.push((k, tm, f * te, f * te / sqrt_e - 1.0));
    }
    out
}

/// `(τ_mid, f_c t_E(0))` and `(τ_mid, f_c/(√E/t_E(0)) − 1)` per interval.
fn fc_points(e: &EngineData, te: f64) -> (Curve, Curve) {
    let rows = fc_rows(e, te);
    (rows.iter().map(|r| (r.1, r.2)).collect(), rows.iter().map(|r| (r.1, r.3)).collect())
}

fn provenance_section(run: &RunData, prefix: &str) -> Section {
    let mut s = Section::new(format!("{prefix}provenance"));
    s.para(format!("Run folder {}; the resolved scene and provenance.json of the run:", run.dir.display()));
    s.pre(run.scene_toml.trim_end().to_string());
    s.pre(serde_json::to_string_pretty(&run.provenance).unwrap_or_default());
    s
}

// ------------------------------------------------------------------ checks

/// The checks this scene's data supports, gate-style.
pub fn scene_checks(run: &RunData) -> anyhow::Result<Vec<GateResult>> {
    let mut out = Vec::new();
    let tmax = tau_max(run);
    if tmax <= 0.0 {
        return Ok(out);
    }
    let theory = Theory::new(tmax);
    let m = run.scene.replicas;
    for c in &run.cases {
        // ED against J: the window means against the expansion's measured
        // error at this N (hardsoft_checks::jcheck). No check where the
        // measurements do not reach (another ν, r, dimension, τ_c(0) or N).
        if let Some(e) = c.engine("ed").filter(|_| c.ed_tau_c0 > 0.0) {
            let setting = jcheck_setting(run, c);
            if jcheck::not_calibrated(&setting).is_none() {
                let reps = analysis::replica_deviations(e, &*theory.j(c.ed_tau_c0, Psi::ThirdOrder)?);
                if let Ok(jc) = jcheck::check(&setting, &reps) {
                    let w = jc.worst();
                    out.push(GateResult {
                        error: None,
                        id: format!("ed-j-{}", fmt_tc(c.ed_tau_c0)),
                        metric: format!(
                            "largest |z| over the windows of the replica mean of E_ED/E_J − 1 (third-order Ψ, \
                             averaged over each window) against the expansion's measured error, τ_c(0) = {}",
                            fmt_tc(c.ed_tau_c0)
                        ),
                        value: w.z.abs(),
                        tolerance: jc.z_bound,
                        reason: format!(
                            "z = (D − ε(N))/√(σ(N)²/m + se_ε²): D the replica mean of E_ED/E_J − 1 averaged over a \
                             window, ε(N) and σ(N) the expansion's measured error and one replica's spread at N = {} \
                             (docs/physics.md), m = {}; {}",
                            run.scene.particles,
                            w.stat.replicas,
                            hardsoft_checks::gates::jcheck_worst(&jc)
                        ),
                        passed: jc.passed,
                        wall_s: 0.0,
                        detail: hardsoft_checks::gates::jcheck_detail(&jc),
                    });
                }
            }
        }
        // ED further from E_τ than MD at the same t_c (the paper's finding).
        if let (Some(ed), Some(md)) = (c.engine("ed"), c.engine("md")) {
            if m >= 2 && c.ed_tau_c0 > 0.0 {
                let (_, pe, se_e) = peak(ed);
                let (_, pm, se_m) = peak(md);
                let tol = 3.0 * (se_e * se_e + se_m * se_m).sqrt();
                out.push(GateResult {
                    error: None,
                    id: format!("ed-above-md-{}", fmt_tc(c.ed_tau_c0)),
                    metric: format!(
                        "peak E/E_τ of ED minus that of MD at τ_c(0) = {} (must exceed the tolerance)",
                        fmt_tc(c.ed_tau_c0)
                    ),
                    value: pe - pm,
                    tolerance: tol,
                    reason: "the paper's finding, Fig. 2 right: at the same t_c the TC model deviates more from E_τ \
                             than soft spheres; 3 combined standard errors of the two peaks"
                        .into(),
                    passed: pe - pm > tol,
                    wall_s: 0.0,
                    detail: json!({ "ed_peak": pe, "md_peak": pm }),
                });
            }
        }
        // hardsoft MD against LAMMPS/LIGGGHTS: paired over replicas.
        for code in ["lammps", "liggghts"] {
            if let (Some(md), Some(r)) = (c.engine("md"), c.engine(code)) {
                if md.replicas.len() < 2 || md.replicas.len() != r.replicas.len() {
                    continue;
                }
                let rows = md.e.len().min(r.e.len());
                let tq = t_quantile(1.0 - 0.005 / rows.max(1) as f64, md.replicas.len() - 1);
                let (mut worst, mut worst_tol, mut at) = (0.0f64, f64::INFINITY, f64::NAN);
                for row in 1..rows {
                    let d: Vec<f64> = md
                        .replicas
                        .iter()
                        .zip(&r.replicas)
                        .filter_map(|(a, b)| Some(a.col("E").ok()?.get(row)? / b.col("E").ok()?.get(row)? - 1.0))
                        .collect();
                    if d.len() < 2 {
                        continue;
                    }
                    let (mean, se) = hardsoft_series::stats::mean_se(&d);
                    let tol = tq * se + 1e-9;
                    if mean.abs() / tol > worst / worst_tol || !worst_tol.is_finite() {
                        (worst, worst_tol, at) = (mean.abs(), tol, md.tau[row]);
                    }
                }
                if worst_tol.is_finite() {
                    out.push(GateResult {
                        error: None,
                        id: format!("md-{code}-{}", fmt_tc(c.md_tau_c0.unwrap_or(0.0))),
                        metric: format!(
                            "|mean over replicas of E_MD/E_{} − 1|, paired, at the worst τ",
                            engine_label(code)
                        ),
                        value: worst,
                        tolerance: worst_tol,
                        reason: format!(
                            "same initial states, same contact law and step: a paired Student-t bound at 0.5 % \
                             Bonferroni-corrected over the {rows} samples (shown at τ = {at:.3})"
                        ),
                        passed: worst <= worst_tol,
                        wall_s: 0.0,
                        detail: json!({ "at_tau": at }),
                    });
                }
            }
        }
        // Eq. (6): the ED collision frequency follows √E/t_E(0).
        if let Some(e) = c.engine("ed") {
            let te = run.scene.enskog_time0();
            let r = fc_rows(e, te);
            let cpp = &e.collisions_per_particle;
            let mut worst = (0.0f64, 1.0f64, f64::NAN);
            for &(k, t, _, dev) in &r {
                // Counting noise: ΔC binary collisions in the interval, over all replicas.
                let dc = (cpp[k] - cpp[k - 1]).abs() * run.scene.particles as f64 / 2.0 * m as f64;
                let tol = 0.005 + 3.0 / dc.max(1.0).sqrt();
                if dev.abs() / tol > worst.0 / worst.1 {
                    worst = (dev.abs(), tol, t);
                }
            }
            // A clustering run is made to leave the homogeneous gas whose
            // rate Eq. (6) is: shown there, not checked (fc_section says so).
            if run.scene.dim == 3 && !r.is_empty() && !run.scene.observe.clusters {
                out.push(GateResult {
                    error: None,
                    id: format!(
                        "ed-fc{}",
                        if c.label.is_empty() { String::new() } else { format!("-{}", fmt_tc(c.ed_tau_c0)) }
                    ),
                    metric: "max over intervals of |f_c/(√E/t_E(0)) − 1|, Eq. (6)".into(),
                    value: worst.0,
                    tolerance: worst.1,
                    reason: format!(
                        "the measured error of the Enskog rate in 3D at ν = 0.25 (0.5 %) + 3/√ΔC for the counting \
                         noise of ΔC collisions in the interval; shown at τ = {:.3}",
                        worst.2
                    ),
                    passed: worst.0 <= worst.1,
                    wall_s: 0.0,
                    detail: json!({ "at_tau": worst.2 }),
                });
            }
        }
    }
    Ok(out)
}
