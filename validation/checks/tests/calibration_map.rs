//! The law of the calibration map: fitted on synthetic points drawn from a
//! known law with known errors, it recovers the law within its own error
//! bars and predicts held-out points with z of order one; a law that is
//! wrong shows in the held-out z. `X` is the Enskog frequency's
//! sensitivity to the diameter times the penetration per `τ_c(0)`.

use hardsoft_checks::calibration::{Fit, Point};
use hardsoft_checks::calibration_map::{fit_law, is_training, law_variable, MapPoint, Role};
use hardsoft_core::Scene;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

fn gas(nu: f64) -> Scene {
    Scene::from_toml(&format!(
        "dim = 3\nparticles = 2197\nvolume_fraction = {nu}\nrestitution = 0.99\n[stop]\ntau = 10.0\n"
    ))
    .unwrap()
}

fn point(nu: f64, tau_c0: f64, alpha: f64, se: f64) -> MapPoint {
    let fit = Fit { alpha, lo: alpha - 2.0 * se, hi: alpha + 2.0 * se, se, objective: 0.0, at_grid_edge: false };
    MapPoint {
        member: "synthetic".into(),
        dim: 3,
        particles: 2197,
        replicas: 8,
        role: Role::Main,
        point: Point {
            tau_c0,
            volume_fraction: nu,
            restitution: 0.99,
            contact_time: 0.0,
            fit,
            tau_window: [0.0, 10.0],
            samples: 40,
            md_multi_contact_fraction: 0.0,
            ed_tc_elastic_fraction_alpha1: None,
            ed_tc_elastic_fraction_alpha: 0.0,
            md_max_excess: 0.0,
            ed_max_excess_alpha1: None,
            start: "shared",
            energy: "kinetic",
        },
        x: law_variable(&gas(nu)),
    }
}

const NUS: [f64; 9] = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45];

/// Points of `truth` at every ν and three contact times, with Gaussian
/// errors of standard deviation `se`.
fn synthetic(truth: impl Fn(f64, f64) -> f64, se: f64, seed: u64) -> Vec<MapPoint> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut out = Vec::new();
    for tc in [0.1, 0.3, 1.0] {
        for nu in NUS {
            let x = law_variable(&gas(nu));
            // Box–Muller.
            let (u1, u2): (f64, f64) = (rng.random(), rng.random());
            let z = (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            out.push(point(nu, tc, truth(x, tc) + se * z, se));
        }
    }
    out
}

#[test]
fn the_variable_falls_with_density_and_is_about_unity_at_a_quarter() {
    // X = S(ν) √(T/m) t_E(0)/σ: the penetration per τ_c(0) falls as 1/(ν g),
    // faster than S grows.
    let x: Vec<f64> = NUS.iter().map(|&nu| law_variable(&gas(nu))).collect();
    assert!(x.windows(2).all(|w| w[1] < w[0]), "{x:?}");
    assert!((0.3..3.0).contains(&x[4]), "X(0.25) = {}", x[4]);
}

#[test]
fn a_true_law_is_recovered_and_predicts_the_held_out_points() {
    let truth = |x: f64, tc: f64| 0.13 + 0.165 * x - 0.03 * tc;
    for seed in 0..20 {
        let pts = synthetic(truth, 0.006, seed);
        let refs: Vec<&MapPoint> = pts.iter().collect();
        let t = fit_law(&refs, is_training).expect("12 training points fix three coefficients");
        assert_eq!(t.law.fitted_on, 12);
        // Within 4 standard errors (20 seeds × 3 coefficients: a 4σ miss
        // has probability 6e-5 each).
        for (k, want) in [0.13, 0.165, -0.03].into_iter().enumerate() {
            assert!((t.law.coef[k] - want).abs() < 4.0 * t.law.se[k], "seed {seed}: coef {k} {:?}", t.law);
        }
        assert_eq!(t.predictions.len(), 15);
        let rms = (t.predictions.iter().map(|q| q.3 * q.3).sum::<f64>() / 15.0).sqrt();
        // 15 held-out z of unit variance: rms within [0.4, 1.7] at far
        // beyond 3σ of its sampling spread.
        assert!((0.4..1.7).contains(&rms), "seed {seed}: rms z = {rms}");
    }
}

#[test]
fn a_wrong_law_shows_in_the_held_out_points() {
    // Truth quadratic in X: the linear law fitted on every second ν misses
    // the low-density end it extrapolates to.
    let truth = |x: f64, tc: f64| 0.13 + 0.02 * x * x * x - 0.03 * tc;
    let pts = synthetic(truth, 0.006, 7);
    let refs: Vec<&MapPoint> = pts.iter().collect();
    let t = fit_law(&refs, is_training).unwrap();
    let worst = t.predictions.iter().map(|q| q.3.abs()).fold(0.0, f64::max);
    assert!(worst > 5.0, "worst held-out |z| = {worst}");
}

#[test]
fn too_few_or_degenerate_training_points_give_no_law() {
    // One τ_c(0): c cannot be fixed; the law is a + b X there.
    let one_tc: Vec<MapPoint> =
        NUS.iter().map(|&nu| point(nu, 0.3, 0.13 + 0.165 * law_variable(&gas(nu)), 0.01)).collect();
    let refs: Vec<&MapPoint> = one_tc.iter().collect();
    let t = fit_law(&refs, is_training).expect("a + b X from one contact time");
    assert!(!t.law.tau_c0_fitted && t.law.coef[2] == 0.0 && t.law.se[2].is_nan());
    assert!((t.law.coef[0] - 0.13).abs() < 1e-9 && (t.law.coef[1] - 0.165).abs() < 1e-9, "{:?}", t.law);
    // One X (one volume fraction): nothing is fixed.
    let one_nu: Vec<MapPoint> = [0.1, 0.3, 1.0, 0.1].iter().map(|&tc| point(0.2, tc, 0.3, 0.01)).collect();
    assert!(fit_law(&one_nu.iter().collect::<Vec<_>>(), |_| true).is_none());
    let three: Vec<&MapPoint> = refs.iter().copied().take(3).collect();
    assert!(fit_law(&three, |_| true).is_none());
}

/// A 2D point of `truth` at `nu`, `τ_c(0) = 0.3`, with Gaussian error `se`.
fn point_2d(nu: f64, truth: impl Fn(f64, f64) -> f64, se: f64, z: f64) -> MapPoint {
    let scene = Scene::from_toml(&format!(
        "dim = 2\nparticles = 2500\nvolume_fraction = {nu}\nrestitution = 0.99\n[stop]\ntau = 10.0\n"
    ))
    .unwrap();
    let x = law_variable(&scene);
    let mut p = point(nu, 0.3, truth(x, 0.3) + se * z, se);
    (p.dim, p.particles, p.role, p.x) = (2, 2500, Role::OtherDim, x);
    p
}

#[test]
fn the_other_dimension_shifts_a_and_its_other_densities_test_b() {
    let law3 = |x: f64, tc: f64| 0.13 + 0.165 * x - 0.03 * tc;
    let shifted = |x: f64, tc: f64| law3(x, tc) + 0.05;
    let mut pts = synthetic(law3, 0.006, 3);
    // The 2D block: ν = 0.25 fixes Δa, ν = 0.4 and 0.55 are predicted.
    for (nu, z) in [(0.25, 0.3), (0.4, -0.8), (0.55, 0.5)] {
        pts.push(point_2d(nu, shifted, 0.008, z));
    }
    let refs: Vec<&MapPoint> = pts.iter().collect();
    let t = fit_law(&refs, is_training).unwrap();
    assert_eq!(t.law.fitted_on, 12, "the 2D points do not enter a, b, c");
    let o = t.law.other_dim.expect("Δa from the 2D block's ν = 0.25");
    assert_eq!(o.fitted_on, 1);
    // Δa's error: the point's own and the 3D law's at its X.
    let x25 = refs.iter().find(|p| p.role == Role::OtherDim).unwrap().x;
    let err = o.se.hypot(t.predict_se(x25, 0.3));
    assert!((o.delta - 0.05).abs() < 4.0 * err, "Δa = {} ± {err}", o.delta);
    let z2: Vec<f64> = t.predictions.iter().filter(|q| refs[q.0].role == Role::OtherDim).map(|q| q.3).collect();
    assert_eq!(z2.len(), 2);
    assert!(z2.iter().all(|z| z.abs() < 2.5), "{z2:?}");
    // A 2D gas whose density dependence differs (b doubled) misses at the
    // densities held out, although Δa absorbs the difference at ν = 0.25.
    let steeper = |x: f64, tc: f64| 0.13 + 0.33 * x - 0.03 * tc;
    let mut wrong = synthetic(law3, 0.006, 3);
    for nu in [0.25, 0.4, 0.55] {
        wrong.push(point_2d(nu, steeper, 0.008, 0.0));
    }
    let refs: Vec<&MapPoint> = wrong.iter().collect();
    let t = fit_law(&refs, is_training).unwrap();
    let worst =
        t.predictions.iter().filter(|q| refs[q.0].role == Role::OtherDim).map(|q| q.3.abs()).fold(0.0, f64::max);
    assert!(worst > 5.0, "worst 2D |z| = {worst}");
}
