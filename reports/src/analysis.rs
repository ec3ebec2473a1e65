//! Numbers the report states beside its plots: deviation of a series from
//! the J solution, peak of E/E_τ, and the effective τ_c(0) that makes the
//! third-order J curve fit a series best.

use super::data::EngineData;
use hardsoft_checks::theory::{haff_energy, JSolution, Psi};

/// The largest deviation `E/E_J − 1` over the rows with `0 < τ ≤ τ_max`.
#[derive(Clone, Copy, Debug)]
pub struct Deviation {
    /// Signed `E/E_J − 1` at the worst row.
    pub value: f64,
    pub at_tau: f64,
    /// Standard error of `E/E_J` there (NaN for one replica).
    pub se: f64,
    /// RMS of `E/E_J − 1` over the rows.
    pub rms: f64,
}

pub fn deviation(s: &EngineData, j: &JSolution) -> Deviation {
    let (mut worst, mut at, mut se, mut sum2, mut n) = (0.0f64, f64::NAN, f64::NAN, 0.0, 0usize);
    for k in s.rows().filter(|&k| s.tau[k] <= j.tau_max()) {
        let ej = j.energy(s.tau[k]);
        let d = s.e[k] / ej - 1.0;
        sum2 += d * d;
        n += 1;
        if d.abs() > worst.abs() {
            worst = d;
            at = s.tau[k];
            se = s.se.as_ref().map(|v| v[k] / ej).unwrap_or(f64::NAN);
        }
    }
    let n = n.max(1) as f64;
    Deviation { value: worst, at_tau: at, se, rms: (sum2 / n).sqrt() }
}

/// `(τ, E/E_τ, standard error of E/E_τ)` at the row where `E/E_τ` is largest.
pub fn peak(s: &EngineData) -> (f64, f64, f64) {
    let mut best = (f64::NAN, f64::NEG_INFINITY, f64::NAN);
    for k in s.rows() {
        let h = haff_energy(s.tau[k]);
        let q = s.e[k] / h;
        if q > best.1 {
            best = (s.tau[k], q, s.se.as_ref().map(|v| v[k] / h).unwrap_or(f64::NAN));
        }
    }
    best
}

/// `E/E_τ` at the last row: how far the series has returned towards Haff.
pub fn last_ratio(s: &EngineData) -> (f64, f64) {
    s.rows().last().map(|k| (s.tau[k], s.e[k] / haff_energy(s.tau[k]))).unwrap_or((f64::NAN, f64::NAN))
}

/// The `τ_c(0)` whose third-order J solution fits `E/E_τ` of the series
/// best (least squares over the rows in `ln(E/E_τ)`), by golden-section
/// search in `ln τ_c(0)` over `[lo, hi]`. The fit is the paper's "which t_c
/// would ED need to match" question, answered through the J curve.
pub fn effective_tau_c0(s: &EngineData, lo: f64, hi: f64) -> Option<f64> {
    let rows: Vec<usize> = s.rows().collect();
    let tau_max = rows.iter().map(|&k| s.tau[k]).fold(0.0, f64::max);
    if rows.len() < 3 || tau_max <= 0.0 {
        return None;
    }
    let cost = |ln_tc: f64| -> f64 {
        let Ok(j) = JSolution::solve(ln_tc.exp(), Psi::ThirdOrder, tau_max) else { return f64::INFINITY };
        rows.iter()
            .map(|&k| (s.e[k] / haff_energy(s.tau[k])).ln() - j.ratio_to_haff(s.tau[k]).ln())
            .map(|d| d * d)
            .sum()
    };
    let (mut a, mut b) = (lo.ln(), hi.ln());
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (cost(c), cost(d));
    for _ in 0..40 {
        if fc < fd {
            b = d;
            (d, fd) = (c, fc);
            c = b - g * (b - a);
            fc = cost(c);
        } else {
            a = c;
            (c, fc) = (d, fd);
            d = a + g * (b - a);
            fd = cost(d);
        }
    }
    let x = (0.5 * (a + b)).exp();
    // At the edge of the bracket the fit has not found a minimum.
    (x > lo * 1.01 && x < hi * 0.99).then_some(x)
}

/// Least-squares slope of `ln y` against `ln x`: the order of a power law
/// (the statistics module's, at the path the report modules use).
pub use hardsoft_series::stats::log_slope;

/// Each replica's `(τ, E/E_J − 1)` series (the statistics of
/// `hardsoft_checks::jcheck` read these).
pub fn replica_deviations(s: &EngineData, j: &JSolution) -> Vec<(Vec<f64>, Vec<f64>)> {
    s.replicas
        .iter()
        .filter_map(|r| Some(hardsoft_checks::jcheck::deviations(r.col("tau").ok()?, r.col("E").ok()?, j)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(tau_c0: f64) -> EngineData {
        let j = JSolution::solve(tau_c0, Psi::ThirdOrder, 10.0).unwrap();
        let tau: Vec<f64> = (0..40).map(|k| 11f64.powf(k as f64 / 39.0) - 1.0).collect();
        let e = tau.iter().map(|&t| j.energy(t.min(10.0))).collect();
        EngineData {
            engine: "ed".into(),
            source: "synthetic".into(),
            tau,
            e,
            band: None,
            se: None,
            fc: Vec::new(),
            collisions_per_particle: Vec::new(),
            replicas: Vec::new(),
            wall_s: 0.0,
        }
    }

    #[test]
    fn power_law_order_is_recovered() {
        let p: Vec<(f64, f64)> = [0.2, 0.1, 0.05, 0.02].iter().map(|&h| (h, 3.0 * h * h)).collect();
        assert!((log_slope(&p).unwrap() - 2.0).abs() < 1e-12);
        assert!(log_slope(&p[..1]).is_none());
    }

    #[test]
    fn effective_contact_time_of_a_j_curve_is_its_own() {
        // The series is the J solution itself: the fit must return its τ_c(0)
        // to the accuracy of the golden-section search (40 steps in ln τ_c).
        let s = synthetic(0.3);
        let fit = effective_tau_c0(&s, 0.015, 0.9).unwrap();
        assert!((fit / 0.3 - 1.0).abs() < 1e-4, "{fit}");
        let d = deviation(&s, &JSolution::solve(0.3, Psi::ThirdOrder, 10.0).unwrap());
        assert!(d.value.abs() < 1e-9, "{d:?}");
        let (t, q, _) = peak(&s);
        assert!(q > 1.5 && t > 1.0 && t < 4.0, "peak {q} at {t}");
    }
}
