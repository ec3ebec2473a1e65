// temporary: fingerprint of trajectories, to compare code versions
use hardsoft_core::{lattice::lattice_start, theory, Engine, Target};
use hardsoft_md::{MdConfig, MdEngine};
fn fp<const D: usize>(n: usize, nu: f64, r: f64, tau: f64, spc: f64, t: f64) -> String {
    let state = lattice_start::<D>(n, nu, 3);
    let tc = tau * theory::enskog_time(D, nu, 1.0, 1.0, 1.0);
    let cfg = MdConfig { contact_time: tc, restitution: r, dt: tc / spc, clamp: false, max_overlap: 0.5 };
    let mut md = MdEngine::new(&state, cfg).unwrap();
    md.advance(Target::Time(t)).unwrap();
    let mut h: u64 = 1469598103934665603;
    for x in md.positions().iter().chain(md.velocities()).chain(md.forces()) {
        for c in x.iter() {
            h = (h ^ c.to_bits()).wrapping_mul(1099511628211);
        }
    }
    format!(
        "{D}D n={n} steps={} rebuilds={} coll={} ke={:e} el={:e} hash={h:016x}\n",
        md.steps(),
        md.neighbour_rebuilds(),
        md.collisions(),
        md.kinetic_energy(),
        md.elastic_energy()
    )
}
#[test]
fn fingerprint() {
    let mut s = String::new();
    s += &fp::<3>(2197, 0.25, 0.9, 0.01, 50.0, 0.3);
    s += &fp::<3>(40000, 0.25, 0.9, 0.01, 50.0, 0.05);
    s += &fp::<3>(5000, 0.4, 0.7, 0.3, 30.0, 0.5);
    s += &fp::<2>(20000, 0.3, 0.8, 0.2, 50.0, 0.5);
    std::fs::write(std::env::var("FP_OUT").unwrap(), s).unwrap();
}
