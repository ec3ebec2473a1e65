//! `hardsoft run`: scene → shared initial state → engine(s) → time series,
//! written into one folder.

use crate::checkpoint::{check_stop, Checkpoints, Interrupted, RunIdentity, Task};
use crate::checkpoint::{load_table, save_table};
use crate::driver::progress_bar;
use crate::ed::run_ed;
use crate::reference::{recorded_reference, recording, reference_options, run_reference};
use crate::shard::{task_key, Deal, Selection, Shard};
use crate::state::{obtain_state_from, StateSource};
use anyhow::{bail, Context};
use hardsoft_core::scene::Case;
use hardsoft_core::scene::{EngineKind, MdStart};
use hardsoft_core::{Enc, Scene, State};
use hardsoft_reference::{self as reference, ReferenceCode};
use hardsoft_series::provenance::{
    InitialState, InitialStates, Machine, Provenance, ProvenanceWall, ReferenceEntry, StateOrigin, GIT_COMMIT,
};
use hardsoft_series::shard::{ShardRecord, SHARD_FILE};
use hardsoft_series::summary::{CaseSummary, EngineSummary, SweepSummary, FORMAT_VERSION};
use hardsoft_series::{bad_input, refuse, FolderLock, GuardStop};
use hardsoft_series::{mean_table, sampling_grid, Grid, MD_START_STATE_FILE, STATE_FILE};
use hardsoft_series::{write_atomic, write_record, Cell, Final, Status, Summary, Table};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Start from this file (a state file, extended XYZ, LAMMPS data or
    /// dump) instead of generating one.
    pub state: Option<PathBuf>,
    /// The frame of a multi-frame `state` file (from 0; the last when `None`).
    pub frame: Option<usize>,
    /// Overwrite a folder that already holds a run.
    pub force: bool,
    /// Draw progress bars (only on a terminal).
    pub progress: bool,
    /// Test-only: run the ED without the TC rule whatever the scene says,
    /// so that the tests can check that the TC gates catch it.
    pub break_tc_rule: bool,
    /// Run LAMMPS/LIGGGHTS even where a recording of the same work exists
    /// in `reference/data/` (see [`hardsoft_reference::recorded`]).
    pub rerun_references: bool,
    /// Continue the interrupted run in `out` from its checkpoint
    /// ([`crate::checkpoint`]).
    pub resume: bool,
    /// Run only this slice of the tasks, into a shard folder for
    /// `hardsoft merge` ([`crate::shard`]).
    pub shard: Option<Shard>,
    /// With `shard`: the tasks of this run in a deal over several runs
    /// ([`crate::shard::deal`]) instead of the scene's own deal.
    pub shard_deal: Option<Deal>,
}

impl RunOptions {
    /// Defaults for a run into `out`: generated state, no overwrite, no
    /// progress bars, recordings used where they match.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            out: out.into(),
            state: None,
            frame: None,
            force: false,
            progress: false,
            break_tc_rule: false,
            rerun_references: false,
            resume: false,
            shard: None,
            shard_deal: None,
        }
    }
}

/// What a finished run reports back: its summary, or for a shard its
/// record.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub out: PathBuf,
    pub summary: Option<Summary>,
    pub shard: Option<ShardRecord>,
}

pub fn run(name: &str, scene: &Scene, opts: &RunOptions) -> anyhow::Result<RunResult> {
    let selection = match opts.shard {
        Some(s) => Selection::of_shard(scene, s, opts.shard_deal.as_ref()).map_err(bad_input)?,
        None => Selection::all(),
    };
    // A missing reference binary is found before any work is done (unless
    // a recording of the same work stands in for it).
    for e in scene.engines.iter().filter(|e| selection.wants_engine(**e)) {
        if let Some(code) = ReferenceCode::from_engine(*e) {
            let recorded = !opts.rerun_references && recording(name, scene, code).is_some();
            if !recorded {
                reference::locate_binary(code, &reference_options(scene, code)?)?;
            }
        }
    }
    // Memory and time: refused up front when they cannot fit.
    let threads = rayon::current_num_threads();
    crate::limits::check_estimate(scene, selection.estimate(scene, threads)).map_err(bad_input)?;
    // A starting configuration is checked before anything is written.
    if let (Some(path), false) = (&opts.state, opts.resume) {
        if scene.replicas > 1 {
            return Err(refuse(format_args!(
                "--state gives one initial state, but the scene asks for replicas = {}",
                scene.replicas
            )));
        }
        crate::state::check_source(scene, &StateSource { path: path.clone(), frame: opts.frame }).map_err(bad_input)?;
    }
    // One command at a time in a folder; released however the run ends.
    let _lock = FolderLock::take(&opts.out)?;
    prepare_folder(&opts.out, opts.force, opts.resume)?;
    let identity = RunIdentity {
        name: name.to_string(),
        scene_toml: scene.to_toml(),
        rerun_references: opts.rerun_references,
        break_tc_rule: opts.break_tc_rule,
        state: opts.state.clone(),
        frame: opts.frame,
        build: RunIdentity::this_build(),
        command_line: std::env::args().collect(),
        shard: opts.shard,
        shard_deal: opts.shard_deal.clone(),
    };
    let ck = Checkpoints::open(&opts.out, &identity, scene.output.checkpoint_minutes, opts.resume)?;
    execute(name, scene, opts, ck, &selection)
}

/// Runs the selected tasks with the checkpoint folder `ck` open.
fn execute(
    name: &str,
    scene: &Scene,
    opts: &RunOptions,
    ck: Checkpoints,
    selection: &Selection,
) -> anyhow::Result<RunResult> {
    let result = match scene.dim {
        2 => run_dim::<2>(name, scene, opts, &ck, selection),
        3 => run_dim::<3>(name, scene, opts, &ck, selection),
        d => bail!("dim = {d} must be 2 or 3"),
    };
    // A finished run (ok or failed: summary.json says which) needs no
    // checkpoint; an interrupted one keeps it (a finished shard has
    // kept its records under another name).
    if opts.out.join("summary.json").exists() {
        ck.finish()?;
    }
    // Whichever task noticed the stop, the message names the run's folder.
    match result {
        Err(e) if crate::checkpoint::is_interrupted(&e) => Err(Interrupted { dir: opts.out.clone() }.into()),
        r => r,
    }
}

/// The run assembled from the finished tasks' records gathered in
/// `out/checkpoint/` (by `hardsoft merge`): the summaries, replica means
/// and provenance a single run writes, by the same code; nothing is run.
pub(crate) fn assemble_from_records(
    name: &str,
    scene: &Scene,
    out: &Path,
    identity: &RunIdentity,
) -> anyhow::Result<RunResult> {
    let ck = Checkpoints::gathered(out, identity)?;
    let opts = RunOptions {
        state: identity.state.clone(),
        rerun_references: identity.rerun_references,
        break_tc_rule: identity.break_tc_rule,
        ..RunOptions::new(out)
    };
    execute(name, scene, &opts, ck, &Selection::records())
}

/// `hardsoft run --resume DIR`: the scene and options stored with the
/// checkpoint, continued.
pub fn resume(out: &Path, progress: bool) -> anyhow::Result<RunResult> {
    if out.join("summary.json").exists() {
        return Err(refuse(format_args!("{} holds a finished run (summary.json): nothing to resume", out.display())));
    }
    crate::shard::before_resume(out).map_err(bad_input)?;
    let id = RunIdentity::read(out).map_err(bad_input)?;
    let scene = Scene::from_toml(&id.scene_toml).context("the scene stored with the checkpoint")?;
    let opts = RunOptions {
        state: id.state.clone(),
        frame: id.frame,
        progress,
        rerun_references: id.rerun_references,
        break_tc_rule: id.break_tc_rule,
        resume: true,
        shard: id.shard,
        shard_deal: id.shard_deal.clone(),
        ..RunOptions::new(out)
    };
    run(&id.name, &scene, &opts)
}

fn prepare_folder(out: &Path, force: bool, resume: bool) -> anyhow::Result<()> {
    let finished = out.join("summary.json").exists() || out.join(SHARD_FILE).exists();
    if resume {
        if finished {
            return Err(refuse(format_args!(
                "{} holds a finished run (summary.json): nothing to resume",
                out.display()
            )));
        }
        hardsoft_series::output::remove_stale_temporaries(out)?;
        return Ok(());
    }
    if finished && !force {
        return Err(refuse(format_args!(
            "{} already holds a run (summary.json or shard.json); choose another --out or pass --force to overwrite it",
            out.display()
        )));
    }
    if force {
        crate::shard::remove_record(out)?;
    }
    if out.join(crate::checkpoint::DIR).exists() && !force {
        return Err(refuse(format_args!(
            "{} holds an interrupted run: continue it with `hardsoft run --resume {}`, or pass --force to start over",
            out.display(),
            out.display()
        )));
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))
}
/// One replica's shared initial state.
struct Start<const D: usize> {
    state: State<D>,
    sha: String,
    info: StateOrigin,
    wall: f64,
}

/// One engine's outcome in one replica.
struct EngineOutcome {
    kind: EngineKind,
    summary: EngineSummary,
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
    selection: &Selection,
) -> anyhow::Result<RunResult> {
    let started = Instant::now();
    let out = &opts.out;
    let m = scene.replicas;
    if opts.state.is_some() && m > 1 {
        return Err(refuse(format_args!("--state gives one initial state, but the scene asks for replicas = {m}")));
    }
    write_atomic(&out.join("scene.toml"), scene.to_toml().as_bytes())?;
    let starts = initial_states::<D>(scene, opts, ck, selection)?;
    let mut cases = Vec::new();
    for (ci, case) in scene.cases().iter().enumerate() {
        let case_dir = if scene.is_sweep() { out.join(&case.label) } else { out.clone() };
        cases.push(run_case::<D>(name, scene, case, ci, &case_dir, &starts, opts, ck, selection)?);
    }
    if selection.shard.is_some() {
        let states = starts.iter().enumerate().filter_map(|(k, s)| s.as_ref().map(|s| (k, s.sha.clone()))).collect();
        let done = cases.iter().enumerate().flat_map(|(ci, per)| {
            per.iter().enumerate().flat_map(move |(k, os)| os.iter().map(move |o| ((ci, k, o.kind), o.error.clone())))
        });
        let record = crate::shard::finish(ck, name, scene, selection, states, done.collect(), started)?;
        return Ok(RunResult { out: out.clone(), summary: None, shard: Some(record) });
    }
    let starts: Vec<Start<D>> = starts.into_iter().map(|s| s.expect("a whole run makes every state")).collect();
    assemble::<D>(name, scene, opts, ck, &starts, &cases, started)
}

/// The summaries of a whole run from its tasks' outcomes (per case, per
/// replica): replica means, `sweep.csv`, `provenance.json`, `summary.json`.
fn assemble<const D: usize>(
    name: &str,
    scene: &Scene,
    opts: &RunOptions,
    ck: &Checkpoints,
    starts: &[Start<D>],
    cases: &[Vec<Vec<EngineOutcome>>],
    started: Instant,
) -> anyhow::Result<RunResult> {
    let out = &opts.out;
    let sweep = scene.is_sweep();
    let mut references = Vec::new();
    let mut failure: Option<(String, bool)> = None;
    let mut cases_summary = Vec::new();
    let swept_keys: Vec<String> = scene.swept().iter().map(|(k, _)| k.to_string()).collect();
    let mut sweep_rows = Table::new(&["case", "folder", "status"]);
    sweep_rows.header.extend(swept_keys.iter().cloned());
    sweep_rows.header.extend(scene.engines.iter().map(|e| format!("E_final_{}", e.name())));
    let shas: Vec<String> = starts.iter().map(|s| s.sha.clone()).collect();
    for ((ci, case), outcomes) in scene.cases().iter().enumerate().zip(cases) {
        let case_dir = if sweep { out.join(&case.label) } else { out.clone() };
        for (k, o) in outcomes.iter().enumerate().flat_map(|(k, r)| r.iter().map(move |o| (k, o))) {
            if let Some(provenance) = &o.summary.provenance {
                references.push(ReferenceEntry {
                    case: case.label.clone(),
                    engine: o.kind.name().to_string(),
                    provenance: provenance.clone(),
                    replica: k,
                });
            }
        }
        let case_summary = summarize_case::<D>(name, scene, case, &case_dir, &shas, outcomes, &mut failure)?;
        if sweep {
            write_record(&case_dir.join("summary.json"), &case_summary)?;
            let mut row = vec![Cell::from(ci), Cell::from(case.label.as_str()), Cell::from(case_summary.status.name())];
            row.extend(case.values.iter().map(|(_, x)| Cell::from(*x)));
            row.extend(case.scene.engines.iter().map(|e| Cell::from(case_summary.engines[e.name()].final_values.e)));
            sweep_rows.push(row);
        }
        cases_summary.push(case_summary);
    }
    if sweep {
        sweep_rows.write(&out.join("sweep.csv"))?;
    }
    write_record(&out.join("provenance.json"), &provenance(name, scene, opts, ck, starts, references, started))?;
    let summary = if sweep {
        Summary::Sweep(SweepSummary {
            cases: cases_summary,
            cpu: Some(hardsoft_core::cpu_description()),
            format_version: FORMAT_VERSION,
            scene: name.to_string(),
            simd: Some(simd_name()),
            status: Status::from_failed(failure.is_some()),
            swept: swept_keys,
            wall_s: started.elapsed().as_secs_f64(),
        })
    } else {
        let case = cases_summary.pop().expect("one case");
        Summary::Case(CaseSummary {
            cpu: Some(hardsoft_core::cpu_description()),
            simd: Some(simd_name()),
            wall_s: Some(started.elapsed().as_secs_f64()),
            ..case
        })
    };
    write_record(&out.join("summary.json"), &summary)?;
    if let Some((f, guard)) = failure {
        let msg =
            format!("{f}\n(the rows up to the failure are kept in {}; summary.json says what happened)", out.display());
        // ED and MD stop on their guards (collapse, overlap, instability);
        // a reference code that failed is not one of them.
        return Err(if guard { GuardStop(msg).into() } else { anyhow::anyhow!(msg) });
    }
    Ok(RunResult { out: out.clone(), summary: Some(summary), shard: None })
}

/// The initial states, one per replica, shared by every case and engine.
/// A shard makes only the states of its tasks' replicas (`None` for the
/// others).
fn initial_states<const D: usize>(
    scene: &Scene,
    opts: &RunOptions,
    ck: &Checkpoints,
    selection: &Selection,
) -> anyhow::Result<Vec<Option<Start<D>>>> {
    let out = &opts.out;
    let m = scene.replicas;
    (0..m)
        .into_par_iter()
        .map(|k| {
            if !selection.wants_replica(None, k) {
                return Ok(None);
            }
            let t = Instant::now();
            let dir = replica_dir(out, m, k);
            let task = ck.task(&format!("state-{k}"));
            if let Some(record) = task.finished(|d| Ok((d.string()?, d.string()?, d.f64()?)))? {
                return resumed_start::<D>(record, &dir.join(STATE_FILE)).map(Some);
            }
            if selection.records_only {
                bail!("no record of replica {k}'s initial state among the shards");
            }
            check_stop(out)?;
            let mut sk = scene.clone();
            sk.seed = scene.replica_seed(k);
            let source = opts.state.as_ref().map(|p| StateSource { path: p.clone(), frame: opts.frame });
            let (state, info) = obtain_state_from::<D>(&sk, source.as_ref(), opts.progress && m == 1).map_err(|e| {
                if is_stopped(&e) {
                    Interrupted { dir: out.clone() }.into()
                } else {
                    e
                }
            })?;
            let text = state.to_text();
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            write_atomic(&dir.join(STATE_FILE), text.as_bytes())?;
            let sha = hardsoft_core::state::sha256_hex(text.as_bytes());
            let wall = t.elapsed().as_secs_f64();
            let mut record = Enc::new();
            record.str(&sha);
            record.str(&serde_json::to_string(&info)?);
            record.f64(wall);
            task.complete(record)?;
            Ok(Some(Start { state, sha, info, wall }))
        })
        .collect()
}

/// Every replica of one case: the engines' outcomes, per replica.
#[allow(clippy::too_many_arguments)]
fn run_case<const D: usize>(
    name: &str,
    scene: &Scene,
    case: &Case,
    ci: usize,
    case_dir: &Path,
    starts: &[Option<Start<D>>],
    opts: &RunOptions,
    ck: &Checkpoints,
    selection: &Selection,
) -> anyhow::Result<Vec<Vec<EngineOutcome>>> {
    let m = scene.replicas;
    let grid = sampling_grid(&case.scene);
    let pb = progress_bar(opts.progress && m > 1, m as u64, "replicas");
    let label = if scene.is_sweep() { case.label.as_str() } else { "" };
    let outcomes = (0..m)
        .into_par_iter()
        .map(|k| {
            if !selection.wants_replica(Some(ci), k) {
                return Ok(Vec::new());
            }
            let start = starts[k].as_ref().expect("the state of a selected replica is made");
            let dir = replica_dir(case_dir, m, k);
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            let recorded = |code: ReferenceCode, sha: &str| {
                if opts.rerun_references {
                    return None;
                }
                recording(name, scene, code)?.run(label, k, sha)
            };
            let r = run_engines::<D>(
                &case.scene,
                &start.state,
                &grid,
                &dir,
                opts.progress && m == 1,
                opts.break_tc_rule,
                &recorded,
                &start.sha,
                &Tasks { ck, selection, case: ci, replica: k },
            );
            pb.inc(1);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    Ok(outcomes)
}

/// The summary of one case from its outcomes; with replicas, writes the
/// replica means. The first engine error goes to `failure`.
fn summarize_case<const D: usize>(
    name: &str,
    scene: &Scene,
    case: &Case,
    case_dir: &Path,
    shas: &[String],
    outcomes: &[Vec<EngineOutcome>],
    failure: &mut Option<(String, bool)>,
) -> anyhow::Result<CaseSummary> {
    let m = scene.replicas;
    let sweep = scene.is_sweep();
    let mut engines = std::collections::BTreeMap::new();
    for (e, kind) in case.scene.engines.iter().enumerate() {
        let per: Vec<&EngineOutcome> = outcomes.iter().map(|r| &r[e]).collect();
        for (k, o) in per.iter().enumerate() {
            if let Some(err) = &o.error {
                let rep = if m > 1 { format!(" (replica {k})") } else { String::new() };
                let at = if sweep { format!(" [{}]", case.label) } else { String::new() };
                let guard = matches!(kind, EngineKind::Ed | EngineKind::Md);
                failure.get_or_insert_with(|| (format!("{} engine{rep}{at}: {err}", kind.name()), guard));
            }
        }
        let summary = if m == 1 {
            per[0].summary.clone()
        } else {
            let tables: Vec<&Table> = per.iter().map(|o| &o.table).collect();
            let mean = mean_table(&tables)?;
            mean.write(&case_dir.join(format!("{}.csv", kind.name())))?;
            if crate::clusters::observed_engine(&case.scene) == Some(*kind) {
                crate::clusters::write_replica_mean(case_dir, m)?;
            }
            let mut extra = std::collections::BTreeMap::new();
            if case.scene.observe.contacts && matches!(kind, EngineKind::Ed | EngineKind::Md) {
                crate::contacts::write_replica_sum(case_dir, m, *kind)?;
                let replicas: Vec<_> = per.iter().map(|o| &o.summary.extra).collect();
                if let Some(pooled) = crate::contacts::pool(&replicas) {
                    extra.insert("contacts".to_string(), pooled);
                }
            }
            EngineSummary {
                final_values: Final::of(&mean),
                status: Status::from_failed(per.iter().any(|o| o.error.is_some())),
                replicas: per.iter().map(|o| o.summary.clone()).collect(),
                extra,
                ..EngineSummary::default()
            }
        };
        engines.insert(kind.name().to_string(), summary);
    }
    Ok(CaseSummary {
        case: case.label.clone(),
        cpu: None,
        dim: D,
        engines,
        enskog_time0: scene.enskog_time0(),
        format_version: FORMAT_VERSION,
        initial_state_sha256: shas.to_vec(),
        particles: scene.particles,
        replicas: m,
        restitution: scene.restitution,
        scene: name.to_string(),
        simd: None,
        status: Status::from_failed(outcomes.iter().flatten().any(|o| o.error.is_some())),
        volume_fraction: scene.volume_fraction,
        wall_s: None,
    })
}

/// The SIMD path the engines of this process run (they choose it by the
/// same rule; a bad `HARDSOFT_SIMD` has stopped them before any output).
pub(crate) fn simd_name() -> String {
    hardsoft_core::SimdPath::chosen().map_or_else(|e| format!("unknown ({e})"), |p| p.name().to_string())
}

/// `provenance.json`: build, command, machine, initial states, references.
fn provenance<const D: usize>(
    name: &str,
    scene: &Scene,
    opts: &RunOptions,
    ck: &Checkpoints,
    starts: &[Start<D>],
    references: Vec<ReferenceEntry>,
    started: Instant,
) -> Provenance {
    let m = scene.replicas;
    let state = |k: usize, file: String| InitialState {
        file,
        how: starts[k].info.clone(),
        sha256: starts[k].sha.clone(),
        wall_s: starts[k].wall,
    };
    let initial_state = if m == 1 {
        InitialStates::One(state(0, STATE_FILE.to_string()))
    } else {
        InitialStates::Replicas((0..m).map(|k| state(k, format!("replicas/{k}/{STATE_FILE}"))).collect())
    };
    Provenance {
        command_line: ck.identity.command_line.clone(),
        cpu: Some(hardsoft_core::cpu_description()),
        format_version: FORMAT_VERSION,
        git_commit: GIT_COMMIT.to_string(),
        initial_state,
        machine: Machine::this(),
        md_start: (scene.md.start == MdStart::SoftThermalized).then(|| {
            format!(
                "soft-thermalized: MD, LAMMPS and LIGGGHTS start from {MD_START_STATE_FILE} in each case's and \
                 replica's folder (the shared state run elastically as soft spheres, r = 1 and the same k, for \
                 {} contacts per particle, rescaled to T = {}); ED starts from the shared initial state, so a \
                 replica's ED and MD runs do not start from the same state",
                scene.init.thermalize_collisions, scene.temperature
            )
        }),
        merged_from: Vec::new(),
        program: "hardsoft".to_string(),
        references,
        replica_seeds: (0..m).map(|k| scene.replica_seed(k)).collect(),
        resumed_with: opts.resume.then(|| std::env::args().collect()),
        scene: name.to_string(),
        seed: scene.seed,
        simd: Some(simd_name()),
        threads: rayon::current_num_threads(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        wall_s: ProvenanceWall {
            initial_states: starts.iter().map(|s| s.wall).sum(),
            total: started.elapsed().as_secs_f64(),
        },
    }
}

/// A replica's initial state from the record of a finished task (SHA-256,
/// how it was made, wall time) and the state file it wrote (checked against
/// the recorded SHA-256).
fn resumed_start<const D: usize>((sha, info, wall): (String, String, f64), file: &Path) -> anyhow::Result<Start<D>> {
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
    recorded: &dyn Fn(ReferenceCode, &str) -> Option<hardsoft_reference::recorded::RecordedRun>,
    shared_sha: &str,
    tasks: &Tasks,
) -> anyhow::Result<Vec<EngineOutcome>> {
    let mut out = Vec::new();
    // With `[md] start = "soft-thermalized"`, made once when the first
    // engine that starts from it runs (the same bits when remade).
    let mut soft: Option<Result<crate::md::MdStartState<D>, hardsoft_core::EngineError>> = None;
    for kind in &scene.engines {
        let Some(mut task) = tasks.task(*kind) else { continue };
        let finished = task.finished(|d| {
            let summary = d.string()?;
            let table = load_table(d)?;
            let error = d.string()?;
            Ok((summary, table, error))
        })?;
        if let Some((summary, table, error)) = finished {
            let summary = serde_json::from_str(&summary)?;
            out.push(EngineOutcome { kind: *kind, summary, table, error: (!error.is_empty()).then_some(error) });
            continue;
        }
        if tasks.selection.records_only {
            bail!("no record of task {} among the shards", task_key(tasks.case, tasks.replica, *kind));
        }
        task.check_stop()?;
        let t = Instant::now();
        let soft_start = *kind != EngineKind::Ed && scene.md.start == MdStart::SoftThermalized;
        if soft_start && soft.is_none() {
            // A guard's stop of the elastic run is the engine's failure
            // (kept in summary.json, as a stop of the run itself would be).
            soft = Some(match crate::md::soft_start::<D>(scene, state, dir) {
                Ok(s) => Ok(s),
                Err(e) => Err(e.downcast::<hardsoft_core::EngineError>()?),
            });
        }
        let from = soft.as_ref().filter(|_| soft_start);
        let made = match from {
            Some(Ok(s)) => Some(s),
            Some(Err(e)) => {
                let (summary, table, error) = crate::md::failed_start(*kind, e.clone())?;
                let error = error.map(|e| e.to_string());
                out.push(EngineOutcome {
                    kind: *kind,
                    summary: EngineSummary { error: error.clone(), status: Status::Failed, ..summary },
                    table,
                    error,
                });
                continue;
            }
            None => None,
        };
        let (md_state, sha) = made.map_or((state, shared_sha), |s| (&s.state, s.sha256.as_str()));
        let (mut summary, table, error) = match kind {
            EngineKind::Ed => run_ed::<D>(scene, state, grid, dir, progress, break_tc_rule, &mut task)?,
            EngineKind::Md => crate::md::run_md::<D>(scene, md_state, grid, dir, progress, &mut task)?,
            EngineKind::Lammps | EngineKind::Liggghts => {
                let code = ReferenceCode::from_engine(*kind).expect("a reference engine");
                match recorded(code, sha) {
                    Some(rec) => recorded_reference(code, rec, dir)?,
                    None => run_reference::<D>(code, scene, md_state, dir)?,
                }
            }
        };
        if let Some(s) = made {
            summary.extra.insert("start".into(), s.record.clone());
        }
        summary.wall_s = Some(t.elapsed().as_secs_f64());
        summary.status = Status::from_failed(error.is_some());
        let error = error.map(|e| e.to_string());
        summary.error.clone_from(&error);
        let mut record = Enc::new();
        record.str(&serde_json::to_string(&summary)?);
        save_table(&mut record, &table);
        record.str(error.as_deref().unwrap_or(""));
        task.complete(record)?;
        out.push(EngineOutcome { kind: *kind, summary, table, error });
    }
    Ok(out)
}

/// The checkpoint tasks of one replica of one case, those selected.
struct Tasks<'a> {
    ck: &'a Checkpoints,
    selection: &'a Selection,
    case: usize,
    replica: usize,
}

impl Tasks<'_> {
    fn task(&self, kind: EngineKind) -> Option<Task> {
        self.selection
            .wants(self.case, self.replica, kind)
            .then(|| self.ck.task(&task_key(self.case, self.replica, kind)))
    }
}

/// A few lines for the terminal after a run.
pub fn describe(result: &RunResult) -> String {
    let show = |x: Option<f64>| serde_json::Value::from(x).to_string();
    if let Some(shard) = &result.shard {
        return crate::shard::describe(&result.out, shard);
    }
    let mut s = format!("run written to {}", result.out.display());
    for case in result.summary.iter().flat_map(Summary::cases) {
        let label = if case.case.is_empty() { String::new() } else { format!(" [{}]", case.case) };
        for (name, e) in &case.engines {
            let f = &e.final_values;
            s.push_str(&format!(
                "\n  {name}{label}: t = {}, tau = {}, E = {}, collisions per particle = {}",
                show(f.t),
                show(f.tau),
                show(f.e),
                show(f.collisions_per_particle)
            ));
            if let Some(w) = e.wall_s {
                s.push_str(&format!(", wall {w:.2} s"));
            }
        }
    }
    s
}
