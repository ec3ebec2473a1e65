//! The report of a `hardsoft calibrate` folder: the factor α
//! between the TC contact time and the soft-sphere contact duration with
//! its 95 % interval, against τ_c(0), ν and r; the paper's "about 30 %
//! smaller" tested; and why, from the MD multi-contact fraction and the ED
//! fraction of collisions the TC rule makes elastic.

use super::html::Section;
use super::plot::{render, Figure, Panel, Series, Shape, GREY, PALETTE};
use anyhow::Context;
use hardsoft_checks::calibration::CalibrationRecord;
use std::path::Path;

/// The paper's factor: an ED `t_c` "about 30 % smaller" than the MD one.
pub const PAPER_ALPHA: f64 = 0.7;

pub fn is_calibration_dir(p: &Path) -> bool {
    p.is_dir() && p.join("calibration.json").is_file()
}

#[derive(Clone, Debug)]
struct Point {
    tau_c0: f64,
    nu: f64,
    r: f64,
    alpha: f64,
    lo: f64,
    hi: f64,
    replicas: u64,
    edge: bool,
    multi: f64,
    tc1: f64,
    tca: f64,
    md_excess: f64,
    ed_excess1: f64,
    window: (f64, f64),
    start: String,
    energy: String,
}

fn points(rec: &CalibrationRecord) -> anyhow::Result<Vec<Point>> {
    let need = |x: Option<f64>, k: &str| x.with_context(|| format!("calibration.json: a point lacks {k}"));
    rec.points
        .iter()
        .map(|p| {
            Ok(Point {
                tau_c0: p.tau_c0,
                nu: p.volume_fraction,
                r: p.restitution,
                alpha: p.alpha,
                lo: p.alpha_lo,
                hi: p.alpha_hi,
                replicas: rec.replicas as u64,
                edge: p.at_grid_edge,
                multi: p.md_multi_contact_fraction,
                tc1: need(p.ed_tc_elastic_fraction_alpha1, "ed_tc_elastic_fraction_alpha1")?,
                tca: p.ed_tc_elastic_fraction_alpha,
                md_excess: p.md_max_excess,
                ed_excess1: need(p.ed_max_excess_alpha1, "ed_max_excess_alpha1")?,
                window: (p.tau_window[0], p.tau_window[1]),
                start: p.start.clone(),
                energy: p.energy.clone(),
            })
        })
        .collect()
}

/// Error bars as unlabelled two-point lines.
fn bars(color: plotters::style::RGBColor, pts: &[(f64, f64, f64)]) -> Vec<Series> {
    pts.iter().map(|&(x, lo, hi)| Series::line("", color, vec![(x, lo), (x, hi)]).unlabelled()).collect()
}

/// The MD energies the points were fitted on, in words.
fn energies(rec: &CalibrationRecord) -> String {
    let mut e: Vec<&str> =
        rec.points
            .iter()
            .map(|p| {
                if p.energy == "total" {
                    "E_total = (K + U)/K(0), the springs' energy counted"
                } else {
                    "the kinetic E"
                }
            })
            .collect();
    let mut seen = Vec::new();
    e.retain(|x| {
        let new = !seen.contains(x);
        seen.push(*x);
        new
    });
    e.join("; ")
}

pub fn sections(dir: &Path, plots: &Path, findings: &mut Vec<String>) -> anyhow::Result<Vec<Section>> {
    let rec = CalibrationRecord::read(dir)?;
    let all = points(&rec)?;
    anyhow::ensure!(!all.is_empty(), "calibration.json holds no points");
    // The figures and verdicts are of the first MD start and energy; the
    // others are in the table and compared below it.
    let how = |p: &Point| (p.start.clone(), p.energy.clone());
    let first = how(&all[0]);
    let pts: Vec<Point> = all.iter().filter(|p| how(p) == first).cloned().collect();
    let mut s = Section::new("Calibration: the TC contact time against soft spheres");
    s.para(format!(
        "For each MD contact duration t_c (τ_c(0) = t_c/t_E(0)), the factor α for which ED with the TC contact \
         time α t_c cools like the MD from the same initial states. Objective: {}. Interval: {}. MD energy \
         fitted on: {}.",
        rec.objective,
        rec.interval,
        energies(&rec)
    ));

    // α against τ_c(0), one series per (ν, r).
    let mut groups: Vec<(f64, f64)> = Vec::new();
    for p in &pts {
        if !groups.contains(&(p.nu, p.r)) {
            groups.push((p.nu, p.r));
        }
    }
    alpha_figure(&pts, &groups, plots, &mut s)?;
    if all.len() > pts.len() {
        s.para(format!(
            "The figure and the verdicts below are of the {} start fitted on the {} energy; the table holds every \
             start and energy fitted.",
            first.0, first.1
        ));
    }
    points_table(&all, &mut s);
    verdicts(&pts, &groups, &mut s, findings);
    others(&all, &first, &mut s, findings);
    skipped(&rec, &mut s, findings);
    why_alpha_is_below_one(&pts, &groups, &mut s);
    let mut out = vec![s];
    let own = format!("nu{}-r{}", all[0].nu, all[0].r);
    if let Some(c) = super::contacts::first_in_calibration(dir, dir, plots, Some(&own))? {
        out.push(c);
    }
    Ok(out)
}

/// The figure of α against τ_c(0) per (ν, r) with the fractions that explain
/// One line of the "why" panel: label, value of a point, marker, filled.
type Curve = (&'static str, fn(&Point) -> f64, Shape, bool);

/// it, and α against ν when several ν are run.
fn alpha_figure(pts: &[Point], groups: &[(f64, f64)], plots: &Path, s: &mut Section) -> anyhow::Result<()> {
    let x_lo = pts.iter().map(|p| p.tau_c0).fold(f64::INFINITY, f64::min) / 1.5;
    let x_hi = pts.iter().map(|p| p.tau_c0).fold(0.0, f64::max) * 1.5;
    let mut a = Panel::new("τ_c(0) of the MD (t_c / t_E(0))", "α (ED t_c / MD t_c)", true, false);
    for (k, (nu, r)) in groups.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let g: Vec<&Point> = pts.iter().filter(|p| p.nu == *nu && p.r == *r).collect();
        a.series.push(
            Series::markers(
                format!("ν = {nu}, r = {r}"),
                c,
                g.iter().map(|p| (p.tau_c0, p.alpha)).collect(),
                Shape::Circle,
                true,
            )
            .joined(),
        );
        a.series.extend(bars(c, &g.iter().map(|p| (p.tau_c0, p.lo, p.hi)).collect::<Vec<_>>()));
    }
    a.series.push(Series::dashed(
        "the paper: about 30 % smaller (α = 0.7)",
        GREY,
        vec![(x_lo, PAPER_ALPHA), (x_hi, PAPER_ALPHA)],
    ));
    a.y_range = Some((0.0, 1.0));
    a.x_range = Some((x_lo, x_hi));
    let mut why = Panel::new("τ_c(0) of the MD", "fraction", true, true);
    let base: Vec<&Point> = pts.iter().filter(|p| (p.nu, p.r) == groups[0]).collect();
    let series = |f: fn(&Point) -> f64| base.iter().map(|p| (p.tau_c0, f(p))).collect::<Vec<_>>();
    let curves: [Curve; 3] = [
        ("MD: particles in ≥ 2 contacts", |p| p.multi, Shape::Square, true),
        ("ED at α = 1: collisions made elastic by TC", |p| p.tc1, Shape::Triangle, true),
        ("ED at the fitted α", |p| p.tca, Shape::Triangle, false),
    ];
    for (k, (label, f, shape, filled)) in curves.into_iter().enumerate() {
        why.series.push(Series::markers(label, PALETTE[k], series(f), shape, filled).joined());
    }
    why.legend_upper_left = true;
    // α against ν at the first r and contact time, when several ν are run.
    let mut by_nu: Vec<&Point> = pts.iter().filter(|p| p.r == groups[0].1 && p.tau_c0 == pts[0].tau_c0).collect();
    by_nu.sort_by(|a, b| a.nu.total_cmp(&b.nu));
    let mut nu_panel = Panel::new("volume fraction ν", "α", false, false);
    nu_panel.series.push(
        Series::markers(
            format!("τ_c(0) = {}, r = {}", pts[0].tau_c0, groups[0].1),
            PALETTE[0],
            by_nu.iter().map(|p| (p.nu, p.alpha)).collect(),
            Shape::Circle,
            true,
        )
        .joined(),
    );
    nu_panel.series.extend(bars(PALETTE[0], &by_nu.iter().map(|p| (p.nu, p.lo, p.hi)).collect::<Vec<_>>()));
    nu_panel.y_range = Some((0.0, 1.0));
    let several_tc = base.iter().map(|p| p.tau_c0.to_bits()).collect::<std::collections::BTreeSet<_>>().len() > 1;
    let mut panels = Vec::new();
    if several_tc {
        panels.push(a);
        panels.push(why);
    }
    if by_nu.len() > 1 {
        panels.push(nu_panel);
    }
    let stem = "calibration-alpha";
    render(&Figure::new("α: TC contact time over soft-sphere contact duration", panels), plots, stem)?;
    s.figure(
        stem,
        format!(
            "{}{}",
            if several_tc {
                format!(
                    "α with its 95 % interval for each MD contact time, per (ν, r), the paper's factor dashed; below \
                     (ν = {}, r = {}), the fraction of MD particles in two or more contacts at once and of ED \
                     collisions the TC rule makes elastic, with the same t_c (α = 1) and at the fitted α. ",
                    groups[0].0, groups[0].1
                )
            } else {
                String::new()
            },
            if by_nu.len() > 1 { "α with its 95 % interval against the volume fraction." } else { "" }
        ),
    );
    Ok(())
}

/// The other MD starts and energies against the first, point by point.
fn others(all: &[Point], first: &(String, String), s: &mut Section, findings: &mut Vec<String>) {
    let base = |p: &Point| {
        all.iter()
            .find(|q| (&q.start, &q.energy) == (&first.0, &first.1) && (q.tau_c0, q.nu, q.r) == (p.tau_c0, p.nu, p.r))
    };
    let mut lines = Vec::new();
    for p in all.iter().filter(|p| (&p.start, &p.energy) != (&first.0, &first.1)) {
        if let Some(b) = base(p) {
            let apart = p.hi < b.lo || b.hi < p.lo;
            lines.push(format!(
                "τ_c(0) = {}, ν = {}, r = {}: {} start, {} energy {:.3} [{:.3}, {:.3}] against {:.3} [{:.3}, {:.3}] ({})",
                p.tau_c0, p.nu, p.r, p.start, p.energy, p.alpha, p.lo, p.hi, b.alpha, b.lo, b.hi,
                if apart { "intervals apart" } else { "intervals overlap" }
            ));
        }
    }
    if !lines.is_empty() {
        let text = format!("Against the {} start and {} energy: {}.", first.0, first.1, lines.join("; "));
        s.para(text.clone());
        findings.push(format!("Calibration: {text}"));
    }
}

/// The points a guard stopped, with the diagnosis.
fn skipped(rec: &CalibrationRecord, s: &mut Section, findings: &mut Vec<String>) {
    if rec.skipped.is_empty() {
        return;
    }
    let rows = rec
        .skipped
        .iter()
        .map(|k| {
            let why: String = k.reason.chars().take(200).collect();
            vec![
                k.volume_fraction.to_string(),
                k.restitution.to_string(),
                format!("{:?}", k.tau_c0),
                k.start.clone(),
                k.engine.clone(),
                why,
            ]
        })
        .collect();
    s.para("Not fitted: a run of these points was stopped by a guard (its rows are kept in its folder).");
    s.table(&["ν", "r", "τ_c(0)", "start", "stopped", "diagnosis (start)"], rows);
    findings.push(format!("Calibration: {} points not fitted (a run stopped by a guard).", rec.skipped.len()));
}

/// One row per calibration point.
fn points_table(pts: &[Point], s: &mut Section) {
    s.table(
        &[
            "τ_c(0)",
            "ν",
            "r",
            "start",
            "energy",
            "α",
            "95 % interval",
            "replicas",
            "τ window",
            "MD multi-contact",
            "ED TC-elastic (α = 1)",
            "ED TC-elastic (α)",
            "max E/E_τ − 1: MD",
            "ED at α = 1",
        ],
        pts.iter()
            .map(|p| {
                vec![
                    format!("{}", p.tau_c0),
                    format!("{}", p.nu),
                    format!("{}", p.r),
                    p.start.clone(),
                    p.energy.clone(),
                    format!("{:.3}{}", p.alpha, if p.edge { " (grid edge)" } else { "" }),
                    format!("[{:.3}, {:.3}]", p.lo, p.hi),
                    p.replicas.to_string(),
                    format!("{:.3}–{:.3}", p.window.0, p.window.1),
                    format!("{:.4}", p.multi),
                    format!("{:.3}", p.tc1),
                    format!("{:.3}", p.tca),
                    format!("{:.3}", p.md_excess),
                    format!("{:.3}", p.ed_excess1),
                ]
            })
            .collect(),
    );
}

/// The paper's factor tested against every interval, and where α depends on
/// the gas.
fn verdicts(pts: &[Point], groups: &[(f64, f64)], s: &mut Section, findings: &mut Vec<String>) {
    // The paper's factor, tested against every interval.
    let holds: Vec<&Point> = pts.iter().filter(|p| p.lo <= PAPER_ALPHA && PAPER_ALPHA <= p.hi).collect();
    let (amin, amax) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.alpha), b.max(p.alpha)));
    let verdict = if holds.is_empty() {
        format!(
            "The paper's \"about 30 % smaller\" t_c (α ≈ {PAPER_ALPHA}) does not hold: every 95 % interval excludes it; \
             the measured α lies between {amin:.3} and {amax:.3}, i.e. the TC model needs a contact time {:.0}–{:.0} % \
             smaller than the soft spheres' to cool like them.",
            100.0 * (1.0 - amax),
            100.0 * (1.0 - amin)
        )
    } else {
        format!(
            "The paper's \"about 30 % smaller\" t_c (α ≈ {PAPER_ALPHA}) is inside the 95 % interval at {} of {} points; \
             α lies between {amin:.3} and {amax:.3}.",
            holds.len(),
            pts.len()
        )
    };
    s.para(verdict.clone());
    findings.push(format!("Calibration: {verdict}"));
    // Where α depends on the gas: points of the same τ_c(0) whose
    // intervals do not overlap.
    let mut dep = Vec::new();
    for (what, key) in [("ν", 0usize), ("r", 1)] {
        let mut seen: Vec<(f64, &Point)> = Vec::new();
        for p in pts {
            let (other, this) = if key == 0 { (p.r, p.nu) } else { (p.nu, p.r) };
            let base_other = if key == 0 { groups[0].1 } else { groups[0].0 };
            if other == base_other && p.tau_c0 == pts[0].tau_c0 {
                seen.push((this, p));
            }
        }
        if seen.len() < 2 {
            continue;
        }
        seen.sort_by(|a, b| a.0.total_cmp(&b.0));
        let list = seen
            .iter()
            .map(|(x, p)| format!("{what} = {x}: {:.3} [{:.3}, {:.3}]", p.alpha, p.lo, p.hi))
            .collect::<Vec<_>>();
        let separated = seen.windows(2).any(|w| w[0].1.hi < w[1].1.lo || w[1].1.hi < w[0].1.lo);
        dep.push(format!(
            "At τ_c(0) = {}: {} — α {} on {what} (95 % intervals {}).",
            pts[0].tau_c0,
            list.join(", "),
            if separated { "depends" } else { "does not measurably depend" },
            if separated { "separate" } else { "overlap" }
        ));
    }
    for d in &dep {
        s.para(d.clone());
        findings.push(format!("Calibration: {d}"));
    }
}

/// The TC-elastic fraction of ED against the MD multi-contact fraction.
fn why_alpha_is_below_one(pts: &[Point], groups: &[(f64, f64)], s: &mut Section) {
    let base: Vec<&Point> = pts.iter().filter(|p| (p.nu, p.r) == groups[0]).collect();
    let ratio = base.iter().map(|p| p.tc1 / p.multi.max(1e-12)).fold(f64::INFINITY, f64::min);
    if ratio > 1.0 {
        s.para(format!(
            "Why α is below 1: with the same t_c the TC rule makes at least {ratio:.0} times more of the ED \
             collisions elastic than the share of MD particles that are in two or more contacts at once (bottom \
             panel; ν = {}, r = {}), and those MD contacts still dissipate. The TC window acts far more often than \
             the multi-contact effect it stands for, so a shorter ED t_c matches the MD cooling.",
            groups[0].0, groups[0].1
        ));
    } else {
        s.para("The TC-elastic fraction of ED is not above the MD multi-contact fraction at every point here.");
    }
}
