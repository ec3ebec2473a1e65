//! `hardsoft run`: scene → shared initial state → engine(s) → time series,
//! written into one folder.

use crate::checkpoint::{check_stop, load_table, save_table, Checkpoints, Interrupted, RunIdentity, Task};
use crate::output::{num, opt_num, write_atomic, write_json, Table};
use crate::reference::{self, PairStyle, ReferenceCode, ReferenceOptions};
use anyhow::{bail, Context};
use hardsoft_core::scene::{EngineKind, Spacing, StopAt};
use hardsoft_core::{Checkpoint, CheckpointError, Dec, Enc, Engine, EngineError, Scene, State, Target};
use hardsoft_ed::{init::initial_state, EdConfig, EdEngine};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde_json::{json, Value};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Columns every engine's time series starts with (the public contract).
pub const BASE_COLUMNS: [&str; 5] = ["t", "tau", "E", "fc", "collisions_per_particle"];

#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Start from this state file instead of generating one.
    pub state: Option<PathBuf>,
    /// Overwrite a folder that already holds a run.
    pub force: bool,
    /// Draw progress bars (only on a terminal).
    pub progress: bool,
    /// Test-only: run the ED without the TC rule whatever the scene says,
    /// so that the tests can check that the TC gates catch it.
    pub break_tc_rule: bool,
    /// Run LAMMPS/LIGGGHTS even where a recording of the same work exists
    /// in `reference/data/` (see [`crate::recorded`]).
    pub rerun_references: bool,
    /// Continue the interrupted run in `out` from its checkpoint
    /// ([`crate::checkpoint`]).
    pub resume: bool,
}

impl RunOptions {
    /// Defaults for a run into `out`: generated state, no overwrite, no
    /// progress bars, recordings used where they match.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            out: out.into(),
            state: None,
            force: false,
            progress: false,
            break_tc_rule: false,
            rerun_references: false,
            resume: false,
        }
    }
}

/// What a finished run reports back.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub out: PathBuf,
    pub summary: Value,
}

pub const STATE_FILE: &str = "initial_state.txt";

pub fn run(name: &str, scene: &Scene, opts: &RunOptions) -> anyhow::Result<RunResult> {
    // A missing reference binary is found before any work is done (unless
    // a recording of the same work stands in for it).
    for e in &scene.engines {
        if let Some(code) = ReferenceCode::from_engine(*e) {
            let recorded = !opts.rerun_references && recording(name, scene, code).is_some();
            if !recorded {
                reference::locate_binary(code, &reference_options(scene, code)?)?;
            }
        }
    }
    // Memory and time: refused up front when they cannot fit.
    crate::limits::check(scene, rayon::current_num_threads())?;
    prepare_folder(&opts.out, opts.force, opts.resume)?;
    let identity = RunIdentity {
        name: name.to_string(),
        scene_toml: scene.to_toml(),
        rerun_references: opts.rerun_references,
        break_tc_rule: opts.break_tc_rule,
        state: opts.state.clone(),
        build: RunIdentity::this_build(),
        command_line: std::env::args().collect(),
    };
    let ck = Checkpoints::open(&opts.out, &identity, scene.output.checkpoint_minutes, opts.resume)?;
    let result = match scene.dim {
        2 => run_dim::<2>(name, scene, opts, &ck),
        3 => run_dim::<3>(name, scene, opts, &ck),
        d => bail!("dim = {d} must be 2 or 3"),
    };
    // A finished run (ok or failed: summary.json says which) needs no
    // checkpoint; an interrupted one keeps it.
    if opts.out.join("summary.json").exists() {
        ck.finish()?;
    }
    // Whichever task noticed the stop, the message names the run's folder.
    match result {
        Err(e) if crate::checkpoint::is_interrupted(&e) => Err(Interrupted { dir: opts.out.clone() }.into()),
        r => r,
    }
}

/// `hardsoft run --resume DIR`: the scene and options stored with the
/// checkpoint, continued.
pub fn resume(out: &Path, progress: bool) -> anyhow::Result<RunResult> {
    if out.join("summary.json").exists() {
        bail!("{} holds a finished run (summary.json): nothing to resume", out.display());
    }
    let id = RunIdentity::read(out)?;
    let scene = Scene::from_toml(&id.scene_toml).context("the scene stored with the checkpoint")?;
    let opts = RunOptions {
        state: id.state.clone(),
        progress,
        rerun_references: id.rerun_references,
        break_tc_rule: id.break_tc_rule,
        resume: true,
        ..RunOptions::new(out)
    };
    run(&id.name, &scene, &opts)
}

fn prepare_folder(out: &Path, force: bool, resume: bool) -> anyhow::Result<()> {
    let finished = out.join("summary.json").exists();
    if resume {
        if finished {
            bail!("{} holds a finished run (summary.json): nothing to resume", out.display());
        }
        crate::output::remove_stale_temporaries(out)?;
        return Ok(());
    }
    if finished && !force {
        bail!(
            "{} already holds a run (summary.json); choose another --out or pass --force to overwrite it",
            out.display()
        );
    }
    if out.join(crate::checkpoint::DIR).exists() && !force {
        bail!(
            "{} holds an interrupted run: continue it with `hardsoft run --resume {}`, or pass --force to start over",
            out.display(),
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))
}

pub(crate) fn progress_bar(show: bool, len: u64, what: &str) -> ProgressBar {
    if !show || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    pb.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// The initial state: read from `path` or made by the shared generator.
pub fn obtain_state<const D: usize>(
    scene: &Scene,
    path: Option<&Path>,
    progress: bool,
) -> anyhow::Result<(State<D>, Value)> {
    if let Some(p) = path {
        let s = State::<D>::read(p)?;
        check_state_matches(scene, &s)?;
        return Ok((s, json!({ "source": p.display().to_string() })));
    }
    let pb = progress_bar(progress, 1000, "thermalize");
    // Stops on a signal; a resumed run thermalizes again (deterministic).
    let (s, prep) = initial_state::<D>(scene, &mut |done, total| {
        pb.set_position((done * 1000).checked_div(total).unwrap_or(1000));
        !crate::checkpoint::stop_requested()
    })?;
    pb.finish_and_clear();
    Ok((
        s,
        json!({
            "source": "generated",
            "lattice": prep.lattice,
            "compressed_from_volume_fraction": prep.compressed_from,
            "thermalize_binary_collisions": prep.thermalize_collisions,
        }),
    ))
}

fn check_state_matches<const D: usize>(scene: &Scene, s: &State<D>) -> anyhow::Result<()> {
    let pbox = scene.pbox();
    let rel = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    if s.len() != scene.particles {
        bail!("the state file has {} particles but the scene says particles = {}", s.len(), scene.particles);
    }
    if !rel(s.pbox.length, pbox.length) || !rel(s.diameter, scene.diameter) || !rel(s.mass, scene.mass) {
        bail!(
            "the state file (box {}, diameter {}, mass {}) does not match the scene (box {} from volume_fraction = {}, diameter {}, mass {})",
            s.pbox.length,
            s.diameter,
            s.mass,
            pbox.length,
            scene.volume_fraction,
            scene.diameter,
            scene.mass
        );
    }
    Ok(())
}

/// Sampling targets: simulated times, or binary-collision counts for a
/// collision stop; the start and the stop are always included.
#[derive(Clone, Debug, PartialEq)]
pub enum Grid {
    Times(Vec<f64>),
    Collisions(Vec<u64>),
}

pub fn sampling_grid(scene: &Scene) -> Grid {
    let s = scene.output.samples;
    let frac = |k: usize| k as f64 / (s - 1) as f64;
    let log = scene.output.spacing == Spacing::Log;
    match scene.stop_at() {
        StopAt::Time(t_stop) => {
            // Log-spaced in 1 + t/t0: t0 = 2D t_E(0)/λ makes t/t0 = τ; for
            // r = 1 the unit is t_E(0).
            let t0 = match scene.scaled_time(1.0) {
                Some(tau_per_t) => 1.0 / tau_per_t,
                None => scene.enskog_time0(),
            };
            let mut g: Vec<f64> = (0..s)
                .map(|k| if log { t0 * ((1.0 + t_stop / t0).powf(frac(k)) - 1.0) } else { t_stop * frac(k) })
                .collect();
            g[0] = 0.0;
            g[s - 1] = t_stop;
            crate::clusters::with_snapshot_times(scene, Grid::Times(g))
        }
        StopAt::Collisions(c_stop) => {
            let n = scene.particles as f64;
            let per_stop = 2.0 * c_stop as f64 / n;
            let mut g: Vec<u64> = (0..s)
                .map(|k| {
                    let per = if log { (1.0 + per_stop).powf(frac(k)) - 1.0 } else { per_stop * frac(k) };
                    (per * n / 2.0).round() as u64
                })
                .collect();
            g[0] = 0;
            g[s - 1] = c_stop;
            g.dedup();
            Grid::Collisions(g)
        }
    }
}

/// One replica's shared initial state.
struct Start<const D: usize> {
    state: State<D>,
    sha: String,
    info: Value,
    wall: f64,
}

/// One engine's outcome in one replica.
struct EngineOutcome {
    kind: EngineKind,
    summary: Value,
    table: Table,
    error: Option<String>,
}

/// `base` itself for a single replica, else `base/replicas/<k>`.
fn replica_dir(base: &Path, replicas: usize, k: usize) -> PathBuf {
    if replicas == 1 {
        base.to_path_buf()
    } else {
        base.join("replicas").join(k.to_string())
    }
}

fn run_dim<const D: usize>(
    name: &str,
    scene: &Scene,
    opts: &RunOptions,
    ck: &Checkpoints,
) -> anyhow::Result<RunResult> {
    let started = Instant::now();
    let out = &opts.out;
    let m = scene.replicas;
    if opts.state.is_some() && m > 1 {
        bail!("--state gives one initial state, but the scene asks for replicas = {m}");
    }
    write_atomic(&out.join("scene.toml"), scene.to_toml().as_bytes())?;
    // The initial states, one per replica, shared by every case and engine.
    let starts: Vec<Start<D>> = (0..m)
        .into_par_iter()
        .map(|k| {
            let t = Instant::now();
            let dir = replica_dir(out, m, k);
            let task = ck.task(&format!("state-{k}"));
            if let Some(bytes) = task.finished()? {
                return resumed_start::<D>(&task, &bytes, &dir.join(STATE_FILE));
            }
            check_stop(out)?;
            let mut sk = scene.clone();
            sk.seed = scene.replica_seed(k);
            let (state, info) = obtain_state::<D>(&sk, opts.state.as_deref(), opts.progress && m == 1)
                .map_err(|e| if is_stopped(&e) { Interrupted { dir: out.clone() }.into() } else { e })?;
            let text = state.to_text();
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            write_atomic(&dir.join(STATE_FILE), text.as_bytes())?;
            let sha = hardsoft_core::state::sha256_hex(text.as_bytes());
            let wall = t.elapsed().as_secs_f64();
            let mut record = Enc::new();
            record.str(&sha);
            record.str(&info.to_string());
            record.f64(wall);
            task.complete(record)?;
            Ok(Start { state, sha, info, wall })
        })
        .collect::<anyhow::Result<_>>()?;

    let sweep = scene.is_sweep();
    let mut references = Vec::new();
    let mut failure: Option<String> = None;
    let mut cases_summary = Vec::new();
    let mut sweep_rows = Table::new(&["case", "folder", "status"]);
    let swept_keys: Vec<&str> = scene.swept().iter().map(|(k, _)| *k).collect();
    sweep_rows.header.extend(swept_keys.iter().map(|k| k.to_string()));
    sweep_rows.header.extend(scene.engines.iter().map(|e| format!("E_final_{}", e.name())));
    for (ci, case) in scene.cases().iter().enumerate() {
        let case_dir = if sweep { out.join(&case.label) } else { out.clone() };
        let grid = sampling_grid(&case.scene);
        let pb = progress_bar(opts.progress && m > 1, m as u64, "replicas");
        let label = if sweep { case.label.as_str() } else { "" };
        let outcomes: Vec<Vec<EngineOutcome>> = (0..m)
            .into_par_iter()
            .map(|k| {
                let dir = replica_dir(&case_dir, m, k);
                std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
                let recorded = |code: ReferenceCode| {
                    if opts.rerun_references {
                        return None;
                    }
                    recording(name, scene, code)?.run(label, k, &starts[k].sha)
                };
                let r = run_engines::<D>(
                    &case.scene,
                    &starts[k].state,
                    &grid,
                    &dir,
                    opts.progress && m == 1,
                    opts.break_tc_rule,
                    &recorded,
                    &|kind: EngineKind| ck.task(&format!("{ci}-{k}-{}", kind.name())),
                );
                pb.inc(1);
                r
            })
            .collect::<anyhow::Result<_>>()?;
        pb.finish_and_clear();
        for (k, o) in outcomes.iter().enumerate().flat_map(|(k, r)| r.iter().map(move |o| (k, o))) {
            if !o.summary["provenance"].is_null() {
                references.push(json!({ "engine": o.kind.name(), "case": case.label, "replica": k,
                    "provenance": o.summary["provenance"] }));
            }
        }
        let mut engines_summary = serde_json::Map::new();
        for (e, kind) in case.scene.engines.iter().enumerate() {
            let per: Vec<&EngineOutcome> = outcomes.iter().map(|r| &r[e]).collect();
            for (k, o) in per.iter().enumerate() {
                if let Some(err) = &o.error {
                    let rep = if m > 1 { format!(" (replica {k})") } else { String::new() };
                    let at = if sweep { format!(" [{}]", case.label) } else { String::new() };
                    failure.get_or_insert_with(|| format!("{} engine{rep}{at}: {err}", kind.name()));
                }
            }
            let summary = if m == 1 {
                per[0].summary.clone()
            } else {
                let tables: Vec<&Table> = per.iter().map(|o| &o.table).collect();
                let mean = mean_table(&tables)?;
                mean.write(&case_dir.join(format!("{}.csv", kind.name())))?;
                if crate::clusters::observed_engine(&case.scene) == Some(*kind) {
                    crate::clusters::write_replica_mean(&case_dir, m)?;
                }
                json!({
                    "final": final_values(&mean),
                    "status": if per.iter().any(|o| o.error.is_some()) { "failed" } else { "ok" },
                    "replicas": per.iter().map(|o| o.summary.clone()).collect::<Vec<_>>(),
                })
            };
            engines_summary.insert(kind.name().into(), summary);
        }
        let status = if outcomes.iter().flatten().any(|o| o.error.is_some()) { "failed" } else { "ok" };
        let case_summary = json!({
            "scene": name,
            "case": case.label,
            "status": status,
            "dim": D,
            "particles": scene.particles,
            "volume_fraction": scene.volume_fraction,
            "restitution": scene.restitution,
            "replicas": m,
            "enskog_time0": scene.enskog_time0(),
            "initial_state_sha256": starts.iter().map(|s| s.sha.clone()).collect::<Vec<_>>(),
            "engines": engines_summary,
        });
        if sweep {
            write_json(&case_dir.join("summary.json"), &case_summary)?;
            let mut row = vec![ci.to_string(), case.label.clone(), status.to_string()];
            row.extend(case.values.iter().map(|(_, x)| num(*x)));
            row.extend(
                case.scene.engines.iter().map(|e| opt_num(case_summary["engines"][e.name()]["final"]["E"].as_f64())),
            );
            sweep_rows.push(row);
        }
        cases_summary.push(case_summary);
    }
    if sweep {
        sweep_rows.write(&out.join("sweep.csv"))?;
    }
    let init_wall: f64 = starts.iter().map(|s| s.wall).sum();
    let mut provenance = json!({
        "program": "hardsoft",
        "version": env!("CARGO_PKG_VERSION"),
        "git_commit": env!("HARDSOFT_GIT_COMMIT"),
        "command_line": ck.identity.command_line,
        "scene": name,
        "seed": scene.seed,
        "replica_seeds": (0..m).map(|k| scene.replica_seed(k)).collect::<Vec<_>>(),
        "initial_state": if m == 1 {
            json!({ "file": STATE_FILE, "sha256": starts[0].sha, "wall_s": starts[0].wall, "how": starts[0].info })
        } else {
            json!((0..m).map(|k| json!({
                "file": format!("replicas/{k}/{STATE_FILE}"),
                "sha256": starts[k].sha,
                "wall_s": starts[k].wall,
                "how": starts[k].info,
            })).collect::<Vec<_>>())
        },
        "machine": machine(),
        "threads": rayon::current_num_threads(),
        "references": references,
        "wall_s": { "initial_states": init_wall, "total": started.elapsed().as_secs_f64() },
    });
    if opts.resume {
        provenance["resumed_with"] = json!(std::env::args().collect::<Vec<_>>());
    }
    write_json(&out.join("provenance.json"), &provenance)?;
    let mut summary = if sweep {
        json!({
            "scene": name,
            "status": if failure.is_some() { "failed" } else { "ok" },
            "swept": swept_keys,
            "cases": cases_summary,
        })
    } else {
        cases_summary.pop().expect("one case")
    };
    summary["wall_s"] = json!(started.elapsed().as_secs_f64());
    write_json(&out.join("summary.json"), &summary)?;
    if let Some(f) = failure {
        bail!("{f}\n(the rows up to the failure are kept in {}; summary.json says what happened)", out.display());
    }
    Ok(RunResult { out: out.clone(), summary })
}

/// A replica's initial state from the record of a finished task and the
/// state file it wrote (checked against the recorded SHA-256).
fn resumed_start<const D: usize>(task: &Task, record: &[u8], file: &Path) -> anyhow::Result<Start<D>> {
    let (sha, info, wall) = task.decode_done(record, |d| Ok((d.string()?, d.string()?, d.f64()?)))?;
    let text = std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    let actual = hardsoft_core::state::sha256_hex(&text);
    if actual != sha {
        bail!("{} has SHA-256 {actual}, but the checkpoint recorded {sha}: the file was changed", file.display());
    }
    let state = State::<D>::read(file)?;
    Ok(Start { state, sha, info: serde_json::from_str(&info)?, wall })
}

fn is_stopped(e: &anyhow::Error) -> bool {
    matches!(e.downcast_ref::<hardsoft_core::EngineError>(), Some(hardsoft_core::EngineError::Stopped))
}

/// Every engine of the scene from one initial state, into `dir`; an engine
/// finished before an interruption is taken from its checkpoint record.
#[allow(clippy::too_many_arguments)]
fn run_engines<const D: usize>(
    scene: &Scene,
    state: &State<D>,
    grid: &Grid,
    dir: &Path,
    progress: bool,
    break_tc_rule: bool,
    recorded: &dyn Fn(ReferenceCode) -> Option<crate::recorded::RecordedRun>,
    task_of: &dyn Fn(EngineKind) -> Task,
) -> anyhow::Result<Vec<EngineOutcome>> {
    let mut out = Vec::new();
    for kind in &scene.engines {
        let mut task = task_of(*kind);
        if let Some(bytes) = task.finished()? {
            let (summary, table, error) = task.decode_done(&bytes, |d| {
                let summary = d.string()?;
                let table = load_table(d)?;
                let error = d.string()?;
                Ok((summary, table, error))
            })?;
            let summary = serde_json::from_str(&summary)?;
            out.push(EngineOutcome { kind: *kind, summary, table, error: (!error.is_empty()).then_some(error) });
            continue;
        }
        task.check_stop()?;
        let t = Instant::now();
        let (mut summary, table, error) = match kind {
            EngineKind::Ed => run_ed::<D>(scene, state, grid, dir, progress, break_tc_rule, &mut task)?,
            EngineKind::Md => crate::md::run_md::<D>(scene, state, grid, dir, progress, &mut task)?,
            EngineKind::Lammps | EngineKind::Liggghts => {
                let code = ReferenceCode::from_engine(*kind).expect("a reference engine");
                match recorded(code) {
                    Some(rec) => recorded_reference(code, rec, dir)?,
                    None => run_reference::<D>(code, scene, state, dir)?,
                }
            }
        };
        summary["wall_s"] = json!(t.elapsed().as_secs_f64());
        summary["status"] = json!(if error.is_some() { "failed" } else { "ok" });
        if let Some(e) = &error {
            summary["error"] = json!(e.to_string());
        }
        let error = error.map(|e| e.to_string());
        let mut record = Enc::new();
        record.str(&summary.to_string());
        save_table(&mut record, &table);
        record.str(error.as_deref().unwrap_or(""));
        task.complete(record)?;
        out.push(EngineOutcome { kind: *kind, summary, table, error });
    }
    debug_assert!(out.iter().zip(&scene.engines).all(|(o, k)| o.kind == *k));
    Ok(out)
}

/// `hardsoft export`: the deck and data file of the scene's initial state.
pub fn export(code: &str, scene: &Scene, out: &Path, state: Option<&Path>, progress: bool) -> anyhow::Result<String> {
    let code = match code {
        "lammps" => ReferenceCode::Lammps,
        "liggghts" => ReferenceCode::Liggghts,
        other => bail!("`{other}`: export to `lammps` or `liggghts`"),
    };
    if scene.is_sweep() || scene.replicas > 1 {
        bail!("export writes one deck: give a scene without sweeps and with replicas = 1");
    }
    if scene.md_contact_time().is_none() {
        bail!("the deck takes its contact law from [md]: give [md] contact_time or tau_c0");
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let options = reference_options(scene, code)?;
    let deck = match scene.dim {
        2 => reference::export::<2>(code, scene, &obtain_state::<2>(scene, state, progress)?.0, out, &options)?,
        _ => reference::export::<3>(code, scene, &obtain_state::<3>(scene, state, progress)?.0, out, &options)?,
    };
    Ok(format!(
        "wrote {} and {}; run it with: cd {} && {}",
        deck.input.display(),
        deck.data.display(),
        out.display(),
        reference::shell_line(&deck.command)
    ))
}

/// The `[lammps]` / `[liggghts]` keys as the adapter's options.
pub fn reference_options(scene: &Scene, code: ReferenceCode) -> anyhow::Result<ReferenceOptions> {
    Ok(match code {
        ReferenceCode::Lammps => ReferenceOptions {
            binary: scene.lammps.binary.clone(),
            mpi_ranks: scene.lammps.mpi_ranks,
            pair_style: scene.lammps.pair_style.parse::<PairStyle>()?,
        },
        ReferenceCode::Liggghts => ReferenceOptions {
            binary: scene.liggghts.binary.clone(),
            mpi_ranks: scene.liggghts.mpi_ranks,
            pair_style: PairStyle::default(),
        },
    })
}

fn run_reference<const D: usize>(code: ReferenceCode, scene: &Scene, state: &State<D>, dir: &Path) -> EngineRun {
    let run = reference::run::<D>(code, scene, state, dir, &reference_options(scene, code)?)?;
    run.table.write(&dir.join(code.csv_file()))?;
    let mut summary = run.summary();
    summary["final"] = final_values(&run.table);
    summary["provenance"] = run.provenance();
    Ok((summary, run.table, None))
}

/// A recorded run standing in for the code: the same table, written where
/// the run would have written it, with the recording's provenance.
fn recorded_reference(code: ReferenceCode, rec: crate::recorded::RecordedRun, dir: &Path) -> EngineRun {
    rec.table.write(&dir.join(code.csv_file()))?;
    let summary = json!({
        "final": final_values(&rec.table),
        "source": "recorded",
        "version": rec.provenance["version"],
        "provenance": rec.provenance,
    });
    Ok((summary, rec.table, None))
}

/// The embedded recording of `code` for the scene `name`, if it is of this
/// scene (see [`crate::recorded`]).
fn recording(name: &str, scene: &Scene, code: ReferenceCode) -> Option<crate::recorded::Recording> {
    crate::recorded::Recording::embedded(name, code).filter(|r| r.is_of(scene))
}

/// The mean over replicas, row by row on their common grid (rows beyond
/// the shortest replica are left out), with `E_se,E_lo,E_hi`: the standard
/// error of `E` and its 95 % Student-t interval.
pub fn mean_table(tables: &[&Table]) -> anyhow::Result<Table> {
    let m = tables.len();
    anyhow::ensure!(m >= 2, "a mean over replicas needs at least two");
    let mut header: Vec<&str> = tables[0].header.iter().map(String::as_str).collect();
    header.extend_from_slice(&["E_se", "E_lo", "E_hi"]);
    let mut out = Table::new(&header);
    let rows = tables.iter().map(|t| t.rows.len()).min().unwrap_or(0);
    let e_col = tables[0].header.iter().position(|h| h == "E").context("series lacks an E column")?;
    let t975 = StudentsT::new(0.0, 1.0, (m - 1) as f64)?.inverse_cdf(0.975);
    for r in 0..rows {
        let mut row = Vec::with_capacity(header.len());
        for c in 0..tables[0].header.len() {
            let vals: Option<Vec<f64>> = tables.iter().map(|t| t.rows[r][c].parse::<f64>().ok()).collect();
            row.push(vals.map(|v| num(v.iter().sum::<f64>() / m as f64)).unwrap_or_default());
        }
        let e: Vec<f64> = tables.iter().map(|t| t.rows[r][e_col].parse::<f64>().unwrap_or(f64::NAN)).collect();
        let mean = e.iter().sum::<f64>() / m as f64;
        let var = e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1) as f64;
        let se = (var / m as f64).sqrt();
        row.extend([num(se), num(mean - t975 * se), num(mean + t975 * se)]);
        out.push(row);
    }
    Ok(out)
}

/// Engine-specific columns of a series: their names, one row's values, and
/// whatever they carry from row to row (saved with a checkpoint).
pub trait Columns<E> {
    fn names(&self) -> Vec<&'static str>;
    /// Called once on a fresh engine, before the first row.
    fn start(&mut self, _engine: &E) {}
    fn row(&mut self, engine: &mut E) -> Vec<String>;
    fn save(&self, _e: &mut Enc) {}
    fn load(&mut self, _d: &mut Dec) -> Result<(), CheckpointError> {
        Ok(())
    }
}

/// Where a series stands: the next sampling target, the rows so far, and
/// what the next row is measured against.
struct Progress {
    next: usize,
    table: Table,
    k0: f64,
    t_prev: f64,
    c_prev: u64,
}

impl Progress {
    fn save(&self, e: &mut Enc) {
        e.usize(self.next);
        save_table(e, &self.table);
        e.f64(self.k0);
        e.f64(self.t_prev);
        e.u64(self.c_prev);
    }
    fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        Ok(Self { next: d.usize()?, table: load_table(d)?, k0: d.f64()?, t_prev: d.f64()?, c_prev: d.u64()? })
    }
}

/// What [`sample_series`] gives back: the engine and columns at the end,
/// the series, the error that stopped the run if any (the rows before it
/// are kept), and the wall time spent, over all resumptions.
pub struct Sampled<E, C> {
    pub engine: E,
    pub columns: C,
    pub table: Table,
    pub error: Option<EngineError>,
    pub wall_s: f64,
}

/// Drives an engine over the sampling grid and collects the base columns
/// plus the engine's own. The engine is made by `make`, or read from the
/// task's checkpoint when resuming; between chunks of `budget` events or
/// steps the task may write a checkpoint, and on a stop the rows so far go
/// to `csv` before the run stops.
#[allow(clippy::too_many_arguments)]
pub fn sample_series<const D: usize, E: Engine<D> + Checkpoint, C: Columns<E>>(
    make: impl FnOnce() -> anyhow::Result<E>,
    mut columns: C,
    scene: &Scene,
    grid: &Grid,
    budget: u64,
    pb: &ProgressBar,
    task: &mut Task,
    csv: &Path,
) -> anyhow::Result<Sampled<E, C>> {
    let t0 = Instant::now();
    let (mut engine, mut p, wall_before) = match task.in_progress()? {
        Some(bytes) => task.decode_progress(&bytes, |d| {
            let engine = E::load(d)?;
            let p = Progress::load(d)?;
            columns.load(d)?;
            Ok((engine, p, d.f64()?))
        })?,
        None => {
            let engine = make()?;
            columns.start(&engine);
            let mut header: Vec<&str> = BASE_COLUMNS.to_vec();
            header.extend_from_slice(&["kinetic_energy", "collisions", "momentum_per_particle"]);
            header.extend(columns.names());
            let p = Progress {
                next: 0,
                table: Table::new(&header),
                k0: engine.kinetic_energy(),
                t_prev: engine.time(),
                c_prev: engine.collisions(),
            };
            (engine, p, 0.0)
        }
    };
    let n = scene.particles as f64;
    let targets: Vec<Target> = match grid {
        Grid::Times(ts) => ts.iter().map(|&t| Target::Time(t)).collect(),
        Grid::Collisions(cs) => cs.iter().map(|&c| Target::Collisions(c)).collect(),
    };
    let snapshot = |engine: &E, p: &Progress, columns: &C| {
        let mut e = Enc::new();
        engine.save(&mut e);
        p.save(&mut e);
        columns.save(&mut e);
        e.f64(wall_before + t0.elapsed().as_secs_f64());
        e
    };
    let mut error = None;
    'grid: while p.next < targets.len() {
        let k = p.next;
        loop {
            match engine.advance_some(targets[k], budget) {
                Ok(true) => break,
                Ok(false) => {
                    if let Err(stop) = task.poll(|| snapshot(&engine, &p, &columns)) {
                        p.table.write(csv)?;
                        return Err(stop);
                    }
                }
                Err(e) => {
                    error = Some(e);
                    break 'grid;
                }
            }
        }
        let (t, c) = (engine.time(), engine.collisions());
        let fc = (k > 0 && t > p.t_prev).then(|| 2.0 * (c - p.c_prev) as f64 / (n * (t - p.t_prev)));
        let ke = engine.kinetic_energy();
        let mut row = vec![
            num(t),
            opt_num(scene.scaled_time(t)),
            num(ke / p.k0),
            opt_num(fc),
            num(2.0 * c as f64 / n),
            num(ke),
            c.to_string(),
            num(engine.momentum().norm() / n),
        ];
        row.extend(columns.row(&mut engine));
        p.table.push(row);
        (p.t_prev, p.c_prev) = (t, c);
        p.next = k + 1;
        pb.set_position(p.next as u64);
        if p.next < targets.len() {
            if let Err(stop) = task.poll(|| snapshot(&engine, &p, &columns)) {
                p.table.write(csv)?;
                return Err(stop);
            }
        }
    }
    let wall_s = wall_before + t0.elapsed().as_secs_f64();
    Ok(Sampled { engine, columns, table: p.table, error, wall_s })
}

/// Final values of a series for summary.json.
pub fn final_values(table: &Table) -> Value {
    let Some(last) = table.rows.last() else { return json!({}) };
    let get = |col: &str| -> Value {
        table
            .header
            .iter()
            .position(|h| h == col)
            .and_then(|i| last[i].parse::<f64>().ok())
            .map(Value::from)
            .unwrap_or(Value::Null)
    };
    json!({
        "t": get("t"),
        "tau": get("tau"),
        "E": get("E"),
        "collisions_per_particle": get("collisions_per_particle"),
        "rows": table.rows.len(),
    })
}

/// An engine's summary, its series, and the error that stopped it, if any.
pub type EngineRun = anyhow::Result<(Value, Table, Option<EngineError>)>;

/// Events per chunk between checkpoint checks (about 20 ms).
const ED_BUDGET: u64 = 1 << 16;

/// The ED columns: the pressure when asked for, the fraction of collisions
/// made elastic by the TC rule whenever TC is on, and the spatial
/// observables (clusters, snapshots).
struct EdColumns<'a> {
    scene: &'a Scene,
    pressure: bool,
    tc: bool,
    prev_t: f64,
    prev_w: f64,
    prev_k: f64,
    prev_c: u64,
    prev_tc: u64,
    spatial: Option<crate::clusters::SpatialObserver>,
}

impl<const D: usize> Columns<EdEngine<D>> for EdColumns<'_> {
    fn names(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.pressure {
            v.push("pressure");
        }
        if self.tc {
            v.push("tc_elastic_fraction");
        }
        v
    }

    fn start(&mut self, ed: &EdEngine<D>) {
        (self.prev_t, self.prev_w, self.prev_k) = (ed.time(), ed.virial(), ed.kinetic_energy());
        (self.prev_c, self.prev_tc) = (ed.counters().collisions, ed.counters().tc_elastic);
    }

    fn row(&mut self, ed: &mut EdEngine<D>) -> Vec<String> {
        if let Some(o) = self.spatial.as_mut() {
            o.observe::<D, _>(ed, self.scene);
        }
        let (t, w, k, c) = (ed.time(), ed.virial(), ed.kinetic_energy(), ed.counters());
        let mut row = Vec::new();
        if self.pressure {
            // P = ΔW / (D N T̄ Δt) with T̄ = (K_a + K_b)/(D N), the
            // trapezoidal mean over the interval: P = ΔW / ((K_a + K_b) Δt).
            let p = (t > self.prev_t).then(|| (w - self.prev_w) / ((self.prev_k + k) * (t - self.prev_t)));
            row.push(opt_num(p));
        }
        if self.tc {
            let dc = c.collisions - self.prev_c;
            row.push(opt_num((dc > 0).then(|| (c.tc_elastic - self.prev_tc) as f64 / dc as f64)));
        }
        (self.prev_t, self.prev_w, self.prev_k, self.prev_c, self.prev_tc) = (t, w, k, c.collisions, c.tc_elastic);
        row
    }

    fn save(&self, e: &mut Enc) {
        for x in [self.prev_t, self.prev_w, self.prev_k] {
            e.f64(x);
        }
        e.u64(self.prev_c);
        e.u64(self.prev_tc);
        if let Some(o) = &self.spatial {
            o.save(e);
        }
    }

    fn load(&mut self, d: &mut Dec) -> Result<(), CheckpointError> {
        (self.prev_t, self.prev_w, self.prev_k) = (d.f64()?, d.f64()?, d.f64()?);
        (self.prev_c, self.prev_tc) = (d.u64()?, d.u64()?);
        if let Some(o) = self.spatial.as_mut() {
            o.load(d)?;
        }
        Ok(())
    }
}

fn run_ed<const D: usize>(
    scene: &Scene,
    state: &State<D>,
    grid: &Grid,
    out: &Path,
    progress: bool,
    break_tc_rule: bool,
    task: &mut Task,
) -> EngineRun {
    let contact_time = if break_tc_rule { 0.0 } else { scene.ed_contact_time() };
    let config = EdConfig { restitution: scene.restitution, contact_time };
    let pb = progress_bar(progress, scene.output.samples as u64, "ed");
    let columns = EdColumns {
        scene,
        pressure: scene.observe.pressure,
        tc: config.contact_time > 0.0,
        prev_t: 0.0,
        prev_w: 0.0,
        prev_k: 0.0,
        prev_c: 0,
        prev_tc: 0,
        spatial: crate::clusters::SpatialObserver::new(scene, grid, out, EngineKind::Ed),
    };
    let csv = out.join("ed.csv");
    let make = || Ok(EdEngine::new(state, config)?);
    let Sampled { engine: ed, columns, table, error, wall_s } =
        sample_series::<D, _, _>(make, columns, scene, grid, ED_BUDGET, &pb, task, &csv)?;
    pb.finish_and_clear();
    table.write(&csv)?;
    let c = ed.counters();
    let mut summary = json!({
        "final": final_values(&table),
        "contact_time": config.contact_time,
        "tau_c0": config.contact_time / scene.enskog_time0(),
        "collisions": c.collisions,
        "tc_elastic_collisions": c.tc_elastic,
        "cell_crossings": c.crossings,
        "stale_events": c.stale,
        "collisions_per_s": c.collisions as f64 / wall_s,
        "final_momentum_per_particle": ed.momentum().norm() / scene.particles as f64,
    });
    if let Some(o) = columns.spatial {
        summary["spatial"] = o.finish()?;
    }
    Ok((summary, table, error))
}

fn machine() -> Value {
    let read = |p: &str| std::fs::read_to_string(p).ok().map(|s| s.trim().to_string());
    let cpu = read("/proc/cpuinfo").and_then(|s| {
        s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
    });
    json!({
        "hostname": read("/proc/sys/kernel/hostname"),
        "cpu": cpu,
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
    })
}

/// The state-file text of a scene's generated initial state.
pub fn initial_state_text(scene: &Scene, progress: bool) -> anyhow::Result<String> {
    Ok(match scene.dim {
        2 => obtain_state::<2>(scene, None, progress)?.0.to_text(),
        _ => obtain_state::<3>(scene, None, progress)?.0.to_text(),
    })
}

/// A few lines for the terminal after a run.
pub fn describe(result: &RunResult) -> String {
    let mut s = format!("run written to {}", result.out.display());
    let cases: Vec<&Value> = match result.summary["cases"].as_array() {
        Some(c) => c.iter().collect(),
        None => vec![&result.summary],
    };
    for case in cases {
        let label = case["case"].as_str().filter(|l| !l.is_empty()).map(|l| format!(" [{l}]")).unwrap_or_default();
        if let Some(engines) = case["engines"].as_object() {
            for (name, e) in engines {
                let f = &e["final"];
                s.push_str(&format!(
                    "\n  {name}{label}: t = {}, tau = {}, E = {}, collisions per particle = {}",
                    f["t"], f["tau"], f["E"], f["collisions_per_particle"]
                ));
                if let Some(w) = e["wall_s"].as_f64() {
                    s.push_str(&format!(", wall {w:.2} s"));
                }
            }
        }
    }
    s
}
