//! ED and MD from the same initial states in the homogeneous cooling state
//! (the paper's Fig. 2 right at small τ_c): 3D, N = 512, ν = 0.25, r = 0.9, τ_c(0) = 0.003, to
//! τ = 3.
use hardsoft_core::theory::time_from_scaled;
use hardsoft_core::{Engine, Scene, Target};
use hardsoft_ed::{init::initial_state, EdConfig, EdEngine};
use hardsoft_md::MdEngine;

const TAUS: [f64; 4] = [0.5, 1.0, 2.0, 3.0];

fn scene(seed: u64) -> Scene {
    Scene::from_toml(&format!(
        "dim = 3\nparticles = 512\nvolume_fraction = 0.25\nrestitution = 0.9\nseed = {seed}\n\
         engines = [\"ed\", \"md\"]\n[stop]\ntau = 3.0\n[ed]\ntau_c0 = 0.003\n[md]\ntau_c0 = 0.003\n"
    ))
    .unwrap()
}

/// `E(τ)` of ED and MD for one seed, from one initial state.
fn one_seed(seed: u64) -> (Vec<f64>, Vec<f64>) {
    let scene = scene(seed);
    let (s0, _) = initial_state::<3>(&scene.init_config(), &mut |_, _| true).unwrap();
    let k0 = s0.kinetic_energy();
    let te = scene.enskog_time0();
    let mut ed =
        EdEngine::new(&s0, EdConfig { restitution: 0.9, contact_time: scene.ed_contact_time(), contact_stats: None })
            .unwrap();
    let mut md = MdEngine::new(&s0, scene.md_config().unwrap()).unwrap();
    let (mut e_ed, mut e_md) = (Vec::new(), Vec::new());
    for tau in TAUS {
        let t = time_from_scaled(3, 0.9, te, tau);
        ed.advance(Target::Time(t)).unwrap();
        md.advance(Target::Time(t)).unwrap();
        e_ed.push(ed.kinetic_energy() / k0);
        e_md.push(md.kinetic_energy() / k0);
    }
    (e_ed, e_md)
}

fn mean_se(v: &[f64]) -> (f64, f64) {
    let m = v.len() as f64;
    let mean = v.iter().sum::<f64>() / m;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0);
    (mean, (var / m).sqrt())
}

#[test]
fn md_follows_haff_and_the_ed_engine() {
    // 12 seeds: one N = 512 run scatters by about 3 % in E at τ = 1–3
    // (measured), so the standard error of the mean is about 0.9 %.
    let seeds: Vec<u64> = (1..=12).collect();
    let runs: Vec<(Vec<f64>, Vec<f64>)> = std::thread::scope(|s| {
        let hs: Vec<_> =
            seeds.chunks(6).map(|ch| s.spawn(move || ch.iter().map(|&k| one_seed(k)).collect::<Vec<_>>())).collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    for (k, tau) in TAUS.iter().enumerate() {
        let haff = (1.0 + tau).powi(-2);
        let md: Vec<f64> = runs.iter().map(|r| r.1[k] / haff).collect();
        let ratio: Vec<f64> = runs.iter().map(|r| r.1[k] / r.0[k]).collect();
        let (m, se) = mean_se(&md);
        let (q, qse) = mean_se(&ratio);
        println!("tau={tau}: MD/Haff = {m:.4} ± {se:.4}, MD/ED = {q:.4} ± {qse:.4}");
        // 3 % against Haff's law up to τ = 1. Beyond, this small box
        // (L = 20.5 a against L_c ≈ 28 a at r = 0.9) cools slower than Haff
        // in *both* engines: the ED alone, t_c = 0, 40 seeds, gives
        // E/E_Haff(τ = 3) = 1.041 ± 0.003 at N = 512 (1.035 at N = 216,
        // 1.02 at N = 125, 0.998 at r = 0.99). That deviation belongs to the
        // gas, not to the soft-sphere engine, so from τ = 2 on the check is
        // MD against ED below (2 %), not against Haff.
        if *tau <= 1.0 {
            assert!((m - 1.0).abs() < 0.03, "tau={tau}: MD/Haff = {m} ± {se}");
        }
        // Never below Haff by more than the statistical error (2 standard
        // errors): the corrections at this r and t_c all slow the cooling.
        assert!(m > 1.0 - 2.0 * se, "tau={tau}: MD/Haff = {m} ± {se} below Haff");
        // Same t_c, same starts: ED and MD within 2 % (acceptance); their
        // difference is the soft contacts' multi-particle effect, tiny at
        // τ_c(0) = 0.003, plus the chaos-decorrelated noise (printed).
        assert!((q - 1.0).abs() < 0.02, "tau={tau}: MD/ED = {q} ± {qse}");
    }
}
