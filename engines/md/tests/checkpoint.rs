//! A checkpoint taken between any two steps and read back continues bit for
//! bit as the uninterrupted engine does, so that a resumed run gives
//! byte-identical data files.

#[path = "../../core/tests/support/resume.rs"]
mod resume;

use hardsoft_core::lattice::lattice_start;
use hardsoft_core::{theory, Checkpoint, Dec, Engine, Target};
use hardsoft_md::{MdConfig, MdEngine};
use resume::{advance_both, snapshot};

fn check<const D: usize>(n: usize, nu: f64, restitution: f64, clamp: bool, contact_stats: bool) {
    let state = lattice_start::<D>(n, nu, 5);
    let tc = 0.3 * theory::enskog_time(D, nu, 1.0, 1.0, 1.0);
    let config = MdConfig { contact_time: tc, restitution, dt: tc / 20.0, clamp, max_overlap: 0.5, contact_stats };
    let t_end = 8.0 * theory::enskog_time(D, nu, 1.0, 1.0, 1.0);
    let mut whole = MdEngine::<D>::new(&state, config).unwrap();
    // Interrupted at uneven step counts, each time through a file image.
    let resumed = MdEngine::<D>::new(&state, config).unwrap();
    let resumed = advance_both(&mut whole, resumed, Target::Time(t_end), 1, |chunk| chunk * 3 + 1);
    assert!(whole.neighbour_rebuilds() > 3 && whole.collisions() > n as u64, "the run must rebuild and collide");
    assert_eq!(resumed.steps(), whole.steps());
    assert_eq!(resumed.multi_contact_fraction().to_bits(), whole.multi_contact_fraction().to_bits());
    // The snapshots compared hold the contacts' opening steps and both
    // histograms of the contact statistics; they must have counted.
    assert_eq!(resumed.contact_times(), whole.contact_times());
    if let Some((durations, openings)) = resumed.contact_times() {
        assert!(durations.count() > n as u64 / 2 && openings.count() > n as u64 / 2);
    }
    // And the same by collision targets.
    let c = whole.collisions() + n as u64;
    advance_both(&mut whole, resumed, Target::Collisions(c), 7, |chunk| chunk);
}

#[test]
fn a_resumed_3d_gas_takes_the_same_steps() {
    check::<3>(1000, 0.3, 0.7, false, false);
}

#[test]
fn a_resumed_2d_gas_takes_the_same_steps() {
    check::<2>(800, 0.4, 0.5, true, false);
}

#[test]
fn a_snapshot_of_the_other_dimension_is_refused() {
    let state = lattice_start::<3>(64, 0.2, 1);
    let tc = 0.1;
    let config = MdConfig {
        contact_time: tc,
        restitution: 0.9,
        dt: tc / 20.0,
        clamp: false,
        max_overlap: 0.5,
        contact_stats: false,
    };
    let file = snapshot(&MdEngine::<3>::new(&state, config).unwrap());
    let mut d = Dec::unseal(&file).unwrap();
    assert!(MdEngine::<2>::load(&mut d).is_err());
}

#[test]
fn a_resumed_gas_keeps_its_contact_statistics() {
    check::<3>(500, 0.3, 0.7, false, true);
}
