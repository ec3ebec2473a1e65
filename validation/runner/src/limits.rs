//! Resource guards: before a run starts, its memory and wall
//! time are estimated from the scene; a run that cannot fit in the memory
//! this machine has, or that would take far longer than the scene's
//! `[limits] wall_minutes`, is refused with the estimate, instead of being
//! killed hours later or swapping the machine to a halt.
//!
//! The rates are this code's own, measured on the 2-core machine of the
//! project (`hardsoft bench`), and rounded down; the estimate is meant to be
//! right within a factor of about two, hence the factor three of the time
//! guard.

use anyhow::bail;
use hardsoft_core::scene::{EngineKind, StopAt};
use hardsoft_core::{theory, Scene};

/// ED binary collisions per second (bench: 3.4e5 at N = 8788, 3D elastic).
const ED_COLLISIONS_PER_S: f64 = 2.5e5;
/// MD atom-steps per second and thread (bench: 6–8e7 at N = 2197).
const MD_ATOM_STEPS_PER_S: f64 = 4e7;
/// LAMMPS / LIGGGHTS atom-steps per second, one process (docs/performance.md:
/// 2.3e7 for LAMMPS `gran/hooke` at N = 32768).
const REFERENCE_ATOM_STEPS_PER_S: f64 = 2e7;
/// Bytes per particle of one engine instance, with room (bench peak RSS:
/// ED about 1 kB per particle at N = 8788 including the program itself).
const ED_BYTES: f64 = 400.0;
const MD_BYTES: f64 = 800.0;
/// The state, its text (17 digits per coordinate) and the generator.
const STATE_BYTES: f64 = 600.0;
/// A run estimated at more than this many times its budget is refused.
pub const WALL_FACTOR: f64 = 3.0;

/// What a run is expected to cost.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    pub bytes: f64,
    pub wall_s: f64,
    pub ed_collisions: f64,
    pub md_atom_steps: f64,
    pub reference_atom_steps: f64,
    /// Replicas run at the same time.
    pub concurrent: usize,
}

/// Collisions per particle an ED run makes up to simulated time `t`
/// (HCS: `(2D/λ) ln(1 + τ)`; elastic: `t / t_E(0)`).
fn ed_collisions_per_particle(scene: &Scene, t: f64) -> f64 {
    let te = scene.enskog_time0();
    match scene.scaled_time(t) {
        Some(tau) => 2.0 * scene.dim as f64 / theory::dissipation(scene.restitution) * (1.0 + tau).ln(),
        None => t / te,
    }
}

/// Work of one kind or another, in the units the rates above are in.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    pub ed_collisions: f64,
    pub md_atom_steps: f64,
    pub reference_atom_steps: f64,
}

impl Work {
    /// Seconds of one core at this machine's rates.
    pub fn seconds(&self) -> f64 {
        self.ed_collisions / ED_COLLISIONS_PER_S
            + self.md_atom_steps / MD_ATOM_STEPS_PER_S
            + self.reference_atom_steps / REFERENCE_ATOM_STEPS_PER_S
    }

    fn times(self, f: f64) -> Work {
        Work {
            ed_collisions: f * self.ed_collisions,
            md_atom_steps: f * self.md_atom_steps,
            reference_atom_steps: f * self.reference_atom_steps,
        }
    }

    pub fn add(&mut self, o: Work) {
        self.ed_collisions += o.ed_collisions;
        self.md_atom_steps += o.md_atom_steps;
        self.reference_atom_steps += o.reference_atom_steps;
    }
}

/// The thermalization of one replica's initial state.
pub fn state_work(scene: &Scene) -> Work {
    Work { ed_collisions: scene.init.thermalize_collisions * scene.particles as f64 / 2.0, ..Work::default() }
}

/// One engine's run of one replica of the case whose scene is `s`.
pub fn engine_work(s: &Scene, e: EngineKind) -> Work {
    let n = s.particles as f64;
    let t_stop = match s.stop_at() {
        StopAt::Time(t) => Some(t),
        StopAt::Collisions(_) => None,
    };
    match e {
        EngineKind::Ed => Work {
            ed_collisions: match s.stop_at() {
                StopAt::Collisions(c) => c as f64,
                StopAt::Time(t) => ed_collisions_per_particle(s, t) * n / 2.0,
            },
            ..Work::default()
        },
        EngineKind::Md | EngineKind::Lammps | EngineKind::Liggghts => {
            let steps = match (t_stop, s.md_dt()) {
                (Some(t), Some(dt)) if dt > 0.0 => t / dt,
                _ => 0.0,
            };
            if e == EngineKind::Md {
                Work { md_atom_steps: steps * n, ..Work::default() }
            } else {
                Work { reference_atom_steps: steps * n, ..Work::default() }
            }
        }
    }
}

/// The estimate for the whole scene (every case and replica), with
/// `threads` worker threads.
pub fn estimate(scene: &Scene, threads: usize) -> Estimate {
    // Thermalization: once per replica.
    let mut work = state_work(scene).times(scene.replicas as f64);
    for case in scene.cases() {
        for e in &case.scene.engines {
            work.add(engine_work(&case.scene, *e).times(case.scene.replicas as f64));
        }
    }
    estimate_of(scene, threads, scene.replicas, work)
}

/// The estimate of `work` spread over `replicas` replicas (a part of the
/// scene's tasks, as a shard runs), with `threads` worker threads.
pub fn estimate_of(scene: &Scene, threads: usize, replicas: usize, work: Work) -> Estimate {
    let n = scene.particles as f64;
    let concurrent = replicas.clamp(1, threads.max(1));
    let engines_bytes: f64 = scene
        .engines
        .iter()
        .map(|e| match e {
            EngineKind::Ed => ED_BYTES,
            EngineKind::Md => MD_BYTES,
            _ => 0.0,
        })
        .fold(0.0, f64::max);
    let bytes = concurrent as f64 * n * (engines_bytes + STATE_BYTES);
    Estimate {
        bytes,
        wall_s: work.seconds() / concurrent as f64,
        ed_collisions: work.ed_collisions,
        md_atom_steps: work.md_atom_steps,
        reference_atom_steps: work.reference_atom_steps,
        concurrent,
    }
}

/// Memory this machine can give now (`MemAvailable`), bytes.
pub fn available_memory() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib: f64 = s.lines().find(|l| l.starts_with("MemAvailable:"))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Refuses a scene that would not fit (see the module notes).
pub fn check(scene: &Scene, threads: usize) -> anyhow::Result<Estimate> {
    check_estimate(scene, estimate(scene, threads))
}

/// Refuses a run (or the part of it a shard runs) estimated at `e`.
pub fn check_estimate(scene: &Scene, e: Estimate) -> anyhow::Result<Estimate> {
    let describe = |e: &Estimate| {
        format!(
            "{:.0} ED collisions, {:.3e} MD atom-steps, {:.3e} reference atom-steps, {} replica(s) at a time",
            e.ed_collisions, e.md_atom_steps, e.reference_atom_steps, e.concurrent
        )
    };
    if let Some(avail) = available_memory() {
        if e.bytes > avail {
            bail!(
                "the run needs about {:.1} GB of memory ({} particles, {}) but this machine has {:.1} GB \
                 available: lower `particles` or `replicas`",
                e.bytes / 1e9,
                scene.particles,
                describe(&e),
                avail / 1e9
            );
        }
    }
    if let Some(w) = scene.limits.wall_minutes {
        if e.wall_s > WALL_FACTOR * w * 60.0 {
            bail!(
                "`limits.wall_minutes = {w}`: the run is estimated at {:.0} minutes ({}), more than {WALL_FACTOR} \
                 times the budget: shorten the stop, lower particles or replicas, or raise the budget",
                e.wall_s / 60.0,
                describe(&e)
            );
        }
    }
    Ok(e)
}
