//! The elastic collision frequency against Enskog, the velocity distribution
//! after thermalization, and the homogeneous cooling state against Haff's
//! law (the acceptance gates of the engine).
mod common;
use hardsoft_core::theory::{enskog_time, scaled_time};
use hardsoft_core::{Engine, Target};
use hardsoft_ed::{EdConfig, EdEngine};
use statrs::distribution::{ContinuousCDF, Normal};

fn measured_frequency<const D: usize>(n: usize, nu: f64) -> (f64, f64) {
    let scene = common::scene(D, n, nu, 1.0, 11, 50.0);
    let s0 = common::start::<D>(&scene);
    let mut ed = EdEngine::new(&s0, EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None }).unwrap();
    // 200 collisions per particle: the relative statistical error of the
    // rate is about 1/sqrt(C) < 1e-3 (with correlations, a few 1e-3).
    let c = (200 * n / 2) as u64;
    ed.advance(Target::Collisions(c)).unwrap();
    let fc = 2.0 * c as f64 / (n as f64 * ed.time());
    (fc, 1.0 / enskog_time(D, nu, 1.0, 1.0, 1.0))
}

#[test]
fn elastic_collision_frequency_matches_enskog() {
    let mut rows = Vec::new();
    for nu in [0.1, 0.25] {
        rows.push((2, nu, measured_frequency::<2>(4000, nu)));
        rows.push((3, nu, measured_frequency::<3>(4000, nu)));
    }
    for (d, nu, (fc, fe)) in rows {
        let rel = fc / fe - 1.0;
        println!("{d}D nu={nu}: fc={fc:.5} enskog={fe:.5} rel={rel:+.4}");
        // 3 %: the acceptance bound; Henderson/Carnahan–Starling g_D are
        // accurate to about 1 % at these densities, the statistics to 0.3 %.
        assert!(rel.abs() < 0.03, "{d}D nu={nu}: {rel}");
    }
}

/// Kolmogorov–Smirnov p-value (asymptotic distribution with the usual
/// finite-n correction).
fn ks_p_value(mut x: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
    x.sort_by(f64::total_cmp);
    let n = x.len() as f64;
    let mut d: f64 = 0.0;
    for (i, &xi) in x.iter().enumerate() {
        let f = cdf(xi);
        d = d.max((i as f64 + 1.0) / n - f).max(f - i as f64 / n);
    }
    let lambda = (n.sqrt() + 0.12 + 0.11 / n.sqrt()) * d;
    let mut q = 0.0;
    for k in 1..100 {
        let k = k as f64;
        q += 2.0 * (-1f64).powi(k as i32 - 1) * (-2.0 * k * k * lambda * lambda).exp();
    }
    q.clamp(0.0, 1.0)
}

#[test]
fn thermalized_velocities_are_gaussian() {
    let scene = common::scene(3, 8000, 0.25, 0.99, 1, 100.0);
    let s = common::start::<3>(&scene);
    let normal = Normal::new(0.0, 1.0).unwrap(); // √(T0/m) = 1
    for axis in 0..3 {
        let comp: Vec<f64> = s.velocities.iter().map(|v| v[axis]).collect();
        let p = ks_p_value(comp, |x| normal.cdf(x));
        println!("axis {axis}: KS p = {p:.3}");
        assert!(p > 0.01, "component {axis} fails KS at the 1 % level: p = {p}");
    }
    // Scaled exactly to T0 with zero momentum (round-off only).
    assert!((s.temperature() - 1.0).abs() < 1e-13);
    assert!(s.momentum().norm() < 1e-10);
}

/// Mean of `E(τ)/E_Haff(τ)` over seeds at the given τ values, with the
/// standard error.
fn hcs_ratio<const D: usize>(n: usize, nu: f64, r: f64, seeds: u64, taus: &[f64]) -> Vec<(f64, f64, f64)> {
    let mut per_tau = vec![Vec::new(); taus.len()];
    for seed in 1..=seeds {
        let scene = common::scene(D, n, nu, r, seed, 100.0);
        let s0 = common::start::<D>(&scene);
        let k0 = s0.kinetic_energy();
        let te = scene.enskog_time0();
        let mut ed = EdEngine::new(&s0, EdConfig { restitution: r, contact_time: 0.0, contact_stats: None }).unwrap();
        for (k, &tau) in taus.iter().enumerate() {
            let t = hardsoft_core::theory::time_from_scaled(D, r, te, tau);
            ed.advance(Target::Time(t)).unwrap();
            assert!((scaled_time(D, r, te, ed.time()).unwrap() - tau).abs() < 1e-9);
            per_tau[k].push(ed.kinetic_energy() / k0 * (1.0 + tau).powi(2));
        }
    }
    taus.iter()
        .zip(per_tau)
        .map(|(&tau, v)| {
            let m = v.len() as f64;
            let mean = v.iter().sum::<f64>() / m;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0);
            (tau, mean, (var / m).sqrt())
        })
        .collect()
}

/// `E/E_Haff` at τ = 0.5 … 10 (r = 0.99, mean over `seeds`) within 2 %
/// of 1, the acceptance bound; the measured ratios are printed.
fn assert_follows_haff<const D: usize>(n: usize, nu: f64, seeds: u64) {
    for (tau, mean, se) in hcs_ratio::<D>(n, nu, 0.99, seeds, &[0.5, 1.0, 2.0, 5.0, 10.0]) {
        println!("{D}D tau={tau}: E/E_haff = {mean:.4} ± {se:.4}");
        assert!((mean - 1.0).abs() < 0.02, "tau={tau}: {mean} ± {se}");
    }
}

#[test]
fn homogeneous_cooling_follows_haff_3d() {
    // Known contributions to the deviation: the Sonine correction (0.05 % at
    // r = 0.99), g_3 of Carnahan–Starling (≲ 1 % in the rate, which enters E
    // at τ = 10 as ≲ 1.8 %), statistics (printed).
    assert_follows_haff::<3>(8000, 0.25, 3);
}

#[test]
fn homogeneous_cooling_follows_haff_2d() {
    // L = 35 σ = 70 a, below L_c ≈ 150 a at r = 0.99 (`docs/physics.md`). This box
    // already cools a little slower than Haff (+0.9 % ± 0.3 % at τ = 10 over
    // 16 replicas, a finite-box effect), inside the 2 % of the acceptance.
    assert_follows_haff::<2>(400, 0.25, 8);
}

#[test]
fn elastic_pressure_matches_the_enskog_equation_of_state() {
    // P = p/(nT) − 1 = 2ν g_2 (2D), 4ν g_3 (3D) for elastic hard spheres at
    // fluid densities; measured from the collisional virial.
    fn check<const D: usize>(nu: f64) -> f64 {
        let scene = common::scene(D, 2000, nu, 1.0, 21, 50.0);
        let s0 = common::start::<D>(&scene);
        let mut ed = EdEngine::new(&s0, EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None }).unwrap();
        ed.advance(Target::Collisions(200 * 1000)).unwrap();
        let k = ed.kinetic_energy();
        let p = ed.virial() / (2.0 * k * ed.time());
        let theory = 2.0 * (D as f64 - 1.0) * nu * hardsoft_core::theory::contact_probability(D, nu);
        p / theory - 1.0
    }
    for nu in [0.1, 0.25] {
        let (r2, r3) = (check::<2>(nu), check::<3>(nu));
        println!("nu={nu}: pressure vs Enskog EOS: 2D {r2:+.4}, 3D {r3:+.4}");
        // Same statistics and g_D accuracy as the collision rate (P/P_E =
        // f_c/f_E for hard spheres): 3 %.
        assert!(r2.abs() < 0.03 && r3.abs() < 0.03, "nu={nu}: {r2} {r3}");
    }
}
