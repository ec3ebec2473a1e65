//! The contact statistics of `[observe] contacts`: they change no bit of
//! the run whatever the threads, and in a dilute, nearly elastic gas a
//! contact lasts `t_c`.

use hardsoft_core::lattice::lattice_start;
use hardsoft_core::{theory, Engine, Target, TimeHistogram};
use hardsoft_md::{MdConfig, MdEngine};

/// Everything a run reports of the engine, as bits.
fn bits<const D: usize>(md: &MdEngine<D>) -> Vec<u64> {
    let vectors = md.positions().iter().chain(md.velocities()).chain(md.forces());
    let mut out: Vec<u64> = vectors.flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>()).collect();
    out.extend([md.kinetic_energy(), md.elastic_energy(), md.multi_contact_fraction()].map(f64::to_bits));
    out.extend([md.collisions(), md.steps(), md.neighbour_rebuilds()]);
    out.extend(md.particle_collisions());
    out
}

/// Unclamped, `spc` steps per contact.
fn config(tc: f64, r: f64, spc: f64, contact_stats: bool) -> MdConfig {
    MdConfig { contact_time: tc, restitution: r, dt: tc / spc, clamp: false, max_overlap: 0.5, contact_stats }
}

/// Durations and times between openings.
type Times = Option<(TimeHistogram, TimeHistogram)>;

/// The run's bits, its contact times, contact numbers, and particles in
/// two or more contacts by `multi_contact_fraction`.
fn run(threads: usize, stats: bool) -> (Vec<u64>, Times, [u64; 4], u64) {
    // Hot and soft enough for multi-particle contacts and rebuilds, and
    // large enough for several blocks of pairs in the parallel search.
    let (n, nu) = (4000, 0.3);
    let state = lattice_start::<3>(n, nu, 21);
    let tc = 0.3 * theory::enskog_time(3, nu, 1.0, 1.0, 1.0);
    let config = config(tc, 0.7, 30.0, stats);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut md = MdEngine::new(&state, config).unwrap();
        md.advance(Target::Time(3.0 * theory::enskog_time(3, nu, 1.0, 1.0, 1.0))).unwrap();
        let times = md.contact_times().map(|(a, b)| (a.clone(), b.clone()));
        (bits(&md), times, md.contact_numbers(), (md.multi_contact_fraction() * n as f64).round() as u64)
    })
}

#[test]
fn the_statistics_change_no_bit_of_the_run_on_any_threads() {
    let (off, none, ..) = run(1, false);
    assert!(none.is_none());
    let (on, times, numbers, multi) = run(1, true);
    assert_eq!(off, on, "statistics on changed the run");
    let (durations, openings) = times.clone().unwrap();
    assert!(durations.count() > 1000 && openings.count() > 1000);
    assert_eq!(numbers.iter().sum::<u64>(), 4000);
    assert_eq!(numbers[2] + numbers[3], multi, "≥ 2 contacts is multi_contact_fraction");
    let (on2, times2, numbers2, _) = run(2, true);
    assert_eq!((on2, times2, numbers2), (on, times, numbers), "2 threads differ from 1");
}

#[test]
fn a_binary_contact_lasts_t_c_to_within_a_step() {
    // Dilute (ν = 0.05) and nearly elastic (r = 0.99) with t_c = 0.05 t_E:
    // contacts of three are rare (the chance a third particle arrives
    // within t_c is about t_c/t_E), so almost every contact is binary and
    // lasts t_c. With t_c/50 steps a contact is measured to within one
    // step, 2 % of t_c, inside the bin centred on 1 t_c (±12 %).
    let (n, nu) = (2000, 0.05);
    let state = lattice_start::<3>(n, nu, 7);
    let t_e = theory::enskog_time(3, nu, 1.0, 1.0, 1.0);
    let tc = 0.05 * t_e;
    let config = config(tc, 0.99, 50.0, true);
    let mut md = MdEngine::new(&state, config).unwrap();
    md.advance(Target::Time(5.0 * t_e)).unwrap();
    let (durations, openings) = md.contact_times().unwrap();
    let total = durations.count();
    assert!(total > 2000, "{total} contacts");
    // The bin holding the median.
    let mut below = 0;
    let (lo, hi, k) = durations
        .bins()
        .find(|&(_, _, k)| {
            below += k;
            2 * below >= total
        })
        .unwrap();
    println!(
        "{total} contacts, median bin [{lo:.4}, {hi:.4}) with {k}; mean {:?}; long {}",
        durations.mean(),
        durations.long
    );
    assert!(lo < 1.0 && 1.0 < hi, "median bin [{lo}, {hi})");
    // Most in it, not all: the normal turns during an oblique contact and
    // the pair's angular momentum pushes it apart (a centrifugal term in
    // the normal equation), so grazing contacts end before t_c; and a few
    // have a third particle in them. Measured: 89 % in the bin, mean
    // 0.955 t_c, 0.8 % longer than 1.1 t_c.
    assert!(k as f64 > 0.8 * total as f64, "{k} of {total} in the median bin");
    let mean = durations.mean().unwrap();
    assert!(mean > 0.9 && mean < 1.02, "mean duration {mean} t_c");
    assert!((durations.long as f64) < 0.05 * total as f64, "{} of {total} longer than 1.1 t_c", durations.long);
    // The time between openings is ED's free time: over a window T = 5 t_E
    // its mean is (T − 2 t_f)/(T/t_E − 1) (tests/contact_stats.rs of the ED
    // engine), 15 t_c for t_f = t_E = 20 t_c, and below 20 t_c for any t_f > t_E/2.
    let between = openings.mean().unwrap();
    println!("mean time between openings {between:.3} t_c");
    assert!(between > 12.0 && between < 20.6, "{between}");
}
