//! Atom-steps per second of the soft-sphere engine on the scene
//! docs/physics.md quotes for LAMMPS (`gran/hooke`: 4.4e7 at N = 2197,
//! 2.4–3.0e7 at N = 32768–64000, 3D, ν = 0.25, dt = t_c/50):
//!
//! `cargo bench -p hardsoft-md --bench throughput -- [N [tau_c0 [steps [skin|auto [threads]]]]]
//!  [--restitution R] [--state FILE]`
//!
//! Defaults: N = 2197, τ_c(0) = 0.01, 20000 steps, adaptive skin, one
//! thread, r = 1. The run is on a rayon pool of `threads` threads. Without
//! `--state` the lattice start is melted first (about two collisions per
//! particle, untimed); with `--state` (a `hardsoft init` file, the same as
//! `hardsoft export lammps` writes for LAMMPS) the steps are timed from that
//! state, as LAMMPS' "Loop time" is.

use hardsoft_core::{lattice, theory, Engine, State, Target};
use hardsoft_md::{MdConfig, MdEngine};
use std::time::Instant;

fn main() {
    let mut positional = Vec::new();
    let mut restitution = 1.0;
    let mut state_file: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--restitution" => restitution = args.next().and_then(|r| r.parse().ok()).expect("--restitution R"),
            "--state" => state_file = Some(args.next().expect("--state FILE")),
            // cargo bench passes --bench; other flags are not ours.
            _ if a.starts_with('-') => {}
            _ => positional.push(a),
        }
    }
    let n: usize = positional.first().and_then(|a| a.parse().ok()).unwrap_or(2197);
    let tau_c0: f64 = positional.get(1).and_then(|a| a.parse().ok()).unwrap_or(0.01);
    let steps: u64 = positional.get(2).and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let skin: Option<f64> = positional.get(3).and_then(|a| a.parse().ok());
    let threads: usize = positional.get(4).and_then(|a| a.parse().ok()).unwrap_or(1);
    let nu = 0.25;
    let state: State<3> = match &state_file {
        Some(path) => State::read(std::path::Path::new(path)).expect("state file"),
        None => lattice::lattice_start::<3>(n, nu, 1),
    };
    let (n, nu) = (state.len(), state.volume_fraction());
    let tc = tau_c0 * theory::enskog_time(3, nu, 1.0, 1.0, 1.0);
    let config =
        MdConfig { contact_time: tc, restitution, dt: tc / 50.0, clamp: false, max_overlap: 0.5, contact_stats: false };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    pool.install(|| {
        let mut md = match skin {
            Some(s) => MdEngine::with_skin(&state, config, s),
            None => MdEngine::new(&state, config),
        }
        .expect("engine");
        if state_file.is_none() {
            md.advance(Target::Collisions(n as u64)).expect("warm-up");
        }
        let (s0, r0) = (md.steps(), md.neighbour_rebuilds());
        let (start, cpu0) = (Instant::now(), cpu_seconds());
        for _ in 0..steps {
            md.step().expect("step");
        }
        let secs = start.elapsed().as_secs_f64();
        let cpu = cpu_seconds().zip(cpu0).map(|(a, b)| a - b);
        let hwm = vm_kib("VmHWM:").unwrap_or(0) * 1024;
        println!(
            "N = {n}, nu = {nu:.4}, tau_c0 = {tau_c0}, r = {restitution}, dt = t_c/50, {threads} thread(s): \
             {:.3e} atom-steps/s, {} atom-steps per CPU second ({} steps in {secs:.3} s wall, {} s CPU, {} rebuilds, {:.4} contacts per particle, skin now \
             {:.3}, {} listed pairs); engine heap {:.1} bytes per particle, process peak RSS {:.1} bytes per \
             particle",
            n as f64 * steps as f64 / secs,
            cpu.map_or("?".into(), |c| format!("{:.3e}", n as f64 * steps as f64 / c)),
            md.steps() - s0,
            cpu.map_or("?".into(), |c| format!("{c:.2}")),
            md.neighbour_rebuilds() - r0,
            md.contacts_per_particle(),
            md.skin(),
            md.listed_pairs(),
            md.heap_bytes() as f64 / n as f64,
            hwm as f64 / n as f64
        );
    });
}

/// A `/proc/self/status` field in KiB (Linux).
fn vm_kib(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// CPU time of the process (all threads, user + system) from
/// `/proc/self/stat`, in clock ticks of 1/100 s (Linux): on a loaded
/// machine this is the fair measure of one thread's work.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name in parentheses; utime, stime are 14, 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}
