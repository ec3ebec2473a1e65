//! `hardsoft calibrate`: the factor `α` for which event-driven hard spheres
//! with the TC contact time `α t_c` cool like soft spheres with contact
//! duration `t_c` (the paper, Sec. 3.2: "an about 30 per-cent smaller `t_c`"
//! for ED, i.e. `α ≈ 0.7`).
//!
//! Method, per `[md]` contact time of the scene's sweep (and per ν, r of
//! `[calibrate]`):
//! 1. MD with `t_c` and ED with `α_i t_c` on the grid `[calibrate] alpha`,
//!    all replicas from the same initial states (replica `k` of every run
//!    starts from the same state, so ED and MD are paired);
//! 2. objective `S(α) = Σ_τ [ln Ē_ED(α, τ) − ln Ē_MD(τ)]²` over the samples
//!    in the τ window, i.e. least squares on `ln(E/E_τ)` (the `E_τ` cancel),
//!    with `ln Ē_ED(α, τ)` interpolated between the grid points by a natural
//!    cubic spline in `α`, minimised by Brent's method (argmin);
//! 3. the 95 % interval of `α` from the jackknife over replicas (ED and MD
//!    left out together) with Student's t.
//!
//! Beside `α`: the mean MD `multi_contact_fraction` and the mean ED
//! `tc_elastic_fraction` over the window, where the difference comes from.

use anyhow::{bail, Context};
use argmin::core::{CostFunction, Executor};
use argmin::solver::brent::BrentOpt;
use hardsoft_core::scene::{Calibrate, CalibrateEnergy, MdStart};
use hardsoft_core::Scene;
use hardsoft_series::checks::nan_if_null;
use hardsoft_series::{stats, Series};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The columns of `calibration.csv` (public contract: the first four).
pub const COLUMNS: [&str; 20] = [
    "tau_c0",
    "alpha",
    "alpha_lo",
    "alpha_hi",
    "volume_fraction",
    "restitution",
    "contact_time",
    "replicas",
    "tau_lo",
    "tau_hi",
    "objective",
    "rms_log_residual",
    "at_grid_edge",
    "md_multi_contact_fraction",
    "ed_tc_elastic_fraction_alpha1",
    "ed_tc_elastic_fraction_alpha",
    "md_max_excess",
    "ed_max_excess_alpha1",
    "start",
    "energy",
];

/// Natural cubic spline through `(x_i, y_i)`, `x` increasing.
#[derive(Clone, Debug)]
pub struct Spline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl Spline {
    pub fn new(x: &[f64], y: &[f64]) -> Self {
        let n = x.len();
        assert!(n >= 2 && y.len() == n);
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for the interior second derivatives
            // (natural ends: m_0 = m_{n-1} = 0), Thomas algorithm.
            let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
            let mut diag = vec![0.0; n];
            let mut rhs = vec![0.0; n];
            for i in 1..n - 1 {
                diag[i] = 2.0 * (h[i - 1] + h[i]);
                rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
            }
            for i in 2..n - 1 {
                let w = h[i - 1] / diag[i - 1];
                diag[i] -= w * h[i - 1];
                rhs[i] -= w * rhs[i - 1];
            }
            for i in (1..n - 1).rev() {
                m[i] = (rhs[i] - h[i] * m[i + 1]) / diag[i];
            }
        }
        Self { x: x.to_vec(), y: y.to_vec(), m }
    }

    pub fn eval(&self, t: f64) -> f64 {
        let n = self.x.len();
        let i = match self.x.partition_point(|&xi| xi <= t) {
            0 => 0,
            p if p >= n => n - 2,
            p => p - 1,
        };
        let h = self.x[i + 1] - self.x[i];
        let a = (self.x[i + 1] - t) / h;
        let b = (t - self.x[i]) / h;
        a * self.y[i]
            + b * self.y[i + 1]
            + ((a * a * a - a) * self.m[i] + (b * b * b - b) * self.m[i + 1]) * h * h / 6.0
    }
}

/// The data of one fit: `ed[a][k][j]` is `E` of ED at factor `alpha[a]`,
/// replica `k`, window sample `j`; `md[k][j]` the same for MD.
#[derive(Clone, Debug)]
pub struct FitData {
    pub alpha: Vec<f64>,
    pub ed: Vec<Vec<Vec<f64>>>,
    pub md: Vec<Vec<f64>>,
}

/// A fitted factor.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    pub alpha: f64,
    pub lo: f64,
    pub hi: f64,
    /// Jackknife standard error.
    pub se: f64,
    /// `S(α)` at the optimum.
    pub objective: f64,
    /// The optimum lies within 1 % of the grid span of its end: the grid
    /// should be widened (the interval is then censored at the edge).
    pub at_grid_edge: bool,
}

struct Objective {
    splines: Vec<Spline>,
    target: Vec<f64>,
}

impl CostFunction for Objective {
    type Param = f64;
    type Output = f64;
    fn cost(&self, a: &f64) -> Result<f64, argmin::core::Error> {
        Ok(self.splines.iter().zip(&self.target).map(|(s, t)| (s.eval(*a) - t).powi(2)).sum())
    }
}

/// The optimum of `S(α)` for the replicas `pick` (with repetition).
fn optimum(d: &FitData, pick: &[usize]) -> anyhow::Result<(f64, f64)> {
    let samples = d.md[0].len();
    let mean_ln =
        |rows: &dyn Fn(usize) -> f64| -> f64 { (pick.iter().map(|&k| rows(k)).sum::<f64>() / pick.len() as f64).ln() };
    let target: Vec<f64> = (0..samples).map(|j| mean_ln(&|k| d.md[k][j])).collect();
    let splines: Vec<Spline> = (0..samples)
        .map(|j| {
            let y: Vec<f64> = (0..d.alpha.len()).map(|a| mean_ln(&|k| d.ed[a][k][j])).collect();
            Spline::new(&d.alpha, &y)
        })
        .collect();
    let obj = Objective { splines, target };
    let (lo, hi) = (d.alpha[0], d.alpha[d.alpha.len() - 1]);
    // Brent on the whole grid, then the best grid point as a guard against
    // a local minimum of the spline (the objective is smooth and, in the
    // measured cases, has one minimum).
    let res = Executor::new(obj, BrentOpt::new(lo, hi).set_tolerance(1e-10, 1e-12))
        .configure(|s| s.max_iters(200))
        .run()
        .map_err(|e| anyhow::anyhow!("Brent minimisation of the objective failed: {e}"))?;
    let a = res.state().best_param.context("Brent found no optimum")?;
    let f = res.state().best_cost;
    let obj = res.problem.problem.as_ref().expect("the problem is kept");
    let (ag, fg) = d
        .alpha
        .iter()
        .map(|&x| (x, obj.cost(&x).expect("finite")))
        .min_by(|p, q| p.1.total_cmp(&q.1))
        .expect("non-empty grid");
    Ok(if fg < f { (ag, fg) } else { (a, f) })
}

/// Fits `α` and its 95 % interval: the jackknife standard error over
/// replicas (ED and MD left out together, since they share the initial
/// state) with Student's t for `m − 1` degrees of freedom. (A percentile
/// bootstrap was tried first: from 8 replicas it covered a known factor in
/// only 33 of 40 synthetic data sets, the small-sample narrowness of
/// bootstrap intervals; see tests/calibrate.rs.)
pub fn fit(d: &FitData) -> anyhow::Result<Fit> {
    let m = d.md.len();
    if m < 3 || d.ed.iter().any(|e| e.len() != m) {
        bail!("a fit needs the same replicas (at least 3) for ED and MD");
    }
    let all: Vec<usize> = (0..m).collect();
    let (alpha, objective) = optimum(d, &all)?;
    let loo: Vec<f64> = (0..m)
        .map(|k| {
            let pick: Vec<usize> = (0..m).filter(|&j| j != k).collect();
            optimum(d, &pick).map(|o| o.0)
        })
        .collect::<anyhow::Result<_>>()?;
    let se = stats::jackknife_se(&loo);
    let t975 = stats::t_quantile(0.975, m - 1);
    let span = d.alpha[d.alpha.len() - 1] - d.alpha[0];
    let at_grid_edge = alpha - d.alpha[0] < 0.01 * span || d.alpha[d.alpha.len() - 1] - alpha < 0.01 * span;
    Ok(Fit { alpha, lo: alpha - t975 * se, hi: alpha + t975 * se, se, objective, at_grid_edge })
}

/// What one `(ν, r, t_c)` point gave.
#[derive(Clone, Debug)]
pub struct Point {
    pub tau_c0: f64,
    pub volume_fraction: f64,
    pub restitution: f64,
    pub contact_time: f64,
    pub fit: Fit,
    pub tau_window: [f64; 2],
    /// Samples in the window.
    pub samples: usize,
    pub md_multi_contact_fraction: f64,
    pub ed_tc_elastic_fraction_alpha1: Option<f64>,
    pub ed_tc_elastic_fraction_alpha: f64,
    /// Largest `Ē/E_τ − 1` over the window.
    pub md_max_excess: f64,
    pub ed_max_excess_alpha1: Option<f64>,
    /// The MD start (`shared`: the ED's initial state; `soft-thermalized`).
    pub start: &'static str,
    /// The MD energy fitted on (`kinetic` or `total`).
    pub energy: &'static str,
}

/// `calibration.json` of a `hardsoft calibrate` folder. Fields in
/// alphabetical order, the order the file has always had.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationRecord {
    pub alpha_grid: Vec<f64>,
    /// How the interval of `α` is made.
    pub interval: String,
    /// The objective minimised.
    pub objective: String,
    pub points: Vec<PointRecord>,
    pub replicas: usize,
    pub scene: String,
    /// Points that could not be fitted (a run stopped by a guard).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped: Vec<Skipped>,
}

/// A point of a calibration that could not be fitted, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    pub volume_fraction: f64,
    pub restitution: f64,
    /// The `[md]` contact times of the stopped run, as `τ_c(0)`.
    pub tau_c0: Vec<f64>,
    /// The MD start of the stopped run (`shared` for ED).
    pub start: String,
    /// The engine that stopped (`md` or `ed`).
    pub engine: String,
    /// Its diagnosis.
    pub reason: String,
}

impl Skipped {
    pub fn new(scene: &Scene, start: &str, engine: &str, reason: String) -> Self {
        Self {
            volume_fraction: scene.volume_fraction,
            restitution: scene.restitution,
            tau_c0: scene.cases().iter().map(|c| crate::calibration_layout::tau_c0_of(&c.scene)).collect(),
            start: start.into(),
            engine: engine.into(),
            reason,
        }
    }
}

impl CalibrationRecord {
    /// `dir/calibration.json`.
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join("calibration.json");
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{} is not a calibration", path.display()))
    }
}

/// One point of `calibration.json` (a non-finite number is written as
/// `null` and read back as NaN).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointRecord {
    #[serde(deserialize_with = "nan_if_null")]
    pub alpha: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub alpha_hi: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub alpha_lo: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub alpha_se: f64,
    pub at_grid_edge: bool,
    pub contact_time: f64,
    pub ed_max_excess_alpha1: Option<f64>,
    #[serde(deserialize_with = "nan_if_null")]
    pub ed_tc_elastic_fraction_alpha: f64,
    pub ed_tc_elastic_fraction_alpha1: Option<f64>,
    #[serde(deserialize_with = "nan_if_null")]
    pub md_max_excess: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub md_multi_contact_fraction: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub objective: f64,
    pub restitution: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub rms_log_residual: f64,
    pub samples: usize,
    pub tau_c0: f64,
    pub tau_window: [f64; 2],
    pub volume_fraction: f64,
    /// The MD start; files written before it was recorded had `shared`.
    #[serde(default = "shared")]
    pub start: String,
    /// The MD energy fitted on; before it was recorded, `kinetic`.
    #[serde(default = "kinetic")]
    pub energy: String,
}

fn shared() -> String {
    "shared".into()
}

fn kinetic() -> String {
    "kinetic".into()
}

impl From<&Point> for PointRecord {
    fn from(p: &Point) -> Self {
        Self {
            alpha: p.fit.alpha,
            alpha_hi: p.fit.hi,
            alpha_lo: p.fit.lo,
            alpha_se: p.fit.se,
            at_grid_edge: p.fit.at_grid_edge,
            contact_time: p.contact_time,
            ed_max_excess_alpha1: p.ed_max_excess_alpha1,
            ed_tc_elastic_fraction_alpha: p.ed_tc_elastic_fraction_alpha,
            ed_tc_elastic_fraction_alpha1: p.ed_tc_elastic_fraction_alpha1,
            md_max_excess: p.md_max_excess,
            md_multi_contact_fraction: p.md_multi_contact_fraction,
            objective: p.fit.objective,
            restitution: p.restitution,
            rms_log_residual: (p.fit.objective / p.samples as f64).sqrt(),
            samples: p.samples,
            tau_c0: p.tau_c0,
            tau_window: p.tau_window,
            volume_fraction: p.volume_fraction,
            start: p.start.into(),
            energy: p.energy.into(),
        }
    }
}

/// Reads column `col` of every replica's series of `engine` in `case_dir`.
pub fn replica_series(case_dir: &Path, replicas: usize, engine: &str) -> anyhow::Result<Vec<Series>> {
    (0..replicas).map(|k| Series::read(&case_dir.join(format!("replicas/{k}/{engine}.csv")))).collect()
}

/// Fits `α` for one `[md]` contact time, MD start and energy: the MD
/// replicas in `md_case_dir` against the ED sweep `ed_scene` over the `α`
/// grid in `ed_dir`, paired by replica.
#[allow(clippy::too_many_arguments)]
pub fn analyse(
    scene: &Scene,
    cal: &Calibrate,
    (start, energy): (MdStart, CalibrateEnergy),
    case_scene: &Scene,
    md_case_dir: &Path,
    ed_scene: &Scene,
    ed_dir: &Path,
) -> anyhow::Result<Point> {
    let m = scene.replicas;
    let case_dir = md_case_dir;
    let tc = case_scene.md_contact_time().expect("validated: [md] contact time");
    let md = replica_series(case_dir, m, "md")?;
    // ED at α t_c for the grid, from the same initial states.
    let ed: Vec<Vec<Series>> = ed_scene
        .cases()
        .iter()
        .map(|c| replica_series(&ed_dir.join(&c.label), m, "ed"))
        .collect::<anyhow::Result<_>>()?;
    let tau = md[0].col("tau")?.to_vec();
    for s in ed.iter().flatten() {
        if s.col("tau")?.len() != tau.len() {
            bail!("ED and MD sampled different grids ({} and {} rows)", s.col("tau")?.len(), tau.len());
        }
    }
    let last = *tau.last().context("empty series")?;
    let [lo, hi] = cal.tau_window.unwrap_or([tau.get(1).copied().unwrap_or(0.0), last]);
    let rows: Vec<usize> = (0..tau.len()).filter(|&j| tau[j] >= lo && tau[j] <= hi && tau[j] > 0.0).collect();
    if rows.len() < 3 {
        bail!("calibrate.tau_window = [{lo}, {hi}] holds {} samples; at least 3 are needed", rows.len());
    }
    let pick = |s: &Series, col: &str| -> anyhow::Result<Vec<f64>> {
        let c = s.col(col)?;
        Ok(rows.iter().map(|&j| c[j]).collect())
    };
    let data = FitData {
        alpha: cal.alpha.clone(),
        ed: ed.iter().map(|reps| reps.iter().map(|s| pick(s, "E")).collect()).collect::<anyhow::Result<_>>()?,
        md: md.iter().map(|s| pick(s, energy.md_column())).collect::<anyhow::Result<_>>()?,
    };
    let fit = fit(&data)?;
    let mean_over = |series: &[Series], col: &str| -> anyhow::Result<f64> {
        let mut sum = 0.0;
        let mut count = 0usize;
        for s in series {
            for v in pick(s, col)? {
                if v.is_finite() {
                    sum += v;
                    count += 1;
                }
            }
        }
        Ok(if count > 0 { sum / count as f64 } else { f64::NAN })
    };
    let e_tau: Vec<f64> = rows.iter().map(|&j| crate::theory::haff_energy(tau[j])).collect();
    let excess = |curves: &[Vec<f64>]| -> f64 {
        (0..rows.len())
            .map(|j| curves.iter().map(|c| c[j]).sum::<f64>() / curves.len() as f64 / e_tau[j] - 1.0)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let one = cal.alpha.iter().position(|a| (a - 1.0).abs() < 1e-12);
    let nearest = (0..cal.alpha.len())
        .min_by(|&a, &b| (cal.alpha[a] - fit.alpha).abs().total_cmp(&(cal.alpha[b] - fit.alpha).abs()))
        .expect("non-empty grid");
    Ok(Point {
        tau_c0: crate::calibration_layout::tau_c0_of(case_scene),
        volume_fraction: scene.volume_fraction,
        restitution: scene.restitution,
        contact_time: tc,
        tau_window: [lo, hi],
        samples: rows.len(),
        md_multi_contact_fraction: mean_over(&md, "multi_contact_fraction")?,
        ed_tc_elastic_fraction_alpha1: one.map(|a| mean_over(&ed[a], "tc_elastic_fraction")).transpose()?,
        ed_tc_elastic_fraction_alpha: mean_over(&ed[nearest], "tc_elastic_fraction")?,
        md_max_excess: excess(&data.md),
        ed_max_excess_alpha1: one.map(|a| excess(&data.ed[a])),
        fit,
        start: start.name(),
        energy: energy.name(),
    })
}

/// The lines `hardsoft calibrate` prints.
pub fn describe(points: &[Point], skipped: &[Skipped]) -> String {
    let mut s =
        String::from("tau_c0     nu     r      alpha  [95 % interval]     MD multi-contact  ED TC-elastic (alpha=1)\n");
    for p in points {
        s.push_str(&format!(
            "{:<10} {:<6} {:<6} {:.3}  [{:.3}, {:.3}]{}   {:.4}            {}\n",
            p.tau_c0,
            p.volume_fraction,
            p.restitution,
            p.fit.alpha,
            p.fit.lo,
            p.fit.hi,
            if p.fit.at_grid_edge { " (at the grid edge: widen calibrate.alpha)" } else { "" },
            p.md_multi_contact_fraction,
            p.ed_tc_elastic_fraction_alpha1.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into()),
        ));
    }
    for k in skipped {
        s.push_str(&format!(
            "not fitted: nu = {}, r = {}, tau_c0 = {:?}, {} start: {} stopped: {}\n",
            k.volume_fraction, k.restitution, k.tau_c0, k.start, k.engine, k.reason
        ));
    }
    s
}
