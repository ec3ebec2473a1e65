//! The sampling grid of a run: the simulated times (or collision counts)
//! at which every engine writes a row, and the snapshot times on it.

use hardsoft_core::scene::{Scene, Spacing, StopAt};
use hardsoft_core::theory;

/// Sampling targets: simulated times, or binary-collision counts for a
/// collision stop; the start and the stop are always included.
#[derive(Clone, Debug, PartialEq)]
pub enum Grid {
    Times(Vec<f64>),
    Collisions(Vec<u64>),
}

pub fn sampling_grid(scene: &Scene) -> Grid {
    let s = scene.output.samples;
    let frac = |k: usize| k as f64 / (s - 1) as f64;
    let log = scene.output.spacing == Spacing::Log;
    match scene.stop_at() {
        StopAt::Time(t_stop) => {
            // Log-spaced in 1 + t/t0: t0 = 2D t_E(0)/λ makes t/t0 = τ; for
            // r = 1 the unit is t_E(0).
            let t0 = match scene.scaled_time(1.0) {
                Some(tau_per_t) => 1.0 / tau_per_t,
                None => scene.enskog_time0(),
            };
            let mut g: Vec<f64> = (0..s)
                .map(|k| if log { t0 * ((1.0 + t_stop / t0).powf(frac(k)) - 1.0) } else { t_stop * frac(k) })
                .collect();
            g[0] = 0.0;
            g[s - 1] = t_stop;
            with_snapshot_times(scene, Grid::Times(g))
        }
        StopAt::Collisions(c_stop) => {
            let n = scene.particles as f64;
            let per_stop = 2.0 * c_stop as f64 / n;
            let mut g: Vec<u64> = (0..s)
                .map(|k| {
                    let per = if log { (1.0 + per_stop).powf(frac(k)) - 1.0 } else { per_stop * frac(k) };
                    (per * n / 2.0).round() as u64
                })
                .collect();
            g[0] = 0;
            g[s - 1] = c_stop;
            g.dedup();
            Grid::Collisions(g)
        }
    }
}

/// Simulated times of the snapshots: `t(τ)` of Eq. (4), at most the stop.
pub fn snapshot_times(scene: &Scene, t_stop: f64) -> Vec<f64> {
    scene
        .output
        .snapshots
        .iter()
        .map(|&tau| theory::time_from_scaled(scene.dim, scene.restitution, scene.enskog_time0(), tau).min(t_stop))
        .collect()
}

/// Simulated times of a trajectory's frames (`[output] trajectory`): `k ·
/// every_t`, or `t(k · every_tau)` of Eq. (4), for `k = 0, 1, …` up to the
/// stop (a frame within 10⁻¹² of the stop is the stop itself). Empty
/// without a trajectory.
pub fn trajectory_times(scene: &Scene, t_stop: f64) -> Vec<f64> {
    let Some(tr) = &scene.output.trajectory else { return Vec::new() };
    let at = |k: usize| match (tr.every_tau, tr.every_t) {
        (Some(d), _) => theory::time_from_scaled(scene.dim, scene.restitution, scene.enskog_time0(), k as f64 * d),
        (None, Some(d)) => k as f64 * d,
        (None, None) => f64::INFINITY,
    };
    let mut out = Vec::new();
    for k in 0..=hardsoft_core::scene::MAX_TRAJECTORY_FRAMES {
        let t = at(k);
        if t.is_nan() || t > t_stop * (1.0 + 1e-12) {
            break;
        }
        out.push(t.min(t_stop));
    }
    out
}

/// Puts every snapshot time on the grid exactly: the nearest grid time
/// that is not the start, the stop or another snapshot moves onto it (so
/// the rows stay as many and as evenly spaced as asked); where none is
/// free, the time is added. A collision grid is left alone (the scene
/// refuses snapshots with a collision stop).
pub fn with_snapshot_times(scene: &Scene, grid: Grid) -> Grid {
    let Grid::Times(mut g) = grid else { return grid };
    let Some(&t_stop) = g.last() else { return Grid::Times(g) };
    let mut taken = vec![false; g.len()];
    let mut extra = Vec::new();
    for t in snapshot_times(scene, t_stop) {
        if let Some(k) = g.iter().position(|&x| x == t) {
            taken[k] = true;
            continue;
        }
        let free = (1..g.len().saturating_sub(1))
            .filter(|&k| !taken[k])
            .min_by(|&a, &b| (g[a] - t).abs().total_cmp(&(g[b] - t).abs()));
        // Moving a point keeps the grid increasing only if it stays between its neighbours.
        match free.filter(|&k| g[k - 1] < t && t < g[k + 1]) {
            Some(k) => {
                g[k] = t;
                taken[k] = true;
            }
            None => extra.push(t),
        }
    }
    if !extra.is_empty() {
        g.extend(extra);
        g.sort_by(f64::total_cmp);
        g.dedup();
    }
    Grid::Times(g)
}
