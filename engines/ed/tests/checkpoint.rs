//! A checkpoint taken after any event and read back continues bit for bit
//! as the uninterrupted engine does (resumed runs must give byte-identical
//! data files), with the TC rule, in narrow boxes, and by
//! collision targets.

#[path = "../../core/tests/support/resume.rs"]
mod resume;

use hardsoft_core::lattice::lattice_start;
use hardsoft_core::{theory, Checkpoint, Dec, Enc, Engine, Target};
use hardsoft_ed::{EdConfig, EdCounters, EdEngine, Strategy};
use resume::{advance_both, snapshot};

/// The engine's figures in a run's summary and series, as bits: kinetic
/// energy, momentum, virial, counters, per-particle collision counts.
fn summary<const D: usize>(e: &EdEngine<D>) -> (u64, Vec<u64>, u64, EdCounters, Vec<u64>) {
    let p = e.momentum().iter().map(|x| x.to_bits()).collect();
    (e.kinetic_energy().to_bits(), p, e.virial().to_bits(), e.counters(), e.particle_collisions())
}

fn check<const D: usize>(n: usize, nu: f64, config: EdConfig, free_times: f64) {
    let state = lattice_start::<D>(n, nu, 9);
    let t_end = free_times * theory::enskog_time(D, nu, 1.0, 1.0, 1.0);
    let mut whole = EdEngine::<D>::new(&state, config).unwrap();
    let resumed = EdEngine::<D>::new(&state, config).unwrap();
    let resumed = advance_both(&mut whole, resumed, Target::Time(t_end), 1, |chunk| chunk * 2 + 3);
    assert!(whole.collisions() > 2 * n as u64, "the run must collide");
    if config.contact_time > 0.0 {
        assert!(whole.counters().tc_elastic > 0, "the TC rule must act");
    }
    assert_eq!(resumed.virial().to_bits(), whole.virial().to_bits());
    // The figures a run's summary takes from the engine, to the bit.
    assert_eq!(summary(&resumed), summary(&whole), "{D}D N = {n}: the summary figures differ");
    let c = whole.collisions() + n as u64;
    let resumed = advance_both(&mut whole, resumed, Target::Collisions(c), 11, |chunk| chunk);
    assert_eq!(resumed.state().positions, whole.state().positions);
}

#[test]
fn a_resumed_3d_gas_with_the_tc_rule_takes_the_same_events() {
    let tc = 0.3 * theory::enskog_time(3, 0.25, 1.0, 1.0, 1.0);
    check::<3>(2000, 0.25, EdConfig { restitution: 0.6, contact_time: tc, contact_stats: None }, 20.0);
}

#[test]
fn a_resumed_2d_gas_takes_the_same_events() {
    check::<2>(1000, 0.5, EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None }, 20.0);
}

#[test]
fn a_resumed_one_cell_box_takes_the_same_events() {
    // Fewer than four cells per side: the rescan events of a one-cell box.
    check::<3>(8, 0.1, EdConfig { restitution: 0.9, contact_time: 0.01, contact_stats: None }, 200.0);
}

#[test]
fn a_resumed_dense_gas_with_neighbour_lists_takes_the_same_events() {
    // Lists, their rebuilds and the re-sorting (every 4 collisions per
    // particle) all fall between stops.
    let state = lattice_start::<3>(1000, 0.45, 9);
    let config = EdConfig { restitution: 0.9, contact_time: 0.0, contact_stats: None };
    assert_eq!(EdEngine::<3>::new(&state, config).unwrap().strategy(), Strategy::NeighbourLists);
    check::<3>(1000, 0.45, config, 20.0);
}

#[test]
fn a_damaged_snapshot_is_refused() {
    let state = lattice_start::<3>(100, 0.2, 2);
    let mut ed =
        EdEngine::<3>::new(&state, EdConfig { restitution: 0.9, contact_time: 0.0, contact_stats: None }).unwrap();
    ed.advance(Target::Collisions(500)).unwrap();
    let file = snapshot(&ed);
    assert!(Dec::unseal(&file[..file.len() - 1]).is_err(), "truncated");
    let mut bad = file.clone();
    bad[file.len() / 2] ^= 4;
    assert!(Dec::unseal(&bad).is_err(), "corrupted");
    // A consistent frame around the wrong content is refused by the engine.
    let mut e = Enc::new();
    e.str("ed");
    e.usize(3);
    e.f64(10.0);
    let sealed = e.seal();
    let mut d = Dec::unseal(&sealed).unwrap();
    assert!(EdEngine::<3>::load(&mut d).is_err());
    // So is another engine's snapshot.
    let mut e = Enc::new();
    e.str("md");
    e.usize(3);
    let sealed = e.seal();
    let err = EdEngine::<3>::load(&mut Dec::unseal(&sealed).unwrap()).err().unwrap().to_string();
    assert!(err.contains("`md` engine"), "{err}");
}

/// The sums over particles (kinetic energy, momentum) do not depend on the
/// engine's own particle order, which its re-sorts change: an engine that
/// has re-sorted many times and one built afresh from its state (sorted
/// once) give the same bits, and those of the state's own sums. (Summed in
/// the engine's order, the kinetic energy here differed by 2 ulp.)
#[test]
fn sums_over_particles_do_not_depend_on_the_engines_order() {
    for (nu, config) in [
        (0.25, EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None }),
        (0.45, EdConfig { restitution: 0.8, contact_time: 1e-3, contact_stats: None }),
    ] {
        let state = lattice_start::<3>(1000, nu, 4);
        let mut ed = EdEngine::<3>::new(&state, config).unwrap();
        // 40 collisions per particle: past several re-sorts.
        ed.advance(Target::Collisions(20_000)).unwrap();
        let s = ed.state();
        let fresh = EdEngine::<3>::new(&s, config).unwrap();
        let bits = |p: hardsoft_core::Vector<3>| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for e in [&ed, &fresh] {
            assert_eq!(e.kinetic_energy().to_bits(), s.kinetic_energy().to_bits(), "nu = {nu}");
            assert_eq!(bits(e.momentum()), bits(s.momentum()), "nu = {nu}");
        }
        // The velocities in another order sum differently: the test can fail.
        let mut reversed = s.clone();
        reversed.velocities.reverse();
        assert_ne!(bits(reversed.momentum()), bits(s.momentum()), "nu = {nu}");
    }
}

#[test]
fn a_resumed_gas_keeps_its_contact_statistics() {
    // The snapshots compared by `advance_both` hold the histogram; the
    // elastic case keeps the collision times for the statistics alone.
    let tc = 0.3 * theory::enskog_time(3, 0.25, 1.0, 1.0, 1.0);
    for config in [
        EdConfig { restitution: 0.6, contact_time: tc, contact_stats: Some(tc) },
        EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: Some(tc) },
    ] {
        let state = lattice_start::<3>(500, 0.25, 9);
        let mut whole = EdEngine::<3>::new(&state, config).unwrap();
        let resumed = EdEngine::<3>::new(&state, config).unwrap();
        let resumed = advance_both(&mut whole, resumed, Target::Collisions(5000), 7, |chunk| chunk * 3 + 1);
        let h = resumed.intercollision_times().expect("kept");
        assert_eq!(Some(h), whole.intercollision_times());
        assert!(h.count() > 5000, "{config:?}: {} intervals", h.count());
    }
}
