//! ED with the TC model against the J equation (Luding, Eqs. (7)–(8)
//! with the third-order Ψ): a statistic whose null distribution is known
//! for any replica count and size.
//!
//! The statistic is the deviation `E/E_J − 1` averaged over a fixed window
//! of `ln(1 + τ)` (the variable the sampling grid is uniform in), replica by
//! replica. Unlike the largest deviation over τ, it is linear in the data:
//! its replica mean is unbiased, Gaussian (an average over many collisions)
//! and its variance is `σ²(N)/m` for `m` replicas, with the per-replica
//! spread `σ(N)` measured once (docs/physics.md, "The J expansion's error
//! against N"). The largest deviation of a replica mean is pushed up by
//! its own noise by an amount that depends on `m`, and from two replicas no
//! bootstrap can bound it; it is kept as a reading ([`max_deviation`]),
//! not as a check.
//!
//! The check compares the replica mean with the measured error of the
//! expansion at that `N`, `τ_c(0)` and window: `z = (D − ε(N)) /
//! √(σ(N)²/m + se_ε(N)²)`, two-sided at [`ALPHA`].

use crate::theory::JSolution;
use hardsoft_series::stats::mean_se;
use statrs::distribution::{ContinuousCDF, Normal};

/// A window of τ; the deviation is averaged over it in `ln(1 + τ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    pub name: &'static str,
    pub lo: f64,
    pub hi: f64,
}

/// Before the deviation's peak: the only window a run to τ = 1 covers.
pub const EARLY: Window = Window { name: "early", lo: 0.2, hi: 1.0 };
/// Around the largest deviation (τ ≈ 2–3 at every τ_c(0)).
pub const PEAK: Window = Window { name: "peak", lo: 1.0, hi: 10.0 };
/// The return towards Haff's law.
pub const LATE: Window = Window { name: "late", lo: 10.0, hi: 100.0 };
pub const WINDOWS: [Window; 3] = [EARLY, PEAK, LATE];

/// Two-sided false-alarm rate of one check (|z| > 3.29).
pub const ALPHA: f64 = 1e-3;

/// The mean of `y` over `w` in `ln(1 + τ)`, `y` linear in `ln(1 + τ)`
/// between samples; `None` unless the samples reach both ends of `w`.
pub fn window_mean(tau: &[f64], y: &[f64], w: Window) -> Option<f64> {
    let x = |t: f64| t.ln_1p();
    let (a, b) = (x(w.lo), x(w.hi));
    let pts: Vec<(f64, f64)> = tau
        .iter()
        .zip(y)
        .filter(|(t, v)| t.is_finite() && **t >= 0.0 && v.is_finite())
        .map(|(t, v)| (x(*t), *v))
        .collect();
    // Round-off in the sample times: the stop is `hi` to a few ulps.
    let slack = 1e-9 * b;
    if pts.first()?.0 > a + slack || pts.last()?.0 < b - slack {
        return None;
    }
    let mut sum = 0.0;
    for s in pts.windows(2) {
        let ((x0, y0), (x1, y1)) = (s[0], s[1]);
        let (l, h) = (x0.max(a), x1.min(b));
        if h <= l || x1 <= x0 {
            continue;
        }
        let at = |u: f64| y0 + (y1 - y0) * (u - x0) / (x1 - x0);
        sum += 0.5 * (at(l) + at(h)) * (h - l);
    }
    Some(sum / (b - a))
}

/// One replica's `E/E_J − 1` at its samples (those with τ in J's range; a
/// stop a few ulps past it, as a run's last sample is, counts as its end).
pub fn deviations(tau: &[f64], e: &[f64], j: &JSolution) -> (Vec<f64>, Vec<f64>) {
    let end = j.tau_max();
    tau.iter()
        .zip(e)
        .filter(|(t, v)| t.is_finite() && **t >= 0.0 && **t <= end * (1.0 + 1e-9) && v.is_finite())
        .map(|(t, v)| (*t, v / j.energy(t.min(end)) - 1.0))
        .unzip()
}

/// The window mean over replicas, with the replicas' spread.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowStat {
    pub window: Window,
    pub replicas: usize,
    /// Mean over replicas of the per-replica window mean.
    pub mean: f64,
    /// Sample standard deviation of the per-replica window means (NaN
    /// below two replicas).
    pub sd: f64,
    /// `sd/√m`.
    pub se: f64,
}

/// [`WindowStat`] of the replicas' `(τ, E/E_J − 1)` series; `None` unless
/// every replica covers the window.
pub fn window_stat(replicas: &[(Vec<f64>, Vec<f64>)], w: Window) -> Option<WindowStat> {
    let d: Vec<f64> = replicas.iter().map(|(t, y)| window_mean(t, y, w)).collect::<Option<_>>()?;
    if d.is_empty() {
        return None;
    }
    let (mean, se) = mean_se(&d);
    Some(WindowStat { window: w, replicas: d.len(), mean, sd: se * (d.len() as f64).sqrt(), se })
}

/// The largest |deviation| of the replica mean over `0 < τ ≤ hi`, signed,
/// with a bootstrap standard error over replicas of that same maximum
/// (a reading for the documentation's table; see the module note).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaxStat {
    pub value: f64,
    pub at_tau: f64,
    pub se_bootstrap: f64,
}

/// [`MaxStat`] of replicas sampled on one grid (the first replica's τ);
/// `boots` resamples from a fixed generator, so the reading is repeatable.
pub fn max_deviation(replicas: &[(Vec<f64>, Vec<f64>)], hi: f64, boots: usize) -> Option<MaxStat> {
    let tau = &replicas.first()?.0;
    let rows: Vec<usize> = (0..tau.len()).filter(|&k| tau[k] > 0.0 && tau[k] <= hi * (1.0 + 1e-9)).collect();
    if rows.is_empty() || replicas.iter().any(|(t, _)| t.len() != tau.len()) {
        return None;
    }
    let max_of = |pick: &dyn Fn(usize) -> usize| -> (f64, f64) {
        let m = replicas.len();
        let mut best = (0.0f64, f64::NAN);
        for &k in &rows {
            let v = (0..m).map(|i| replicas[pick(i)].1[k]).sum::<f64>() / m as f64;
            if v.abs() > best.0.abs() {
                best = (v, tau[k]);
            }
        }
        best
    };
    let (value, at_tau) = max_of(&|i| i);
    let mut rng = SplitMix(0x9e37_79b9_7f4a_7c15);
    let m = replicas.len() as u64;
    let samples: Vec<f64> = (0..boots)
        .map(|_| {
            let pick: Vec<usize> = (0..m).map(|_| (rng.next() % m) as usize).collect();
            max_of(&|i| pick[i]).0.abs()
        })
        .collect();
    let (_, se) = mean_se(&samples);
    Some(MaxStat { value, at_tau, se_bootstrap: se * (boots as f64).sqrt() })
}

/// A small deterministic generator for the bootstrap (SplitMix64).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// The two-sided p-value of a standard normal `z`.
pub fn p_two_sided(z: f64) -> f64 {
    let n = Normal::new(0.0, 1.0).expect("unit normal");
    2.0 * n.cdf(-z.abs())
}

/// One measured point of the expansion's error: ED with the TC model
/// against the third-order J solution in one window (3D, ν = 0.25,
/// r = 0.99, 60 samples to τ = 100; docs/physics.md, "The J expansion's
/// error against N", gives the commands).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    pub tau_c0: f64,
    pub window: &'static str,
    pub particles: usize,
    pub replicas: usize,
    /// Mean over replicas of the window mean of `E/E_J − 1`.
    pub mean: f64,
    /// Its standard error.
    pub se: f64,
    /// The spread of one replica's window mean.
    pub sd: f64,
}

/// The calibrated setting of [`MEASURED`].
pub const DIM: usize = 3;
pub const VOLUME_FRACTION: f64 = 0.25;
pub const RESTITUTION: f64 = 0.99;

include!("jcheck_measured.rs");

/// What the measurements predict for one window at `N` particles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Expected {
    /// `ε(N)`: the fitted window mean of `E/E_J − 1`.
    pub mean: f64,
    /// The standard error of `ε(N)` from the fit.
    pub mean_se: f64,
    /// `σ(N)`: the spread of one replica's window mean.
    pub sd: f64,
    /// The fit's reduced χ² (1 when the model describes the points within
    /// their errors).
    pub chi2_reduced: f64,
}

/// Equality of two τ_c(0) to round-off (a scene's and the table's are
/// both written as decimals, but may reach here through arithmetic).
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// `ε(N) = a + b/N` by weighted least squares over the measured sizes
/// (the standard error inflated by √χ²_red where the points scatter more
/// than their errors), and `ln(σ√N) = c + d ln N` weighted by each point's
/// `2(m − 1)` (σ ∝ 1/√N where d = 0); `None` outside the measured range of N
/// (neither form is extrapolated) or for an unmeasured `τ_c(0)` or window.
pub fn expected(tau_c0: f64, w: Window, particles: usize) -> Option<Expected> {
    Fit::of(tau_c0, w)?.at(particles)
}

/// The fitted forms of [`expected`] for one τ_c(0) and window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    pub a: f64,
    pub b: f64,
    pub var_a: f64,
    pub var_b: f64,
    pub cov_ab: f64,
    pub chi2_reduced: f64,
    pub c: f64,
    pub d: f64,
    /// The measured range of N.
    pub particles: (usize, usize),
}

/// A weighted least-squares line through `(x, y, weight)`: intercept,
/// slope, and their variances and covariance for unit-variance weights.
fn weighted_line(pts: &[(f64, f64, f64)]) -> (f64, f64, f64, f64, f64) {
    let (mut s, mut sx, mut sxx, mut sy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(x, y, wt) in pts {
        (s, sx, sxx, sy, sxy) = (s + wt, sx + wt * x, sxx + wt * x * x, sy + wt * y, sxy + wt * x * y);
    }
    let det = s * sxx - sx * sx;
    ((sxx * sy - sx * sxy) / det, (s * sxy - sx * sy) / det, sxx / det, s / det, -sx / det)
}

impl Fit {
    /// The fit over the measured table.
    pub fn of(tau_c0: f64, w: Window) -> Option<Fit> {
        let pts: Vec<Point> =
            MEASURED.iter().filter(|p| same(p.tau_c0, tau_c0) && p.window == w.name).copied().collect();
        Fit::over(&pts)
    }

    /// The fit over `pts` (at least three sizes).
    pub fn over(pts: &[Point]) -> Option<Fit> {
        if pts.len() < 3 {
            return None;
        }
        let particles = pts.iter().fold((usize::MAX, 0), |(l, h), p| (l.min(p.particles), h.max(p.particles)));
        let line: Vec<(f64, f64, f64)> =
            pts.iter().map(|p| (1.0 / p.particles as f64, p.mean, 1.0 / (p.se * p.se))).collect();
        let (a, b, var_a, var_b, cov_ab) = weighted_line(&line);
        let chi2: f64 = pts.iter().map(|p| ((p.mean - a - b / p.particles as f64) / p.se).powi(2)).sum();
        // ln(sd √N) has variance 1/(2(m − 1)) from m replicas.
        let spread: Vec<(f64, f64, f64)> = pts
            .iter()
            .map(|p| {
                let n = p.particles as f64;
                (n.ln(), (p.sd * n.sqrt()).ln(), 2.0 * (p.replicas - 1) as f64)
            })
            .collect();
        let (c, d, ..) = weighted_line(&spread);
        Some(Fit { a, b, var_a, var_b, cov_ab, chi2_reduced: chi2 / (pts.len() - 2) as f64, c, d, particles })
    }

    /// The prediction at `particles`, inside the measured range.
    pub fn at(&self, particles: usize) -> Option<Expected> {
        if particles < self.particles.0 || particles > self.particles.1 {
            return None;
        }
        let (n, x) = (particles as f64, 1.0 / particles as f64);
        let var = self.var_a + 2.0 * self.cov_ab * x + self.var_b * x * x;
        Some(Expected {
            mean: self.a + self.b * x,
            mean_se: var.max(0.0).sqrt() * self.chi2_reduced.max(1.0).sqrt(),
            sd: (self.c + self.d * n.ln()).exp() / n.sqrt(),
            chi2_reduced: self.chi2_reduced,
        })
    }
}

/// A run's setting, as far as the check depends on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    pub dim: usize,
    pub particles: usize,
    pub volume_fraction: f64,
    pub restitution: f64,
    pub tau_c0: f64,
}

/// One window of a check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowCheck {
    pub stat: WindowStat,
    pub expected: Expected,
    /// `√(σ(N)²/m + se_ε(N)²)`: the standard deviation of `D − ε(N)` if the
    /// engine is right.
    pub sd_null: f64,
    pub z: f64,
    pub p: f64,
}

/// The J check of one case: every window the replicas cover, each at
/// `ALPHA/k` (Bonferroni over the `k` windows), so the case's false-alarm
/// rate is at most [`ALPHA`].
#[derive(Clone, Debug, PartialEq)]
pub struct JCheck {
    pub tau_c0: f64,
    pub windows: Vec<WindowCheck>,
    /// Index of the window with the largest |z|.
    pub worst: usize,
    /// `|z|` bound of each window: the `1 − ALPHA/(2k)` normal quantile.
    pub z_bound: f64,
    /// `min(1, k · p)` of the worst window.
    pub p_adjusted: f64,
    pub passed: bool,
}

impl JCheck {
    pub fn worst(&self) -> &WindowCheck {
        &self.windows[self.worst]
    }
}

/// Why a setting has no J check (the measurements do not cover it).
pub fn not_calibrated(s: &Setting) -> Option<String> {
    if s.dim != DIM || !same(s.volume_fraction, VOLUME_FRACTION) || !same(s.restitution, RESTITUTION) {
        return Some(format!(
            "measured only for {DIM}D, ν = {VOLUME_FRACTION}, r = {RESTITUTION} (this run: {}D, ν = {}, r = {})",
            s.dim, s.volume_fraction, s.restitution
        ));
    }
    if !MEASURED.iter().any(|p| same(p.tau_c0, s.tau_c0)) {
        let mut tcs: Vec<f64> = MEASURED.iter().map(|p| p.tau_c0).collect();
        tcs.sort_by(f64::total_cmp);
        tcs.dedup();
        let tcs: Vec<String> = tcs.iter().map(|t| t.to_string()).collect();
        return Some(format!("τ_c(0) = {} is not measured (measured: {})", s.tau_c0, tcs.join(", ")));
    }
    let (lo, hi) = MEASURED.iter().fold((usize::MAX, 0), |(l, h), p| (l.min(p.particles), h.max(p.particles)));
    if s.particles < lo || s.particles > hi {
        return Some(format!("N = {} is outside the measured {lo} ≤ N ≤ {hi}", s.particles));
    }
    None
}

/// The check of one case from its replicas' `(τ, E/E_J − 1)` series, with
/// the expected values from `expected` (the measured table, or a test's
/// deliberately wrong one). `Err` names why there is no check.
pub fn check_with(
    s: &Setting,
    replicas: &[(Vec<f64>, Vec<f64>)],
    expected: &dyn Fn(Window) -> Option<Expected>,
) -> Result<JCheck, String> {
    if let Some(why) = not_calibrated(s) {
        return Err(why);
    }
    let mut windows = Vec::new();
    for w in WINDOWS {
        if let (Some(stat), Some(e)) = (window_stat(replicas, w), expected(w)) {
            let sd_null = (e.sd * e.sd / stat.replicas as f64 + e.mean_se * e.mean_se).sqrt();
            let z = (stat.mean - e.mean) / sd_null;
            windows.push(WindowCheck { stat, expected: e, sd_null, z, p: p_two_sided(z) });
        }
    }
    if windows.is_empty() {
        return Err(format!("the run does not cover a window ({})", window_list()));
    }
    let k = windows.len() as f64;
    let z_bound = z_bound(windows.len());
    let worst = (0..windows.len()).max_by(|&a, &b| windows[a].z.abs().total_cmp(&windows[b].z.abs())).unwrap_or(0);
    let p_adjusted = (k * windows[worst].p).min(1.0);
    let passed = windows.iter().all(|w| w.z.abs() <= z_bound);
    Ok(JCheck { tau_c0: s.tau_c0, windows, worst, z_bound, p_adjusted, passed })
}

/// The `|z|` bound of each of `k` windows: the `1 − ALPHA/(2k)` normal
/// quantile (Bonferroni, so that `k` windows together fail at most at
/// [`ALPHA`] when the engine is right).
pub fn z_bound(k: usize) -> f64 {
    Normal::new(0.0, 1.0).expect("unit normal").inverse_cdf(1.0 - ALPHA / (2.0 * k as f64))
}

/// [`check_with`] against the measured table.
pub fn check(s: &Setting, replicas: &[(Vec<f64>, Vec<f64>)]) -> Result<JCheck, String> {
    check_with(s, replicas, &|w| expected(s.tau_c0, w, s.particles))
}

/// `0.2 ≤ τ ≤ 1, …` for messages.
pub fn window_list() -> String {
    WINDOWS.iter().map(|w| format!("{} ≤ τ ≤ {}", w.lo, w.hi)).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples log-spaced in 1 + τ, as a run's grid is.
    fn grid(samples: usize, tau_max: f64) -> Vec<f64> {
        (0..samples).map(|k| (1.0 + tau_max).powf(k as f64 / (samples - 1) as f64) - 1.0).collect()
    }

    #[test]
    fn window_mean_is_exact_for_a_line_in_ln_1_plus_tau() {
        // y = 2 + 3 x, x = ln(1 + τ): the mean over [x(a), x(b)] is y at the
        // midpoint, whatever the samples (the trapezoid is exact for lines).
        for (samples, tau_max) in [(60, 100.0), (30, 10.0), (7, 10.0)] {
            let t = grid(samples, tau_max);
            let y: Vec<f64> = t.iter().map(|t| 2.0 + 3.0 * t.ln_1p()).collect();
            let w = PEAK;
            let mid = 0.5 * (w.lo.ln_1p() + w.hi.ln_1p());
            let m = window_mean(&t, &y, w).expect("covered");
            assert!((m - (2.0 + 3.0 * mid)).abs() < 1e-13, "{samples} samples: {m}");
        }
    }

    #[test]
    fn window_mean_needs_both_ends_covered() {
        let t = grid(30, 1.0);
        let y = vec![0.0; t.len()];
        assert!(window_mean(&t, &y, EARLY).is_some());
        assert!(window_mean(&t, &y, PEAK).is_none());
        assert!(window_mean(&t[10..], &y[10..], EARLY).is_none(), "starts after 0.2");
    }

    #[test]
    fn window_mean_of_a_smooth_curve_does_not_depend_on_the_sampling() {
        // A bump like the measured deviation (peak −1 % at τ ≈ 2.5): the
        // trapezoid's discretisation error at the coarsest report grid (30
        // samples to τ = 10) is far below one replica's spread (≥ 0.05 %).
        let f = |t: f64| -0.01 * (-(t.ln_1p() - 1.25f64).powi(2) / 0.8).exp();
        let mean = |s: usize, tm: f64| {
            let t = grid(s, tm);
            let y: Vec<f64> = t.iter().map(|&t| f(t)).collect();
            window_mean(&t, &y, PEAK).expect("covered")
        };
        let fine = mean(20_000, 10.0);
        for (s, tm) in [(30, 10.0), (50, 10.0), (60, 100.0)] {
            assert!((mean(s, tm) - fine).abs() < 1e-5, "{s} samples to τ = {tm}");
        }
    }

    #[test]
    fn bonferroni_bound_and_p_values() {
        // One window: |z| ≤ 3.29 at α = 1e-3; the p-value at the bound is α.
        assert!((p_two_sided(3.2905) - 1e-3).abs() < 1e-6);
        let s = Setting { dim: 3, particles: 2000, volume_fraction: 0.25, restitution: 0.99, tau_c0: 0.1 };
        let t = grid(60, 100.0);
        let reps = vec![(t.clone(), vec![0.0; t.len()]); 4];
        let exp = |_: Window| Some(Expected { mean: 0.0, mean_se: 0.0, sd: 0.01, chi2_reduced: 1.0 });
        if not_calibrated(&s).is_none() {
            let c = check_with(&s, &reps, &exp).expect("covered");
            assert_eq!(c.windows.len(), 3);
            assert!((c.z_bound - 3.5879).abs() < 1e-3, "{}", c.z_bound);
            assert!(c.passed && c.windows.iter().all(|w| w.z == 0.0));
            // 3.6 standard deviations of the mean of 4 in one window fails.
            let shifted: Vec<_> =
                reps.iter().map(|(t, y)| (t.clone(), y.iter().map(|_| 0.036 / 2.0).collect())).collect();
            assert!(!check_with(&s, &shifted, &exp).expect("covered").passed);
        }
    }

    #[test]
    fn uncalibrated_settings_are_named() {
        let s = Setting { dim: 2, particles: 2000, volume_fraction: 0.25, restitution: 0.99, tau_c0: 0.1 };
        assert!(not_calibrated(&s).expect("2D").contains("2D"));
        let s = Setting { dim: 3, particles: 2000, volume_fraction: 0.3, restitution: 0.99, tau_c0: 0.1 };
        assert!(not_calibrated(&s).expect("ν").contains("ν = 0.3"));
        let s = Setting { dim: 3, particles: 100, volume_fraction: 0.25, restitution: 0.99, tau_c0: 0.1 };
        assert!(not_calibrated(&s).expect("N").contains("N = 100"));
        let s = Setting { dim: 3, particles: 2000, volume_fraction: 0.25, restitution: 0.99, tau_c0: 0.2 };
        assert!(not_calibrated(&s).expect("τ_c(0)").contains("0.2"));
    }

    #[test]
    fn the_fit_recovers_a_one_over_n_law() {
        // The table's form on exact points: ε = a + b/N, σ = c/√N.
        let pts: Vec<Point> = [500usize, 1000, 2000, 4000, 8000, 16000]
            .iter()
            .map(|&n| Point {
                tau_c0: 0.1,
                window: "peak",
                particles: n,
                replicas: 40,
                mean: -0.007 - 2.5 / n as f64,
                se: 3e-4,
                sd: 0.12 / (n as f64).sqrt(),
            })
            .collect();
        let f = Fit::over(&pts).expect("six sizes");
        let e = f.at(3000).expect("in range");
        assert!((e.mean - (-0.007 - 2.5 / 3000.0)).abs() < 1e-12);
        assert!((e.sd - 0.12 / 3000f64.sqrt()).abs() < 1e-12);
        assert!(e.chi2_reduced < 1e-12);
        assert!(f.d.abs() < 1e-12);
        assert!(f.at(400).is_none() && f.at(20_000).is_none());
    }
}
