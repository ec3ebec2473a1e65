//! Many-particle runs: momentum, determinism, contact bookkeeping against
//! brute force, and the cooling of a gas with long contacts (Fig. 2, right).

use hardsoft_core::lattice::lattice_start;
use hardsoft_core::{theory, Engine, PeriodicBox, Target, Vector};
use hardsoft_md::{MdConfig, MdEngine};
use std::collections::HashSet;

fn config<const D: usize>(nu: f64, r: f64, tau_c0: f64, spc: f64) -> MdConfig {
    let tc = tau_c0 * theory::enskog_time(D, nu, 1.0, 1.0, 1.0);
    MdConfig { contact_time: tc, restitution: r, dt: tc / spc, clamp: false, max_overlap: 0.5, contact_stats: false }
}

#[test]
fn momentum_is_conserved_to_round_off() {
    fn check<const D: usize>() {
        let state = lattice_start::<D>(512, 0.25, 3);
        let mut md = MdEngine::new(&state, config::<D>(0.25, 0.9, 0.1, 50.0)).unwrap();
        let p0 = md.momentum();
        let v_max = state.velocities.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let mut kicked = 0.0;
        while md.collisions() < 10 * 256 {
            md.step().unwrap();
            kicked += md.open_contacts() as f64;
        }
        // Every pair force acts as +F on one partner and −F on the other,
        // exactly; what changes Σ m v is the rounding of each kicked velocity
        // component (≤ ε|v|/2 per half kick, 2 partners, D components), a
        // random walk. 10 standard deviations of it with the largest initial
        // speed (the gas cools, so later speeds are smaller).
        let bound = 10.0 * f64::EPSILON * v_max * (4.0 * D as f64 * kicked).sqrt();
        let dp = (md.momentum() - p0).norm();
        println!("{D}D: |ΔP| = {dp:.2e} after {} steps, {kicked} contact-steps, bound {bound:.2e}", md.steps());
        assert!(dp < bound, "{dp} ≥ {bound}");
        // and the energy did go down: dissipation is on.
        assert!(md.kinetic_energy() < 0.9 * state.kinetic_energy());
    }
    check::<2>();
    check::<3>();
}

#[test]
fn same_start_same_bits_however_the_run_is_cut() {
    let state = lattice_start::<2>(400, 0.3, 5);
    let cfg = config::<2>(0.3, 0.8, 0.2, 50.0);
    let t_end = 3.0;
    let mut a = MdEngine::new(&state, cfg).unwrap();
    a.advance(Target::Time(t_end)).unwrap();
    let mut b = MdEngine::new(&state, cfg).unwrap();
    // Cut into pieces by time and by collision targets: the steps are the
    // same, so the numbers must be too.
    for k in 1..30 {
        if k % 3 == 0 {
            b.advance(Target::Collisions(b.collisions() + 17)).unwrap();
        } else {
            b.advance(Target::Time(t_end * k as f64 / 31.0)).unwrap();
        }
        let _ = b.take_max_overlap();
    }
    b.advance(Target::Time(t_end)).unwrap();
    assert_eq!(a.steps(), b.steps());
    assert_eq!(a.time(), b.time());
    let (sa, sb) = (a.state(), b.state());
    assert_eq!(sa.positions, sb.positions);
    assert_eq!(sa.velocities, sb.velocities);
    assert_eq!(a.particle_collisions(), b.particle_collisions());
    assert_eq!(a.elastic_energy().to_bits(), b.elastic_energy().to_bits());
    assert_eq!(a.kinetic_energy().to_bits(), b.kinetic_energy().to_bits());
    // The time target is the first step boundary at or after t (within
    // 1e-9 dt): t_end = n·dt exactly lands on n steps.
    assert_eq!(a.steps(), (t_end / cfg.dt - 1e-9).ceil() as u64);
    assert!(a.time() >= t_end - 1e-9 * cfg.dt && a.time() < t_end + cfg.dt);
}

/// Overlapping pairs by brute force (minimum image).
fn overlapping<const D: usize>(md: &MdEngine<D>, pbox: &PeriodicBox) -> Vec<(usize, usize, f64)> {
    let x = md.positions();
    let mut out = Vec::new();
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let r = pbox.minimum_image(x[i] - x[j]).norm();
            if r < 1.0 {
                out.push((i, j, 1.0 - r));
            }
        }
    }
    out
}

#[test]
fn contact_bookkeeping_matches_brute_force_in_small_and_large_boxes() {
    // A hot, dense, long-contact gas: many multi-particle contacts and list
    // rebuilds. Few particles: a box under 3 cells per side (one cell,
    // every pair a candidate); more: a real grid.
    fn check<const D: usize>(n: usize, small: bool) {
        let nu = 0.3;
        let state = lattice_start::<D>(n, nu, 9);
        let mut md = MdEngine::with_skin(&state, config::<D>(nu, 0.9, 0.5, 30.0), 0.3).unwrap();
        let cells = md.cells_per_side();
        assert!(if small { cells == 1 } else { cells >= 3 }, "{D}D N = {n}: {cells} cells per side");
        let k = md.contact_law().stiffness();
        let mut open: HashSet<(usize, usize)> = HashSet::new();
        let (mut began, mut multi_seen) = (0u64, 0.0f64);
        for _ in 0..3000 {
            md.step().unwrap();
            let now = overlapping(&md, &state.pbox);
            let set: HashSet<(usize, usize)> = now.iter().map(|&(i, j, _)| (i, j)).collect();
            began += set.difference(&open).count() as u64;
            open = set;
            let mut per = vec![0u32; n];
            for &(i, j, _) in &now {
                per[i] += 1;
                per[j] += 1;
            }
            // Counts are exact; energies and overlaps agree to round-off
            // (the engine's pair vector uses a stored image shift, brute
            // force the core's minimum image: ~1e-16 × L apart).
            assert_eq!(md.open_contacts(), now.len());
            assert_eq!(md.collisions(), began);
            assert_eq!(md.contacts_per_particle(), 2.0 * now.len() as f64 / n as f64);
            let multi = per.iter().filter(|&&c| c >= 2).count() as f64 / n as f64;
            assert_eq!(md.multi_contact_fraction(), multi);
            multi_seen = multi_seen.max(multi);
            let elastic: f64 = now.iter().map(|&(_, _, d)| 0.5 * k * d * d).sum();
            assert!((md.elastic_energy() - elastic).abs() <= 1e-12 * elastic.max(1e-300));
            let worst = now.iter().map(|&(_, _, d)| d).fold(0.0, f64::max);
            assert!((md.take_max_overlap() - worst).abs() < 1e-12);
        }
        assert_eq!(md.particle_collisions().iter().sum::<u64>(), 2 * md.collisions());
        println!(
            "{D}D N = {n}, {cells} cells per side: {} contacts began, {} rebuilds, largest multi-contact \
             fraction {multi_seen:.3}",
            md.collisions(),
            md.neighbour_rebuilds()
        );
        // The run must have exercised what it checks.
        assert!(md.collisions() > n as u64 && md.neighbour_rebuilds() > 5 && multi_seen > 0.0);
    }
    check::<3>(27, true);
    check::<3>(216, false);
    check::<2>(5, true);
    check::<2>(300, false);
}

#[test]
fn long_contacts_cool_slower_than_haff() {
    // Fig. 2 (right): with τ_c(0) of order 0.1–1, multi-particle contacts
    // make MD dissipate less than Haff's law, E/E_τ > 1, E_τ = (1+τ)^−2,
    // τ = (1−r²) t/(6 t_E(0)). The third-order theory (the paper, Eqs. 7–8)
    // puts the excess at tens of per cent by τ = 2, far beyond the ~5 %
    // statistical scatter of E for N = 512; and this must run with the
    // default guards (max_overlap 0.5).
    let (n, nu, r) = (512, 0.25, 0.99);
    let te = theory::enskog_time(3, nu, 1.0, 1.0, 1.0);
    for &tau_c0 in &[0.3, 1.0] {
        let state = lattice_start::<3>(n, nu, 21);
        let mut md = MdEngine::new(&state, config::<3>(nu, r, tau_c0, 50.0)).unwrap();
        let k0 = md.kinetic_energy();
        let mut line = String::new();
        for step in 1..=10 {
            let tau = 0.2 * step as f64;
            md.advance(Target::Time(theory::time_from_scaled(3, r, te, tau))).unwrap();
            let tau_now = theory::scaled_time(3, r, te, md.time()).unwrap();
            let ratio = md.kinetic_energy() / k0 * (1.0 + tau_now).powi(2);
            line += &format!(" τ={tau:.1}: {ratio:.3}");
            assert!(ratio > 1.0, "τ_c0 = {tau_c0}, τ = {tau_now}: E/E_τ = {ratio}");
        }
        println!(
            "τ_c0 = {tau_c0}: E/E_τ{line}; largest overlap {:.3} σ, {:.2} contacts per particle at the end",
            md.max_overlap_run(),
            md.contacts_per_particle()
        );
    }
}

#[test]
fn state_round_trips_through_the_engine() {
    // A fresh engine shows its input (positions wrapped into the box).
    let mut state = lattice_start::<3>(64, 0.2, 1);
    state.positions[3] += Vector::<3>::new(state.pbox.length, 0.0, -state.pbox.length);
    let md = MdEngine::new(&state, config::<3>(0.2, 0.9, 0.1, 50.0)).unwrap();
    let s = md.state();
    assert_eq!(md.name(), "md");
    assert_eq!(s.velocities, state.velocities);
    for (a, b) in s.positions.iter().zip(&state.positions) {
        assert_eq!(*a, state.pbox.wrap(*b));
    }
    assert_eq!(md.time(), 0.0);
    assert_eq!(md.collisions(), 0);
}
