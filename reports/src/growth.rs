//! Cluster growth (Sec. 3.3 of the paper; Figs. 1, 3, 4, 5): the runs of
//! several restitutions on common axes, their snapshots, and the three
//! regimes measured — homogeneous cooling (Eq. 4), cluster growth
//! (`E ∝ τ^−1` in the paper) and saturation (`E ∝ τ^−2` again once the
//! largest cluster has reached system size).

use super::data::RunData;
use super::growth_replicas;
use super::html::Section;
use super::plot::{render, render_section, Figure, Panel, Series, Shape, GREY, PALETTE};
use anyhow::Context;
use hardsoft_checks::theory::haff_energy;
use hardsoft_series::stats::{interval, line_fit, Interval};
use hardsoft_series::Series as Csv;
use std::path::Path;

/// How far E may be above Eq. (4) before the HCS is left (10 %).
pub const HCS_DEPARTURE: f64 = 0.10;
/// The cluster-growth window starts this factor after the HCS is left (the
/// crossover takes about half a decade in these runs).
const CROSSOVER: f64 = 3.1622776601683795;
/// The growth window ends where `m_x` first reaches this fraction of its
/// late plateau (the largest cluster has about reached its final size).
const SATURATION_FRACTION: f64 = 0.8;
/// The plateau of `m_x` is its mean over the last half decade of τ.
pub(crate) const LATE_WINDOW: f64 = 3.1622776601683795;
/// The saturation regime over replicas is fitted over the last decade of τ.
const SATURATION_WINDOW: f64 = 10.0;
/// From this many replicas on, a run's saturation regime is measured
/// replica by replica (the spread over replicas is the uncertainty).
const ENSEMBLE_REPLICAS: usize = 4;

/// A least-squares power law `E ∝ τ^slope` over `[lo, hi]`.
#[derive(Clone, Debug, PartialEq)]
pub struct PowerFit {
    pub lo: f64,
    pub hi: f64,
    pub samples: usize,
    pub slope: f64,
    /// Least-squares standard error (residuals taken as independent).
    pub se: f64,
    /// The slopes of the two halves of the window (in ln τ): their spread
    /// shows how far the decay is from one power law there.
    pub halves: (f64, f64),
    /// The least-squares standard error of the second half's slope.
    pub late_se: f64,
}

impl PowerFit {
    /// The uncertainty quoted: the larger of the standard error and half
    /// the difference of the half-window slopes (the residuals of a
    /// fluctuating, correlated E(τ) are not independent, so the standard
    /// error alone is too small).
    pub fn uncertainty(&self) -> f64 {
        self.se.max(0.5 * (self.halves.0 - self.halves.1).abs())
    }
}

/// Least-squares slope and its standard error; `None` below three points
/// (no standard error from two).
fn slope_fit(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    line_fit(pts).map(|l| (l.slope, l.slope_se))
}

/// Least squares of ln E on ln τ over the samples with `lo ≤ τ ≤ hi`.
pub fn power_fit(tau: &[f64], e: &[f64], lo: f64, hi: f64) -> Option<PowerFit> {
    let pts: Vec<(f64, f64)> = tau
        .iter()
        .zip(e)
        .filter(|(t, e)| **t >= lo && **t <= hi && **t > 0.0 && **e > 0.0)
        .map(|(t, e)| (t.ln(), e.ln()))
        .collect();
    let (slope, se) = slope_fit(&pts)?;
    let mid = 0.5 * (lo.ln() + hi.ln());
    let first: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 <= mid).collect();
    let second: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 >= mid).collect();
    let late = slope_fit(&second)?;
    let halves = (slope_fit(&first)?.0, late.0);
    Some(PowerFit { lo, hi, samples: pts.len(), slope, se, halves, late_se: late.1 })
}

/// The regimes of one run.
#[derive(Clone, Debug)]
pub struct Regimes {
    /// First τ at which `E/E_τ − 1` exceeds [`HCS_DEPARTURE`] (interpolated
    /// in ln τ between samples); `None` if E stays within it.
    pub tau_leave: Option<f64>,
    /// `E ∝ τ^a` from `CROSSOVER · tau_leave` to the saturation of `m_x`.
    pub growth: Option<PowerFit>,
    /// `E ∝ τ^a` after the saturation of `m_x` (at least half a decade).
    pub saturation: Option<PowerFit>,
    /// First τ at which `m_x` reaches `SATURATION_FRACTION` of its plateau.
    pub tau_saturated: Option<f64>,
    /// Plateau of `m_x`: mean, standard deviation of the samples, their
    /// number, and the change of the mean from the first to the second half
    /// of the window (a plateau still rising shows it).
    pub m_x: Option<(f64, f64, usize, f64)>,
    pub tau_stop: f64,
}

/// Measures the regimes from `E(τ)` and, when clusters were computed,
/// `m_x(τ)` on its own τ grid.
pub fn regimes(tau: &[f64], e: &[f64], mx: Option<(&[f64], &[f64])>) -> Regimes {
    let tau_stop = tau.iter().copied().filter(|t| t.is_finite()).fold(0.0, f64::max);
    let excess = |k: usize| e[k] / haff_energy(tau[k]) - 1.0;
    let tau_leave = (1..tau.len()).find(|&k| excess(k) > HCS_DEPARTURE).map(|k| {
        let (a, b) = (excess(k - 1), excess(k));
        if tau[k - 1] > 0.0 && b > a {
            let w = (HCS_DEPARTURE - a) / (b - a);
            (tau[k - 1].ln() + w * (tau[k].ln() - tau[k - 1].ln())).exp()
        } else {
            tau[k]
        }
    });
    let plateau = mx.and_then(|(t, m)| {
        let pick: Vec<(f64, f64)> = t
            .iter()
            .zip(m)
            .filter(|(t, m)| **t >= tau_stop / LATE_WINDOW && m.is_finite())
            .map(|(t, m)| (*t, *m))
            .collect();
        if pick.len() < 4 {
            return None;
        }
        let n = pick.len() as f64;
        let mean = pick.iter().map(|p| p.1).sum::<f64>() / n;
        let sd = (pick.iter().map(|p| (p.1 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let half = pick.len() / 2;
        let avg = |s: &[(f64, f64)]| s.iter().map(|p| p.1).sum::<f64>() / s.len() as f64;
        Some((mean, sd, pick.len(), avg(&pick[half..]) - avg(&pick[..half])))
    });
    let tau_saturated = match (mx, plateau) {
        (Some((t, m)), Some((mean, ..))) => {
            t.iter().zip(m).find(|(_, m)| **m >= SATURATION_FRACTION * mean).map(|(t, _)| *t)
        }
        _ => None,
    };
    let growth = tau_leave.and_then(|tl| {
        let lo = CROSSOVER * tl;
        let hi = tau_saturated.unwrap_or(tau_stop).min(tau_stop);
        (hi / lo >= 3.0).then(|| power_fit(tau, e, lo, hi)).flatten()
    });
    let saturation = tau_saturated
        .filter(|ts| tau_stop / ts >= LATE_WINDOW && growth.is_some())
        .and_then(|ts| power_fit(tau, e, ts, tau_stop));
    Regimes { tau_leave, growth, saturation, tau_saturated, m_x: plateau, tau_stop }
}

/// One run of a cluster-growth report.
struct Run<'a> {
    data: &'a RunData,
    tau: Vec<f64>,
    e: Vec<f64>,
    fc: Vec<(f64, f64)>,
    clusters: Option<Csv>,
    /// 2D and 3D runs in one report: labels name the dimension.
    mixed: bool,
}

/// Three significant digits, without an exponent in the range shown here.
pub(crate) fn g3(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

pub(crate) fn fmt_fit(f: &Option<PowerFit>) -> (String, String) {
    match f {
        Some(f) => (
            format!("{:.2} ± {:.2} (halves {:.2}, {:.2})", f.slope, f.uncertainty(), f.halves.0, f.halves.1),
            format!("{}–{} ({} samples)", g3(f.lo), g3(f.hi), f.samples),
        ),
        None => ("—".into(), "—".into()),
    }
}

/// The sections, when at least one of `runs` computed clusters (ED).
pub fn sections(runs: &[&RunData], plots: &Path, findings: &mut Vec<String>) -> anyhow::Result<Vec<Section>> {
    let mut set: Vec<Run> = Vec::new();
    let mut ensembles = Vec::new();
    let mixed = {
        let mut dims: Vec<usize> = runs.iter().map(|d| d.scene.dim).collect();
        dims.dedup();
        dims.len() > 1
    };
    for d in runs {
        let Some(case) = d.cases.first() else { continue };
        let Some(ed) = case.engine("ed") else { continue };
        let path = case.dir.join(hardsoft_series::folder::CLUSTERS_FILE);
        let clusters = if path.is_file() { Some(Csv::read(&path)?) } else { None };
        if clusters.is_none() {
            continue;
        }
        // Replicated runs are measured replica by replica (or say why they
        // cannot be: too few replicas); the figures of the paper are of
        // single runs, and a mean over replicas is not one.
        if ed.replicas.len() > 1 {
            ensembles.push(*d);
            continue;
        }
        let te = d.scene.enskog_time0();
        let ks: Vec<usize> = ed.rows().collect();
        let fc = fc_points(&ed.tau, &ed.fc, te);
        set.push(Run {
            data: d,
            tau: ks.iter().map(|&k| ed.tau[k]).collect(),
            e: ks.iter().map(|&k| ed.e[k]).collect(),
            fc,
            clusters,
            mixed,
        });
    }
    let mut tail = Vec::new();
    let mut exponents = Vec::new();
    for d in ensembles {
        if let Some(rep) = growth_replicas::measure(d)? {
            exponents.push(rep.exponent().0);
            tail.push(growth_replicas::section(&rep, plots, findings)?);
        }
        // The saturation regime over replicas: a 2D box small enough to reach it.
        if d.scene.dim == 2 {
            tail.extend(ensemble_section(d, plots, findings)?);
        }
    }
    set.sort_by(|a, b| {
        a.data.scene.dim.cmp(&b.data.scene.dim).then(b.data.scene.restitution.total_cmp(&a.data.scene.restitution))
    });
    let mut out = Vec::new();
    if !set.is_empty() {
        out.push(fig1_section(&set, plots)?);
        out.push(fig4_section(&set, plots)?);
        out.push(regimes_section(&set, findings, &mut exponents)?);
        out.push(snapshots_section(&set, plots)?);
    }
    out.extend(tail);
    out.extend(growth_replicas::dimensions_section(&exponents, findings));
    Ok(out)
}

/// The legend label of a run (with its dimension when 2D and 3D share a plot).
fn label(r: &Run) -> String {
    if r.mixed {
        format!("r = {}, {}D", r.data.scene.restitution, r.data.scene.dim)
    } else {
        format!("r = {}", r.data.scene.restitution)
    }
}

/// "2D", "3D" or "2D and 3D": the dimensions of the runs.
fn dims(set: &[Run]) -> String {
    let mut d: Vec<usize> = set.iter().map(|r| r.data.scene.dim).collect();
    d.sort_unstable();
    d.dedup();
    d.iter().map(|d| format!("{d}D")).collect::<Vec<_>>().join(" and ")
}

/// Fig. 1: E and f_c against τ with Eq. (4), Eq. (6) and the τ^−1 line.
fn fig1_section(set: &[Run], plots: &Path) -> anyhow::Result<Section> {
    let tau_hi = set.iter().flat_map(|r| r.tau.iter().copied()).fold(1.0, f64::max);
    let tau_lo = set.iter().flat_map(|r| r.tau.iter().copied()).filter(|t| *t > 0.0).fold(tau_hi, f64::min);
    let grid: Vec<f64> = (0..=200).map(|k| tau_lo * (tau_hi / tau_lo).powf(k as f64 / 200.0)).collect();
    let mut e_panel = Panel::new("τ", "E = K/K(0)", true, true);
    let mut f_panel = Panel::new("τ", "f_c t_E(0)", true, true);
    for (k, r) in set.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let pts: Vec<(f64, f64)> = r.tau.iter().copied().zip(r.e.iter().copied()).filter(|p| p.0 > 0.0).collect();
        e_panel.series.push(Series::line(label(r), c, pts));
        f_panel.series.push(Series::markers(label(r), c, r.fc.clone(), Shape::Circle, false));
    }
    e_panel.series.push(Series::dashed(
        "Eq. (4): (1 + τ)^−2",
        GREY,
        grid.iter().map(|&t| (t, haff_energy(t))).collect(),
    ));
    // The τ^−1 guide through E = 1 at τ = 1 … placed at the data's level.
    let anchor = set.iter().filter_map(|r| r.e.last().zip(r.tau.last())).map(|(e, t)| e * t).fold(0.0, f64::max);
    e_panel.series.push(Series::dashed("∝ τ^−1", PALETTE[7], grid.iter().map(|&t| (t, anchor / t)).collect()));
    f_panel.series.push(Series::dashed(
        "Eq. (6): (1 + τ)^−1",
        GREY,
        grid.iter().map(|&t| (t, 1.0 / (1.0 + t))).collect(),
    ));
    e_panel.legend_upper_left = false;
    render_section(
        &Figure::new(format!("Fig. 1: energy and collision frequency, {}", dims(set)), vec![e_panel, f_panel]),
        plots,
        "growth-fig1",
        "Cluster growth: energy and collision frequency (Fig. 1)",
        format!(
            "E(τ) (top) with Eq. (4) and a τ^−1 line, and the collision frequency per particle in units of 1/t_E(0) \
         (bottom) with Eq. (6) in the homogeneous cooling state, for each restitution (one run each, {}, \
         N = {}, ν = {}, TC model). Collision frequencies are per sampling interval, at its geometric mean τ.",
            dims(set),
            distinct(set, |r| r.data.scene.particles as f64),
            distinct(set, |r| r.data.scene.volume_fraction),
        ),
    )
}

/// Fig. 4: M_1 and m_x against τ.
fn fig4_section(set: &[Run], plots: &Path) -> anyhow::Result<Section> {
    let mut m1 = Panel::new("τ", "M_1 (mean cluster size)", true, true);
    let mut mx = Panel::new("τ", "m_x (largest cluster / N)", true, false);
    for (k, r) in set.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let cl = r.clusters.as_ref().expect("clusters");
        let (t, a, b) = (cl.col("tau")?, cl.col("M1")?, cl.col("m_x")?);
        m1.series.push(Series::line(
            label(r),
            c,
            t.iter().copied().zip(a.iter().copied()).filter(|p| p.0 > 0.0).collect(),
        ));
        mx.series.push(Series::line(
            label(r),
            c,
            t.iter().copied().zip(b.iter().copied()).filter(|p| p.0 > 0.0).collect(),
        ));
    }
    mx.y_range = Some((0.0, 1.0));
    mx.legend_upper_left = true;
    m1.legend_upper_left = true;
    let gap = set[0].data.scene.observe.cluster_gap();
    render_section(
        &Figure::new(format!("Fig. 4: cluster growth, {}", dims(set)), vec![m1, mx]),
        plots,
        "growth-fig4",
        "Cluster growth: cluster moments (Fig. 4)",
        format!(
            "First moment M_1 of the cluster-size distribution (top) and the fraction m_x of particles in the \
             largest cluster (bottom); two particles share a cluster when their surfaces are closer than {gap} σ \
             (Sec. 3.3), periodic images included."
        ),
    )
}

/// The three regimes measured per restitution, with the verdicts against the paper.
fn regimes_section(
    set: &[Run],
    findings: &mut Vec<String>,
    exponents: &mut Vec<growth_replicas::Exponent>,
) -> anyhow::Result<Section> {
    let mut rows = Vec::new();
    let mut summary = Vec::new();
    for r in set {
        let cl = r.clusters.as_ref().expect("clusters");
        let g = regimes(&r.tau, &r.e, Some((cl.col("tau")?, cl.col("m_x")?)));
        let (gs, gw) = fmt_fit(&g.growth);
        let (ss, sw) = fmt_fit(&g.saturation);
        let plateau = match g.m_x {
            Some((m, sd, n, drift)) => format!(
                "{m:.3} ± {sd:.3} (sd of {n} samples, τ ≥ {}; second half minus first {drift:+.3})",
                g3(g.tau_stop / LATE_WINDOW)
            ),
            None => "—".into(),
        };
        exponents.push(growth_replicas::single(r.data, &g));
        let name = label(r).trim_start_matches("r = ").to_string();
        rows.push(vec![
            name.clone(),
            g.tau_leave.map(g3).unwrap_or_else(|| format!("stays within to τ = {}", g3(g.tau_stop))),
            gs.clone(),
            gw,
            g.tau_saturated.map(g3).unwrap_or_else(|| "—".into()),
            ss,
            sw,
            plateau,
        ]);
        summary.push((name, r.data.scene.dim, g));
    }
    let mut s = Section::new("Cluster growth: the three regimes measured");
    s.para(format!(
        "Per restitution: the τ at which E first exceeds Eq. (4) by {:.0} %; the exponent a of E ∝ τ^a fitted \
         (least squares of ln E on ln τ) in the cluster-growth window, from {:.2} times that τ to the τ at which \
         m_x first reaches {:.0} % of its plateau; the exponent after that (saturation regime, when at least half \
         a decade is left); and the plateau of m_x, its mean over the last half decade of the run. The \
         uncertainty of an exponent is the larger of its least-squares standard error and half the difference of \
         the slopes of the window's two halves (the residuals of one fluctuating run are correlated, so the \
         standard error alone understates it); one run per restitution, so there is no spread over replicas.",
        100.0 * HCS_DEPARTURE,
        CROSSOVER,
        100.0 * SATURATION_FRACTION
    ));
    s.table(
        &[
            "r",
            "τ leaving the HCS (+10 %)",
            "cluster-growth exponent",
            "fit window (τ)",
            "τ at m_x saturation",
            "saturation exponent",
            "fit window (τ)",
            "m_x plateau",
        ],
        rows,
    );
    // Against the paper: a ≈ −1 in cluster growth whatever r; −2 again in
    // saturation; earlier departure and larger m_x for smaller r.
    let mut verdicts = Vec::new();
    for (r, _, g) in &summary {
        if let Some(f) = &g.growth {
            let z = (f.slope + 1.0) / f.uncertainty().max(1e-12);
            verdicts.push(format!(
                "r = {r}: a = {:.2} ± {:.2}, {} the paper's −1 ({:.1} uncertainties away)",
                f.slope,
                f.uncertainty(),
                if z.abs() <= 2.0 { "consistent with" } else { "not consistent with" },
                z.abs()
            ));
        } else {
            verdicts.push(format!(
                "r = {r}: no cluster-growth window within τ ≤ {} (the HCS is left {})",
                g3(g.tau_stop),
                g.tau_leave.map(|t| format!("at τ = {}", g3(t))).unwrap_or_else(|| "not at all".into())
            ));
        }
        if let Some(f) = &g.saturation {
            let z = (f.slope + 2.0) / f.uncertainty().max(1e-12);
            verdicts.push(format!(
                "r = {r} after m_x saturates: a = {:.2} ± {:.2}, {} the paper's −2 of the saturation regime \
                 ({:.1} uncertainties away{})",
                f.slope,
                f.uncertainty(),
                if z.abs() <= 2.0 { "consistent with" } else { "not yet" },
                z.abs(),
                if z.abs() <= 2.0 { "" } else { "; the run ends while the largest cluster still grows and breaks up" }
            ));
        }
    }
    // Per dimension: the runs are sorted by decreasing r within each.
    let mut ds: Vec<usize> = summary.iter().map(|x| x.1).collect();
    ds.dedup();
    for dim in ds {
        let of = || summary.iter().filter(move |x| x.1 == dim);
        let leave: Vec<(&str, f64)> = of().filter_map(|(r, _, g)| g.tau_leave.map(|t| (r.as_str(), t))).collect();
        let earlier = leave.windows(2).all(|w| w[1].1 <= w[0].1);
        let plateaus: Vec<(&str, f64)> = of().filter_map(|(r, _, g)| g.m_x.map(|m| (r.as_str(), m.0))).collect();
        let larger = plateaus.windows(2).all(|w| w[1].1 >= w[0].1);
        verdicts.push(format!(
            "The HCS is left {} as r decreases ({}), as the paper says; the m_x plateau {} as r decreases ({}){}.",
            if earlier { "earlier" } else { "not monotonically earlier" },
            leave.iter().map(|(r, t)| format!("r = {r}: τ = {}", g3(*t))).collect::<Vec<_>>().join(", "),
            if larger { "grows" } else { "does not grow monotonically" },
            plateaus.iter().map(|(r, m)| format!("r = {r}: {m:.2}")).collect::<Vec<_>>().join(", "),
            if larger { ", as in the paper's Fig. 4 (high dissipation, a very large cluster at last)" } else { "" }
        ));
    }
    for v in &verdicts {
        s.para(v.clone());
    }
    findings.push(format!("Cluster growth ({}): {}", dims(set), verdicts.join("; ")));
    Ok(s)
}

/// Figs. 3 and 5: the snapshots each run wrote, early to late, and zooms.
fn snapshots_section(set: &[Run], plots: &Path) -> anyhow::Result<Section> {
    let mut s = Section::new("Cluster growth: snapshots (Figs. 3, 5)");
    s.para(
        "Particles coloured by their collision rate over the interval since the previous sample (colour bar in \
         each image), as in the paper's Fig. 3; the zooms show the lower-right part of the box (Fig. 5). The \
         extended-XYZ files beside them (snapshots/tau_<τ>.xyz in each run folder) open in OVITO or ParaView. \
         A 3D snapshot shows the spheres whose centres lie in a slab about the mid-plane z = L/2, seen along z \
         (its thickness in each title), nearer ones drawn over farther ones.",
    );
    for r in set {
        let dir = r.data.cases[0].dir.join(hardsoft_series::folder::SNAPSHOT_DIR);
        add_snapshots(&mut s, &dir, &r.data.name, &label(r), plots)?;
    }
    Ok(s)
}

/// The PNGs of a snapshot folder, by τ (zooms after the whole box), copied
/// into `plots` as `<prefix>-<file>` and added to `s` as images.
pub(crate) fn add_snapshots(s: &mut Section, dir: &Path, prefix: &str, what: &str, plots: &Path) -> anyhow::Result<()> {
    let mut pngs: Vec<(f64, String)> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().into_string().ok())
            .filter(|f| f.ends_with(".png"))
            .filter_map(|f| {
                let tau: f64 =
                    f.strip_prefix("tau_")?.trim_end_matches(".png").trim_end_matches("_zoom").parse().ok()?;
                Some((tau, f))
            })
            .collect(),
        Err(_) => Vec::new(),
    };
    pngs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (tau, f) in pngs {
        let target = format!("{prefix}-{f}");
        std::fs::copy(dir.join(&f), plots.join(&target))
            .with_context(|| format!("cannot copy {} into {}", dir.join(&f).display(), plots.display()))?;
        let zoom = if f.contains("_zoom") { "zoom, " } else { "" };
        s.image(target, format!("{zoom}{what}, τ = {tau}"));
    }
    Ok(())
}

/// The distinct values of `f` over the runs, for a caption.
fn distinct(set: &[Run], f: impl Fn(&Run) -> f64) -> String {
    let mut v: Vec<f64> = set.iter().map(f).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", ")
}

/// One replica over the last decade of its run (the saturation regime once
/// its largest cluster has reached system size).
#[derive(Clone, Debug)]
pub struct ReplicaSaturation {
    pub e: PowerFit,
    pub fc: Option<PowerFit>,
    /// Mean and minimum of `m_x` over the window.
    pub m_x: (f64, f64),
}

/// Fits `E ∝ τ^a` and `f_c ∝ τ^b` over `[τ_stop / SATURATION_WINDOW, τ_stop]`.
pub fn replica_saturation(
    tau: &[f64],
    e: &[f64],
    fc: &[(f64, f64)],
    mx: (&[f64], &[f64]),
) -> Option<ReplicaSaturation> {
    let stop = tau.iter().copied().filter(|t| t.is_finite()).fold(0.0, f64::max);
    let lo = stop / SATURATION_WINDOW;
    let e_fit = power_fit(tau, e, lo, stop)?;
    let (ft, fv): (Vec<f64>, Vec<f64>) = fc.iter().copied().unzip();
    let fc_fit = power_fit(&ft, &fv, lo, stop);
    let m: Vec<f64> = mx.0.iter().zip(mx.1).filter(|(t, m)| **t >= lo && m.is_finite()).map(|(_, m)| *m).collect();
    if m.is_empty() {
        return None;
    }
    let m_x = (m.iter().sum::<f64>() / m.len() as f64, m.iter().copied().fold(f64::INFINITY, f64::min));
    Some(ReplicaSaturation { e: e_fit, fc: fc_fit, m_x })
}

/// Pearson's correlation coefficient of the pairs.
fn pearson(p: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    let (mx, my) = (p.iter().map(|q| q.0).sum::<f64>() / n, p.iter().map(|q| q.1).sum::<f64>() / n);
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let syy: f64 = p.iter().map(|q| (q.1 - my).powi(2)).sum();
    sxy / (sxx * syy).sqrt()
}

/// The collision frequency per sampling interval, at the interval's
/// geometric-mean τ, in units of `1/t_E(0)`.
fn fc_points(tau: &[f64], fc: &[f64], te: f64) -> Vec<(f64, f64)> {
    (1..tau.len().min(fc.len()))
        .filter(|&k| fc[k].is_finite() && tau[k - 1] > 0.0 && tau[k] > tau[k - 1])
        .map(|k| ((tau[k - 1] * tau[k]).sqrt(), fc[k] * te))
        .collect()
}

/// Each replica's saturation fits and the plot of E and m_x over replicas
/// (its file stem); `Err` says why there are none (fewer than
/// [`ENSEMBLE_REPLICAS`] replicas, or replicas with a saturation window).
type EnsembleFits = Result<(Vec<ReplicaSaturation>, String), String>;

fn ensemble_fits(d: &RunData, plots: &Path) -> anyhow::Result<EnsembleFits> {
    let Some(case) = d.cases.first() else { return Ok(Err("the run has no case".into())) };
    let Some(ed) = case.engine("ed") else { return Ok(Err("the run has no ED series".into())) };
    if ed.replicas.len() < ENSEMBLE_REPLICAS {
        return Ok(Err(format!(
            "{} replicas; the saturation regime is measured over at least {ENSEMBLE_REPLICAS} (the spread over \
             replicas is its uncertainty)",
            ed.replicas.len()
        )));
    }
    let te = d.scene.enskog_time0();
    let mut fits = Vec::new();
    let mut e_panel = Panel::new("τ", "E = K/K(0)", true, true);
    let mut m_panel = Panel::new("τ", "m_x (largest cluster / N)", true, false);
    let mut log_e: Vec<(f64, f64, usize)> = Vec::new();
    for (k, rep) in ed.replicas.iter().enumerate() {
        let cl = Csv::read(&case.dir.join(format!("replicas/{k}/{}", hardsoft_series::folder::CLUSTERS_FILE)))?;
        let (tau, e) = (rep.col("tau")?, rep.col("E")?);
        let fc = fc_points(tau, rep.col("fc")?, te);
        let (ct, cm) = (cl.col("tau")?, cl.col("m_x")?);
        let c = PALETTE[5];
        let pts: Vec<(f64, f64)> =
            tau.iter().copied().zip(e.iter().copied()).filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
        for (j, p) in pts.iter().enumerate() {
            match log_e.get_mut(j) {
                Some(a) => {
                    a.1 += p.1.ln();
                    a.2 += 1;
                }
                None => log_e.push((p.0, p.1.ln(), 1)),
            }
        }
        let line = Series::line("replicas", c, pts);
        e_panel.series.push(if k == 0 { line } else { line.unlabelled() });
        let mline =
            Series::line("replicas", c, ct.iter().copied().zip(cm.iter().copied()).filter(|p| p.0 > 0.0).collect());
        m_panel.series.push(if k == 0 { mline } else { mline.unlabelled() });
        if let Some(f) = replica_saturation(tau, e, &fc, (ct, cm)) {
            fits.push(f);
        }
    }
    let m = ed.replicas.len();
    if fits.len() < ENSEMBLE_REPLICAS {
        return Ok(Err(format!(
            "only {} of the {m} replicas have a window to fit (the last decade of the run, with m_x recorded); \
             the saturation regime is measured over at least {ENSEMBLE_REPLICAS}",
            fits.len()
        )));
    }
    // The geometric mean over replicas (the arithmetic mean of E is the
    // hottest replica's), with the paper's two laws through its value at
    // the start of the window.
    let geo: Vec<(f64, f64)> = log_e.iter().filter(|a| a.2 == m).map(|a| (a.0, (a.1 / m as f64).exp())).collect();
    let (lo, hi) = (fits[0].e.lo, fits[0].e.hi);
    if let Some(&(t0, e0)) = geo.iter().find(|p| p.0 >= lo) {
        let grid: Vec<f64> = (0..=20).map(|k| t0 * (hi / t0).powf(k as f64 / 20.0)).collect();
        e_panel.series.push(Series::dashed(
            "∝ τ^−2",
            PALETTE[1],
            grid.iter().map(|&t| (t, e0 * (t0 / t).powi(2))).collect(),
        ));
        e_panel.series.push(Series::dashed("∝ τ^−1", PALETTE[2], grid.iter().map(|&t| (t, e0 * t0 / t)).collect()));
    }
    e_panel.series.push(Series::line("geometric mean", super::plot::BLACK_, geo));
    let mean_cl = Csv::read(&case.dir.join(hardsoft_series::folder::CLUSTERS_FILE))?;
    m_panel.series.push(Series::line(
        "mean over replicas",
        super::plot::BLACK_,
        mean_cl.col("tau")?.iter().copied().zip(mean_cl.col("m_x")?.iter().copied()).filter(|p| p.0 > 0.0).collect(),
    ));
    m_panel.y_range = Some((0.0, 1.0));
    m_panel.legend_upper_left = true;
    e_panel.legend_upper_left = false;
    let stem = format!("growth-saturation-{}", d.name);
    render(&Figure::new(format!("Saturation regime, {} replicas", m), vec![e_panel, m_panel]), plots, &stem)?;
    Ok(Ok((fits, stem)))
}

/// The saturation regime of a replicated run: each replica's exponents over
/// the last decade, their mean with its interval, and the verdict against
/// the paper's `E ∝ τ^−2`, `f_c ∝ τ^−1`.
fn ensemble_section(d: &RunData, plots: &Path, findings: &mut Vec<String>) -> anyhow::Result<Option<Section>> {
    let (fits, stem) = match ensemble_fits(d, plots)? {
        Ok(f) => f,
        Err(why) => {
            let mut s = Section::new(format!("Saturation regime over replicas ({})", d.name));
            let text = format!(
                "r = {} (N = {}): the saturation regime is not measured: {why}.",
                d.scene.restitution, d.scene.particles
            );
            s.para(text.clone());
            findings.push(format!("Saturation regime (2D): {text}"));
            return Ok(Some(s));
        }
    };
    let Some(case) = d.cases.first() else { return Ok(None) };
    let m = case.engine("ed").map_or(0, |ed| ed.replicas.len());
    let (lo, hi) = (fits[0].e.lo, fits[0].e.hi);
    let a: Vec<f64> = fits.iter().map(|f| f.e.slope).collect();
    let b: Vec<f64> = fits.iter().filter_map(|f| f.fc.as_ref().map(|f| f.slope)).collect();
    let Interval { mean: am, se: ase, half: aw } = interval(&a);
    let mx: Vec<f64> = fits.iter().map(|f| f.m_x.0).collect();
    let Interval { mean: mm, se: mse, .. } = interval(&mx);
    let mut sorted = a.clone();
    sorted.sort_by(f64::total_cmp);
    let median = 0.5 * (sorted[(sorted.len() - 1) / 2] + sorted[sorted.len() / 2]);
    let verdict = |law: f64, mean: f64, w: f64| {
        if (mean - law).abs() <= w {
            format!("consistent with the paper's {law}")
        } else {
            format!("not consistent with the paper's {law} ({:.1} half-widths away)", (mean - law).abs() / w)
        }
    };
    let mut s = Section::new(format!("Saturation regime over replicas ({})", d.name));
    s.figure(
        &stem,
        format!(
            "E(τ) of each of the {m} replicas (top; 2D, N = {}, ν = {}, r = {}, TC τ_c(0) = {}) with their \
             geometric mean and the paper's saturation law τ^−2 beside the growth law τ^−1, both through the \
             geometric mean at τ = {}; m_x of each replica (bottom).",
            d.scene.particles,
            d.scene.volume_fraction,
            d.scene.restitution,
            case.ed_tau_c0,
            g3(lo)
        ),
    );
    s.para(format!(
        "Each replica's exponents are fitted over the last decade of the run, τ = {}–{} (least squares of ln E \
         and ln f_c on ln τ), where the largest cluster holds m_x = {mm:.2} ± {mse:.2} of the particles (mean over \
         replicas and the window ± standard error): a box this small saturates early, so the run reaches deep \
         into the saturation regime (the paper: N does not matter once it is not too small). The uncertainty of \
         the mean exponent is the 95 % Student-t interval over the {} replicas, which are independent.",
        g3(lo),
        g3(hi),
        fits.len()
    ));
    let rows = fits
        .iter()
        .enumerate()
        .map(|(k, f)| {
            vec![
                k.to_string(),
                format!("{:.2}", f.e.slope),
                f.fc.as_ref().map(|f| format!("{:.2}", f.slope)).unwrap_or_else(|| "—".into()),
                format!("{:.2}", f.m_x.0),
                format!("{:.2}", f.m_x.1),
            ]
        })
        .collect();
    s.table(&["replica", "E exponent", "f_c exponent", "m_x mean", "m_x min"], rows);
    let mut text = format!(
        "r = {} (N = {}, {} replicas), τ = {}–{}: E ∝ τ^a with a = {am:.2} ± {aw:.2} (95 %; standard error \
         {ase:.2}, median {median:.2}, replicas from {:.2} to {:.2}), {}",
        d.scene.restitution,
        d.scene.particles,
        fits.len(),
        g3(lo),
        g3(hi),
        sorted[0],
        sorted[sorted.len() - 1],
        verdict(-2.0, am, aw)
    );
    if b.len() >= ENSEMBLE_REPLICAS {
        let Interval { mean: bm, half: bw, .. } = interval(&b);
        text += &format!("; f_c ∝ τ^b with b = {bm:.2} ± {bw:.2}, {}", verdict(-1.0, bm, bw));
    }
    text += &format!("; m_x = {mm:.2} ± {mse:.2} in the window");
    // How the exponent goes with the dominance of the largest cluster: the
    // replicas split at the median of their window-mean m_x.
    let mut by_m: Vec<(f64, f64)> = fits.iter().map(|f| (f.m_x.0, f.e.slope)).collect();
    by_m.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (low, high) = by_m.split_at(by_m.len() / 2);
    if low.len() >= 2 && high.len() >= 2 {
        let Interval { mean: hm, half: hw, .. } = interval(&high.iter().map(|p| p.1).collect::<Vec<_>>());
        let Interval { mean: lm, half: lw, .. } = interval(&low.iter().map(|p| p.1).collect::<Vec<_>>());
        text += &format!(
            ". The replicas whose largest cluster holds more (window-mean m_x {:.2}–{:.2}) decay with a = {hm:.2} ± \
             {hw:.2}, {}; those with less (m_x {:.2}–{:.2}), where the largest cluster breaks up and re-forms in \
             cluster–cluster collisions, with a = {lm:.2} ± {lw:.2}; correlation of a with m_x {:+.2}",
            high[0].0,
            high[high.len() - 1].0,
            verdict(-2.0, hm, hw),
            low[0].0,
            low[low.len() - 1].0,
            pearson(&by_m)
        );
    }
    s.para(text.clone());
    findings.push(format!("Saturation regime (2D): {text}"));
    Ok(Some(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// E(τ) with the three regimes built in: Eq. (4) to τ = 10, then
    /// `τ^−1`, then `τ^−2` after τ = 1000; m_x saturating at 0.6.
    fn synthetic() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let tau: Vec<f64> = (0..=400).map(|k| 10f64.powf(-2.0 + 6.0 * k as f64 / 400.0) - 0.01).collect();
        let e = tau
            .iter()
            .map(|&t| {
                let hcs = haff_energy(t);
                if t < 10.0 {
                    hcs
                } else if t < 1000.0 {
                    haff_energy(10.0) * 10.0 / t
                } else {
                    haff_energy(10.0) * 10.0 / 1000.0 * (1000.0 / t).powi(2)
                }
            })
            .collect();
        let mx = tau.iter().map(|&t| 0.6 * (t / 1000.0).min(1.0)).collect();
        (tau, e, mx)
    }

    #[test]
    fn the_regimes_of_a_known_curve_are_found() {
        let (tau, e, mx) = synthetic();
        let g = regimes(&tau, &e, Some((&tau, &mx)));
        let leave = g.tau_leave.unwrap();
        assert!(leave > 10.0 && leave < 13.0, "leaves at {leave}");
        let growth = g.growth.unwrap();
        assert!((growth.slope + 1.0).abs() < 0.02, "{growth:?}");
        let sat = g.saturation.unwrap();
        assert!((sat.slope + 2.0).abs() < 0.05, "{sat:?}");
        let (m, sd, _, _) = g.m_x.unwrap();
        assert!((m - 0.6).abs() < 1e-9 && sd < 1e-9);
        assert!((g.tau_saturated.unwrap() - 800.0).abs() < 20.0);
    }

    #[test]
    fn a_gas_that_stays_homogeneous_has_no_growth_window() {
        let tau: Vec<f64> = (0..100).map(|k| k as f64).collect();
        let e: Vec<f64> = tau.iter().map(|&t| haff_energy(t) * 1.01).collect();
        let g = regimes(&tau, &e, None);
        assert!(g.tau_leave.is_none() && g.growth.is_none() && g.saturation.is_none());
    }

    #[test]
    fn a_replica_in_saturation_is_fitted_over_its_last_decade() {
        // τ^−1 to τ = 100, τ^−2 after: only the last decade (100–1000) counts.
        let tau: Vec<f64> = (1..=300).map(|k| 10f64.powf(k as f64 / 100.0)).collect();
        let e: Vec<f64> = tau.iter().map(|&t| if t < 100.0 { 1.0 / t } else { 100.0 / (t * t) }).collect();
        let fc: Vec<(f64, f64)> = tau.iter().map(|&t| (t, 0.5 / t)).collect();
        let mx: Vec<f64> = tau.iter().map(|&t| if t < 100.0 { 0.1 } else { 0.6 }).collect();
        let f = replica_saturation(&tau, &e, &fc, (&tau, &mx)).unwrap();
        assert!((f.e.lo - 100.0).abs() < 1e-9 && (f.e.hi - 1000.0).abs() < 1e-9);
        assert!((f.e.slope + 2.0).abs() < 1e-9, "{:?}", f.e);
        assert!((f.fc.unwrap().slope + 1.0).abs() < 1e-9);
        assert!((f.m_x.0 - 0.6).abs() < 1e-12 && f.m_x.1 == 0.6, "{:?}", f.m_x);
    }

    #[test]
    fn the_ensemble_statistics_are_the_textbook_ones() {
        let Interval { mean: m, se, half: w } = interval(&[1.0, 2.0, 3.0, 4.0]);
        // s² = 5/3, se = √(5/12), t(0.975, 3) = 3.182.
        assert!((m - 2.5).abs() < 1e-12 && (se - (5.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert!((w / se - 3.182446).abs() < 1e-5, "{}", w / se);
        assert!((pearson(&[(1.0, 2.0), (2.0, 4.0), (3.0, 6.5)]) - 0.997949).abs() < 1e-6);
        assert!((pearson(&[(1.0, 3.0), (2.0, 2.0), (3.0, 1.0)]) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_power_law_is_fitted_exactly_and_its_halves_agree() {
        let tau: Vec<f64> = (1..200).map(|k| k as f64).collect();
        let e: Vec<f64> = tau.iter().map(|t| 3.0 * t.powf(-1.3)).collect();
        let f = power_fit(&tau, &e, 2.0, 150.0).unwrap();
        assert!((f.slope + 1.3).abs() < 1e-12 && f.uncertainty() < 1e-10);
    }
}
