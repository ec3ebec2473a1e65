//! Elastic soft spheres conserve kinetic plus elastic energy up to the
//! integrator's error (checked at r = 1, 3D, N = 2197, ν = 0.25, τ_c0 = 0.01).
//!
//! What the error is. Velocity Verlet is symplectic, but the contact force
//! has a kink at δ = 0, so each contact that opens or closes inside a step
//! changes the energy by O((ω0 dt)²) with a sign set by where in the step
//! it happens (head-on contacts of exactly integer steps per contact cancel
//! entry against exit and do better, `tests/binary.rs`). In a gas those
//! changes add up as a random walk with no mean. So the test measures the
//! rms energy change per window of N/8 collisions at three steps, takes the
//! order from it, and bounds the drift over the run by 5 standard
//! deviations of that walk.
//!
//! Cost: 20 collisions per particle at 25, 50 and 100 steps per contact,
//! and the full 100 at the default 50 only (about 2 + 16 + 6 s in release
//! mode on the 2-core test machine).

use hardsoft_core::{theory, Engine, State};
use hardsoft_md::{MdConfig, MdEngine};

const N: usize = 2197;
const NU: f64 = 0.25;

fn start() -> State<3> {
    hardsoft_core::lattice::lattice_start(N, NU, 7)
}

struct Drift {
    /// rms relative energy change per window of N/8 collisions.
    window_rms: f64,
    windows: usize,
    /// Largest |E(t)/E(0) − 1| seen (sampled every 5 steps).
    max_drift: f64,
    /// Largest drift within the first 20 collisions per particle.
    max_drift_20: f64,
    atom_steps_per_second: f64,
}

fn run(steps_per_contact: f64, collisions_per_particle: u64) -> Drift {
    let tc = 0.01 * theory::enskog_time(3, NU, 1.0, 1.0, 1.0);
    let config = MdConfig {
        contact_time: tc,
        restitution: 1.0,
        dt: tc / steps_per_contact,
        clamp: false,
        max_overlap: 0.5,
        contact_stats: false,
    };
    let mut md = MdEngine::new(&start(), config).unwrap();
    let e0 = md.total_energy();
    let window = (N / 8) as u64;
    // The first two windows melt the lattice; the walk is measured after.
    let mut next = 2 * window;
    let (mut last, mut sq, mut windows) = (e0, 0.0, 0usize);
    let (mut max_drift, mut max_drift_20) = (0.0f64, 0.0f64);
    let clock = std::time::Instant::now();
    while md.collisions() < collisions_per_particle * N as u64 / 2 {
        md.step().unwrap();
        if md.steps() % 5 == 0 {
            max_drift = max_drift.max((md.total_energy() / e0 - 1.0).abs());
        }
        if md.collisions() >= next {
            let e = md.total_energy();
            if next > 2 * window && md.collisions() <= 20 * N as u64 / 2 {
                sq += ((e - last) / e0).powi(2);
                windows += 1;
            }
            if md.collisions() <= 20 * N as u64 / 2 {
                max_drift_20 = max_drift;
            }
            last = e;
            next += window;
        }
    }
    let secs = clock.elapsed().as_secs_f64();
    Drift {
        window_rms: (sq / windows as f64).sqrt(),
        windows,
        max_drift,
        max_drift_20,
        atom_steps_per_second: N as f64 * md.steps() as f64 / secs,
    }
}

#[test]
fn total_energy_error_falls_at_second_order_and_stays_bounded() {
    let spcs = [25.0, 50.0, 100.0];
    let runs: Vec<Drift> = spcs.iter().map(|&s| run(s, if s == 50.0 { 100 } else { 20 })).collect();
    for (s, d) in spcs.iter().zip(&runs) {
        println!(
            "{s:>5} steps per contact: rms change per N/8 collisions {:.3e} ({} windows), max |ΔE/E| over 20 \
             collisions per particle {:.3e}, over the run {:.3e}; {:.2e} atom-steps/s",
            d.window_rms, d.windows, d.max_drift_20, d.max_drift, d.atom_steps_per_second
        );
    }
    // Order: least-squares slope of log(rms) against log(dt). Measured here
    // 1.85 (the kink errors are O(dt²) per contact). With ~78 windows the
    // rms carries ~8 % statistical error, ±0.1 on the slope over a factor
    // 4 in dt; 1.6–2.4 says "second order" and fails a first-order error.
    let xs: Vec<f64> = spcs.iter().map(|s| (1.0 / s).ln()).collect();
    let ys: Vec<f64> = runs.iter().map(|d| d.window_rms.ln()).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / 3.0, ys.iter().sum::<f64>() / 3.0);
    let order = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    println!("observed order of the energy error: {order:.3}");
    assert!((1.6..2.4).contains(&order), "order {order}");
    // Bound: a walk of M windows of rms σ_w stays within 5 σ_w √M except
    // with probability below 1e-5 (reflection principle), so any secular
    // drift or a blow-up would cross it. It falls with dt as σ_w does.
    // 20 collisions per particle are 10 N collisions: 80 windows of N/8.
    for (s, d) in spcs.iter().zip(&runs) {
        let bound_20 = 5.0 * d.window_rms * (80.0f64).sqrt();
        assert!(d.max_drift_20 < bound_20, "{s}: {} ≥ {bound_20}", d.max_drift_20);
    }
    let d50 = &runs[1];
    let bound_100 = 5.0 * d50.window_rms * (400.0f64).sqrt();
    println!("100 collisions per particle at t_c/50: max |ΔE/E| {:.3e} < bound {bound_100:.3e}", d50.max_drift);
    assert!(d50.max_drift < bound_100);
}
