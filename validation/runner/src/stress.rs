//! `hardsoft validate --suite stress`: the stability matrix of edge cases.
//! Each row is an edge case with the outcome it must have: a pass with a
//! measured error inside its bound, or a clear refusal (before the run, or
//! a stop with a diagnosis) whose message names the cause. Anything else —
//! a panic, a NaN, an unexpected success or refusal, an error beyond its
//! bound — is a failure of the row. Every row does a bounded amount of work
//! (a fixed number of collisions or steps, or a guard that must trip).

use hardsoft_core::{lattice, theory, Engine, EngineError, PeriodicBox, Scene, State, Target, Vector};
use hardsoft_ed::{init::initial_state, EdConfig, EdEngine};
use hardsoft_md::{phase_sweep, stability_limit, ContactLaw, MdConfig, MdEngine};
use hardsoft_series::GateResult;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

/// What a row did.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Ran; the measured value.
    Pass(f64),
    /// Refused or stopped with this message.
    Refused(String),
}

/// What a row must do.
#[derive(Clone, Debug)]
pub enum Expect {
    /// Run, with the measured value at most this bound (reason beside it).
    Pass { bound: f64 },
    /// Refuse, with a message containing this fragment.
    Refuse { fragment: &'static str },
}

pub struct Row {
    pub id: String,
    pub engine: &'static str,
    pub metric: &'static str,
    pub expect: Expect,
    pub reason: String,
    pub run: std::sync::Arc<dyn Fn() -> Result<Outcome, String> + Send + Sync>,
}

use hardsoft_series::checks::StressDetail;
pub use hardsoft_series::checks::STRESS_ROW_SECONDS as ROW_SECONDS;

fn row(
    id: impl Into<String>,
    engine: &'static str,
    metric: &'static str,
    expect: Expect,
    reason: impl Into<String>,
    run: impl Fn() -> Result<Outcome, String> + Send + Sync + 'static,
) -> Row {
    Row { id: id.into(), engine, metric, expect, reason: reason.into(), run: std::sync::Arc::new(run) }
}

fn scene(text: &str) -> Scene {
    Scene::from_toml(text).expect("stress scenes are valid")
}

/// An engine error as the row's outcome (a refusal with its message).
fn refused(e: impl std::fmt::Display) -> Outcome {
    Outcome::Refused(e.to_string())
}

/// Worst restitution error of head-on contacts over 32 phases at `t_c/spc`.
fn restitution_error(r: f64, spc: f64, clamp: bool) -> Result<Outcome, String> {
    restitution_error_at(0.05, r, spc, clamp)
}

fn restitution_error_at(tc: f64, r: f64, spc: f64, clamp: bool) -> Result<Outcome, String> {
    let law = match ContactLaw::new(tc, r, 1.0, clamp) {
        Ok(l) => l,
        Err(e) => return Ok(refused(e)),
    };
    let speed = 0.01 * std::f64::consts::PI / tc;
    match phase_sweep::<3>(&law, tc / spc, 1.0, speed, 0.0, 32) {
        Ok(s) => {
            let e = s.worst_restitution_error(r);
            if e.is_finite() {
                Ok(Outcome::Pass(e))
            } else {
                Err(format!("restitution error is {e}"))
            }
        }
        Err(e) => Ok(refused(e)),
    }
}

/// The run's step guards ([`MdEngine::new`]'s linear limit, then
/// [`crate::md::check_step`]) and, if the step passes, the restitution error.
fn guarded_restitution_error(r: f64, spc: f64) -> Result<Outcome, String> {
    let tc = 0.05;
    let config = MdConfig {
        contact_time: tc,
        restitution: r,
        dt: tc / spc,
        clamp: false,
        max_overlap: 0.5,
        contact_stats: false,
    };
    if let Err(e) = MdEngine::new(&pair(1.0), config) {
        return Ok(refused(e));
    }
    let law = ContactLaw::new(tc, r, 1.0, false).map_err(|e| e.to_string())?;
    if let Err(e) = crate::md::check_step(&law, tc / spc, 1.0) {
        return Ok(refused(e));
    }
    restitution_error(r, spc, false)
}

/// Relative change of the kinetic energy of an elastic ED run over
/// `collisions` (round-off only), or the refusal.
fn ed_elastic_drift<const D: usize>(state: &State<D>, collisions: u64) -> Result<Outcome, String> {
    let mut ed = match EdEngine::new(state, EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None }) {
        Ok(e) => e,
        Err(e) => return Ok(refused(e)),
    };
    let e0 = ed.kinetic_energy();
    if let Err(e) = ed.advance(Target::Collisions(collisions)) {
        return Ok(refused(e));
    }
    let drift = (ed.kinetic_energy() / e0 - 1.0).abs();
    let overlap = ed.max_overlap();
    if !(drift.is_finite() && overlap < 1e-9) {
        return Err(format!("drift {drift}, max overlap {overlap}"));
    }
    Ok(Outcome::Pass(drift))
}

/// Round-off bound of an elastic run: each collision changes the pair's
/// energy, 2/N of the total, by about 1e-15 relative (a few ulps, up to the
/// condition number of grazing contacts), summed over `collisions` without
/// cancellation, plus 1e-15·√N for the sum over particles itself.
fn round_off_bound(n: usize, collisions: u64) -> f64 {
    1e-15 * collisions as f64 * 2.0 / n as f64 + 1e-15 * (n as f64).sqrt()
}

const ROUND_OFF: &str =
    "elastic collisions conserve E to round-off: 1e-15 of the pair's energy (2/N of the total) per \
                         collision, summed, plus 1e-15·√N for the sum";

/// The shared generator's state for a scene.
fn generated<const D: usize>(s: &Scene) -> Result<State<D>, String> {
    initial_state::<D>(&s.init_config(), &mut |_, _| true).map(|(st, _)| st).map_err(|e| e.to_string())
}

/// Two particles approaching head-on at `speed` in a box of side 10σ.
fn pair(speed: f64) -> State<3> {
    State {
        pbox: PeriodicBox::new(10.0),
        diameter: 1.0,
        mass: 1.0,
        time: 0.0,
        positions: vec![Vector::<3>::new(3.0, 5.0, 5.0), Vector::<3>::new(4.5, 5.0, 5.0)],
        velocities: vec![Vector::<3>::new(speed / 2.0, 0.0, 0.0), Vector::<3>::new(-speed / 2.0, 0.0, 0.0)],
        meta: Vec::new(),
    }
}

/// Every row of the matrix.
pub fn rows() -> Vec<Row> {
    let mut v = md_restitution_rows();
    v.extend(md_step_rows());
    v.extend(md_contact_rows());
    v.extend(ed_rows());
    v.extend(elastic_drift_rows());
    v
}

/// MD: the restitution across its range at t_c/50, and stiff contacts.
fn md_restitution_rows() -> Vec<Row> {
    let mut v = Vec::new();
    // --- MD: restitution across its range at t_c/50 (docs/physics.md spreads
    // over contact phases: r = 0.9 0.8996–0.9036, r = 0.5 0.4925–0.5070,
    // r = 0.01 gives 0.004; the others measured here, bound 1.5×).
    // Bounds: the spreads docs/physics.md documents at t_c/50, +10 % for the
    // phase sampling; where it documents none, 1.5× the value measured here.
    for (r, bound, why) in [
        (0.01, 0.66, "docs/physics.md: r = 0.01 at t_c/50 gives 0.004 (relative error 0.6; t_c/1000 is needed)"),
        (0.1, 0.2, "measured here 0.131 over 32 phases at t_c/50, bound 1.5×"),
        (0.5, 0.0165, "docs/physics.md: 0.4925–0.5070 over contact phases at t_c/50 (relative 0.015)"),
        (0.9, 0.0044, "docs/physics.md: 0.8996–0.9036 over contact phases at t_c/50 (relative 0.0040)"),
        (0.99, 4.5e-5, "measured here 3.0e-5 over 32 phases at t_c/50, bound 1.5×"),
        (
            1.0,
            3e-5,
            "elastic: energy error per contact at t_c/50 about 3e-5 (docs/physics.md), restitution half of it; bound 2×",
        ),
    ] {
        v.push(row(
            format!("md-restitution-{r}"),
            "md",
            "worst |r_eff/r - 1| over 32 contact phases at t_c/50",
            Expect::Pass { bound },
            why,
            move || restitution_error(r, 50.0, false),
        ));
    }
    // Stiff contacts: the law is scale-free, so t_c = 1e-5 t_E(0) must give
    // the step error of any t_c at the same steps per contact.
    v.push(row(
        "md-stiff-tau_c0-1e-5",
        "md",
        "worst |r_eff/r - 1| over 32 contact phases at t_c/50, t_c = 1e-5 t_E(0)",
        Expect::Pass { bound: 0.0044 },
        "k is 10^10 times that at t_c = t_E(0); docs/physics.md 0.8996-0.9036 for r = 0.9 at t_c/50 (+10 %)",
        || restitution_error_at(1e-5 * theory::enskog_time(3, 0.25, 1.0, 1.0, 1.0), 0.9, 50.0, false),
    ));
    v
}

/// MD: steps per contact, from beyond the stability limit to t_c/200.
fn md_step_rows() -> Vec<Row> {
    let mut v = Vec::new();
    // Steps per contact: the real limit of the scheme (below the undamped
    // bound 2/ω0) must be refused before a run; just inside it the run is
    // stable but inaccurate; the error falls with the step.
    let limit = stability_limit(0.9);
    let spc_min = 1.0 / limit;
    for (spc, expect, why) in [
        (0.95 * spc_min, Expect::Refuse { fragment: "stability limit" }, "5 % beyond the linear stability limit".to_string()),
        (
            1.05 * spc_min,
            Expect::Refuse { fragment: "gain energy" },
            "5 % inside the linear limit: collisions leave with r_eff up to 2.46 (measured), refused by the run's step guard".into(),
        ),
        (3.0, Expect::Pass { bound: 0.19 }, "t_c/3: single contact phases gain energy (all dissipate only from t_c/3.97), the mean still dissipates, so it runs with a large error: measured 0.173, +10 %".into()),
        (5.0, Expect::Pass { bound: 0.066 }, "t_c/5: measured 0.060, bound +10 %".into()),
        (10.0, Expect::Pass { bound: 0.026 }, "docs/physics.md: t_c/10 gives 0.894–0.921 (relative 0.023), +10 %".into()),
        (20.0, Expect::Pass { bound: 0.011 }, "docs/physics.md: t_c/20 gives 0.898–0.909 (relative 0.010), +10 %".into()),
        (200.0, Expect::Pass { bound: 0.0011 }, "first order in dt: t_c/50's 0.0040 × 50/200, +10 %".into()),
    ] {
        v.push(row(
            format!("md-steps-per-contact-{spc:.3}"),
            "md",
            "worst |r_eff/r - 1| over 32 contact phases, r = 0.9, after the run's step guard",
            expect,
            why,
            move || guarded_restitution_error(0.9, spc),
        ));
    }
    v
}

/// MD: the clamped law, an impact too fast for the step, dense packings.
fn md_contact_rows() -> Vec<Row> {
    let mut v = Vec::new();
    v.push(row(
        "md-clamped-r-0.5",
        "md",
        "worst |r_eff/r - 1| over 32 contact phases at t_c/50, clamped law",
        Expect::Pass { bound: 0.17 },
        "F >= 0 cuts the attractive end of the damped contact, so the clamped law is more elastic than its r: \
         measured r_eff 0.556 for r = 0.5 (relative 0.112; a run reports it), bound 1.5×",
        || restitution_error(0.5, 50.0, true),
    ));
    v.push(row(
        "md-impact-overlap-per-step-0.6-sigma",
        "md",
        "stop with a diagnosis",
        Expect::Refuse { fragment: "overlap" },
        "a relative speed of 0.6 σ per step overlaps the pair by more than max_overlap = 0.5 σ in one step",
        || {
            let tc = 0.05;
            let dt = tc / 50.0;
            let config = MdConfig {
                contact_time: tc,
                restitution: 0.9,
                dt,
                clamp: false,
                max_overlap: 0.5,
                contact_stats: false,
            };
            let mut md = match MdEngine::new(&pair(0.6 / dt), config) {
                Ok(m) => m,
                Err(e) => return Ok(refused(e)),
            };
            for _ in 0..10 {
                if let Err(e) = md.step() {
                    return Ok(refused(e));
                }
            }
            Ok(Outcome::Pass(md.take_max_overlap()))
        },
    ));
    for (dim, nu) in [(2usize, 0.80), (3, 0.60)] {
        v.push(row(
            format!("md-dense-{dim}d-nu-{nu}"),
            "md",
            "largest overlap / σ over 2000 steps",
            Expect::Pass { bound: 0.05 },
            "a compressed packing at τ_c(0) = 0.01: peak overlap about u_n t_c/π ≈ 0.3 % of σ (docs/physics.md); 5 % is \
             where the law stops being a contact law",
            move || {
                let s = scene(&format!(
                    "dim = {dim}\nparticles = 500\nvolume_fraction = {nu}\nrestitution = 0.9\nengines = [\"md\"]\n\
                     [init]\nthermalize_collisions = 20\n[stop]\ntime = 1.0\n[md]\ntau_c0 = 0.01\n"
                ));
                let config = s.md_config().map_err(|e| e.to_string())?;
                let overlap = |e: Result<f64, EngineError>| e.map(Outcome::Pass).or_else(|e| Ok(refused(e)));
                if dim == 2 {
                    let st = generated::<2>(&s)?;
                    overlap(run_md_steps(&st, config, 2000))
                } else {
                    let st = generated::<3>(&s)?;
                    overlap(run_md_steps(&st, config, 2000))
                }
            },
        ));
    }
    v
}

/// ED: inelastic collapse with and without TC, long cooling, near-crystal and tiny boxes, 10^6 particles.
fn ed_rows() -> Vec<Row> {
    let mut v = Vec::new();
    // --- ED.
    v.push(row(
        "ed-collapse-no-tc",
        "ed",
        "stop with a diagnosis naming the particles",
        Expect::Refuse { fragment: "inelastic collapse" },
        "2D, ν = 0.5, r = 0.2, no TC: collapse (Sec. 2.4 of the paper and docs/physics.md, TC model: without TC a dense, \
         strongly inelastic cluster collapses; here every cluster qualifies); the guard stops after 1000 back-to-back collisions",
        || {
            let s = scene(
                "dim = 2\nparticles = 400\nvolume_fraction = 0.5\nrestitution = 0.2\n[init]\n\
                 thermalize_collisions = 20\n[stop]\ntau = 1000.0\n",
            );
            ed_run(&s, 20_000_000)
        },
    ));
    v.push(row(
        "ed-collapse-with-tc",
        "ed",
        "E at the end (runs through)",
        Expect::Pass { bound: 1.0 },
        "the same gas with τ_c(0) = 0.01: the TC model removes the collapse; E must have fallen (< 1)",
        || {
            let s = scene(
                "dim = 2\nparticles = 400\nvolume_fraction = 0.5\nrestitution = 0.2\n[init]\n\
                 thermalize_collisions = 20\n[stop]\ntau = 1000.0\n[ed]\ntau_c0 = 0.01\n",
            );
            ed_run(&s, 20_000_000)
        },
    ));
    v.push(row(
        "ed-long-cooling-1e12",
        "ed",
        "E at τ = 10^6 (energy falls by 10^12)",
        Expect::Pass { bound: 1e-10 },
        "Haff: E = (1+τ)^-2 = 1e-12 at τ = 1e6 (clusters slow it, so the bound is 100×); the clock and calendar \
         must cope with times growing by 10^6",
        || {
            let s = scene(
                "dim = 2\nparticles = 100\nvolume_fraction = 0.05\nrestitution = 0.5\n[init]\n\
                 thermalize_collisions = 20\n[stop]\ntau = 1000000.0\n[ed]\ntau_c0 = 0.01\n",
            );
            ed_run(&s, 50_000_000)
        },
    ));
    for (dim, n, nu, why) in [
        (3usize, 500usize, 0.60, "near-crystal 3D, ν = 0.60 (compressed start)"),
        (2, 500, 0.80, "near-crystal 2D, ν = 0.80 (compressed start)"),
        (3, 2, 0.2, "N = 2 (L = 1.7σ: every image is checked)"),
        (3, 8, 0.25, "a box of fewer than three cells per side (L = 2.6σ)"),
        (2, 5, 0.25, "2D box of fewer than three cells per side"),
    ] {
        v.push(row(
            format!("ed-{dim}d-n{n}-nu-{nu}"),
            "ed",
            "relative energy change over 10^5 elastic collisions",
            Expect::Pass { bound: round_off_bound(n, 100_000) },
            format!("{why}: {ROUND_OFF}"),
            move || {
                let s = scene(&format!(
                    "dim = {dim}\nparticles = {n}\nvolume_fraction = {nu}\nrestitution = 1.0\n[init]\n\
                     thermalize_collisions = 20\n[stop]\ncollisions = 1\n"
                ));
                if dim == 2 {
                    ed_elastic_drift(&generated::<2>(&s)?, 100_000)
                } else {
                    ed_elastic_drift(&generated::<3>(&s)?, 100_000)
                }
            },
        ));
    }
    v.push(row(
        "ed-3d-n1000000",
        "ed",
        "relative energy change over 2·10^6 elastic collisions",
        Expect::Pass { bound: round_off_bound(1_000_000, 2_000_000) },
        format!("10^6 particles from the shared generator (one thermalizing collision per particle): {ROUND_OFF}"),
        || {
            let s = scene(
                "dim = 3\nparticles = 1000000\nvolume_fraction = 0.25\nrestitution = 1.0\n[init]\n\
                 thermalize_collisions = 1\n[stop]\ncollisions = 1\n",
            );
            ed_elastic_drift(&generated::<3>(&s)?, 2_000_000)
        },
    ));
    v
}

/// Both engines: r = 1 over long runs.
fn elastic_drift_rows() -> Vec<Row> {
    let mut v = Vec::new();
    // --- Both: r = 1 over long runs.
    v.push(row(
        "ed-elastic-drift-1e6",
        "ed",
        "relative energy change over 10^6 collisions, N = 1000",
        Expect::Pass { bound: round_off_bound(1000, 1_000_000) },
        format!("{ROUND_OFF} (measured 1.8e-13 in tests/conservation.rs)"),
        || ed_elastic_drift(&lattice::lattice_start::<3>(1000, 0.25, 5), 1_000_000),
    ));
    v.push(row(
        "md-elastic-drift-1e5-steps",
        "md",
        "relative change of the total energy over 10^5 steps, r = 1, t_c/50",
        Expect::Pass { bound: 1e-3 },
        "velocity Verlet at t_c/50 changes E by about ±3e-5 per elastic contact (docs/physics.md), a random walk over \
         the ~10^4 contacts of the run: about 3e-3/√N_contacts·… ≲ 1e-4 relative; bound 1e-3",
        || {
            let state = lattice::lattice_start::<3>(343, 0.25, 6);
            let tc = 0.05 * theory::enskog_time(3, 0.25, 1.0, 1.0, 1.0);
            let config = MdConfig {
                contact_time: tc,
                restitution: 1.0,
                dt: tc / 50.0,
                clamp: false,
                max_overlap: 0.5,
                contact_stats: false,
            };
            let mut md = match MdEngine::new(&state, config) {
                Ok(m) => m,
                Err(e) => return Ok(refused(e)),
            };
            let e0 = md.total_energy();
            for _ in 0..100_000 {
                if let Err(e) = md.step() {
                    return Ok(refused(e));
                }
            }
            Ok(Outcome::Pass((md.total_energy() / e0 - 1.0).abs()))
        },
    ));
    v
}

fn run_md_steps<const D: usize>(state: &State<D>, config: MdConfig, steps: u64) -> Result<f64, EngineError> {
    let mut md = MdEngine::new(state, config)?;
    for _ in 0..steps {
        md.step()?;
    }
    Ok(md.max_overlap_run())
}

/// An ED run of the scene to its stop (at most `max_collisions`): the final
/// `E`, or the refusal.
fn ed_run(s: &Scene, max_collisions: u64) -> Result<Outcome, String> {
    let state = generated::<2>(s)?;
    let mut ed = EdEngine::new(
        &state,
        EdConfig { restitution: s.restitution, contact_time: s.ed_contact_time(), contact_stats: None },
    )
    .map_err(|e| e.to_string())?;
    let e0 = ed.kinetic_energy();
    let t = match s.stop_at() {
        hardsoft_core::scene::StopAt::Time(t) => t,
        hardsoft_core::scene::StopAt::Collisions(_) => f64::INFINITY,
    };
    // In slices, so that the work is bounded even if the clock stalls.
    let slices = 1000;
    for k in 1..=slices {
        let target = t * k as f64 / slices as f64;
        if let Err(e) = ed.advance(Target::Time(target)) {
            return Ok(refused(e));
        }
        if ed.collisions() > max_collisions {
            return Err(format!("more than {max_collisions} collisions before t = {target}: the run does not end"));
        }
    }
    let e = ed.kinetic_energy() / e0;
    if !e.is_finite() {
        return Err(format!("E = {e}"));
    }
    Ok(Outcome::Pass(e))
}

/// Runs every row (in parallel) and judges it.
pub fn run_suite() -> Vec<GateResult> {
    use rayon::prelude::*;
    // `HARDSOFT_STRESS_FILTER=text` runs only the rows whose id contains it.
    let filter = std::env::var("HARDSOFT_STRESS_FILTER").ok();
    let rows: Vec<Row> = rows().into_iter().filter(|r| filter.as_deref().is_none_or(|f| r.id.contains(f))).collect();
    rows.par_iter()
        .map(|r| {
            let t0 = Instant::now();
            // On its own thread, so that a row that never ends is reported
            // as hung after ROW_SECONDS instead of hanging the suite.
            let (tx, rx) = std::sync::mpsc::channel();
            let f = r.run.clone();
            std::thread::spawn(move || {
                let _ = tx.send(catch_unwind(AssertUnwindSafe(|| f())));
            });
            let got = match rx.recv_timeout(std::time::Duration::from_secs(ROW_SECONDS)) {
                Ok(g) => g,
                Err(_) => Ok(Err(format!("no result within {ROW_SECONDS} s: the row hung"))),
            };
            let wall_s = t0.elapsed().as_secs_f64();
            let (passed, value, observed) = match (&r.expect, got) {
                (_, Err(p)) => {
                    let msg = p
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default();
                    (false, f64::NAN, format!("panic: {msg}"))
                }
                (_, Ok(Err(e))) => (false, f64::NAN, format!("failure: {e}")),
                (Expect::Pass { bound }, Ok(Ok(Outcome::Pass(x)))) => (x <= *bound, x, format!("ran, {x:e}")),
                (Expect::Pass { .. }, Ok(Ok(Outcome::Refused(m)))) => (false, f64::NAN, format!("refused: {m}")),
                (Expect::Refuse { fragment }, Ok(Ok(Outcome::Refused(m)))) => {
                    (m.contains(fragment), 0.0, format!("refused: {m}"))
                }
                (Expect::Refuse { .. }, Ok(Ok(Outcome::Pass(x)))) => {
                    (false, x, format!("ran ({x:e}) instead of refusing"))
                }
            };
            eprintln!("{:<4} {:<40} {observed} ({wall_s:.1} s)", if passed { "ok" } else { "FAIL" }, r.id);
            let (expected, tolerance) = match &r.expect {
                Expect::Pass { bound } => ("pass".to_string(), *bound),
                Expect::Refuse { fragment } => (format!("refusal naming `{fragment}`"), 0.0),
            };
            GateResult {
                error: None,
                id: r.id.clone(),
                metric: r.metric.into(),
                value,
                tolerance,
                reason: format!("expected {expected}: {}", r.reason),
                passed,
                wall_s,
                detail: serde_json::to_value(StressDetail {
                    engine: r.engine.into(),
                    expected: expected.to_string(),
                    observed: observed.to_string(),
                })
                .expect("strings serialize"),
            }
        })
        .collect()
}
