//! Atom-steps per second of the soft-sphere engine on the scene physics.md
//! quotes for LAMMPS (`gran/hooke`: 4.4e7 at N = 2197, 3D, ν = 0.25,
//! dt = t_c/50): `cargo bench -p hardsoft-md [-- N tau_c0 steps]`.

use hardsoft_core::{lattice, theory, Engine, Target};
use hardsoft_md::{MdConfig, MdEngine};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let n: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(2197);
    let tau_c0: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(0.01);
    let steps: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let skin: Option<f64> = args.get(3).and_then(|a| a.parse().ok());
    let nu = 0.25;
    let state = lattice::lattice_start::<3>(n, nu, 1);
    let tc = tau_c0 * theory::enskog_time(3, nu, 1.0, 1.0, 1.0);
    let config = MdConfig { contact_time: tc, restitution: 1.0, dt: tc / 50.0, clamp: false, max_overlap: 0.5 };
    let mut md = match skin {
        Some(s) => MdEngine::with_skin(&state, config, s),
        None => MdEngine::new(&state, config),
    }
    .expect("engine");
    // Warm up until the lattice has melted (about two collisions per particle).
    md.advance(Target::Collisions(n as u64)).expect("warm-up");
    let (s0, r0) = (md.steps(), md.neighbour_rebuilds());
    let start = Instant::now();
    for _ in 0..steps {
        md.step().expect("step");
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "N = {n}, tau_c0 = {tau_c0}, dt = t_c/50: {:.3e} atom-steps/s ({} steps in {secs:.2} s, {} rebuilds, \
         {:.3} contacts per particle, skin now {:.3})",
        n as f64 * steps as f64 / secs,
        md.steps() - s0,
        md.neighbour_rebuilds() - r0,
        md.contacts_per_particle(),
        md.skin()
    );
}
