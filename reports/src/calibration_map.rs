//! The report of a calibration map (`hardsoft calibrate calibrate-map`):
//! `α(ν)` per τ_c(0) for both MD starts and both energies, the side lines
//! in r, N and dimension, the law `α = a + b X + c τ_c(0)` fitted on part
//! of the points and its predictions of the others, the paper's "about
//! 30 % smaller" tested against every point, and the points the soft
//! spheres cannot run.

use super::calibration::PAPER_ALPHA;
use super::html::Section;
use super::plot::{render, Figure, Panel, Series, Shape, GREY, PALETTE};
use hardsoft_checks::calibration_map::{self as map, LawTest, MapData, MapPoint, MapRecord, Role};
use hardsoft_core::Scene;
use std::path::Path;

/// The (start, energy) combinations the points hold, in order.
fn combos(points: &[MapPoint]) -> Vec<(&'static str, &'static str)> {
    let mut c = Vec::new();
    for p in points {
        let k = (p.point.start, p.point.energy);
        if !c.contains(&k) {
            c.push(k);
        }
    }
    c
}

fn distinct(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out.sort_by(f64::total_cmp);
    out
}

fn bars(color: plotters::style::RGBColor, pts: &[(f64, f64, f64)]) -> Vec<Series> {
    pts.iter().map(|&(x, lo, hi)| Series::line("", color, vec![(x, lo), (x, hi)]).unlabelled()).collect()
}

fn label(start: &str, energy: &str) -> String {
    format!("{start} start, {} energy", if energy == "total" { "total (K + U)" } else { "kinetic" })
}

pub fn sections(dir: &Path, plots: &Path, findings: &mut Vec<String>) -> anyhow::Result<Vec<Section>> {
    let rec = MapRecord::read(dir)?;
    let data = map::collect(dir)?;
    let first = rec.members.first().map(|m| Scene::from_toml(&m.scene_toml)).transpose()?;
    let mut s = Section::new("The map of α: TC contact time over soft-sphere contact duration");
    let core_h = data.core_s / 3600.0;
    s.para(format!(
        "{} calibrations ({}), each in its own folder; the report reads every point whose runs are finished. \
         Fitted: {} (point, contact time, start, energy); stopped by a guard: {}; not yet run: {}. Engine time of \
         the runs so far: {core_h:.2} core-hours.",
        rec.members.len(),
        rec.members.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", "),
        data.points.len(),
        data.skipped.len(),
        data.pending.len(),
    ));
    s.para(
        "Two MD starts: shared (MD begins from ED's initial state) and soft-thermalized (that state run \
         elastically as soft spheres first, md_start_state.txt; ED cannot start with overlaps and keeps the shared \
         state, so with this start a replica's ED and MD runs do not begin from the same state). Two energies: the \
         kinetic E and E_total = (K + U)/K(0), the springs' energy counted.",
    );
    cost_table(&data, &mut s);
    precision_table(&data, &mut s);
    if data.points.is_empty() {
        s.para("No point is fitted yet: run `hardsoft calibrate calibrate-map` (or its shards) first.");
        return Ok(vec![s]);
    }
    let tests: Vec<(&str, &str, Option<LawTest>)> = combos(&data.points)
        .into_iter()
        .map(|(st, en)| {
            let pts: Vec<&MapPoint> =
                data.points.iter().filter(|p| p.point.start == st && p.point.energy == en).collect();
            (st, en, map::fit_law(&pts, map::is_training))
        })
        .collect();
    main_figure(&data, first.as_ref(), &tests, plots, &mut s)?;
    side_figure(&data, plots, &mut s)?;
    law_section(&data, &tests, &mut s, findings);
    dependences(&data, &mut s, findings);
    paper_factor(&data, &mut s, findings);
    stopped(&data, &mut s, findings);
    points_table(&data, &tests, &mut s);
    let mut out = vec![s];
    if let Some(c) = contacts(dir, &rec, plots)? {
        out.push(c);
    }
    Ok(out)
}

/// Cost per member: engine core-hours of what has run, runs done of all,
/// and the member's whole cost extrapolated from the runs done (a rough
/// estimate: runs at other densities cost alike within a factor 2).
fn cost_table(data: &MapData, s: &mut Section) {
    s.table(
        &["calibration", "runs finished or stopped", "engine core-hours so far", "whole member, extrapolated"],
        data.core_s_by_member
            .iter()
            .map(|(n, c, done, all)| {
                let whole =
                    if *done > 0 { format!("{:.2}", c / 3600.0 * *all as f64 / *done as f64) } else { "–".into() };
                vec![n.clone(), format!("{done} of {all}"), format!("{:.3}", c / 3600.0), whole]
            })
            .collect(),
    );
}

/// What the replicas reached: per member, the half-widths of the 95 %
/// intervals against the target ±0.01 in α.
fn precision_table(data: &MapData, s: &mut Section) {
    let mut rows = Vec::new();
    for (name, ..) in &data.core_s_by_member {
        let mut half: Vec<f64> = data
            .points
            .iter()
            .filter(|p| &p.member == name)
            .map(|p| (p.point.fit.hi - p.point.fit.lo) / 2.0)
            .filter(|h| h.is_finite())
            .collect();
        if half.is_empty() {
            continue;
        }
        half.sort_by(f64::total_cmp);
        let reps = data.points.iter().find(|p| &p.member == name).map_or(0, |p| p.replicas);
        let within = half.iter().filter(|&&h| h <= 0.01).count();
        rows.push(vec![
            name.clone(),
            reps.to_string(),
            format!("{:.4}", half[half.len() / 2]),
            format!("{:.4}", half[half.len() - 1]),
            format!("{within} of {}", half.len()),
        ]);
    }
    s.table(&["calibration", "replicas", "median half-width", "largest", "within ±0.01"], rows);
}

/// α against ν on the main grid: one panel per (start, energy), one
/// series per τ_c(0), the law's curves dashed.
fn main_figure(
    data: &MapData,
    first: Option<&Scene>,
    tests: &[(&str, &str, Option<LawTest>)],
    plots: &Path,
    s: &mut Section,
) -> anyhow::Result<()> {
    let main: Vec<&MapPoint> = data.points.iter().filter(|p| p.role == Role::Main).collect();
    if main.is_empty() {
        return Ok(());
    }
    let taus = distinct(main.iter().map(|p| p.point.tau_c0));
    let nus = distinct(main.iter().map(|p| p.point.volume_fraction));
    let (nu_lo, nu_hi) = (nus[0] * 0.8, nus[nus.len() - 1] * 1.05);
    let mut panels = Vec::new();
    for (st, en, test) in tests {
        let short = format!("{}, {}", st.split('-').next().unwrap_or(st), if *en == "total" { "E_total" } else { "E" });
        let mut panel = Panel::new("volume fraction ν", &format!("α ({short})"), false, false);
        for (k, &tc) in taus.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            let mut g: Vec<&&MapPoint> =
                main.iter().filter(|p| p.point.start == *st && p.point.energy == *en && p.point.tau_c0 == tc).collect();
            g.sort_by(|a, b| a.point.volume_fraction.total_cmp(&b.point.volume_fraction));
            let xy = g.iter().map(|p| (p.point.volume_fraction, p.point.fit.alpha)).collect();
            panel.series.push(Series::markers(format!("τ_c(0) = {tc}"), c, xy, Shape::Circle, true));
            panel.series.extend(bars(
                c,
                &g.iter().map(|p| (p.point.volume_fraction, p.point.fit.lo, p.point.fit.hi)).collect::<Vec<_>>(),
            ));
            if let (Some(t), Some(scene)) = (test, first) {
                let curve = (0..=40)
                    .map(|i| {
                        let nu = nu_lo + (nu_hi - nu_lo) * i as f64 / 40.0;
                        let mut sc = scene.clone();
                        sc.volume_fraction = nu;
                        (nu, t.law.predict(map::law_variable(&sc), tc))
                    })
                    .collect();
                panel.series.push(Series::dashed("", c, curve).unlabelled());
            }
        }
        panel.series.push(Series::dashed("the paper: α = 0.7", GREY, vec![(nu_lo, PAPER_ALPHA), (nu_hi, PAPER_ALPHA)]));
        panel.y_range = Some((0.0, 1.0));
        panel.x_range = Some((nu_lo, nu_hi));
        panel.weight = 2;
        panels.push(panel);
    }
    let stem = "calibration-map-nu";
    render(&Figure::new("α against the volume fraction (main grid)", panels), plots, stem)?;
    s.figure(
        stem,
        "α with its 95 % interval against ν for each MD contact time, one panel per MD start (shared, soft: \
         soft-thermalized) and energy (E kinetic, E_total with the springs' energy); dashed \
         in the same colour, the law fitted on ν = 0.1, 0.2, 0.3, 0.4 (its other points are predictions); grey, \
         the paper's factor.",
    );
    Ok(())
}

/// One side line: axis label, x of a point, its role, log axis.
type SideLine = (&'static str, fn(&MapPoint) -> f64, Role, bool);

/// The side lines: α against r and N (ν = 0.25, τ_c(0) = 0.3) and the 2D
/// block against ν, kinetic energy, one series per start.
fn side_figure(data: &MapData, plots: &Path, s: &mut Section) -> anyhow::Result<()> {
    let kin = |p: &&MapPoint| p.point.energy == "kinetic";
    let base = |p: &&MapPoint| p.role == Role::Main && p.point.volume_fraction == 0.25 && p.point.tau_c0 == 0.3;
    let lines: [SideLine; 3] = [
        ("restitution r (ν = 0.25, τ_c(0) = 0.3)", |p| p.point.restitution, Role::Restitution, false),
        ("particles N (ν = 0.25, τ_c(0) = 0.3)", |p| p.particles as f64, Role::Size, true),
        ("volume fraction ν, 2D (τ_c(0) = 0.3)", |p| p.point.volume_fraction, Role::OtherDim, false),
    ];
    let mut panels = Vec::new();
    for (xl, x, role, log) in lines {
        let pts: Vec<&MapPoint> =
            data.points.iter().filter(kin).filter(|p| p.role == role || (role != Role::OtherDim && base(p))).collect();
        if !pts.iter().any(|p| p.role == role) {
            continue;
        }
        let mut panel = Panel::new(xl, "α (kinetic energy)", log, false);
        for (k, st) in ["shared", "soft-thermalized"].iter().enumerate() {
            let mut g: Vec<&&MapPoint> = pts.iter().filter(|p| p.point.start == *st).collect();
            g.sort_by(|a, b| x(a).total_cmp(&x(b)));
            let c = PALETTE[k];
            panel.series.push(
                Series::markers(
                    format!("{st} start"),
                    c,
                    g.iter().map(|p| (x(p), p.point.fit.alpha)).collect(),
                    Shape::Circle,
                    k == 0,
                )
                .joined(),
            );
            panel.series.extend(bars(c, &g.iter().map(|p| (x(p), p.point.fit.lo, p.point.fit.hi)).collect::<Vec<_>>()));
        }
        panel.y_range = Some((0.0, 1.0));
        panels.push(panel);
    }
    if panels.is_empty() {
        return Ok(());
    }
    let stem = "calibration-map-side";
    render(&Figure::new("α on the side lines", panels), plots, stem)?;
    s.figure(stem, "α with its 95 % interval against r, N and, in 2D, ν; fitted on the kinetic energy.");
    Ok(())
}

/// The law per (start, energy): formula, parameters, and how well it
/// predicts the points it was not fitted on.
fn law_section(data: &MapData, tests: &[(&str, &str, Option<LawTest>)], s: &mut Section, findings: &mut Vec<String>) {
    s.para(
        "The law: α = a + b X + c τ_c(0), X = S(ν) √(T/m) t_E(0)/σ with S = (D − 1) + D ν g′(ν)/g(ν). A soft \
         contact lets the spheres overlap by about v t_c/π, so a soft-sphere gas collides like hard spheres a \
         little smaller: its Enskog frequency (∝ n σ^(D−1) g(ν)) falls by S times the relative penetration, which \
         is ∝ τ_c(0) √(T/m) t_E(0)/σ. The TC rule lowers the dissipation by making a share ∝ α τ_c(0) of the \
         collisions elastic; matching the two gives α = a + b X, with a the part that does not depend on the \
         density (the time spent in contact) and c τ_c(0) the first correction in the contact time. Fitted by \
         weighted least squares (weights 1/se² of the jackknife errors; parameter errors scaled by √(χ²/dof) \
         where that exceeds 1) on the main grid at ν = 0.1, 0.2, 0.3, 0.4; every other point is predicted. In the \
         other dimension a is shifted by Δa, the weighted mean of α − law at its block's ν = 0.25, with b and c \
         kept: its other densities test whether the density dependence b X carries over.",
    );
    let mut rows = Vec::new();
    for (st, en, test) in tests {
        let Some(t) = test else {
            rows.push(vec![
                label(st, en),
                "too few training points".into(),
                String::new(),
                String::new(),
                String::new(),
            ]);
            continue;
        };
        let [a, b, c] = t.law.coef;
        let [sa, sb, sc] = t.law.se;
        let n = t.predictions.len();
        let within = t.predictions.iter().filter(|q| q.3.abs() <= 2.0).count();
        let rms = (t.predictions.iter().map(|q| q.3 * q.3).sum::<f64>() / n.max(1) as f64).sqrt();
        let pts: Vec<&MapPoint> =
            data.points.iter().filter(|p| p.point.start == *st && p.point.energy == *en).collect();
        let mean_abs =
            t.predictions.iter().map(|q| (q.1 - pts[q.0].point.fit.alpha).abs()).sum::<f64>() / n.max(1) as f64;
        // The same per kind of point: the law is made for the main grid;
        // the side lines and the other dimension test how far it carries.
        let by_role = [(Role::Main, "main grid"), (Role::Restitution, "r"), (Role::Size, "N"), (Role::OtherDim, "2D")]
            .iter()
            .filter_map(|(role, name)| {
                let z: Vec<f64> = t.predictions.iter().filter(|q| pts[q.0].role == *role).map(|q| q.3).collect();
                (!z.is_empty()).then(|| {
                    let ok = z.iter().filter(|z| z.abs() <= 2.0).count();
                    let worst = z.iter().fold(0.0f64, |m, z| m.max(z.abs()));
                    format!("{name}: {ok} of {} within 2σ (largest |z| {worst:.1})", z.len())
                })
            })
            .collect::<Vec<_>>()
            .join("; ");
        let mut formula = if t.law.tau_c0_fitted {
            format!("a = {a:.4} ± {sa:.4}, b = {b:.5} ± {sb:.5}, c = {c:.4} ± {sc:.4}")
        } else {
            format!("a = {a:.4} ± {sa:.4}, b = {b:.5} ± {sb:.5}, c not fixed (one τ_c(0) in the training set; 0 taken)")
        };
        if let Some(o) = t.law.other_dim {
            let dim = pts.iter().find(|p| p.role == Role::OtherDim).map_or(0, |p| p.dim);
            let plural = if o.fitted_on == 1 { "" } else { "s" };
            formula.push_str(&format!("; {dim}D: Δa = {:+.4} ± {:.4} ({} point{plural})", o.delta, o.se, o.fitted_on));
        }
        rows.push(vec![
            label(st, en),
            formula.clone(),
            format!("{} points, χ²/dof = {:.2}", t.law.fitted_on, t.law.chi2_red),
            format!("{within} of {n} within 2σ; rms z = {rms:.2}. {by_role}"),
            format!("{mean_abs:.4}"),
        ]);
        findings.push(format!(
            "Calibration map ({}): α = a + b X + c τ_c(0) with {formula}; on {n} held-out points {within} lie within \
             2σ of the prediction (rms z = {rms:.2}, mean |Δα| = {mean_abs:.4}; {by_role}).",
            label(st, en)
        ));
    }
    s.table(&["MD start and energy", "law", "fitted on", "held-out predictions", "mean |α_law − α|"], rows);
}

/// The things a point is made of: D, N, ν, r, τ_c(0), start, energy.
fn key(p: &MapPoint) -> [String; 7] {
    [
        p.dim.to_string(),
        p.particles.to_string(),
        p.point.volume_fraction.to_string(),
        p.point.restitution.to_string(),
        p.point.tau_c0.to_string(),
        p.point.start.to_string(),
        p.point.energy.to_string(),
    ]
}

/// Which dependences are real: pairs of points that differ in one thing
/// only and whose 95 % intervals are apart.
fn dependences(data: &MapData, s: &mut Section, findings: &mut Vec<String>) {
    let apart = |a: &MapPoint, b: &MapPoint| a.point.fit.hi < b.point.fit.lo || b.point.fit.hi < a.point.fit.lo;
    let names = ["the dimension", "N", "ν", "r", "τ_c(0)", "the MD start", "the energy fitted"];
    let mut rows = Vec::new();
    for (f, what) in names.iter().enumerate().skip(1) {
        let (mut pairs, mut sep) = (0, 0);
        for (i, a) in data.points.iter().enumerate() {
            let ka = key(a);
            for b in &data.points[i + 1..] {
                let kb = key(b);
                if (0..7).all(|j| (j == f) != (ka[j] == kb[j])) {
                    pairs += 1;
                    sep += usize::from(apart(a, b));
                }
            }
        }
        if pairs > 0 {
            let verdict = if sep > 0 { "real" } else { "not measurable" };
            rows.push(vec![what.to_string(), format!("{sep} of {pairs}"), verdict.to_string()]);
            findings.push(format!(
                "Calibration map: the dependence of α on {what} is {verdict} ({sep} of {pairs} pairs of points that \
                 differ only in it have 95 % intervals apart)."
            ));
        }
    }
    s.table(&["α depends on", "pairs differing only in it, intervals apart", "verdict"], rows);
}

/// The paper's "about 30 % smaller" against every interval.
fn paper_factor(data: &MapData, s: &mut Section, findings: &mut Vec<String>) {
    let holds: Vec<&MapPoint> =
        data.points.iter().filter(|p| p.point.fit.lo <= PAPER_ALPHA && PAPER_ALPHA <= p.point.fit.hi).collect();
    let (lo, hi) = data
        .points
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.point.fit.alpha), b.max(p.point.fit.alpha)));
    let v = if holds.is_empty() {
        format!(
            "The paper's \"about 30 % smaller\" t_c (α ≈ 0.7) holds at none of the {} points: every 95 % interval \
             excludes it; α lies between {lo:.3} and {hi:.3}.",
            data.points.len()
        )
    } else {
        let at: Vec<String> = holds
            .iter()
            .map(|p| {
                format!(
                    "{}D ν = {} τ_c(0) = {} ({} start)",
                    p.dim, p.point.volume_fraction, p.point.tau_c0, p.point.start
                )
            })
            .collect();
        format!(
            "The paper's α ≈ 0.7 lies inside the 95 % interval at {} of {} points: {}.",
            holds.len(),
            data.points.len(),
            at.join("; ")
        )
    };
    s.para(v.clone());
    findings.push(format!("Calibration map: {v}"));
}

/// Points a guard stopped.
fn stopped(data: &MapData, s: &mut Section, findings: &mut Vec<String>) {
    if data.skipped.is_empty() {
        return;
    }
    let rows = data
        .skipped
        .iter()
        .map(|(m, k)| {
            let why: String = k.reason.chars().take(160).collect();
            vec![
                m.clone(),
                k.volume_fraction.to_string(),
                format!("{:?}", k.tau_c0),
                k.start.clone(),
                k.engine.clone(),
                why,
            ]
        })
        .collect();
    s.para(
        "Points the soft spheres cannot run: at a fixed τ_c(0) = t_c/t_E(0), t_c grows as the gas thins (t_E(0) \
         ∝ 1/(ν g(ν))), so the spring softens and a fast pair overlaps beyond max_overlap = 0.5σ. There the \
         soft-sphere model itself stops being a model of spheres, and α is not defined.",
    );
    s.table(&["calibration", "ν", "τ_c(0)", "start", "stopped", "diagnosis (start)"], rows);
    findings.push(format!(
        "Calibration map: {} points stopped (soft spheres overlapping beyond max_overlap).",
        data.skipped.len()
    ));
}

/// Every fitted point, with the law's prediction where it was held out.
fn points_table(data: &MapData, tests: &[(&str, &str, Option<LawTest>)], s: &mut Section) {
    let mut rows = Vec::new();
    for (st, en, test) in tests {
        let pts: Vec<&MapPoint> =
            data.points.iter().filter(|p| p.point.start == *st && p.point.energy == *en).collect();
        for (i, p) in pts.iter().enumerate() {
            let pred = test.as_ref().and_then(|t| t.predictions.iter().find(|q| q.0 == i));
            let law = match (pred, test) {
                (Some(q), _) => format!("{:.3} ± {:.3} (z = {:.1})", q.1, q.2, q.3),
                (None, Some(_)) if map::is_training(p) => "fitted".into(),
                _ => "–".into(),
            };
            rows.push(vec![
                p.member.clone(),
                format!("{}D N = {}", p.dim, p.particles),
                p.point.volume_fraction.to_string(),
                p.point.restitution.to_string(),
                p.point.tau_c0.to_string(),
                st.to_string(),
                en.to_string(),
                format!("{:.3} [{:.3}, {:.3}]", p.point.fit.alpha, p.point.fit.lo, p.point.fit.hi),
                p.replicas.to_string(),
                format!("{:.2}", p.x),
                law,
            ]);
        }
    }
    s.table(&["calibration", "gas", "ν", "r", "τ_c(0)", "start", "energy", "α [95 %]", "replicas", "X", "law"], rows);
}

/// The contact statistics of the first member's first point that has
/// them.
fn contacts(dir: &Path, rec: &MapRecord, plots: &Path) -> anyhow::Result<Option<Section>> {
    for m in &rec.members {
        let own = Scene::from_toml(&m.scene_toml).ok().map(|s| format!("nu{}-r{}", s.volume_fraction, s.restitution));
        if let Some(s) = super::contacts::first_in_calibration(&dir.join(&m.name), dir, plots, own.as_deref())? {
            return Ok(Some(s));
        }
    }
    Ok(None)
}
