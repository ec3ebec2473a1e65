//! The two partner searches (cells, neighbour lists) and the spatial
//! re-sorting: same physics, same numbers for the same start.
mod common;
use hardsoft_core::{Engine, State, Target};
use hardsoft_ed::{EdConfig, EdEngine, Strategy};

const ELASTIC: EdConfig = EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None };

fn engine(s0: &State<3>, strategy: Strategy) -> EdEngine<3> {
    let mut ed = EdEngine::new(s0, ELASTIC).unwrap();
    ed.set_strategy(strategy);
    assert_eq!(ed.strategy(), strategy);
    ed
}

#[test]
fn both_strategies_conserve_energy_and_never_overlap() {
    for nu in [0.25, 0.5] {
        let scene = common::scene(3, 1000, nu, 1.0, 4, 10.0);
        let s0 = common::start::<3>(&scene);
        let k0 = s0.kinetic_energy();
        for strategy in [Strategy::Cells, Strategy::NeighbourLists] {
            let mut ed = engine(&s0, strategy);
            for k in 1..=10u64 {
                ed.advance(Target::Collisions(20_000 * k)).unwrap();
                // Same bounds and reasons as the conservation test.
                let overlap = ed.max_overlap();
                assert!(overlap < 1e-9, "{strategy:?} nu={nu}: overlap {overlap}");
                let drift = (ed.kinetic_energy() / k0 - 1.0).abs();
                assert!(drift < 1e-10, "{strategy:?} nu={nu}: energy drift {drift}");
            }
            assert_eq!(ed.particle_collisions().iter().sum::<u64>(), 2 * 200_000);
        }
    }
}

#[test]
fn strategies_agree_over_a_short_run() {
    // Half a collision per particle: the two searches compute pair times
    // with different round-off (image shift per cell against minimum
    // image), which the chaos of the gas amplifies only over many
    // collisions; so the same collisions, and positions equal to round-off.
    let scene = common::scene(3, 2000, 0.3, 1.0, 6, 10.0);
    let s0 = common::start::<3>(&scene);
    let mut a = engine(&s0, Strategy::Cells);
    let mut b = engine(&s0, Strategy::NeighbourLists);
    for ed in [&mut a, &mut b] {
        ed.advance(Target::Collisions(500)).unwrap();
    }
    assert_eq!(a.particle_collisions(), b.particle_collisions());
    let (sa, sb) = (a.state(), b.state());
    for (xa, xb) in sa.positions.iter().zip(&sb.positions) {
        assert!(sa.pbox.minimum_image(xa - xb).norm() < 1e-9, "{xa:?} vs {xb:?}");
    }
    for (va, vb) in sa.velocities.iter().zip(&sb.velocities) {
        assert!((va - vb).norm() < 1e-9, "{va:?} vs {vb:?}");
    }
}

#[test]
fn same_start_same_numbers_through_re_sorting() {
    // 20 collisions per particle: past two re-sorts of the particle order.
    let scene = common::scene(3, 1000, 0.25, 1.0, 8, 10.0);
    let s0 = common::start::<3>(&scene);
    for strategy in [Strategy::Cells, Strategy::NeighbourLists] {
        let mut a = engine(&s0, strategy);
        let mut b = engine(&s0, strategy);
        a.advance(Target::Collisions(10_000)).unwrap();
        b.advance(Target::Collisions(10_000)).unwrap();
        let (sa, sb) = (a.state(), b.state());
        assert_eq!(sa.positions, sb.positions);
        assert_eq!(sa.velocities, sb.velocities);
        assert_eq!(a.particle_collisions(), b.particle_collisions());
        // The caller's order survives the re-sorting: each particle has
        // diffused about a diameter from its start (20 free paths of 0.23σ),
        // while shuffled ids would put it half a box (8σ) away on average.
        let moved = sa.positions.iter().zip(&s0.positions).map(|(x, x0)| sa.pbox.minimum_image(x - x0).norm());
        let mean = moved.sum::<f64>() / 1000.0;
        assert!(mean < 3.0, "mean displacement {mean}");
    }
}

/// The engine that takes the state (and gives it back) runs the same gas as
/// the one that copies it: same collisions, same numbers, and the state it
/// returns is the one `state()` shows.
#[test]
fn an_engine_taking_the_state_runs_the_same_gas() {
    for (nu, r, tc) in [(0.25, 1.0, 0.0), (0.5, 0.8, 1e-3)] {
        let scene = common::scene(3, 1000, nu, r, 9, 10.0);
        let s0 = common::start::<3>(&scene);
        let config = EdConfig { restitution: r, contact_time: tc, contact_stats: None };
        let mut a = EdEngine::new(&s0, config).unwrap();
        let mut b = EdEngine::from_state(s0.clone(), config).unwrap();
        a.advance(Target::Collisions(20_000)).unwrap();
        b.advance(Target::Collisions(20_000)).unwrap();
        assert_eq!(a.counters(), b.counters());
        assert_eq!(a.particle_collisions(), b.particle_collisions());
        assert_eq!(a.particle_collisions().iter().sum::<u64>(), 2 * 20_000);
        let (sa, sb) = (a.state(), b.into_state());
        assert_eq!(sa.positions, sb.positions);
        assert_eq!(sa.velocities, sb.velocities);
        assert_eq!((sa.time, sa.diameter), (sb.time, sb.diameter));
    }
}
