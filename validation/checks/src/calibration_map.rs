//! The map of `α` (`hardsoft calibrate calibrate-map`): several
//! calibrations, each in its own folder below the map's, read point by
//! point from whatever runs are finished, and a law for `α` fitted on part
//! of the points and tested on the others (docs/physics.md, "A law for the
//! calibration factor").

use crate::calibration::{self, Point, Skipped};
use crate::calibration_layout as layout;
use anyhow::Context;
use hardsoft_core::scene::MdStart;
use hardsoft_core::{theory, Scene};
use hardsoft_series::summary::{failed_run_of, finished_run_of, read_summary};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The map's own file: which calibrations it is made of.
pub const MAP_FILE: &str = "calibration-map.json";

/// `calibration-map.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapRecord {
    pub format_version: u32,
    pub name: String,
    /// The calibrations, in order; each in the folder of its name.
    pub members: Vec<MapMember>,
}

/// One calibration of a map: its name and resolved scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapMember {
    pub name: String,
    pub scene_toml: String,
}

impl MapRecord {
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(MAP_FILE);
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{} is not a calibration map", path.display()))
    }
}

pub fn is_map_dir(p: &Path) -> bool {
    p.is_dir() && p.join(MAP_FILE).is_file()
}

/// Where a point sits in the map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The main grid: the first member's dimension, N and r.
    Main,
    /// Another restitution.
    Restitution,
    /// Another N.
    Size,
    /// Another dimension.
    OtherDim,
}

/// A fitted point of the map.
#[derive(Clone, Debug)]
pub struct MapPoint {
    pub member: String,
    pub dim: usize,
    pub particles: usize,
    pub replicas: usize,
    pub role: Role,
    pub point: Point,
    /// The law's variable `X` of the point's gas ([`law_variable`]).
    pub x: f64,
}

/// What a map folder holds now.
#[derive(Clone, Debug, Default)]
pub struct MapData {
    pub points: Vec<MapPoint>,
    pub skipped: Vec<(String, Skipped)>,
    /// Points whose runs are not (all) finished: member, ν, r.
    pub pending: Vec<(String, f64, f64)>,
    /// Engine core-seconds of the finished and stopped runs (sum over
    /// replicas of each engine run's wall time; one replica runs on one
    /// core).
    pub core_s: f64,
    /// The same per member.
    pub core_s_by_member: Vec<(String, f64, usize, usize)>,
}

/// `X = S(ν) · √(T/m) t_E(0)/σ`, `S = (D − 1) + D ν g′(ν)/g(ν)`: the
/// relative change of the Enskog collision frequency `∝ n σ^{D−1} g(ν)`
/// per relative change of the diameter (`S`), times the soft contact's
/// penetration per unit `τ_c(0)` (`δ ≈ v t_c/π`, `t_c = τ_c(0) t_E(0)`).
/// A soft-sphere gas collides as if its spheres were smaller by about
/// `δ`: its frequency falls by `∝ τ_c(0) X`, which the TC rule must mimic
/// with a share `∝ α τ_c(0)` of elastic collisions, hence `α = a + b X`.
pub fn law_variable(scene: &Scene) -> f64 {
    let (d, nu) = (scene.dim, scene.volume_fraction);
    let g = |x: f64| theory::contact_probability(d, x);
    let h = 1e-6 * nu;
    let dlng = nu * (g(nu + h) - g(nu - h)) / (2.0 * h) / g(nu);
    let s = (d as f64 - 1.0) + d as f64 * dlng;
    s * (scene.temperature / scene.mass).sqrt() * scene.enskog_time0() / scene.diameter
}

fn role(first: &Scene, s: &Scene) -> Role {
    if s.dim != first.dim {
        Role::OtherDim
    } else if s.particles != first.particles {
        Role::Size
    } else if s.restitution != first.restitution {
        Role::Restitution
    } else {
        Role::Main
    }
}

/// Engine core-seconds of a finished or stopped run in `dir`.
fn core_seconds(dir: &Path) -> f64 {
    let Ok(summary) = read_summary(dir) else { return 0.0 };
    summary
        .cases()
        .iter()
        .flat_map(|c| c.engines.values())
        .map(|e| {
            if e.replicas.is_empty() {
                e.wall_s.unwrap_or(0.0)
            } else {
                e.replicas.iter().filter_map(|r| r.wall_s).sum()
            }
        })
        .sum()
}

/// Reads every member of the map in `dir`: each point whose MD and ED runs
/// are finished is fitted for each MD start and energy of its member.
pub fn collect(dir: &Path) -> anyhow::Result<MapData> {
    let rec = MapRecord::read(dir)?;
    let mut data = MapData::default();
    let mut first: Option<Scene> = None;
    for m in &rec.members {
        let scene = Scene::from_toml(&m.scene_toml).with_context(|| format!("{MAP_FILE}: the scene of {}", m.name))?;
        let cal = scene.calibrate.clone().unwrap_or_default();
        let first = first.get_or_insert_with(|| scene.clone()).clone();
        let out = dir.join(&m.name);
        let (mut core, mut done, mut all) = (0.0, 0usize, 0usize);
        for (sub, runs) in layout::plan(&scene, &cal, &out) {
            let mut stopped: Vec<MdStart> = Vec::new();
            let mut pending = false;
            let all_runs = runs.mds.iter().map(|(_, r)| r).chain(runs.eds.iter().map(|e| &e.ed)).chain(&runs.contacts);
            for r in all_runs {
                all += 1;
                if finished_run_of(&r.dir, &r.scene) || failed_run_of(&r.dir, &r.scene).is_some() {
                    done += 1;
                    core += core_seconds(&r.dir);
                }
            }
            for (start, md) in &runs.mds {
                if let Some(why) = failed_run_of(&md.dir, &md.scene) {
                    stopped.push(*start);
                    data.skipped.push((m.name.clone(), Skipped::new(&sub, start.name(), "md", why)));
                } else if !finished_run_of(&md.dir, &md.scene) {
                    stopped.push(*start);
                    pending = true;
                }
            }
            for e in &runs.eds {
                if let Some(why) = failed_run_of(&e.ed.dir, &e.ed.scene) {
                    data.skipped.push((m.name.clone(), Skipped::new(&sub, "shared", "ed", why)));
                    continue;
                }
                if !finished_run_of(&e.ed.dir, &e.ed.scene) {
                    pending = true;
                    continue;
                }
                for (start, case_scene, case_dir) in e.md_cases.iter().filter(|c| !stopped.contains(&c.0)) {
                    for &energy in &cal.energy.0 {
                        let how = (*start, energy);
                        let point =
                            calibration::analyse(&sub, &cal, how, case_scene, case_dir, &e.ed.scene, &e.ed.dir)?;
                        data.points.push(MapPoint {
                            member: m.name.clone(),
                            dim: sub.dim,
                            particles: sub.particles,
                            replicas: sub.replicas,
                            role: role(&first, &sub),
                            point,
                            x: law_variable(&sub),
                        });
                    }
                }
            }
            if pending {
                data.pending.push((m.name.clone(), sub.volume_fraction, sub.restitution));
            }
        }
        data.core_s += core;
        data.core_s_by_member.push((m.name.clone(), core, done, all));
    }
    Ok(data)
}

/// The law `α = a + b X + c τ_c(0)` fitted by weighted least squares
/// (weights `1/se²` of the points' jackknife errors).
#[derive(Clone, Debug, PartialEq)]
pub struct Law {
    /// `[a, b, c]`.
    pub coef: [f64; 3],
    /// Their standard errors, scaled by `√(χ²/dof)` where that exceeds 1.
    pub se: [f64; 3],
    /// `χ²/(n − 3)` of the fit.
    pub chi2_red: f64,
    pub fitted_on: usize,
    /// Whether `c` was fitted; with one `τ_c(0)` in the training set it
    /// is 0 and its error NaN.
    pub tau_c0_fitted: bool,
    /// In the other dimension `a` is shifted by `Δa` ([`OtherDimOffset`]),
    /// fitted on that dimension's training points with `b`, `c` kept.
    pub other_dim: Option<OtherDimOffset>,
}

/// `Δa` of the other dimension: `α = a + Δa + b X + c τ_c(0)` there. The
/// weighted mean of `α − law` over its training points; `se` from their
/// jackknife errors alone (the law's own error enters each prediction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OtherDimOffset {
    pub delta: f64,
    pub se: f64,
    pub fitted_on: usize,
    /// Weighted means of `X` and `τ_c(0)` over those points: a prediction
    /// `law(X) + Δa` differs from them by `b (X − x̄) + c (τ − τ̄)`, so its
    /// error from the law is that difference's, `a` cancelling.
    x_mean: f64,
    tau_mean: f64,
}

impl Law {
    pub fn predict(&self, x: f64, tau_c0: f64) -> f64 {
        self.coef[0] + self.coef[1] * x + self.coef[2] * tau_c0
    }

    /// The prediction's standard error from the parameters' covariance
    /// (kept as the scaled inverse normal matrix).
    fn predict_se(&self, cov: &[[f64; 3]; 3], x: f64, tau_c0: f64) -> f64 {
        let v = [1.0, x, tau_c0];
        let mut s = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                s += v[i] * cov[i][j] * v[j];
            }
        }
        s.max(0.0).sqrt()
    }
}

/// Inverse of a symmetric positive 3×3 matrix (cofactors); `None` when
/// singular to round-off.
fn invert3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    // Relative to the diagonal's product: collinear columns (one τ_c(0)
    // only) leave a determinant of round-off size.
    let scale = (m[0][0] * m[1][1] * m[2][2]).abs();
    if !(det.is_finite() && det.abs() > 1e-10 * scale) {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = c(j, i) / det;
        }
    }
    Some(inv)
}

/// A law fitted on some points and its predictions of the others.
#[derive(Clone, Debug)]
pub struct LawTest {
    pub law: Law,
    cov: [[f64; 3]; 3],
    /// Per held-out point (its index in the points given): prediction,
    /// its standard error, and `z = (predicted − measured)/√(se_p² + se_m²)`.
    pub predictions: Vec<(usize, f64, f64, f64)>,
}

impl LawTest {
    pub fn predict_se(&self, x: f64, tau_c0: f64) -> f64 {
        self.law.predict_se(&self.cov, x, tau_c0)
    }
}

/// Fits the law on the points `train` picks in the main dimension and
/// predicts the rest (`c = 0` when they hold one τ_c(0) only); the points
/// `train` picks in the other dimension fix its `Δa` ([`OtherDimOffset`]).
/// `None` with fewer than 4 training points, or when they do not fix the
/// coefficients (one X).
pub fn fit_law(points: &[&MapPoint], train: impl Fn(&MapPoint) -> bool) -> Option<LawTest> {
    let usable = |p: &MapPoint| p.point.fit.se.is_finite() && p.point.fit.se > 0.0 && p.point.fit.alpha.is_finite();
    let other = |p: &MapPoint| p.role == Role::OtherDim;
    let fit_set: Vec<&MapPoint> = points.iter().copied().filter(|p| usable(p) && train(p) && !other(p)).collect();
    if fit_set.len() < 4 {
        return None;
    }
    let mut a = [[0.0; 3]; 3];
    let mut y = [0.0; 3];
    for p in &fit_set {
        let w = 1.0 / (p.point.fit.se * p.point.fit.se);
        let v = [1.0, p.x, p.point.tau_c0];
        for i in 0..3 {
            y[i] += w * v[i] * p.point.fit.alpha;
            for j in 0..3 {
                a[i][j] += w * v[i] * v[j];
            }
        }
    }
    // One τ_c(0) in the training set cannot fix c: then c = 0 and the law
    // holds at that contact time (a 2×2 system in a, b; c's row and
    // column of the covariance stay 0).
    let one_tau = fit_set.iter().all(|p| p.point.tau_c0 == fit_set[0].point.tau_c0);
    let (inv, params) = if one_tau {
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        if !(det.is_finite() && det.abs() > 1e-10 * (a[0][0] * a[1][1]).abs()) {
            return None;
        }
        let mut inv = [[0.0; 3]; 3];
        (inv[0][0], inv[0][1], inv[1][0], inv[1][1]) = (a[1][1] / det, -a[0][1] / det, -a[1][0] / det, a[0][0] / det);
        (inv, 2)
    } else {
        (invert3(&a)?, 3)
    };
    let coef: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| inv[i][j] * y[j]).sum());
    let resid =
        |p: &MapPoint| (p.point.fit.alpha - (coef[0] + coef[1] * p.x + coef[2] * p.point.tau_c0)) / p.point.fit.se;
    let chi2: f64 = fit_set.iter().map(|p| resid(p).powi(2)).sum();
    let dof = fit_set.len() - params;
    let chi2_red = if dof > 0 { chi2 / dof as f64 } else { f64::NAN };
    // Birge: errors scaled up when the points scatter more than their
    // standard errors say (a law that is only approximate).
    let scale = if chi2_red.is_finite() { chi2_red.max(1.0) } else { 1.0 };
    let cov: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| inv[i][j] * scale));
    let se = std::array::from_fn(|i| if i < params { cov[i][i].sqrt() } else { f64::NAN });
    let mut law = Law { coef, se, chi2_red, fitted_on: fit_set.len(), tau_c0_fitted: !one_tau, other_dim: None };
    let offset_set: Vec<&MapPoint> = points.iter().copied().filter(|p| usable(p) && train(p) && other(p)).collect();
    if !offset_set.is_empty() {
        let w = |p: &MapPoint| 1.0 / (p.point.fit.se * p.point.fit.se);
        let sum_w: f64 = offset_set.iter().map(|p| w(p)).sum();
        let mean = |f: &dyn Fn(&MapPoint) -> f64| offset_set.iter().map(|p| w(p) * f(p)).sum::<f64>() / sum_w;
        law.other_dim = Some(OtherDimOffset {
            delta: mean(&|p| p.point.fit.alpha - law.predict(p.x, p.point.tau_c0)),
            se: sum_w.recip().sqrt(),
            fitted_on: offset_set.len(),
            x_mean: mean(&|p| p.x),
            tau_mean: mean(&|p| p.point.tau_c0),
        });
    }
    let predictions = points
        .iter()
        .enumerate()
        .filter(|(_, p)| usable(p) && !train(p))
        .map(|(i, p)| {
            let (pred, pse) = match law.other_dim.filter(|_| other(p)) {
                Some(o) => {
                    let d = [0.0, p.x - o.x_mean, p.point.tau_c0 - o.tau_mean];
                    let var: f64 =
                        (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| d[i] * cov[i][j] * d[j]).sum();
                    (law.predict(p.x, p.point.tau_c0) + o.delta, (var.max(0.0) + o.se * o.se).sqrt())
                }
                None => (law.predict(p.x, p.point.tau_c0), law.predict_se(&cov, p.x, p.point.tau_c0)),
            };
            let z = (pred - p.point.fit.alpha) / (pse * pse + p.point.fit.se * p.point.fit.se).sqrt();
            (i, pred, pse, z)
        })
        .collect();
    Some(LawTest { law, cov, predictions })
}

/// The training set of the map's law: the main grid at every second
/// volume fraction (0.1, 0.2, 0.3, 0.4), and for the other dimension's
/// `Δa` its block's ν = 0.25; every other point is held out.
pub fn is_training(p: &MapPoint) -> bool {
    let at = |nus: &[f64]| nus.iter().any(|nu| (p.point.volume_fraction - nu).abs() < 1e-12);
    match p.role {
        Role::Main => at(&[0.1, 0.2, 0.3, 0.4]),
        Role::OtherDim => at(&[0.25]),
        _ => false,
    }
}
