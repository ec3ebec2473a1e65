//! A checkpoint taken after any event and read back continues bit for bit
//! as the uninterrupted engine does (resumed runs must give byte-identical
//! data files), with the TC rule, in narrow boxes, and by
//! collision targets.

#[path = "../../core/tests/support/resume.rs"]
mod resume;

use hardsoft_core::lattice::lattice_start;
use hardsoft_core::{theory, Checkpoint, Dec, Enc, Engine, Target};
use hardsoft_ed::{EdConfig, EdEngine, Strategy};
use resume::{advance_both, snapshot};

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
    let c = whole.collisions() + n as u64;
    let resumed = advance_both(&mut whole, resumed, Target::Collisions(c), 11, |chunk| chunk);
    assert_eq!(resumed.state().positions, whole.state().positions);
}

#[test]
fn a_resumed_3d_gas_with_the_tc_rule_takes_the_same_events() {
    let tc = 0.3 * theory::enskog_time(3, 0.25, 1.0, 1.0, 1.0);
    check::<3>(2000, 0.25, EdConfig { restitution: 0.6, contact_time: tc }, 20.0);
}

#[test]
fn a_resumed_2d_gas_takes_the_same_events() {
    check::<2>(1000, 0.5, EdConfig { restitution: 1.0, contact_time: 0.0 }, 20.0);
}

#[test]
fn a_resumed_one_cell_box_takes_the_same_events() {
    // Fewer than four cells per side: the rescan events of a one-cell box.
    check::<3>(8, 0.1, EdConfig { restitution: 0.9, contact_time: 0.01 }, 200.0);
}

#[test]
fn a_resumed_dense_gas_with_neighbour_lists_takes_the_same_events() {
    // Lists, their rebuilds and the re-sorting (every 4 collisions per
    // particle) all fall between stops.
    let state = lattice_start::<3>(1000, 0.45, 9);
    let config = EdConfig { restitution: 0.9, contact_time: 0.0 };
    assert_eq!(EdEngine::<3>::new(&state, config).unwrap().strategy(), Strategy::NeighbourLists);
    check::<3>(1000, 0.45, config, 20.0);
}

#[test]
fn a_damaged_snapshot_is_refused() {
    let state = lattice_start::<3>(100, 0.2, 2);
    let mut ed = EdEngine::<3>::new(&state, EdConfig { restitution: 0.9, contact_time: 0.0 }).unwrap();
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
