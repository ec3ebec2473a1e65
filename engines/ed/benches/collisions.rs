//! Collisions per CPU second of the ED engine on a prepared gas.
//!
//! ```sh
//! cargo bench -p hardsoft-ed --bench collisions -- N NU COLLISIONS [options]
//! cargo bench -p hardsoft-ed --bench collisions -- 8788 0.25 5000000
//! cargo bench -p hardsoft-ed --bench collisions -- 8000 0.25 0 --restitution 0.99 --tau-c0 0.01 --tau 100
//! ```
//!
//! Options: `--dim D` (3), `--restitution r` (1), `--tau-c0 x` (0),
//! `--thermalize c` (elastic collisions per particle before the timed part,
//! 20), `--seed s` (1), `--strategy cells|lists` (the engine's choice), `--tau T` (a cooling run to scaled time `T` instead of
//! a fixed number of collisions; rates are reported per tenth of the run).
//! The state is prepared and thermalized outside the timed part; one JSON
//! object goes to stdout. CPU time is the process's own (from
//! `/proc/self/schedstat`), so other load on the machine does not count.

use hardsoft_core::theory::time_from_scaled;
use hardsoft_core::{Engine, Scene, Target};
use hardsoft_ed::{init::initial_state, EdConfig, EdEngine, Strategy};
use std::time::Instant;

/// CPU time of this process in seconds (on-CPU nanoseconds).
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/schedstat").expect("/proc/self/schedstat");
    s.split_whitespace().next().unwrap().parse::<f64>().unwrap() * 1e-9
}

/// Peak resident set size in bytes (`VmHWM`).
fn peak_rss_bytes() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

struct Args {
    dim: usize,
    n: usize,
    nu: f64,
    collisions: u64,
    restitution: f64,
    tau_c0: f64,
    thermalize: f64,
    seed: u64,
    tau: Option<f64>,
    strategy: Option<Strategy>,
}

fn parse() -> Args {
    // `cargo bench` passes `--bench`; skip flags we do not know.
    let raw: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let mut pos = Vec::new();
    let mut a = Args {
        dim: 3,
        n: 8788,
        nu: 0.25,
        collisions: 2_000_000,
        restitution: 1.0,
        tau_c0: 0.0,
        thermalize: 20.0,
        seed: 1,
        tau: None,
        strategy: None,
    };
    let mut it = raw.into_iter();
    while let Some(x) = it.next() {
        let mut val = || it.next().unwrap_or_else(|| panic!("{x} needs a value"));
        match x.as_str() {
            "--dim" => a.dim = val().parse().unwrap(),
            "--restitution" => a.restitution = val().parse().unwrap(),
            "--tau-c0" => a.tau_c0 = val().parse().unwrap(),
            "--thermalize" => a.thermalize = val().parse().unwrap(),
            "--seed" => a.seed = val().parse().unwrap(),
            "--tau" => a.tau = Some(val().parse().unwrap()),
            "--strategy" => {
                a.strategy = Some(match val().as_str() {
                    "cells" => Strategy::Cells,
                    "lists" => Strategy::NeighbourLists,
                    s => panic!("--strategy cells|lists, not {s}"),
                })
            }
            _ => pos.push(x),
        }
    }
    if let Some(v) = pos.first() {
        a.n = v.parse().unwrap();
    }
    if let Some(v) = pos.get(1) {
        a.nu = v.parse().unwrap();
    }
    if let Some(v) = pos.get(2) {
        a.collisions = v.parse().unwrap();
    }
    a
}

fn run<const D: usize>(a: &Args) {
    let scene = Scene::from_toml(&format!(
        "dim = {D}\nparticles = {}\nvolume_fraction = {}\nrestitution = {}\nseed = {}\n\
         [init]\nthermalize_collisions = {}\n[stop]\ncollisions = 1\n{}",
        a.n,
        a.nu,
        a.restitution,
        a.seed,
        a.thermalize,
        if a.tau_c0 > 0.0 { format!("[ed]\ntau_c0 = {}\n", a.tau_c0) } else { String::new() }
    ))
    .unwrap();
    let prep = Instant::now();
    let (s0, _) = initial_state::<D>(&scene.init_config(), &mut |_, _| true).unwrap();
    let prep_s = prep.elapsed().as_secs_f64();
    let config = EdConfig { restitution: a.restitution, contact_time: scene.ed_contact_time(), contact_stats: None };
    let k0 = s0.kinetic_energy();
    let mut ed = EdEngine::new(&s0, config).unwrap();
    drop(s0);
    if let Some(s) = a.strategy {
        ed.set_strategy(s);
    }
    let (w0, c0) = (Instant::now(), cpu_seconds());
    let mut tenths = Vec::new();
    match a.tau {
        None => ed.advance(Target::Collisions(a.collisions)).unwrap(),
        Some(tau) => {
            let te = scene.enskog_time0();
            for k in 1..=10 {
                let (cpu, col) = (cpu_seconds(), ed.collisions());
                let t = time_from_scaled(D, a.restitution, te, tau * k as f64 / 10.0);
                ed.advance(Target::Time(t)).unwrap();
                let (dc, ds) = (ed.collisions() - col, cpu_seconds() - cpu);
                tenths.push(format!("{:.0}", dc as f64 / ds));
                eprintln!("tenth {k}: {dc} collisions in {ds:.3} s CPU: {:.0}/s", dc as f64 / ds);
            }
        }
    }
    let (wall, cpu) = (w0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    let c = ed.collisions();
    let counters = ed.counters();
    let rss = peak_rss_bytes();
    println!(
        "{{\"engine\": \"hardsoft-ed\", \"dim\": {D}, \"n\": {}, \"nu\": {}, \"restitution\": {}, \"tau_c0\": {}, \
         \"collisions\": {c}, \"wall_s\": {wall:.3}, \"cpu_s\": {cpu:.3}, \"collisions_per_cpu_s\": {:.0}, \
         \"strategy\": \"{:?}\", \"crossings_or_rebuilds\": {}, \"stale\": {}, \"energy_ratio\": {:.6e}, \"prepare_s\": {prep_s:.2}, \
         \"peak_rss_bytes\": {rss}, \"bytes_per_particle\": {:.1}, \"rate_per_tenth\": [{}]}}",
        a.n,
        a.nu,
        a.restitution,
        a.tau_c0,
        c as f64 / cpu,
        ed.strategy(),
        counters.crossings,
        counters.stale,
        ed.kinetic_energy() / k0,
        rss as f64 / a.n as f64,
        tenths.join(", "),
    );
}

fn main() {
    let a = parse();
    match a.dim {
        2 => run::<2>(&a),
        3 => run::<3>(&a),
        d => panic!("dim {d}"),
    }
}
