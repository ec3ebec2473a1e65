//! Cluster growth over replicas, and the growth exponent in 2D beside 3D.
//!
//! The paper (Sec. 3.3) states that in the cluster-growth regime
//! `E ∝ τ^−1` "independently of r and D". A replicated run is measured
//! replica by replica with the regimes of [`super::growth::regimes`]; the
//! spread over replicas, which are independent, is the uncertainty of
//! their mean exponent. One run gives only its fit's uncertainty.

use super::data::RunData;
use super::growth::{add_snapshots, fmt_fit, g3, regimes, Regimes, LATE_WINDOW};
use super::html::Section;
use super::plot::{render, Figure, Panel, Series, BLACK_, GREY, PALETTE};
use hardsoft_checks::theory::haff_energy;
use hardsoft_series::stats::{interval, Interval};
use hardsoft_series::Series as Csv;
use std::path::Path;

/// A run's growth exponent, as compared across dimensions.
#[derive(Clone, Debug)]
pub struct Exponent {
    pub dim: usize,
    pub restitution: f64,
    pub particles: usize,
    /// Where the run came from (its folder name).
    pub name: String,
    /// `None`: no cluster-growth window (or fewer than two replicas with one).
    pub fit: Option<Fit>,
}

#[derive(Clone, Debug)]
pub struct Fit {
    /// Replicas with a growth window (1 for a single run).
    pub replicas: usize,
    pub slope: f64,
    /// One standard uncertainty, by the rule of [`super::growth::PowerFit::uncertainty`]:
    /// the larger of the statistical error (least squares for one run,
    /// the standard error over replicas) and half the difference of the
    /// window halves' slopes (averaged over replicas), since replicas
    /// average the noise away but not the curvature of ln E against ln τ.
    pub sigma: f64,
    /// The fit window (τ), or the range of the replicas' windows.
    pub window: (f64, f64),
    /// The slopes of the window's first and second halves (means over
    /// replicas) and the second's standard error (least squares for one
    /// run, which understates it; over replicas otherwise).
    pub halves: (f64, f64, f64),
}

impl Fit {
    /// How many uncertainties the exponent lies from `law`.
    pub fn z(&self, law: f64) -> f64 {
        (self.slope - law) / self.sigma.max(1e-12)
    }
}

fn entry(d: &RunData, fit: Option<Fit>) -> Exponent {
    Exponent {
        dim: d.scene.dim,
        restitution: d.scene.restitution,
        particles: d.scene.particles,
        name: d.name.clone(),
        fit,
    }
}

/// The growth exponent of a single run, from its regimes.
pub fn single(d: &RunData, g: &Regimes) -> Exponent {
    let fit = g.growth.as_ref().map(|f| Fit {
        replicas: 1,
        slope: f.slope,
        sigma: f.uncertainty(),
        window: (f.lo, f.hi),
        halves: (f.halves.0, f.halves.1, f.late_se),
    });
    entry(d, fit)
}

/// A curve `(τ, value)`.
type Curve = Vec<(f64, f64)>;

/// Each replica's regimes, with its E(τ) and m_x(τ) for the plot.
pub struct Replicas<'a> {
    pub data: &'a RunData,
    pub each: Vec<(Regimes, Curve, Curve)>,
}

/// Reads and measures every replica of a replicated cluster run.
pub fn measure(d: &RunData) -> anyhow::Result<Option<Replicas<'_>>> {
    let Some(case) = d.cases.first() else { return Ok(None) };
    let Some(ed) = case.engine("ed") else { return Ok(None) };
    let mut each = Vec::new();
    for (k, rep) in ed.replicas.iter().enumerate() {
        let cl = Csv::read(&case.dir.join(format!("replicas/{k}/{}", hardsoft_series::folder::CLUSTERS_FILE)))?;
        let (tau, e) = (rep.col("tau")?, rep.col("E")?);
        let (ct, cm) = (cl.col("tau")?, cl.col("m_x")?);
        let ok = |t: &f64, v: &f64| t.is_finite() && *t > 0.0 && v.is_finite();
        let rows: Vec<(f64, f64)> = tau.iter().copied().zip(e.iter().copied()).filter(|(t, v)| ok(t, v)).collect();
        let (tv, ev): (Vec<f64>, Vec<f64>) = rows.iter().copied().unzip();
        let g = regimes(&tv, &ev, Some((ct, cm)));
        let m: Vec<(f64, f64)> = ct.iter().copied().zip(cm.iter().copied()).filter(|(t, v)| ok(t, v)).collect();
        each.push((g, rows, m));
    }
    Ok(Some(Replicas { data: d, each }))
}

impl Replicas<'_> {
    /// The mean growth exponent over the replicas that have a window, with
    /// its interval.
    pub fn exponent(&self) -> (Exponent, Option<Interval>) {
        match mean_fit(self.each.iter().map(|e| &e.0)) {
            Some((fit, iv)) => (entry(self.data, Some(fit)), Some(iv)),
            None => (entry(self.data, None), None),
        }
    }
}

/// The mean over replicas of their growth exponents (those with a window),
/// with the uncertainty of [`Fit::sigma`] and the interval over replicas;
/// `None` below two: no spread to take the standard error from.
pub fn mean_fit<'a>(replicas: impl Iterator<Item = &'a Regimes>) -> Option<(Fit, Interval)> {
    let fits: Vec<_> = replicas.filter_map(|g| g.growth.as_ref()).collect();
    if fits.len() < 2 {
        return None;
    }
    let iv = interval(&fits.iter().map(|f| f.slope).collect::<Vec<_>>());
    let early = interval(&fits.iter().map(|f| f.halves.0).collect::<Vec<_>>());
    let late = interval(&fits.iter().map(|f| f.halves.1).collect::<Vec<_>>());
    let curvature = fits.iter().map(|f| 0.5 * (f.halves.0 - f.halves.1).abs()).sum::<f64>() / fits.len() as f64;
    let lo = fits.iter().map(|f| f.lo).fold(f64::INFINITY, f64::min);
    let hi = fits.iter().map(|f| f.hi).fold(0.0, f64::max);
    let fit = Fit {
        replicas: fits.len(),
        slope: iv.mean,
        sigma: iv.se.max(curvature),
        window: (lo, hi),
        halves: (early.mean, late.mean, late.se),
    };
    Some((fit, iv))
}

/// The section of one replicated run: a figure of every replica, the
/// regimes of each, and the mean exponent with its interval.
pub fn section(rep: &Replicas, plots: &Path, findings: &mut Vec<String>) -> anyhow::Result<Section> {
    let d = rep.data;
    let m = rep.each.len();
    let mut s = Section::new(format!("Cluster growth over replicas ({})", d.name));
    let mut e_panel = Panel::new("τ", "E = K/K(0)", true, true);
    let mut m_panel = Panel::new("τ", "m_x (largest cluster / N)", true, false);
    let mut log_e: Vec<(f64, f64, usize)> = Vec::new();
    for (k, (_, e, mx)) in rep.each.iter().enumerate() {
        for (j, p) in e.iter().enumerate() {
            match log_e.get_mut(j) {
                Some(a) if a.0 == p.0 => {
                    a.1 += p.1.ln();
                    a.2 += 1;
                }
                Some(_) => {}
                None => log_e.push((p.0, p.1.ln(), 1)),
            }
        }
        let line = Series::line("replicas", PALETTE[5], e.clone());
        e_panel.series.push(if k == 0 { line } else { line.unlabelled() });
        let line = Series::line("replicas", PALETTE[5], mx.clone());
        m_panel.series.push(if k == 0 { line } else { line.unlabelled() });
    }
    // The geometric mean (the arithmetic mean of E is the hottest
    // replica's), Eq. (4) and the paper's τ^−1 through the mean at the end.
    let geo: Vec<(f64, f64)> = log_e.iter().filter(|a| a.2 == m).map(|a| (a.0, (a.1 / m as f64).exp())).collect();
    if let (Some(&(t0, _)), Some(&(t1, e1))) = (geo.first(), geo.last()) {
        let grid: Vec<f64> = (0..=100).map(|k| t0 * (t1 / t0).powf(k as f64 / 100.0)).collect();
        e_panel.series.push(Series::dashed(
            "Eq. (4): (1 + τ)^−2",
            GREY,
            grid.iter().map(|&t| (t, haff_energy(t))).collect(),
        ));
        e_panel.series.push(Series::dashed("∝ τ^−1", PALETTE[2], grid.iter().map(|&t| (t, e1 * t1 / t)).collect()));
    }
    e_panel.series.push(Series::line("geometric mean", BLACK_, geo));
    e_panel.legend_upper_left = false;
    m_panel.y_range = Some((0.0, 1.0));
    m_panel.legend_upper_left = true;
    let stem = format!("growth-replicas-{}", d.name);
    render(
        &Figure::new(format!("Cluster growth, {m} replicas, {}D", d.scene.dim), vec![e_panel, m_panel]),
        plots,
        &stem,
    )?;
    s.figure(
        &stem,
        format!(
            "E(τ) of each of the {m} replicas (top; {}D, N = {}, ν = {}, r = {}, TC τ_c(0) = {}) with their geometric \
             mean, Eq. (4) and a τ^−1 line through the mean at the stop; m_x of each replica (bottom).",
            d.scene.dim,
            d.scene.particles,
            d.scene.volume_fraction,
            d.scene.restitution,
            d.cases.first().map_or(0.0, |c| c.ed_tau_c0)
        ),
    );
    let rows = rep
        .each
        .iter()
        .enumerate()
        .map(|(k, (g, ..))| {
            let (gs, gw) = fmt_fit(&g.growth);
            let (ss, _) = fmt_fit(&g.saturation);
            vec![
                k.to_string(),
                g.tau_leave.map(g3).unwrap_or_else(|| "—".into()),
                gs,
                gw,
                ss,
                g.m_x.map(|(m, sd, ..)| format!("{m:.3} ± {sd:.3}")).unwrap_or_else(|| "—".into()),
            ]
        })
        .collect();
    s.para(format!(
        "Each replica is measured as a single run (the regimes section above says how): the τ at which it \
         leaves the HCS, its cluster-growth exponent and window, its exponent after m_x saturates, and its m_x \
         plateau over τ ≥ {} (mean ± standard deviation of the samples).",
        g3(rep.each.first().map_or(0.0, |e| e.0.tau_stop) / LATE_WINDOW)
    ));
    s.table(
        &[
            "replica",
            "τ leaving the HCS (+10 %)",
            "cluster-growth exponent",
            "fit window (τ)",
            "saturation exponent",
            "m_x plateau",
        ],
        rows,
    );
    let text = match rep.exponent() {
        (Exponent { fit: Some(x), .. }, Some(iv)) => {
            let leave: Vec<f64> = rep.each.iter().filter_map(|e| e.0.tau_leave).collect();
            let li = interval(&leave);
            format!(
                "r = {} ({}D, N = {}, {} of {m} replicas with a growth window): a = {:.2} ± {:.2}, {} the paper's \
                 −1 ({:.1} σ away). The standard error over the replicas is only {:.3} (95 % Student-t {:.2}), but \
                 E is not one power law in the window: its halves decay as τ^{:.2} and τ^{:.2} on average, and \
                 half their difference is the uncertainty, as for one run. The second half, past the crossover \
                 from the HCS: a = {:.3} ± {:.3} (standard error over replicas), {:.1} of them from −1. The HCS is \
                 left at τ = {} ± {} (mean ± standard error)",
                d.scene.restitution,
                d.scene.dim,
                d.scene.particles,
                x.replicas,
                x.slope,
                x.sigma,
                if x.z(-1.0).abs() <= 2.0 { "consistent with" } else { "not consistent with" },
                x.z(-1.0).abs(),
                iv.se,
                iv.half,
                x.halves.0,
                x.halves.1,
                x.halves.1,
                x.halves.2,
                ((x.halves.1 + 1.0) / x.halves.2.max(1e-12)).abs(),
                g3(li.mean),
                g3(li.se)
            )
        }
        _ => format!(
            "r = {} ({}D, N = {}): {} of the {m} replicas have a cluster-growth window; the exponent over \
             replicas needs at least two",
            d.scene.restitution,
            d.scene.dim,
            d.scene.particles,
            rep.each.iter().filter(|e| e.0.growth.is_some()).count()
        ),
    };
    s.para(text.clone());
    findings.push(format!("Cluster growth over replicas ({}D): {text}", d.scene.dim));
    if let Some(case) = d.cases.first() {
        let dir = case.dir.join("replicas/0").join(hardsoft_series::folder::SNAPSHOT_DIR);
        if dir.is_dir() {
            s.para(
                "Replica 0's snapshots, coloured by collision rate over the interval before each (a 3D one shows \
                 the spheres of a slab about the mid-plane z = L/2, seen along z); the extended-XYZ frame beside \
                 them (replicas/0/snapshots/) opens in OVITO or ParaView.",
            );
            add_snapshots(
                &mut s,
                &dir,
                &format!("{}-replica0", d.name),
                &format!("r = {}, replica 0", d.scene.restitution),
                plots,
            )?;
        }
    }
    Ok(s)
}

/// The growth exponents of 2D and 3D side by side against the paper's
/// "independently of r and D": each against −1, and 3D against 2D at the
/// same restitution.
pub fn dimensions_section(all: &[Exponent], findings: &mut Vec<String>) -> Option<Section> {
    let dims: Vec<usize> = all.iter().map(|x| x.dim).collect();
    if !(dims.contains(&2) && dims.contains(&3)) {
        return None;
    }
    let mut v = all.to_vec();
    v.sort_by(|a, b| b.restitution.total_cmp(&a.restitution).then(a.dim.cmp(&b.dim)));
    let mut s = Section::new("Cluster growth: 2D beside 3D");
    s.para(
        "The paper: in the cluster-growth regime E ∝ τ^−1 \"independently of r and D\". The exponent of each run \
         or replicated run (the mean over replicas), with one uncertainty by one rule: the larger of the \
         statistical error (the fit's for one run, the standard error over replicas) and half the difference of \
         the slopes of the window's halves; its distance from −1 in that uncertainty; and, at each restitution \
         run in both dimensions, 3D minus 2D with the two uncertainties combined in quadrature. The second half's \
         slope shows the decay past the crossover from the HCS (its error: least squares for one run, which \
         understates it, the standard error over replicas otherwise).",
    );
    let rows = v
        .iter()
        .map(|x| {
            let (a, late, w, z, k) = match &x.fit {
                Some(f) => (
                    format!("{:.2} ± {:.2}", f.slope, f.sigma),
                    format!("{:.3} ± {:.3}", f.halves.1, f.halves.2),
                    format!("{}–{}", g3(f.window.0), g3(f.window.1)),
                    format!("{:+.1}", f.z(-1.0)),
                    f.replicas.to_string(),
                ),
                None => ("no growth window".into(), "—".into(), "—".into(), "—".into(), "—".into()),
            };
            vec![
                format!("{}", x.restitution),
                format!("{}D", x.dim),
                x.particles.to_string(),
                k,
                a,
                w,
                z,
                late,
                x.name.clone(),
            ]
        })
        .collect();
    s.table(&["r", "D", "N", "replicas", "exponent a", "window (τ)", "(a + 1)/σ", "second half's a", "run"], rows);
    let mut verdicts = Vec::new();
    let mut rs: Vec<f64> = v.iter().map(|x| x.restitution).collect();
    rs.dedup();
    for r in rs {
        let at = |dim| v.iter().find(|x| x.restitution == r && x.dim == dim).and_then(|x| x.fit.as_ref());
        if let (Some(a), Some(b)) = (at(2), at(3)) {
            let diff = b.slope - a.slope;
            let sigma = (a.sigma.powi(2) + b.sigma.powi(2)).sqrt();
            let z = diff / sigma.max(1e-12);
            verdicts.push(format!(
                "r = {r}: 3D a = {:.2} ± {:.2}, 2D a = {:.2} ± {:.2}; 3D − 2D = {diff:+.2} ± {sigma:.2} ({:.1} σ), {}",
                b.slope,
                b.sigma,
                a.slope,
                a.sigma,
                z.abs(),
                if z.abs() <= 2.0 {
                    "independent of D within the uncertainty, as the paper says"
                } else {
                    "the exponent depends on D beyond the uncertainty"
                }
            ));
        }
    }
    for x in v.iter().filter(|x| x.dim == 3) {
        verdicts.push(match &x.fit {
            Some(f) => format!(
                "3D r = {}: a = {:.2} ± {:.2} is {:.1} σ from −1, {}",
                x.restitution,
                f.slope,
                f.sigma,
                f.z(-1.0).abs(),
                if f.z(-1.0).abs() <= 2.0 { "consistent with the paper's −1" } else { "not consistent with −1" }
            ),
            None => format!("3D r = {}: no cluster-growth window to compare", x.restitution),
        });
    }
    for t in &verdicts {
        s.para(t.clone());
    }
    findings.push(format!("Cluster growth, 2D beside 3D: {}", verdicts.join("; ")));
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// E(τ): Eq. (4) to τ = 10, then `τ^slope`; m_x rising to 0.5 at τ = 1000.
    fn replica(slope: f64) -> Regimes {
        let tau: Vec<f64> = (1..=300).map(|k| 10f64.powf(-1.0 + 5.0 * k as f64 / 300.0)).collect();
        let e: Vec<f64> = tau
            .iter()
            .map(|&t| if t < 10.0 { haff_energy(t) } else { haff_energy(10.0) * (t / 10.0).powf(slope) })
            .collect();
        let mx: Vec<f64> = tau.iter().map(|&t| 0.5 * (t / 1000.0).min(1.0)).collect();
        regimes(&tau, &e, Some((&tau, &mx)))
    }

    #[test]
    fn the_mean_exponent_over_replicas_carries_their_spread() {
        let reps: Vec<Regimes> = [-0.9, -1.0, -1.1, -1.2].iter().map(|&a| replica(a)).collect();
        let (fit, iv) = mean_fit(reps.iter()).unwrap();
        // Each replica's fit finds its own slope; the mean and its standard
        // error are those of −0.9 … −1.2: −1.05 and √(0.0167/4) = 0.0645.
        // Each is one power law in its window, so the halves agree and the
        // spread over replicas is the uncertainty.
        assert_eq!(fit.replicas, 4);
        assert!((fit.slope + 1.05).abs() < 0.01, "{fit:?}");
        assert!((iv.se - 0.0645).abs() < 0.005, "{iv:?}");
        assert!((fit.sigma - iv.se).abs() < 1e-12, "{fit:?}");
        assert!((fit.halves.1 - fit.slope).abs() < 0.02, "{fit:?}");
        assert!((iv.half / iv.se - 3.182).abs() < 0.01);
        assert!(mean_fit(reps[..1].iter()).is_none(), "one replica gives no spread");
    }

    /// E(τ): Eq. (4) to τ = 10, then `τ^-1.5` to τ = 100 and `τ^-1` on.
    fn bent(shift: f64) -> Regimes {
        let tau: Vec<f64> = (1..=300).map(|k| 10f64.powf(-1.0 + 5.0 * k as f64 / 300.0)).collect();
        let e: Vec<f64> = tau
            .iter()
            .map(|&t| match t {
                t if t < 10.0 => haff_energy(t),
                t if t < 100.0 => haff_energy(10.0) * (t / 10.0).powf(-1.5 - shift),
                t => haff_energy(10.0) * 10f64.powf(-1.5 - shift) * (t / 100.0).powf(-1.0 - shift),
            })
            .collect();
        let mx: Vec<f64> = tau.iter().map(|&t| 0.5 * (t / 1000.0).min(1.0)).collect();
        regimes(&tau, &e, Some((&tau, &mx)))
    }

    #[test]
    fn replicas_average_the_noise_away_but_not_the_curvature() {
        // Four replicas bent alike (−1.5, then −1) differ by ±0.01: their
        // standard error is ≈ 0.006, but the halves differ by ≈ 0.5, so
        // the uncertainty is half that, as for one run.
        let reps: Vec<Regimes> = [-0.01, 0.0, 0.005, 0.01].iter().map(|&d| bent(d)).collect();
        let (fit, iv) = mean_fit(reps.iter()).unwrap();
        assert!(iv.se < 0.01, "{iv:?}");
        let curvature = 0.5 * (fit.halves.0 - fit.halves.1).abs();
        assert!(curvature > 0.1, "{fit:?}");
        assert!((fit.sigma - curvature).abs() < 0.02, "{fit:?}");
        assert!(fit.halves.0 < fit.slope && fit.slope < fit.halves.1, "{fit:?}");
        assert!((fit.halves.1 + 1.0).abs() < 0.1, "late half near the τ^-1 leg: {fit:?}");
        assert!(fit.halves.2 < 0.01, "late-half spread over replicas: {fit:?}");
    }

    fn exponent(dim: usize, slope: f64, sigma: f64) -> Exponent {
        Exponent {
            dim,
            restitution: 0.9,
            particles: 1000,
            name: format!("run-{dim}d"),
            fit: Some(Fit { replicas: 4, slope, sigma, window: (10.0, 1000.0), halves: (slope, slope, sigma) }),
        }
    }

    #[test]
    fn two_and_three_dimensions_are_compared_in_their_combined_uncertainty() {
        let mut f = Vec::new();
        let same = dimensions_section(&[exponent(2, -1.0, 0.05), exponent(3, -1.08, 0.05)], &mut f).unwrap();
        let text = |s: &Section| format!("{:?}", s.blocks);
        // 0.08 apart in √2 · 0.05 = 0.071: 1.1 σ.
        assert!(text(&same).contains("-0.08 ± 0.07 (1.1 σ), independent of D"), "{}", text(&same));
        assert!(text(&same).contains("1.6 σ from −1, consistent with the paper's −1"), "{}", text(&same));
        let apart = dimensions_section(&[exponent(2, -1.0, 0.05), exponent(3, -1.4, 0.05)], &mut f).unwrap();
        assert!(text(&apart).contains("depends on D beyond the uncertainty"), "{}", text(&apart));
        assert!(text(&apart).contains("8.0 σ from −1, not consistent"), "{}", text(&apart));
        assert!(dimensions_section(&[exponent(2, -1.0, 0.05)], &mut f).is_none(), "one dimension: nothing to compare");
    }
}
