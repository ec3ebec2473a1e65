//! The validation gates as a table of data: each row names its gate, the
//! scenes it reads (or the binary contacts the command measures for it),
//! the suites it belongs to, the measured part of its tolerance with the
//! reason, and the evaluation that reads the finished run folders. Running
//! the scenes is the command's business (`hardsoft validate`); this module
//! only reads what the runs wrote.

use crate::jcheck;
use crate::theory::{self, JSolution, Psi};
use hardsoft_series::stats::mean_se;
use hardsoft_series::{GateResult, Series};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Suite {
    Ci,
    Full,
    /// The stability matrix of edge cases (the runner's stress suite).
    Stress,
}

/// Deliberately wrong inputs, for the test that every gate can fail.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// Added to the restitution the theory is evaluated with.
    pub theory_restitution_offset: f64,
    /// Replaces the MD steps per contact.
    pub md_steps_per_contact: Option<f64>,
    /// Runs the ED without the TC rule while the theory expects it.
    pub break_tc_rule: bool,
    /// Added to Alder–Hoover–Young's C0 (1.90 ± 0.01) in `ed-eos-2d-dense`.
    pub ahy_c0_offset: f64,
    /// The run of this gate scene fails (every gate that reads it must be
    /// reported as an error, and the others still run).
    pub fail_scene: Option<&'static str>,
}

impl Faults {
    /// The restitution the theory is evaluated with for a run at `r`.
    fn theory_restitution(&self, r: f64) -> f64 {
        (r + self.theory_restitution_offset).clamp(0.0, 1.0)
    }
}

/// A scene a gate reads: `hardsoft validate` runs it into `<out>/<name>`.
#[derive(Clone, Debug, PartialEq)]
pub struct GateScene {
    pub name: String,
    pub toml: String,
}

/// One head-on binary contact swept over contact phases, measured by the
/// command (the checks run no engine): the worst relative error of
/// restitution and contact time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinaryContact {
    pub restitution: f64,
    pub steps_per_contact: f64,
    pub worst_error: f64,
}

/// What a gate needs before it can be evaluated.
#[derive(Clone, Debug, PartialEq)]
pub enum Needs {
    /// Finished runs of these scenes.
    Runs(Vec<GateScene>),
    /// Binary contacts at these (restitution, steps per contact), swept over
    /// this many contact phases.
    BinaryContacts { cases: Vec<(f64, f64)>, phases: usize },
}

/// What the command hands a gate's evaluation.
pub struct Input<'a> {
    /// The run folder of each scene of [`Needs::Runs`], in order.
    pub dirs: &'a [PathBuf],
    /// The measured contacts of [`Needs::BinaryContacts`], in order.
    pub contacts: &'a [BinaryContact],
    pub faults: Faults,
}

/// A gate's measurement: everything of its result but the row's data.
pub struct Measured {
    pub value: f64,
    pub tolerance: f64,
    pub passed: bool,
    pub detail: Value,
    /// The reason with the run's numbers filled in.
    pub reason: String,
}

impl Measured {
    /// `value` against `tolerance`: passed when within it.
    fn within(value: f64, tolerance: f64, detail: Value, reason: String) -> Self {
        Self { value, tolerance, passed: value <= tolerance, detail, reason }
    }

    /// A gate over several points, each against its own tolerance: the
    /// worst point's value and tolerance, passed only when every gated
    /// point is within its own.
    fn points(g: &Gate, worst: (f64, f64), passed: bool, points: Vec<Value>) -> Self {
        Self { value: worst.0, tolerance: worst.1, passed, detail: json!(points), reason: g.reason.clone() }
    }
}

type Measure = Box<dyn Fn(&Gate, &Input) -> anyhow::Result<Measured> + Send + Sync>;

/// One row of the table.
pub struct Gate {
    pub id: String,
    pub metric: String,
    pub suites: &'static [Suite],
    pub needs: Needs,
    /// The measured (non-statistical) part of the tolerance: a theory error
    /// or an accuracy target. Statistical gates add 3 standard errors of
    /// their own runs to it.
    pub tolerance: f64,
    /// Why that tolerance; `{…}` marks a number the run fills in.
    pub reason: String,
    measure: Measure,
}

impl Gate {
    /// The scenes this gate reads (none for binary contacts).
    pub fn scenes(&self) -> &[GateScene] {
        match &self.needs {
            Needs::Runs(s) => s,
            Needs::BinaryContacts { .. } => &[],
        }
    }

    /// Evaluates the gate on its finished inputs. `run_wall` is its share
    /// of the wall time of the runs it read (added to the evaluation's own).
    pub fn evaluate(&self, input: &Input, run_wall: f64) -> anyhow::Result<Vec<GateResult>> {
        let t0 = Instant::now();
        let m = (self.measure)(self, input)?;
        Ok(vec![GateResult {
            error: None,
            id: self.id.clone(),
            metric: self.metric.clone(),
            value: m.value,
            tolerance: m.tolerance,
            reason: m.reason,
            passed: m.passed,
            wall_s: run_wall + t0.elapsed().as_secs_f64(),
            detail: m.detail,
        }])
    }
}

const CI_FULL: &[Suite] = &[Suite::Ci, Suite::Full];
const FULL: &[Suite] = &[Suite::Full];

fn gate(
    id: impl Into<String>,
    metric: impl Into<String>,
    suites: &'static [Suite],
    needs: Needs,
    tolerance: f64,
    reason: impl Into<String>,
    measure: impl Fn(&Gate, &Input) -> anyhow::Result<Measured> + Send + Sync + 'static,
) -> Gate {
    Gate {
        id: id.into(),
        metric: metric.into(),
        suites,
        needs,
        tolerance,
        reason: reason.into(),
        measure: Box::new(measure),
    }
}

fn runs(scenes: impl IntoIterator<Item = (String, String)>) -> Needs {
    Needs::Runs(scenes.into_iter().map(|(name, toml)| GateScene { name, toml }).collect())
}

/// Every gate, in the order they run and are reported.
pub fn table() -> Vec<Gate> {
    let mut v = enskog_gates();
    v.extend(haff_gates());
    v.extend(tc_gates());
    v.push(md_binary_gate());
    v.extend(ed_md_gates());
    v.push(eos_gate());
    v.push(eos_2d_dense_gate());
    v.push(eos_3d_gate());
    v.push(haff_dense_gate());
    v
}

/// The gates of a suite, in order (none for the stress suite, which the
/// runner's own table covers).
pub fn suite(suite: Suite) -> Vec<Gate> {
    table().into_iter().filter(|g| g.suites.contains(&suite)).collect()
}

fn replica_series(dir: &Path, engine: &str, replicas: usize) -> anyhow::Result<Vec<Series>> {
    (0..replicas).map(|k| Series::read(&dir.join(format!("replicas/{k}/{engine}.csv")))).collect()
}

// ---------------------------------------------------------------- Enskog

const REPLICAS: usize = 4;

/// Measured accuracy of the Enskog collision rate with `g_D` at ν = 0.25
/// (elastic ED, N = 4000, 200 collisions per particle): +0.06 % in 2D
/// (Henderson), +0.45 % in 3D (Carnahan–Starling), rounded up.
fn enskog_rate_error(dim: usize) -> f64 {
    if dim == 2 {
        0.001
    } else {
        0.005
    }
}

fn enskog_scene(dim: usize) -> String {
    format!(
        "dim = {dim}\nparticles = 2000\nvolume_fraction = 0.25\nrestitution = 1.0\nreplicas = {REPLICAS}\n\
         [init]\nthermalize_collisions = 50\n[stop]\ncollisions = 200\n[output]\nsamples = 3\nspacing = \"linear\"\n"
    )
}

fn enskog_gates() -> Vec<Gate> {
    [2usize, 3]
        .into_iter()
        .map(|dim| {
            gate(
                format!("ed-enskog-{dim}d"),
                "|f_c t_E − 1|, elastic, ν = 0.25",
                CI_FULL,
                runs([(format!("enskog-{dim}d"), enskog_scene(dim))]),
                enskog_rate_error(dim),
                format!(
                    "3 standard errors over {REPLICAS} replicas ({{3se}}) + {} for g_D: measured +0.06 % (2D, \
                     Henderson) and +0.45 % (3D, Carnahan–Starling) at ν = 0.25, N = 4000",
                    enskog_rate_error(dim)
                ),
                move |g, input| {
                    let te = theory::enskog_time(dim, 0.25, 1.0, 1.0, 1.0);
                    let rel: Vec<f64> = replica_series(&input.dirs[0], "ed", REPLICAS)?
                        .iter()
                        .map(|s| {
                            let (t, c) = (s.col("t")?, s.col("collisions_per_particle")?);
                            Ok(c[c.len() - 1] / t[t.len() - 1] * te - 1.0)
                        })
                        .collect::<anyhow::Result<_>>()?;
                    let (m, se) = mean_se(&rel);
                    let tol = g.tolerance + 3.0 * se;
                    Ok(Measured::within(
                        m.abs(),
                        tol,
                        json!({ "relative_deviation": m, "standard_error": se }),
                        g.reason.replace("{3se}", &format!("{:.1e}", 3.0 * se)),
                    ))
                },
            )
        })
        .collect()
}

// ---------------------------------------------------------------- Haff

fn haff_scene(dim: usize, large: bool) -> String {
    // 2D: N = 200 keeps L = 50 a at a third of L_c ≈ 150 a (r = 0.99); at
    // N = 400 (L = 70 a) this box already cools slower than Haff, +0.9 % ±
    // 0.3 % at τ = 10 over 16 replicas (measured), a finite-box effect.
    let (n, replicas) = match (dim, large) {
        (3, false) => (4000, REPLICAS),
        (3, true) => (16000, REPLICAS),
        _ => (200, 32),
    };
    format!(
        "dim = {dim}\nparticles = {n}\nvolume_fraction = 0.25\nrestitution = 0.99\nreplicas = {replicas}\n\
         [stop]\ntau = 10.0\n[output]\nsamples = 21\n"
    )
}

fn haff_gates() -> Vec<Gate> {
    [(3usize, false, CI_FULL), (2, false, CI_FULL), (3, true, FULL)]
        .into_iter()
        .map(|(dim, large, suites)| {
            let name = format!("haff-{dim}d{}", if large { "-large" } else { "" });
            gate(
                format!("ed-{name}"),
                "max over τ ≤ 10 of |E/E_τ − 1| (Haff with the Sonine factor), r = 0.99",
                suites,
                runs([(name.clone(), haff_scene(dim, large))]),
                enskog_rate_error(dim),
                format!(
                    "per τ: 3 standard errors of the replica mean + the measured error of the Enskog rate ({}) \
                     times 2τ/(1+τ); shown at the τ closest to its bound, τ = {{tau}}",
                    enskog_rate_error(dim)
                ),
                move |g, input| {
                    let s = Series::read(&input.dirs[0].join("ed.csv"))?;
                    let (taus, e, se) = (s.col("tau")?, s.col("E")?, s.col("E_se")?);
                    let r = input.faults.theory_restitution(0.99);
                    // Bound per τ: 3 SE + the measured g_D rate error carried
                    // into E, |d ln E / d ln rate| = 2τ/(1+τ). Reported: the τ
                    // closest to its bound.
                    let (mut worst, mut worst_tol, mut worst_tau) = (0.0f64, 1.0f64, 0.0);
                    for k in 1..taus.len() {
                        let tau_th = taus[k] * theory::dissipation(r) / theory::dissipation(0.99);
                        let dev = (e[k] / theory::haff_energy_sonine(tau_th, r, dim) - 1.0).abs();
                        let tol = 3.0 * se[k] / e[k] + g.tolerance * 2.0 * taus[k] / (1.0 + taus[k]);
                        if dev / tol >= worst / worst_tol {
                            (worst, worst_tol, worst_tau) = (dev, tol, taus[k]);
                        }
                    }
                    Ok(Measured::within(
                        worst,
                        worst_tol,
                        json!({ "worst_tau": worst_tau }),
                        g.reason.replace("{tau}", &format!("{worst_tau:.3}")),
                    ))
                },
            )
        })
        .collect()
}

// ---------------------------------------------------------------- TC and J

fn tc_scene() -> String {
    format!(
        "dim = 3\nparticles = {TC_PARTICLES}\nvolume_fraction = 0.25\nrestitution = 0.99\nreplicas = {REPLICAS}\n\
         [stop]\ntau = 100.0\n[ed]\ntau_c0 = [0.03, 0.1, 0.3]\n[output]\nsamples = 60\n"
    )
}

/// N of the TC gates' scene.
const TC_PARTICLES: usize = 2000;

fn tc_gates() -> Vec<Gate> {
    TC_TAU_C0
        .into_iter()
        .map(|tau_c0| {
            gate(
                format!("ed-tc-j-{tau_c0}"),
                format!(
                    "largest |z| over the windows of τ ≤ 100 of the replica mean of E/E_J − 1 (third-order Ψ, \
                     averaged over each window) against the expansion's measured error, τ_c(0) = {tau_c0}"
                ),
                CI_FULL,
                runs([("tc-j".to_string(), tc_scene())]),
                jcheck::z_bound(jcheck::WINDOWS.len()),
                format!(
                    "z = (D − ε(N))/√(σ(N)²/m + se_ε²): D the replica mean of E/E_J − 1 averaged over a window, ε(N) \
                     and σ(N) the expansion's measured error and one replica's spread at N = {TC_PARTICLES} \
                     (docs/physics.md), m = {REPLICAS}; the gate's false-alarm rate is at most {}; {{worst}}",
                    jcheck::ALPHA
                ),
                move |g, input| tc_measure(g, input, tau_c0),
            )
        })
        .collect()
}

/// τ_c(0) of the TC gates.
const TC_TAU_C0: [f64; 3] = [0.03, 0.1, 0.3];

fn tc_measure(g: &Gate, input: &Input, tau_c0: f64) -> anyhow::Result<Measured> {
    let case = input.dirs[0].join(format!("tau_c0={tau_c0}"));
    let j = JSolution::solve(tau_c0, Psi::ThirdOrder, 100.0)?;
    let r = input.faults.theory_restitution(0.99);
    let reps = (0..REPLICAS)
        .map(|k| {
            let s = Series::read(&case.join(format!("replicas/{k}/ed.csv")))?;
            // The theory's τ for a different restitution (fault test).
            let tau: Vec<f64> =
                s.col("tau")?.iter().map(|t| t * theory::dissipation(r) / theory::dissipation(0.99)).collect();
            let (t, y) = jcheck::deviations(&tau, s.col("E")?, &j);
            // Back on the run's τ, so the windows are the run's.
            Ok((t.iter().map(|t| t * theory::dissipation(0.99) / theory::dissipation(r)).collect(), y))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let setting = jcheck::Setting { dim: 3, particles: TC_PARTICLES, volume_fraction: 0.25, restitution: 0.99, tau_c0 };
    let c = jcheck::check(&setting, &reps).map_err(|why| anyhow::anyhow!("no J check: {why}"))?;
    let w = c.worst();
    Ok(Measured {
        value: w.z.abs(),
        tolerance: c.z_bound,
        passed: c.passed,
        detail: jcheck_detail(&c),
        reason: g.reason.replace("{worst}", &jcheck_worst(&c)),
    })
}

/// The windows of a J check as JSON (gates and report checks).
pub fn jcheck_detail(c: &jcheck::JCheck) -> Value {
    let windows: Vec<Value> = c
        .windows
        .iter()
        .map(|w| {
            json!({ "window": [w.stat.window.lo, w.stat.window.hi], "replicas": w.stat.replicas,
                "mean": w.stat.mean, "replica_sd": w.stat.sd, "expected": w.expected.mean,
                "expected_se": w.expected.mean_se, "sigma": w.expected.sd, "z": w.z, "p": w.p })
        })
        .collect();
    json!({ "windows": windows, "z_bound": c.z_bound, "p_adjusted": c.p_adjusted })
}

/// The worst window of a J check in words.
pub fn jcheck_worst(c: &jcheck::JCheck) -> String {
    let w = c.worst();
    let k = c.windows.len();
    format!(
        "{k} window{} covered, each held at |z| ≤ {:.2} (α/{k}, α = {}); worst {} ≤ τ ≤ {}: D = {:+.3} %, \
         ε(N) = {:+.3} ± {:.3} %, σ(N)/√m = {:.3} %, z = {:+.2}, p = {:.2e} ({k}p = {:.2e})",
        if k == 1 { "" } else { "s" },
        c.z_bound,
        jcheck::ALPHA,
        w.stat.window.lo,
        w.stat.window.hi,
        100.0 * w.stat.mean,
        100.0 * w.expected.mean,
        100.0 * w.expected.mean_se,
        100.0 * w.expected.sd / (w.stat.replicas as f64).sqrt(),
        w.z,
        w.p,
        c.p_adjusted,
    )
}

// ---------------------------------------------------------------- MD

fn md_binary_gate() -> Gate {
    gate(
        "md-binary",
        "worst relative error of restitution and contact time over contact phases",
        CI_FULL,
        // Binary head-on contacts swept over 32 contact phases.
        Needs::BinaryContacts { cases: vec![(0.99, 500.0), (0.9, 500.0), (0.5, 1000.0)], phases: 32 },
        1e-3,
        "first-order scheme: measured 3.9e-4 (r = 0.9, t_c/500) and 7.1e-4 (r = 0.5, t_c/1000); 1e-3 is the \
         accuracy asked of one contact at those steps",
        |g, input| {
            let worst = input.contacts.iter().map(|c| c.worst_error).fold(0.0f64, f64::max);
            let rows: Vec<Value> = input
                .contacts
                .iter()
                .map(|c| {
                    json!({ "restitution": c.restitution, "steps_per_contact": c.steps_per_contact,
                        "worst_error": c.worst_error })
                })
                .collect();
            Ok(Measured::within(worst, g.tolerance, json!(rows), g.reason.clone()))
        },
    )
}

/// One N = 512 run scatters by about 3 % in E: 8 replicas for the MD gates.
const ED_MD_REPLICAS: usize = 8;

/// ED and MD from the same states at a small contact time. N = 512 at
/// r = 0.9 is a small box (L = 20.5 a against L_c ≈ 28 a) that cools slower
/// than Haff: the ED reference, 40 replicas of this scene, gives
/// E/E_Haff = 1.0154 ± 0.0023 at τ = 0.5 and 1.0250 ± 0.0031 at τ = 1
/// (2026-12-13). That measured deviation is the theory error of the MD gate.
const HCS_512_DEVIATION: [(f64, f64); 2] = [(0.5, 0.0154), (1.0, 0.0250)];

/// The allowance for the different multi-contact corrections of the TC model
/// and soft spheres, in the ED–MD gate.
const ED_MD_ALLOWANCE: f64 = 0.005;

fn ed_md_scene() -> String {
    format!(
        "dim = 3\nparticles = 512\nvolume_fraction = 0.25\nrestitution = 0.9\nreplicas = {ED_MD_REPLICAS}\n\
         engines = [\"ed\", \"md\"]\n[stop]\ntau = 1.0\n[ed]\ntau_c0 = 0.003\n[md]\ntau_c0 = 0.003\n\
         [output]\nsamples = 3\nspacing = \"linear\"\n"
    )
}

fn ed_md_gates() -> Vec<Gate> {
    let scene = || runs([("ed-md".to_string(), ed_md_scene())]);
    vec![
        gate(
            "md-haff",
            "max over τ ∈ {0.5, 1} of |E_MD/E_τ − 1|, 3D N = 512, r = 0.9, τ_c(0) = 0.003",
            CI_FULL,
            scene(),
            // The larger of the per-τ deviations (each τ is gated with its own).
            HCS_512_DEVIATION[1].1,
            "measured slow cooling of this small box in the ED (40 replicas: +1.5 % at τ = 0.5, +2.5 % at τ = 1) \
             + 3 standard errors over 8 replicas",
            |g, input| ed_md_measure(g, input, false),
        ),
        gate(
            "ed-md",
            "max over τ ∈ {0.5, 1} of |E_MD/E_ED − 1| from the same initial states, τ_c(0) = 0.003",
            CI_FULL,
            scene(),
            ED_MD_ALLOWANCE,
            "3 standard errors of the paired ratio over 8 replicas + 0.5 %: the TC and soft-sphere multi-contact \
             corrections differ by about 30 % of the J effect 2·1.268√π τ_c(0) ≈ 1.3 %",
            |g, input| ed_md_measure(g, input, true),
        ),
    ]
}

/// `md-haff` (MD against Haff, tolerance per τ the measured deviation of
/// this box) or, with `paired`, `ed-md` (MD over ED from the same states).
fn ed_md_measure(g: &Gate, input: &Input, paired: bool) -> anyhow::Result<Measured> {
    let ed = replica_series(&input.dirs[0], "ed", ED_MD_REPLICAS)?;
    let md = replica_series(&input.dirs[0], "md", ED_MD_REPLICAS)?;
    let (mut worst, mut worst_tol, mut pass) = (0.0f64, 0.0, true);
    let r = input.faults.theory_restitution(0.9);
    for (k, (tau_ref, deviation)) in HCS_512_DEVIATION.iter().enumerate() {
        let row = k + 1;
        let tau = ed[0].col("tau")?[row];
        anyhow::ensure!((tau - tau_ref).abs() < 1e-9, "ed-md scene grid changed: τ = {tau}");
        let ratio: Vec<f64> = if paired {
            md.iter().zip(&ed).map(|(a, b)| Ok(a.col("E")?[row] / b.col("E")?[row])).collect::<anyhow::Result<_>>()?
        } else {
            // MD rows sit on the first step boundary at or after the grid
            // time: compare each with Haff at its own τ.
            md.iter()
                .map(|s| {
                    let tau_th = s.col("tau")?[row] * theory::dissipation(r) / theory::dissipation(0.9);
                    Ok(s.col("E")?[row] / theory::haff_energy(tau_th))
                })
                .collect::<anyhow::Result<_>>()?
        };
        let (q, qse) = mean_se(&ratio);
        let tol = if paired { g.tolerance } else { *deviation } + 3.0 * qse;
        if (q - 1.0).abs() > tol {
            pass = false;
        }
        if (q - 1.0).abs() >= worst {
            (worst, worst_tol) = ((q - 1.0).abs(), tol);
        }
    }
    Ok(Measured { value: worst, tolerance: worst_tol, passed: pass, detail: Value::Null, reason: g.reason.clone() })
}

// ---------------------------------------------------------------- EOS

/// Elastic 2D pressure against the global equation of state: gated where the
/// fluid branch holds; the ordered range is reported. Measured (N = 2000, 2
/// replicas, 200 collisions per particle): ν = 0.3 +0.1 %, 0.5 −0.3 %,
/// 0.65 −2.4 %, 0.7 +3.9 %, 0.75 +18.6 %, 0.8 +16.5 % (a hexagonal start in
/// a square box is a strained crystal: its pressure is not the relaxed
/// crystal's of the fit).
const EOS_POINTS: [(f64, Option<f64>); 6] =
    [(0.3, Some(0.01)), (0.5, Some(0.01)), (0.65, Some(0.03)), (0.7, None), (0.75, None), (0.8, None)];

fn eos_scene(nu: f64) -> String {
    format!(
        "dim = 2\nparticles = 2000\nvolume_fraction = {nu}\nrestitution = 1.0\nreplicas = 2\n\
         [init]\nthermalize_collisions = 200\n[stop]\ncollisions = 200\n[observe]\npressure = true\n\
         [output]\nsamples = 11\nspacing = \"linear\"\n"
    )
}

fn eos_gate() -> Gate {
    gate(
        "ed-eos-2d",
        "|P/P_global − 1|, elastic 2D, ν = 0.3, 0.5, 0.65 (0.7–0.8 reported, not gated)",
        CI_FULL,
        runs(EOS_POINTS.iter().map(|(nu, _)| (format!("eos-{nu}"), eos_scene(*nu)))),
        // The largest of the per-point tolerances (EOS_POINTS).
        0.03,
        "measured: +0.1 % (0.3), −0.3 % (0.5), −2.4 % (0.65, the fluid branch near ordering): 1 % at 0.3 and 0.5, \
         3 % at 0.65; in the ordered range the strained lattice start does not reach the relaxed crystal of the \
         fit (+4 % to +19 %), so the formula is not a check there",
        |g, input| {
            let mut points = Vec::new();
            let (mut worst, mut worst_tol, mut pass) = (0.0f64, 1.0f64, true);
            for ((nu, tol), dir) in EOS_POINTS.into_iter().zip(input.dirs) {
                let s = Series::read(&dir.join("ed.csv"))?;
                let p: Vec<f64> = s.col("pressure")?.iter().copied().filter(|x| x.is_finite()).collect();
                let (pm, _) = mean_se(&p);
                let rel = pm / theory::pressure_global_2d(nu) - 1.0;
                if let Some(tol) = tol {
                    if rel.abs() > tol {
                        pass = false;
                    }
                    if rel.abs() / tol >= worst / worst_tol {
                        (worst, worst_tol) = (rel.abs(), tol);
                    }
                }
                points
                    .push(json!({ "volume_fraction": nu, "pressure": pm, "global_eos": theory::pressure_global_2d(nu),
                    "relative": rel, "gated": tol.is_some(), "tolerance": tol }));
            }
            Ok(Measured::points(g, (worst, worst_tol), pass, points))
        },
    )
}

/// The 2D crystal: N = 10864 = 97 × 112 sites, rows that match the square
/// box to 0.005 % (`ny/nx = 1.15464` against `2/√3 = 1.15470`), started as
/// that hexagonal lattice (`[init] lattice = "crystal"`), against the
/// Alder–Hoover–Young solid. Measured (2 replicas, 200 collisions per
/// particle): P/P_AHY − 1 = +1.59 % (0.72), +0.41 % (0.75), +0.03 % (0.8),
/// +0.007 % (0.85), against AHY's own uncertainty of 0.24 %, 0.17 %, 0.09 %
/// and 0.04 %; P/P_global − 1 = −4.4 %, −0.41 %, −0.01 %, +0.002 %. AHY expand about close packing (`α = (ν_max − ν)/ν`); at
/// α ≥ 0.2, near melting (ν ≈ 0.72), the crystal lies above them, so 0.72
/// and 0.75 are reported, not gated. Started from the square lattice the
/// auto start picks there, the same gas lies 17 % above (a defective
/// solid).
///
/// Below, the fluid: compressed from ν = 0.3 (`lattice = "compressed"`) and
/// equilibrated. Measured over 5000 collisions per particle in blocks of
/// 1000: at 0.65 no drift (7.412, 7.412, 7.409, 7.407, 7.396); at 0.70 (the
/// fluid–hexatic coexistence) the pressure falls over the first block
/// (9.445 → 9.38) and then scatters by ±0.3 % without a trend, so these
/// points thermalize 1200 collisions per particle. Against the global
/// equation of state: −2.3 % (0.65, its Henderson fluid branch −2.5 %) and
/// +0.7 % (0.70); its accuracy there is not known, so they are reported.
const EOS_2D_DENSE_POINTS: [(f64, bool); 6] =
    [(0.65, false), (0.7, false), (0.72, false), (0.75, false), (0.8, true), (0.85, true)];

/// Above this the start is the crystal, below the compressed fluid.
const EOS_2D_CRYSTAL_FROM: f64 = 0.72;

fn eos_2d_dense_scene(nu: f64) -> String {
    let (lattice, thermalize) = if nu >= EOS_2D_CRYSTAL_FROM { ("crystal", 200) } else { ("compressed", 1200) };
    format!(
        "dim = 2\nparticles = 10864\nvolume_fraction = {nu}\nrestitution = 1.0\nreplicas = 2\n\
         [init]\nthermalize_collisions = {thermalize}\nlattice = \"{lattice}\"\n[stop]\ncollisions = 200\n\
         [observe]\npressure = true\n[output]\nsamples = 11\nspacing = \"linear\"\n"
    )
}

fn eos_2d_dense_gate() -> Gate {
    gate(
        "ed-eos-2d-dense",
        "|P − P_AHY| / bound, elastic 2D crystal (N = 97 × 112), ν = 0.8, 0.85 (0.72, 0.75 and the compressed \
         fluid at 0.65, 0.7 reported)",
        CI_FULL,
        runs(EOS_2D_DENSE_POINTS.iter().map(|(nu, _)| (format!("eos-2d-dense-{nu}"), eos_2d_dense_scene(*nu)))),
        1.0,
        "bound: 2 × the uncertainty of Alder–Hoover–Young from C0 = 1.90 ± 0.01 and C1 = 0.67 ± 0.07 + 3 standard \
         errors of the replica mean; measured +0.03 % (0.8) and +0.007 % (0.85); near melting (0.72, 0.75) the \
         crystal lies +1.6 % and +0.4 % above the expansion about close packing, reported; the global equation \
         of state is reported beside it",
        |g, input| {
            let mut points = Vec::new();
            let (mut worst, mut pass) = (0.0f64, true);
            for ((nu, gated), dir) in EOS_2D_DENSE_POINTS.into_iter().zip(input.dirs) {
                let (p, se) = mean_pressure(dir, 2)?;
                let (ahy, ahy_se) = theory::pressure_ahy_2d(nu);
                // C0 enters pV/(NkT) as an additive constant.
                let ahy = ahy + input.faults.ahy_c0_offset;
                let bound = 2.0 * ahy_se + 3.0 * se;
                let ratio = (p - ahy).abs() / bound;
                if gated {
                    pass &= ratio <= g.tolerance;
                    worst = worst.max(ratio);
                }
                points.push(json!({
                    "volume_fraction": nu, "pressure": p, "pressure_se": se, "ahy": ahy, "ahy_se": ahy_se,
                    "relative_to_ahy": p / ahy - 1.0, "bound": bound, "gated": gated,
                    "global_eos": theory::pressure_global_2d(nu),
                    "relative_to_global_eos": p / theory::pressure_global_2d(nu) - 1.0,
                }));
            }
            Ok(Measured::points(g, (worst, g.tolerance), pass, points))
        },
    )
}

/// Elastic 3D pressure: the fluid against Carnahan–Starling (`4 ν g_3`), the
/// crystal against Speedy's fcc fit. N = 4000 is 10³ fcc cells, so above
/// ν = π/6 (where no simple cubic lattice fits) the start is an unstrained
/// fcc crystal in the cubic box. Fluid–solid coexistence lies at about
/// ν = 0.494–0.545: ν = 0.5 is the metastable fluid (the simple cubic start
/// melts), 0.55 and 0.6 the crystal. Measured (4 replicas, 400 collisions
/// per particle): P/P_CS − 1 = +0.12 % (0.1), +0.28 % (0.2), +0.44 % (0.3),
/// +0.21 % (0.4), +0.27 % (0.45), +0.17 % (0.5); P/P_fcc − 1 = +0.005 %
/// (0.55), +0.002 % (0.6); against Carnahan–Starling the crystal is 40 % and
/// 45 % lower.
const EOS_3D_POINTS: [(f64, Phase); 8] = [
    (0.1, Phase::Fluid),
    (0.2, Phase::Fluid),
    (0.3, Phase::Fluid),
    (0.4, Phase::Fluid),
    (0.45, Phase::Fluid),
    (0.5, Phase::Fluid),
    (0.55, Phase::Crystal),
    (0.6, Phase::Crystal),
];

/// Carnahan–Starling's own error in this range is a few 0.1 % (it lies
/// slightly below simulated pressures); 1 % leaves room for it and for the
/// statistics of 2 replicas (0.1 %).
const EOS_3D_FLUID_TOLERANCE: f64 = 0.01;
/// Speedy's fit reproduces simulated crystal pressures to about 0.1 %;
/// measured here within 0.01 %.
const EOS_3D_CRYSTAL_TOLERANCE: f64 = 0.005;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Fluid,
    Crystal,
}

fn eos_3d_scene(nu: f64) -> String {
    format!(
        "dim = 3\nparticles = 4000\nvolume_fraction = {nu}\nrestitution = 1.0\nreplicas = 2\n\
         [init]\nthermalize_collisions = 200\n[stop]\ncollisions = 200\n[observe]\npressure = true\n\
         [output]\nsamples = 11\nspacing = \"linear\"\n"
    )
}

/// The time-averaged pressure of a run, averaged over its replicas.
fn mean_pressure(dir: &Path, replicas: usize) -> anyhow::Result<(f64, f64)> {
    let per: Vec<f64> = replica_series(dir, "ed", replicas)?
        .iter()
        .map(|s| Ok(mean_se(&s.col("pressure")?.iter().copied().filter(|x| x.is_finite()).collect::<Vec<_>>()).0))
        .collect::<anyhow::Result<_>>()?;
    Ok(mean_se(&per))
}

fn eos_3d_gate() -> Gate {
    gate(
        "ed-eos-3d",
        "|P/P_ref − 1|, elastic 3D: Carnahan–Starling for the fluid (ν = 0.1 … 0.5), Speedy's fcc crystal \
         (ν = 0.55, 0.6)",
        CI_FULL,
        runs(EOS_3D_POINTS.iter().map(|(nu, _)| (format!("eos-3d-{nu}"), eos_3d_scene(*nu)))),
        EOS_3D_FLUID_TOLERANCE,
        "fluid 1 % (Carnahan–Starling lies a few 0.1 % below simulations here; measured +0.12 … +0.44 %), crystal \
         0.5 % (Speedy's fit holds to about 0.1 %; measured within 0.01 %); the crystal lies 40–45 % below \
         Carnahan–Starling, so a melted or strained start fails",
        |g, input| {
            let mut points = Vec::new();
            let (mut worst, mut worst_tol, mut pass) = (0.0f64, 1.0f64, true);
            for ((nu, phase), dir) in EOS_3D_POINTS.into_iter().zip(input.dirs) {
                let (p, se) = mean_pressure(dir, 2)?;
                let (reference, tol) = match phase {
                    Phase::Fluid => (theory::pressure_elastic(3, nu), EOS_3D_FLUID_TOLERANCE),
                    Phase::Crystal => (theory::pressure_fcc_3d(nu), EOS_3D_CRYSTAL_TOLERANCE),
                };
                let rel = p / reference - 1.0;
                pass &= rel.abs() <= tol;
                if rel.abs() / tol >= worst / worst_tol {
                    (worst, worst_tol) = (rel.abs(), tol);
                }
                points.push(json!({
                    "volume_fraction": nu, "phase": format!("{phase:?}").to_lowercase(), "pressure": p,
                    "pressure_se": se, "reference": reference, "relative": rel, "tolerance": tol,
                    "carnahan_starling": theory::pressure_elastic(3, nu),
                }));
            }
            Ok(Measured::points(g, (worst, worst_tol), pass, points))
        },
    )
}

/// The dense 3D homogeneous cooling state against Haff's law, with `t_E`
/// from the elastic pressure measured at the same ν (`g_eff = P/(4ν)`, Eq.
/// (5) with the global correction) and, for comparison, from
/// Carnahan–Starling's `g_3`. Measured (N = 4000, 4 replicas, r = 0.99,
/// τ ≤ 10): `g_eff/g_3 = 1.0045` (ν = 0.35) and 1.0027 (0.45); largest
/// deviations with g_eff +0.76 % (0.35, τ = 10) and +0.28 % (0.45, τ = 10),
/// with g_3 −0.38 % (0.35, τ = 5) and −0.30 % (0.45, τ = 0.6). In 3D up to
/// ν = 0.45 Carnahan–Starling is within 0.5 % of the measured contact value,
/// so the uncorrected law does not fail there; the HCS cools a little
/// slower than the pressure's collision rate says as τ grows.
const HAFF_DENSE_NUS: [f64; 2] = [0.35, 0.45];

fn haff_dense_scenes(nu: f64) -> [(String, String); 2] {
    let gas = format!("dim = 3\nparticles = 4000\nvolume_fraction = {nu}\nreplicas = {REPLICAS}\n");
    [
        (
            format!("haff-3d-dense-{nu}-pressure"),
            format!(
                "{gas}restitution = 1.0\n[init]\nthermalize_collisions = 200\n[stop]\ncollisions = 400\n\
                 [observe]\npressure = true\n[output]\nsamples = 21\nspacing = \"linear\"\n"
            ),
        ),
        (
            format!("haff-3d-dense-{nu}"),
            format!("{gas}restitution = 0.99\n[stop]\ntau = 10.0\n[output]\nsamples = 21\n"),
        ),
    ]
}

fn haff_dense_gate() -> Gate {
    gate(
        "ed-haff-3d-dense",
        "max over τ ≤ 10 of |E/E_τ − 1|, Haff with the Sonine factor and t_E from the measured pressure, r = 0.99, \
         ν = 0.35, 0.45",
        FULL,
        runs(HAFF_DENSE_NUS.iter().flat_map(|nu| haff_dense_scenes(*nu))),
        enskog_rate_error(3),
        format!(
            "per τ: 3 standard errors of the replica mean + the measured error of the 3D Enskog rate ({}) times \
             2τ/(1+τ), as ed-haff-3d; t_E from g_eff = P/(4ν) of the elastic run at the same ν; shown at the \
             τ closest to its bound, {{worst}}",
            enskog_rate_error(3)
        ),
        |g, input| {
            let mut points = Vec::new();
            let (mut worst, mut worst_tol, mut label) = (0.0f64, 1.0f64, String::new());
            for (nu, dirs) in HAFF_DENSE_NUS.into_iter().zip(input.dirs.chunks(2)) {
                let (p, p_se) = mean_pressure(&dirs[0], REPLICAS)?;
                // τ of the run is from g_3; t_E ∝ 1/g, so τ_eff = τ g_eff/g_3.
                let ratio = theory::effective_contact_probability(3, nu, p) / theory::contact_probability(3, nu);
                let s = Series::read(&dirs[1].join("ed.csv"))?;
                let (taus, e, se) = (s.col("tau")?, s.col("E")?, s.col("E_se")?);
                let r = input.faults.theory_restitution(0.99);
                let scale = theory::dissipation(r) / theory::dissipation(0.99);
                let (mut dev_eff, mut dev_cs): (f64, f64) = (0.0, 0.0);
                for k in 1..taus.len() {
                    let haff = |tau: f64| theory::haff_energy_sonine(tau * scale, r, 3);
                    let dev = e[k] / haff(taus[k] * ratio) - 1.0;
                    let tol = 3.0 * se[k] / e[k] + g.tolerance * 2.0 * taus[k] / (1.0 + taus[k]);
                    if dev.abs() / tol >= worst / worst_tol {
                        (worst, worst_tol) = (dev.abs(), tol);
                        label = format!("ν = {nu}, τ = {:.3}", taus[k]);
                    }
                    dev_eff = if dev.abs() > dev_eff.abs() { dev } else { dev_eff };
                    let dev3 = e[k] / haff(taus[k]) - 1.0;
                    dev_cs = if dev3.abs() > dev_cs.abs() { dev3 } else { dev_cs };
                }
                points.push(json!({
                    "volume_fraction": nu, "pressure": p, "pressure_se": p_se, "g_eff_over_g3": ratio,
                    "largest_deviation_g_eff": dev_eff, "largest_deviation_g3": dev_cs,
                }));
            }
            Ok(Measured::within(worst, worst_tol, json!(points), g.reason.replace("{worst}", &label)))
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_the_gates_of_each_suite_in_order() {
        let ids = |s| suite(s).into_iter().map(|g| g.id).collect::<Vec<_>>();
        // The ci ids and their order are the end-to-end test's (tests/validate.rs);
        // here: full is ci plus the large and the dense 3D Haff gates,
        // stress has no gates.
        let ci = ids(Suite::Ci);
        assert_eq!(ci.first().map(String::as_str), Some("ed-enskog-2d"));
        let full = ids(Suite::Full);
        assert_eq!(full.len(), ci.len() + 2);
        assert!(ci.iter().all(|id| full.contains(id)));
        assert!(full.contains(&"ed-haff-3d-large".to_string()));
        assert!(full.contains(&"ed-haff-3d-dense".to_string()));
        assert!(ids(Suite::Stress).is_empty());
    }

    #[test]
    fn every_gate_scene_parses() {
        for g in table() {
            for s in g.scenes() {
                hardsoft_core::Scene::from_toml(&s.toml).unwrap_or_else(|e| panic!("{}: {e}", s.name));
            }
        }
    }
}
