//! Elastic invariants over a long run (an acceptance gate of the engine).
mod common;
use hardsoft_core::{Engine, Target};
use hardsoft_ed::{EdConfig, EdEngine};

#[test]
fn elastic_run_conserves_energy_momentum_and_never_overlaps() {
    let scene = common::scene(3, 1000, 0.25, 1.0, 3, 10.0);
    let s0 = common::start::<3>(&scene);
    let k0 = s0.kinetic_energy();
    let mut ed = EdEngine::new(&s0, EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None }).unwrap();
    let mut worst_overlap = f64::NEG_INFINITY;
    let mut worst_energy: f64 = 0.0;
    let mut worst_momentum: f64 = 0.0;
    for k in 1..=100u64 {
        ed.advance(Target::Collisions(10_000 * k)).unwrap();
        worst_overlap = worst_overlap.max(ed.max_overlap());
        worst_energy = worst_energy.max((ed.kinetic_energy() / k0 - 1.0).abs());
        worst_momentum = worst_momentum.max(ed.momentum().norm() / 1000.0);
    }
    assert_eq!(ed.collisions(), 1_000_000);
    println!("energy {worst_energy:.2e}, momentum/N {worst_momentum:.2e}, overlap {worst_overlap:.2e} sigma");
    // Each collision conserves energy up to a few ulp; 1e6 collisions give a
    // random walk of order 1e-13, far inside 1e-10.
    assert!(worst_energy < 1e-10, "energy drift {worst_energy}");
    // Momentum: each collision adds and subtracts the same dv (round-off 1e-16).
    assert!(worst_momentum < 1e-12, "momentum {worst_momentum}");
    // Contacts are resolved at σ to round-off; 1e-9 σ would mean a missed event.
    assert!(worst_overlap < 1e-9, "overlap {worst_overlap}");
}
