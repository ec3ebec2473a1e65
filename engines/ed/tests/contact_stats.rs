//! The statistics of the time between a particle's collisions
//! (`[observe] contacts`): they change no bit of the run, and in an elastic
//! gas their mean is the mean free time the collision count gives.
mod common;
use hardsoft_core::{theory, Engine, Target};
use hardsoft_ed::{EdConfig, EdEngine};

/// Everything a run reports of the engine, as bits.
fn bits<const D: usize>(e: &EdEngine<D>) -> (Vec<u64>, u64, u64, hardsoft_ed::EdCounters, Vec<u64>) {
    let s = e.state();
    let xv = s.positions.iter().chain(&s.velocities).flat_map(|v| v.iter().map(|x| x.to_bits())).collect();
    (xv, e.kinetic_energy().to_bits(), e.virial().to_bits(), e.counters(), e.particle_collisions())
}

#[test]
fn the_statistics_change_no_bit_of_the_run() {
    let scene = common::scene(3, 1000, 0.25, 0.8, 5, 20.0);
    let s0 = common::start::<3>(&scene);
    let t_e = scene.enskog_time0();
    // TC on (the history is kept anyway), and elastic without TC (kept
    // only for the statistics: the collapse guard must stay off).
    for (r, tc) in [(0.8, 0.3 * t_e), (1.0, 0.0), (0.8, 0.0)] {
        let off = EdConfig { restitution: r, contact_time: tc, contact_stats: None };
        let on = EdConfig { contact_stats: Some(0.3 * t_e), ..off };
        let mut a = EdEngine::new(&s0, off).unwrap();
        let mut b = EdEngine::new(&s0, on).unwrap();
        for e in [&mut a, &mut b] {
            e.advance(Target::Time(20.0 * t_e)).unwrap();
        }
        assert_eq!(bits(&a), bits(&b), "r = {r}, t_c = {tc}");
        assert!(a.intercollision_times().is_none());
        let h = b.intercollision_times().unwrap();
        // Two partners per collision, less each particle's first.
        let n_first = b.particle_collisions().iter().filter(|&&c| c > 0).count() as u64;
        assert_eq!(h.count(), 2 * b.counters().collisions - n_first);
        if tc > 0.0 {
            // A collision is elastic when either partner's Δt < t_c, so at
            // least half as many Δt < t_c as TC-elastic collisions.
            assert!(2 * h.below_one >= b.counters().tc_elastic);
        }
    }
}

#[test]
fn the_mean_time_between_collisions_is_the_mean_free_time() {
    // An elastic dilute gas (ν = 0.05) over T ≈ 100 free times.
    let (n, nu) = (2000, 0.05);
    let scene = common::scene(3, n, nu, 1.0, 17, 50.0);
    let s0 = common::start::<3>(&scene);
    let t_e = theory::enskog_time(3, nu, 1.0, 1.0, 1.0);
    let config = EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: Some(t_e) };
    let mut ed = EdEngine::new(&s0, config).unwrap();
    let t = 100.0 * t_e;
    ed.advance(Target::Time(t)).unwrap();
    let h = ed.intercollision_times().unwrap();
    let c = ed.counters().collisions as f64;
    assert!(ed.particle_collisions().iter().all(|&k| k > 0), "every particle collides in 100 free times");
    // Exactly: each particle's intervals tile [t_first, t_last], so
    //   Σ Δt = N t − Σ_p (t_first,p + (t − t_last,p)),   count = 2C − N.
    // The two gaps are a forward and a backward recurrence time, each
    // t_f = E[Δt²]/(2 E[Δt]) on average (= the mean free time τ = N t/(2C)
    // for exponential Δt). So  mean Δt = (N t − 2 N t_f)/(2C − N).
    // Speed-dependent rates make Δt a mixture of exponentials, t_f ≥ τ, by
    // tens of percent at most; bracketing t_f in [τ/2, 2τ] moves the mean
    // by 1.5 τ/T ≈ 1.5 %, while the gaps' own noise, √(2N) τ over N t, is
    // 3e-4 of it.
    let (nf, unit) = (n as f64, t_e);
    let tau = nf * t / (2.0 * c);
    let mean = h.mean().unwrap() * unit;
    let at = |t_f: f64| (nf * t - 2.0 * nf * t_f) / (2.0 * c - nf);
    println!("mean Δt = {mean:.5}, τ = {tau:.5}, t_E = {t_e:.5}, bracket [{:.5}, {:.5}]", at(2.0 * tau), at(0.5 * tau));
    assert!(mean > at(2.0 * tau) && mean < at(0.5 * tau), "mean Δt {mean} outside the bracket");
    // And τ is Enskog's t_E to the 3 % of the engine's acceptance gate
    // (tests/kinetic_theory.rs).
    assert!((mean / t_e - 1.0).abs() < 0.03, "mean Δt / t_E = {}", mean / t_e);
    // Close to exponential: an exponential puts 1 − e^(−1/2) ≈ 39 % of its
    // mass below half its mean, a mixture of them more. Only the bins
    // wholly below count, one bin (a factor 1.26) short at most: an
    // exponential gives 33–39 % so (measured 36.5 %).
    let below_half: u64 = h.bins().filter(|&(_, hi, _)| hi * unit <= 0.5 * mean).map(|(_, _, k)| k).sum();
    let share = below_half as f64 / h.count() as f64;
    println!("share below half the mean (bins wholly below): {share:.4}");
    assert!(share > 0.30 && share < 0.50, "{share}");
}
