//! An engine advanced to a time in many uneven pieces is the engine
//! advanced there in one call, to the bit: where a caller stops (a
//! sample time, a Python `advance(t)`, a progress poll) must not steer the
//! trajectory. A stale event's reprediction once scanned from the time of
//! the last stop instead of the event's own, which gave round-off
//! differences that grew into other collisions.

use hardsoft_core::lattice::lattice_start;
use hardsoft_core::{theory, Checkpoint, Engine, Target};
use hardsoft_ed::{EdConfig, EdEngine, Strategy};

/// `pieces` stop times from `t_end / 10^4` to `t_end`, log-spaced and
/// jittered so that no two gaps are alike.
fn stops(t_end: f64, pieces: usize) -> Vec<f64> {
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut out: Vec<f64> = (0..pieces)
        .map(|k| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let jitter = (x >> 11) as f64 / (1u64 << 53) as f64;
            let f = (k as f64 + jitter) / pieces as f64;
            t_end * 10f64.powf(-4.0 * (1.0 - f))
        })
        .collect();
    out.push(t_end);
    out
}

fn check<const D: usize>(n: usize, nu: f64, config: EdConfig, free_times: f64, strategy: Strategy) {
    let state = lattice_start::<D>(n, nu, 11);
    let t_end = free_times * theory::enskog_time(D, nu, 1.0, 1.0, 1.0);
    let mut whole = EdEngine::<D>::new(&state, config).unwrap();
    assert_eq!(whole.strategy(), strategy);
    let mut pieces = EdEngine::<D>::new(&state, config).unwrap();
    whole.advance(Target::Time(t_end)).unwrap();
    for t in stops(t_end, 40) {
        pieces.advance(Target::Time(t)).unwrap();
    }
    assert!(whole.counters().stale > 0, "the run must have stale events");
    assert_eq!(pieces.collisions(), whole.collisions(), "{D}D N = {n}: the collision counts differ");
    assert_eq!(pieces.counters(), whole.counters());
    assert!(pieces.state().positions == whole.state().positions, "{D}D N = {n}: the positions differ");
    assert!(pieces.sealed() == whole.sealed(), "{D}D N = {n}: the engines differ");
}

#[test]
fn a_3d_gas_with_the_tc_rule_stopped_anywhere_takes_the_same_events() {
    let tc = 0.1 * theory::enskog_time(3, 0.25, 1.0, 1.0, 1.0);
    check::<3>(4000, 0.25, EdConfig { restitution: 0.9, contact_time: tc, contact_stats: None }, 40.0, Strategy::Cells);
}

#[test]
fn a_2d_gas_stopped_anywhere_takes_the_same_events() {
    check::<2>(
        2000,
        0.25,
        EdConfig { restitution: 0.95, contact_time: 0.0, contact_stats: None },
        40.0,
        Strategy::Cells,
    );
}

#[test]
fn a_dense_gas_with_neighbour_lists_stopped_anywhere_takes_the_same_events() {
    let config = EdConfig { restitution: 0.9, contact_time: 0.0, contact_stats: None };
    check::<3>(1000, 0.45, config, 40.0, Strategy::NeighbourLists);
}
