//! `hardsoft bench ed|md`: throughput of one engine on a freshly prepared
//! gas, measured the way docs/performance.md quotes the peers (ED: binary collisions
//! per CPU second, 3D elastic; MD: atom-steps per second at `dt = t_c/50`),
//! and with `--vs lammps` side by side with LAMMPS on the same state and the
//! same step.
//!
//! The state is made by the shared generator (lattice, velocities, elastic
//! ED thermalization) outside the timed part; so is the construction of the
//! engine (cell grid, first neighbour list, first predictions). Each repeat
//! starts a new engine from the same state, so repeats time the same work;
//! the median over repeats is what the output calls the figure.

use anyhow::{bail, Context};
use hardsoft_core::{Engine, Scene, State, Target};
use hardsoft_ed::{EdConfig, EdEngine};
use hardsoft_md::MdEngine;
use hardsoft_reference::{self as reference, ReferenceCode, ReferenceOptions};
use hardsoft_series::provenance::StateOrigin;
use hardsoft_series::write_atomic;
use serde::Serialize;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which engine to time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BenchEngine {
    Ed,
    Md,
}

impl std::str::FromStr for BenchEngine {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Self> {
        match s {
            "ed" => Ok(BenchEngine::Ed),
            "md" => Ok(BenchEngine::Md),
            _ => bail!("bench engine `{s}` is not known: use `ed` or `md`"),
        }
    }
}

/// The gas and how it is timed: the flags of `hardsoft bench` that its
/// result repeats as they were given.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchSetup {
    pub dim: usize,
    pub n: usize,
    pub nu: f64,
    pub restitution: f64,
    pub seed: u64,
    /// Rayon threads for the engine (the MD force loop).
    pub threads: usize,
    /// Timed repeats; the median is reported.
    pub repeats: usize,
}

impl Default for BenchSetup {
    fn default() -> Self {
        Self { dim: 3, n: 8788, nu: 0.25, restitution: 1.0, seed: 1, threads: 1, repeats: 1 }
    }
}

/// The flags of `hardsoft bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    pub engine: BenchEngine,
    pub setup: BenchSetup,
    /// TC contact time (ED) or soft contact time (MD) over `t_E(0)`. ED
    /// default 0 (no TC), MD default 0.01.
    pub tau_c0: Option<f64>,
    /// ED: binary collisions to time.
    pub collisions: Option<u64>,
    /// ED: run to this scaled time instead, timing each tenth (the rate
    /// late in a cooling run against its start).
    pub tau: Option<f64>,
    /// MD: steps to time.
    pub steps: Option<u64>,
    /// MD: `t_c / dt`.
    pub steps_per_contact: f64,
    /// Thermalizing collisions per particle in the preparation (scene
    /// default when `None`).
    pub thermalize: Option<f64>,
    /// Also run this reference code on the same state (MD only).
    pub vs: Option<ReferenceCode>,
    /// Folder for the reference deck and log [default: a temporary folder].
    pub work: Option<PathBuf>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            engine: BenchEngine::Ed,
            setup: BenchSetup::default(),
            tau_c0: None,
            collisions: None,
            tau: None,
            steps: None,
            steps_per_contact: 50.0,
            thermalize: None,
            vs: None,
            work: None,
        }
    }
}

/// ED default: 100 collisions per particle.
const ED_COLLISIONS_PER_PARTICLE: u64 = 100;
/// MD default: enough steps for several rebuilds of the neighbour list.
const MD_STEPS: u64 = 2000;
/// MD warm-up before timing: the lattice start melts within about one
/// collision per particle, after which contacts are as in the gas.
const MD_WARMUP_COLLISIONS_PER_PARTICLE: f64 = 1.0;

/// The scene the flags describe (validated like a user's scene; the error
/// names the flag).
pub fn bench_scene(o: &BenchOptions) -> anyhow::Result<Scene> {
    let g = &o.setup;
    if g.repeats == 0 {
        bail!("--repeats = 0: at least one timed repeat is needed");
    }
    if g.threads == 0 {
        bail!("--threads = 0: at least one thread is needed");
    }
    let engine = match o.engine {
        BenchEngine::Ed => "ed",
        BenchEngine::Md => "md",
    };
    let mut text = format!(
        "description = \"hardsoft bench {engine}\"\ndim = {}\nparticles = {}\nvolume_fraction = {:?}\n\
         restitution = {:?}\nseed = {}\nengines = [\"{engine}\"]\n",
        g.dim, g.n, g.nu, g.restitution, g.seed
    );
    if let Some(t) = o.thermalize {
        text.push_str(&format!("[init]\nthermalize_collisions = {t:?}\n"));
    }
    match o.engine {
        BenchEngine::Ed => {
            if o.steps.is_some() {
                bail!("--steps is for `bench md`; `bench ed` counts --collisions (or runs to --tau)");
            }
            if o.vs.is_some() {
                bail!("--vs compares soft-sphere codes: use it with `bench md`");
            }
            match (o.tau, o.collisions) {
                (Some(_), Some(_)) => bail!("give --collisions or --tau, not both"),
                (Some(tau), None) => text.push_str(&format!("[stop]\ntau = {tau:?}\n")),
                (None, c) => {
                    let c = c.unwrap_or(ED_COLLISIONS_PER_PARTICLE * g.n as u64);
                    if c == 0 {
                        bail!("--collisions = 0: time at least one collision");
                    }
                    text.push_str(&format!("[stop]\ncollisions = {:?}\n", 2.0 * c as f64 / g.n as f64));
                }
            }
            text.push_str(&format!("[ed]\ntau_c0 = {:?}\n", o.tau_c0.unwrap_or(0.0)));
        }
        BenchEngine::Md => {
            if o.collisions.is_some() || o.tau.is_some() {
                bail!("--collisions and --tau are for `bench ed`; `bench md` counts --steps");
            }
            if o.steps == Some(0) {
                bail!("--steps = 0: time at least one step");
            }
            // The stop is set from the step once the state exists; any
            // time validates here.
            text.push_str(&format!(
                "[stop]\ntime = 1.0\n[md]\ntau_c0 = {:?}\nsteps_per_contact = {:?}\n[output]\nsamples = 2\n",
                o.tau_c0.unwrap_or(0.01),
                o.steps_per_contact
            ));
        }
    }
    Scene::from_toml(&text).map_err(|e| {
        anyhow::anyhow!(
            "{e}\n(the bench flags map to scene keys: --dim → dim, --n → particles, --nu → volume_fraction, \
             --restitution → restitution, --tau-c0 → tau_c0, --steps-per-contact → steps_per_contact, \
             --thermalize → thermalize_collisions)"
        )
    })
}

/// Process CPU time (all threads), seconds.
pub fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Makes glibc return every large array to the system when it is freed.
/// By default the threshold above which it maps arrays on their own rises
/// to the size of each one freed (up to 32 MB), so that after an engine
/// hands its state to the next the freed arrays stay in the heap, unused
/// but resident: measured 157 bytes per particle at peak for an engine of
/// 134 (N = 10^6), against 145 with the threshold fixed. Call once at the
/// start of the program, before any thread.
pub fn release_large_arrays() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: sets one malloc tunable; no memory is touched. The value is
    // glibc's own default, only no longer adjusted.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}

/// Peak resident set of this process (`VmHWM`), bytes.
pub fn peak_rss_bytes() -> Option<u64> {
    proc_status_kib("VmHWM:").map(|k| k * 1024)
}

/// Resident set now (`VmRSS`), bytes.
pub fn rss_bytes() -> Option<u64> {
    proc_status_kib("VmRSS:").map(|k| k * 1024)
}

fn proc_status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// One timed section.
#[derive(Clone, Copy, Debug)]
struct Timed {
    wall_s: f64,
    cpu_s: f64,
    work: f64,
}

// Out of line, so that a profiler can select the timed part alone
// (`valgrind --tool=callgrind --toggle-collect='*bench::timed*'`).
#[inline(never)]
fn timed(f: impl FnOnce() -> anyhow::Result<f64>) -> anyhow::Result<Timed> {
    let (c0, w0) = (cpu_seconds(), Instant::now());
    let work = f()?;
    Ok(Timed { wall_s: w0.elapsed().as_secs_f64(), cpu_s: cpu_seconds() - c0, work })
}

/// What `hardsoft bench` measured; `--json` prints it (keys sorted, the
/// flattened ones among the rest), the terminal line is [`describe`].
/// Fields in alphabetical order.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BenchResult {
    pub build: String,
    pub contact_time: f64,
    /// The CPU, with vendor, family, model and stepping.
    pub cpu: String,
    pub cpu_s: f64,
    pub engine: String,
    pub peak_rss_bytes: Option<u64>,
    pub peak_rss_bytes_per_particle: Option<f64>,
    pub prepare_s: f64,
    pub rss_bytes: Option<u64>,
    #[serde(flatten)]
    pub setup: BenchSetup,
    /// The SIMD path the engine ran (`portable`, `avx2`, `avx512`).
    pub simd: String,
    pub tau_c0: f64,
    pub thermalize_binary_collisions: Option<u64>,
    pub version: String,
    pub wall_s: f64,
    #[serde(flatten)]
    pub ed: Option<EdBench>,
    #[serde(flatten)]
    pub md: Option<MdBench>,
}

/// The ED figures of a bench.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EdBench {
    pub cell_crossings: u64,
    pub collisions: u64,
    pub collisions_per_cpu_s: f64,
    /// With `--tau`: the rate in each tenth of τ, per repeat.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collisions_per_cpu_s_by_tenth: Option<Vec<Vec<f64>>>,
    pub collisions_per_cpu_s_repeats: Vec<f64>,
    pub collisions_per_s: f64,
    pub engine_heap_bytes_per_particle: f64,
    pub final_kinetic_energy_ratio: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_over_first_tenth: Option<f64>,
    pub stale_events: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    pub tc_elastic: u64,
}

/// The MD figures of a bench.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MdBench {
    pub atom_steps: u64,
    pub atom_steps_per_cpu_s: f64,
    pub atom_steps_per_s: f64,
    pub atom_steps_per_s_repeats: Vec<f64>,
    pub contacts_per_particle: f64,
    pub dt: f64,
    pub final_kinetic_energy: f64,
    pub neighbour_rebuilds: u64,
    /// hardsoft's rate over the code's (with `--vs`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio: Option<f64>,
    pub skin: f64,
    pub steps: u64,
    pub steps_per_contact: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vs: Option<VsBench>,
}

/// The reference code's run of `--vs`.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VsBench {
    pub atom_steps_per_s: f64,
    pub atom_steps_per_s_repeats: Vec<f64>,
    pub code: String,
    pub command: String,
    pub final_kinetic_energy: Option<f64>,
    /// Same state, law and step: a short run agrees to round-off (the
    /// trajectory-parity tests), so this tells both codes did the same work.
    pub final_kinetic_energy_rel_diff: Option<f64>,
    pub loop_s: f64,
    pub version: String,
    pub work_dir: String,
}

impl std::fmt::Display for BenchResult {
    /// The JSON object, keys sorted.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = serde_json::to_value(self).map_err(|_| std::fmt::Error)?;
        write!(f, "{v}")
    }
}

/// Runs the benchmark.
pub fn bench(o: &BenchOptions) -> anyhow::Result<BenchResult> {
    let scene = bench_scene(o)?;
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(o.setup.threads).build().context("cannot start the thread pool")?;
    match scene.dim {
        2 => pool.install(|| bench_dim::<2>(o, scene)),
        3 => pool.install(|| bench_dim::<3>(o, scene)),
        d => bail!("--dim = {d} must be 2 or 3"),
    }
}

fn bench_dim<const D: usize>(o: &BenchOptions, mut scene: Scene) -> anyhow::Result<BenchResult> {
    let started = Instant::now();
    let (state, prep) = crate::state::obtain_state::<D>(&scene, None, false)?;
    let prepare_s = started.elapsed().as_secs_f64();
    let mut out = BenchResult {
        build: if cfg!(debug_assertions) { "debug" } else { "release" }.to_string(),
        cpu: hardsoft_core::cpu_description(),
        simd: hardsoft_core::SimdPath::chosen()?.name().to_string(),
        engine: match o.engine {
            BenchEngine::Ed => "ed",
            BenchEngine::Md => "md",
        }
        .to_string(),
        prepare_s,
        setup: BenchSetup { dim: D, ..o.setup.clone() },
        thermalize_binary_collisions: match prep {
            StateOrigin::Generated { thermalize_binary_collisions, .. } => Some(thermalize_binary_collisions),
            StateOrigin::File { .. } | StateOrigin::Imported { .. } => None,
        },
        version: env!("CARGO_PKG_VERSION").to_string(),
        ..BenchResult::default()
    };
    match o.engine {
        BenchEngine::Ed => bench_ed(o, &scene, state, &mut out)?,
        BenchEngine::Md => bench_md(o, &mut scene, &state, &mut out)?,
    }
    out.peak_rss_bytes = peak_rss_bytes();
    out.rss_bytes = rss_bytes();
    out.peak_rss_bytes_per_particle = peak_rss_bytes().map(|b| b as f64 / o.setup.n as f64);
    Ok(out)
}

/// ED: the last repeat's engine takes the state (and earlier repeats a
/// copy), so with one repeat the peak memory is the engine's alone.
fn bench_ed<const D: usize>(
    o: &BenchOptions,
    scene: &Scene,
    state: State<D>,
    out: &mut BenchResult,
) -> anyhow::Result<()> {
    let config =
        EdConfig { restitution: scene.restitution, contact_time: scene.ed_contact_time(), contact_stats: None };
    out.tau_c0 = o.tau_c0.unwrap_or(0.0);
    out.contact_time = config.contact_time;
    let kinetic0 = state.kinetic_energy();
    let mut state = Some(state);
    let mut runs = Vec::new();
    let mut tenths: Vec<Vec<f64>> = Vec::new();
    let mut last_engine: Option<EdEngine<D>> = None;
    let mut heap_per_particle = 0.0;
    for r in 0..o.setup.repeats {
        // One engine at a time.
        drop(last_engine.take());
        let s = if r + 1 == o.setup.repeats { state.take() } else { state.clone() };
        let mut ed = EdEngine::from_state(s.expect("the state until the last repeat"), config)?;
        heap_per_particle = ed.heap_bytes() as f64 / o.setup.n as f64;
        let r = match o.tau {
            None => {
                let c = scene.collisions_total(scene.stop.collisions.expect("collision stop"));
                timed(|| {
                    ed.advance(Target::Collisions(c))?;
                    Ok(ed.collisions() as f64)
                })?
            }
            Some(tau) => {
                let (t, slices) = timed_tenths(&mut ed, scene, tau)?;
                tenths.push(slices);
                t
            }
        };
        runs.push(r);
        last_engine = Some(ed);
    }
    let ed = last_engine.expect("at least one repeat");
    let per_cpu: Vec<f64> = runs.iter().map(|r| r.work / r.cpu_s).collect();
    let per_wall: Vec<f64> = runs.iter().map(|r| r.work / r.wall_s).collect();
    let c = ed.counters();
    out.wall_s = median(&runs.iter().map(|r| r.wall_s).collect::<Vec<_>>());
    out.cpu_s = median(&runs.iter().map(|r| r.cpu_s).collect::<Vec<_>>());
    let mut figures = EdBench {
        cell_crossings: c.crossings,
        collisions: runs[0].work as u64,
        collisions_per_cpu_s: median(&per_cpu),
        collisions_per_cpu_s_by_tenth: None,
        collisions_per_cpu_s_repeats: per_cpu,
        collisions_per_s: median(&per_wall),
        engine_heap_bytes_per_particle: heap_per_particle,
        final_kinetic_energy_ratio: ed.kinetic_energy() / kinetic0,
        last_over_first_tenth: None,
        stale_events: c.stale,
        tau: None,
        tc_elastic: c.tc_elastic,
    };
    if !tenths.is_empty() {
        let first: Vec<f64> = tenths.iter().map(|s| s[0]).collect();
        let last: Vec<f64> = tenths.iter().map(|s| s[9]).collect();
        figures.tau = o.tau;
        figures.last_over_first_tenth = Some(median(&last) / median(&first));
        figures.collisions_per_cpu_s_by_tenth = Some(tenths);
    }
    out.ed = Some(figures);
    Ok(())
}

/// Ten equal slices of τ, each timed: the rate late in a cooling run
/// against the rate at its start.
fn timed_tenths<const D: usize>(ed: &mut EdEngine<D>, scene: &Scene, tau: f64) -> anyhow::Result<(Timed, Vec<f64>)> {
    let mut slices = Vec::new();
    let t = timed(|| {
        for k in 1..=10 {
            let target = hardsoft_core::theory::time_from_scaled(
                D,
                scene.restitution,
                scene.enskog_time0(),
                tau * k as f64 / 10.0,
            );
            let c0 = ed.collisions();
            let s = timed(|| {
                ed.advance(Target::Time(target))?;
                Ok((ed.collisions() - c0) as f64)
            })?;
            slices.push(s.work / s.cpu_s);
        }
        Ok(ed.collisions() as f64)
    })?;
    Ok((t, slices))
}

fn bench_md<const D: usize>(
    o: &BenchOptions,
    scene: &mut Scene,
    state: &State<D>,
    out: &mut BenchResult,
) -> anyhow::Result<()> {
    let config = scene.md_config()?;
    let steps = o.steps.unwrap_or(MD_STEPS);
    out.tau_c0 = o.tau_c0.unwrap_or(0.01);
    out.contact_time = config.contact_time;
    // Warm-up: both codes start from the melted state (the lattice start
    // has no contacts at all, a gas has some).
    let mut warm = MdEngine::new(state, config)?;
    let warm_collisions = (MD_WARMUP_COLLISIONS_PER_PARTICLE * o.setup.n as f64 / 2.0).ceil() as u64;
    warm.advance(Target::Collisions(warm_collisions))?;
    let start = warm.state();
    scene.stop.time = Some(start.time + steps as f64 * config.dt);
    scene.stop.tau = None;
    let work = match &o.work {
        Some(w) => w.clone(),
        None => std::env::temp_dir().join(format!("hardsoft-bench-{}", std::process::id())),
    };
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    let mut last = None;
    for k in 0..o.setup.repeats {
        let mut md = MdEngine::new(&start, config)?;
        // Through `advance_some`, as a run's driver advances it, so that
        // with several threads the engine's spinning team serves the
        // step's loops (one `step()` at a time would wake the rayon pool
        // for every loop instead).
        let r = timed(|| {
            md.advance_some(Target::Time(f64::MAX), steps)?;
            Ok((md.steps() * o.setup.n as u64) as f64)
        })?;
        debug_assert_eq!(md.steps(), steps);
        ours.push(r);
        last = Some(md);
        if let Some(code) = o.vs {
            let dir = work.join(format!("{}-{k}", code.name()));
            theirs.push(reference_run(code, scene, &start, &dir)?);
        }
    }
    let md = last.expect("at least one repeat");
    let per_wall: Vec<f64> = ours.iter().map(|r| r.work / r.wall_s).collect();
    let per_cpu: Vec<f64> = ours.iter().map(|r| r.work / r.cpu_s).collect();
    out.wall_s = median(&ours.iter().map(|r| r.wall_s).collect::<Vec<_>>());
    out.cpu_s = median(&ours.iter().map(|r| r.cpu_s).collect::<Vec<_>>());
    let mut figures = MdBench {
        atom_steps: ours[0].work as u64,
        atom_steps_per_cpu_s: median(&per_cpu),
        atom_steps_per_s: median(&per_wall),
        atom_steps_per_s_repeats: per_wall.clone(),
        contacts_per_particle: md.contacts_per_particle(),
        dt: config.dt,
        final_kinetic_energy: md.kinetic_energy(),
        neighbour_rebuilds: md.neighbour_rebuilds(),
        ratio: None,
        skin: md.skin(),
        steps,
        steps_per_contact: o.steps_per_contact,
        vs: None,
    };
    if let Some(code) = o.vs {
        let rates: Vec<f64> = theirs.iter().map(|t| t.atom_steps_per_s).collect();
        let r = median(&rates);
        let last = theirs.last().expect("one reference run per repeat");
        figures.vs = Some(VsBench {
            atom_steps_per_s: r,
            atom_steps_per_s_repeats: rates,
            code: code.name().to_string(),
            command: last.command.clone(),
            final_kinetic_energy: last.final_kinetic_energy,
            final_kinetic_energy_rel_diff: last.final_kinetic_energy.map(|e| (e / md.kinetic_energy() - 1.0).abs()),
            loop_s: median(&theirs.iter().map(|t| t.loop_s).collect::<Vec<_>>()),
            version: last.version.clone(),
            work_dir: work.display().to_string(),
        });
        figures.ratio = Some(median(&per_wall) / r);
        if o.work.is_none() {
            let _ = std::fs::remove_dir_all(&work);
        }
    }
    out.md = Some(figures);
    Ok(())
}

struct ReferenceTiming {
    atom_steps_per_s: f64,
    loop_s: f64,
    version: String,
    command: String,
    final_kinetic_energy: Option<f64>,
}

/// One run of the code on `state` for the scene's steps: its own `Loop
/// time` (the timed loop, setup excluded, as ours).
fn reference_run<const D: usize>(
    code: ReferenceCode,
    scene: &Scene,
    state: &State<D>,
    dir: &Path,
) -> anyhow::Result<ReferenceTiming> {
    let options = ReferenceOptions { mpi_ranks: 1, ..ReferenceOptions::default() };
    let run = reference::run::<D>(code, scene, state, dir, &options)?;
    let p = &run.deck.parameters;
    let loop_s = run.loop_s.context("the reference log has no `Loop time of` line")?;
    let final_kinetic_energy = run.table.last_f64("E");
    write_atomic(&dir.join("bench.json"), json!({ "loop_s": loop_s }).to_string().as_bytes())?;
    Ok(ReferenceTiming {
        atom_steps_per_s: p.steps as f64 * p.particles as f64 / loop_s,
        loop_s,
        version: run.version.clone(),
        command: reference::shell_line(&run.command),
        final_kinetic_energy: final_kinetic_energy.map(|e| e * state.kinetic_energy()),
    })
}

/// The human-readable line of a bench result.
pub fn describe(v: &BenchResult) -> String {
    let g = &v.setup;
    let head = format!(
        "{} {}D N = {} nu = {} r = {} tau_c0 = {} threads = {} simd = {}",
        v.engine,
        g.dim,
        g.n,
        json!(g.nu),
        json!(g.restitution),
        json!(v.tau_c0),
        g.threads,
        v.simd
    );
    let mut s = match (&v.ed, &v.md) {
        (Some(ed), _) => format!(
            "{head}: {:.4e} collisions per CPU second ({} collisions, {:.2} s CPU, median of {})",
            ed.collisions_per_cpu_s, ed.collisions, v.cpu_s, g.repeats
        ),
        (None, md) => {
            let md = md.clone().unwrap_or_default();
            format!(
                "{head}: {:.4e} atom-steps per second ({:.4e} per CPU second; {} steps in {:.2} s, median of {})",
                md.atom_steps_per_s, md.atom_steps_per_cpu_s, md.steps, v.wall_s, g.repeats
            )
        }
    };
    if let Some(x) = v.ed.as_ref().and_then(|ed| ed.last_over_first_tenth) {
        s.push_str(&format!("\nlast tenth / first tenth of the run: {x:.3}"));
    }
    if let Some(md) = &v.md {
        if let (Some(vs), Some(ratio)) = (&md.vs, md.ratio) {
            s.push_str(&format!(
                "\n{} ({}): {:.4e} atom-steps per second (Loop time)\nratio hardsoft / {}: {ratio:.3}",
                vs.code, vs.version, vs.atom_steps_per_s, vs.code
            ));
        }
    }
    if let Some(b) = v.peak_rss_bytes_per_particle {
        let peak = v.peak_rss_bytes.map_or(f64::NAN, |p| p as f64);
        s.push_str(&format!("\npeak RSS {:.1} MB, {b:.0} bytes per particle", peak / 1e6));
    }
    if let Some(b) = v.ed.as_ref().map(|ed| ed.engine_heap_bytes_per_particle) {
        s.push_str(&format!(" (the engine's own arrays: {b:.0})"));
    }
    s
}
