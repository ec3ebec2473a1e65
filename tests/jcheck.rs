//! The J checks' false-alarm rate, measured: with the engine right, 40
//! independent 2-replica sets at the quick report's size (3D, N = 2000,
//! τ ≤ 10, 30 samples) fail at most at the nominal rate, and their z
//! values are standard normal; with a deliberately wrong expected error
//! (the expansion taken as exact, or the error measured at another N) the
//! same data fail. About 70 s on two cores.
mod common;

use hardsoft_checks::jcheck::{self, Expected, Setting, Window};
use hardsoft_checks::theory::{JSolution, Psi};
use hardsoft_series::Series;
use statrs::distribution::{ChiSquared, ContinuousCDF};
use std::path::Path;

const SETS: usize = 40;
const TAU_C0: [f64; 3] = [0.03, 0.1, 0.3];

/// Seeds not used by the measurements behind the table (1000 + N) nor by
/// any built-in scene, so these replicas are independent of it.
const SEED: u64 = 7001;

fn replicas(dir: &Path, tau_c0: f64, m: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let j = JSolution::solve(tau_c0, Psi::ThirdOrder, 10.0).expect("J");
    (0..m)
        .map(|k| {
            let s = Series::read(&dir.join(format!("tau_c0={tau_c0}/replicas/{k}/ed.csv"))).expect("replica series");
            jcheck::deviations(s.col("tau").expect("tau"), s.col("E").expect("E"), &j)
        })
        .collect()
}

fn setting(tau_c0: f64) -> Setting {
    Setting { dim: 3, particles: 2000, volume_fraction: 0.25, restitution: 0.99, tau_c0 }
}

#[test]
fn j_checks_fail_at_their_nominal_rate_and_catch_a_wrong_constant() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scene = common::scene(
        3,
        2000,
        0.25,
        0.99,
        SEED,
        &format!(
            "replicas = {}\n[stop]\ntau = 10.0\n[ed]\ntau_c0 = [0.03, 0.1, 0.3]\n[output]\nsamples = 30\n",
            2 * SETS
        ),
    );
    std::fs::write(tmp.path().join("s.toml"), scene).expect("scene");
    let o = common::hardsoft(tmp.path(), &["run", "s.toml", "--out", "run", "--quiet"]);
    assert!(o.status.success(), "{}", common::text(&o));
    let dir = tmp.path().join("run");

    let mut failed = Vec::new();
    for tc in TAU_C0 {
        let reps = replicas(&dir, tc, 2 * SETS);
        let checks: Vec<jcheck::JCheck> =
            reps.chunks(2).map(|pair| jcheck::check(&setting(tc), pair).expect("calibrated and covered")).collect();
        assert!(checks.iter().all(|c| c.windows.len() == 2), "τ ≤ 10 covers the early and peak windows");
        failed.extend(checks.iter().filter(|c| !c.passed).map(|c| format!("τ_c(0) = {tc}: {:?}", c.worst())));
        // Per window, the 40 z values: mean 0 within 3.29 of its standard
        // deviation (the table's own error se_ε is shared by every set), and
        // sample variance within the two-sided 0.1 % χ²(39) range of its
        // expected value (σ²/m of the sets over the null variance).
        for w in 0..2 {
            let z: Vec<f64> = checks.iter().map(|c| c.windows[w].z).collect();
            let c0 = &checks[0].windows[w];
            let (sd_null, e) = (c0.sd_null, c0.expected);
            let mean = z.iter().sum::<f64>() / SETS as f64;
            let sd_mean = ((e.sd * e.sd / 2.0 / SETS as f64 + e.mean_se * e.mean_se) / (sd_null * sd_null)).sqrt();
            let name = c0.stat.window.name;
            assert!(mean.abs() <= 3.29 * sd_mean, "τ_c(0) = {tc}, {name}: mean z {mean:.3} (sd {sd_mean:.3})");
            let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (SETS - 1) as f64;
            let expect = e.sd * e.sd / 2.0 / (sd_null * sd_null);
            let chi = ChiSquared::new((SETS - 1) as f64).expect("χ²");
            let (lo, hi) = (chi.inverse_cdf(5e-4) / (SETS - 1) as f64, chi.inverse_cdf(1.0 - 5e-4) / (SETS - 1) as f64);
            eprintln!(
                "τ_c(0) = {tc}, {name}: mean z {mean:+.3} (sd {sd_mean:.3}), variance {var:.3} (expected {expect:.3}), \
                 largest |z| {:.2}",
                z.iter().fold(0.0f64, |a, x| a.max(x.abs()))
            );
            assert!(
                (lo * expect..=hi * expect).contains(&var),
                "τ_c(0) = {tc}, {name}: variance of z {var:.3}, expected {expect:.3} × [{lo:.2}, {hi:.2}]"
            );
        }
        // All 80 replicas at once: one check with 40 times the statistics.
        let all = jcheck::check(&setting(tc), &reps).expect("calibrated");
        assert!(all.passed, "τ_c(0) = {tc}, 80 replicas: {:?}", all.worst());

        // Wrong constant 1: the expansion taken as exact (ε = 0). The
        // deviation is −0.8 % (τ_c(0) = 0.1) and −2.5 % (0.3) in the peak
        // window against σ/√2 ≈ 0.22 %: every set must fail at 0.3, most at 0.1.
        let exact = |w: Window| jcheck::expected(tc, w, 2000).map(|e| Expected { mean: 0.0, mean_se: 0.0, ..e });
        let caught = reps.chunks(2).filter(|p| !jcheck::check_with(&setting(tc), p, &exact).expect("covered").passed);
        let caught = caught.count();
        eprintln!("τ_c(0) = {tc}: with J taken as exact, {caught} of {SETS} sets fail");
        match tc {
            0.3 => assert_eq!(caught, SETS, "τ_c(0) = 0.3 with J taken as exact"),
            0.1 => assert!(caught >= SETS / 2, "τ_c(0) = 0.1 with J taken as exact: {caught} of {SETS} caught"),
            _ => {}
        }
        // Wrong constant 2: the error measured at N = 500 used at N = 2000
        // (the size dependence the table found: 0.2–0.3 % in the peak
        // window). Two replicas cannot see it; 80 must.
        let other_n = |w: Window| jcheck::expected(tc, w, 500);
        if tc >= 0.1 {
            let c = jcheck::check_with(&setting(tc), &reps, &other_n).expect("covered");
            eprintln!("τ_c(0) = {tc}: 80 replicas against N = 500's error: z = {:+.1}", c.worst().z);
            assert!(!c.passed, "τ_c(0) = {tc}, 80 replicas against N = 500's error: {:?}", c.worst());
        }
    }
    eprintln!("{} of {} checks failed", failed.len(), 3 * SETS);
    // 120 checks at a false-alarm rate of at most 1e-3 each: two or more
    // failures have a chance below 1 %.
    assert!(failed.len() <= 1, "{} of {} checks failed:\n{}", failed.len(), 3 * SETS, failed.join("\n"));
}
