//! The same state run on rayon pools of 1, 2 and 3 threads gives the same
//! bits: positions, velocities, forces, energies, contact counts, list
//! rebuilds (design.md, "Determinism"). A correctness test, not a timed one.
//!
//! The systems are large enough that every parallel path has several
//! blocks (particles, listed pairs, cells of the grid), and hot and soft
//! enough for many multi-particle contacts and list rebuilds.

use hardsoft_core::lattice::lattice_start;
use hardsoft_core::{theory, Engine, Target};
use hardsoft_md::{MdConfig, MdEngine};

/// Everything a run shows, as bits.
#[derive(Debug, PartialEq)]
struct Fingerprint {
    steps: u64,
    rebuilds: u64,
    listed_pairs: usize,
    cells: usize,
    collisions: u64,
    open_contacts: usize,
    particle_collisions: Vec<u64>,
    positions: Vec<u64>,
    velocities: Vec<u64>,
    forces: Vec<u64>,
    kinetic_energy: u64,
    elastic_energy: u64,
    multi_contact_fraction: u64,
    max_overlap: u64,
}

fn bits<const D: usize>(v: &[hardsoft_core::Vector<D>]) -> Vec<u64> {
    v.iter().flat_map(|x| x.iter().map(|c| c.to_bits()).collect::<Vec<_>>()).collect()
}

fn run<const D: usize>(threads: usize, n: usize, nu: f64, steps: u64) -> Fingerprint {
    let state = lattice_start::<D>(n, nu, 21);
    let tc = 0.3 * theory::enskog_time(D, nu, 1.0, 1.0, 1.0);
    let config = MdConfig {
        contact_time: tc,
        restitution: 0.7,
        dt: tc / 30.0,
        clamp: false,
        max_overlap: 0.5,
        contact_stats: false,
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut md = MdEngine::new(&state, config).unwrap();
        // Stepped, advanced by time and by collisions: all the same loop.
        for _ in 0..steps / 2 {
            md.step().unwrap();
        }
        md.advance(Target::Collisions(md.collisions() + n as u64 / 4)).unwrap();
        md.advance(Target::Time(md.time() + (steps / 2) as f64 * config.dt)).unwrap();
        Fingerprint {
            steps: md.steps(),
            rebuilds: md.neighbour_rebuilds(),
            listed_pairs: md.listed_pairs(),
            cells: md.cells_per_side().pow(D as u32),
            collisions: md.collisions(),
            open_contacts: md.open_contacts(),
            particle_collisions: md.particle_collisions(),
            positions: bits(md.positions()),
            velocities: bits(md.velocities()),
            forces: bits(md.forces()),
            kinetic_energy: md.kinetic_energy().to_bits(),
            elastic_energy: md.elastic_energy().to_bits(),
            multi_contact_fraction: md.multi_contact_fraction().to_bits(),
            max_overlap: md.max_overlap_run().to_bits(),
        }
    })
}

fn check<const D: usize>(n: usize, nu: f64, steps: u64) {
    let one = run::<D>(1, n, nu, steps);
    // The run must exercise what it checks: rebuilds, many contacts, a
    assert!(one.rebuilds > 5, "{D}D: {} rebuilds", one.rebuilds);
    assert!(one.collisions > n as u64 && one.open_contacts > 100, "{D}D: {} contacts", one.collisions);
    // list longer than several pair blocks (4096 pairs each), a grid of
    // several cell blocks (4096 cells each).
    assert!(one.listed_pairs > 3 * 4096, "{D}D: {} pairs", one.listed_pairs);
    assert!(one.cells > 3 * 4096, "{D}D: {} cells", one.cells);
    for threads in [2, 3] {
        let other = run::<D>(threads, n, nu, steps);
        assert!(one == other, "{D}D: {threads} threads differ from one");
    }
    println!(
        "{D}D N = {n}: {} steps, {} rebuilds, {} contacts begun, {} pairs listed: same bits on 1, 2, 3 threads",
        one.steps, one.rebuilds, one.collisions, one.listed_pairs
    );
}

#[test]
fn one_two_and_three_threads_give_the_same_bits() {
    check::<3>(20_000, 0.3, 400);
    check::<2>(20_000, 0.3, 400);
}
