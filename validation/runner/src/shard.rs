//! Shards of a run: `hardsoft run SCENE --shard K/M` runs the K-th of M
//! slices of the run's tasks (one engine run per case × replica × engine).
//!
//! The slices are balanced by the resource guard's estimate of each task
//! ([`crate::limits`]), not by their count: the tasks are dealt out, the
//! costliest first, each to the shard it leaves least loaded, a shard
//! that lacks the task's replica paying for that initial state too (each
//! shard makes the states of its replicas from the scene's random seed, bit-identical to
//! a full run's). The deal depends on the scene alone, so every shard
//! process computes the same split.

use crate::checkpoint::{Checkpoints, RunIdentity};
use crate::limits::{engine_work, state_work};
use anyhow::{bail, Context};
use hardsoft_core::scene::EngineKind;
use hardsoft_core::Scene;
use hardsoft_series::provenance::Machine;
use hardsoft_series::shard::{ShardRecord, ShardState, ShardTask, SHARD_FILE, TASKS_DIR};
use hardsoft_series::summary::FORMAT_VERSION;
use hardsoft_series::{write_record, Status};
use std::collections::BTreeSet;
use std::fmt;
use std::path::Path;
use std::str::FromStr;
use std::time::Instant;

/// `K/M`: the K-th (1-based) of M shards.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub m: usize,
}

impl FromStr for Shard {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> anyhow::Result<Self> {
        let bad = || anyhow::anyhow!("--shard = `{s}`: give K/M, the K-th of M shards, both whole numbers (e.g. 2/4)");
        let (k, m) = s.split_once('/').ok_or_else(bad)?;
        let (k, m): (usize, usize) = (k.trim().parse().map_err(|_| bad())?, m.trim().parse().map_err(|_| bad())?);
        if m == 0 {
            anyhow::bail!("--shard = {s}: M = 0, there must be at least one shard");
        }
        if !(1..=m).contains(&k) {
            anyhow::bail!("--shard = {s}: K = {k} is outside 1..{m}");
        }
        Ok(Shard { k, m })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.m)
    }
}

/// The name of one engine run in checkpoints and shard records.
pub fn task_key(case: usize, replica: usize, engine: EngineKind) -> String {
    format!("{case}-{replica}-{}", engine.name())
}

/// One engine run of a run and its estimated cost.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedTask {
    /// Index of the case in [`Scene::cases`].
    pub case: usize,
    /// The case's folder name (empty without a sweep).
    pub label: String,
    pub replica: usize,
    pub engine: EngineKind,
    /// Estimated seconds ([`crate::limits::Work::seconds`]).
    pub cost_s: f64,
}

impl PlannedTask {
    pub fn key(&self) -> String {
        task_key(self.case, self.replica, self.engine)
    }
}

/// Every task of the scene, in run order (case, replica, engine).
pub fn tasks(scene: &Scene) -> Vec<PlannedTask> {
    let mut out = Vec::new();
    let sweep = scene.is_sweep();
    for (ci, case) in scene.cases().iter().enumerate() {
        for k in 0..case.scene.replicas {
            for e in &case.scene.engines {
                out.push(PlannedTask {
                    case: ci,
                    label: if sweep { case.label.clone() } else { String::new() },
                    replica: k,
                    engine: *e,
                    cost_s: engine_work(&case.scene, *e).seconds(),
                });
            }
        }
    }
    out
}

/// The scene's tasks dealt into `m` shards (see the module notes); each
/// shard's tasks in run order. Refuses more shards than tasks.
pub fn partition(scene: &Scene, m: usize) -> anyhow::Result<Vec<Vec<PlannedTask>>> {
    let all = tasks(scene);
    if m > all.len() {
        let cases = scene.cases().len();
        anyhow::bail!(
            "--shard K/{m}: the scene has {} tasks ({cases} case(s) × {} replica(s) × {} engine(s)); M can be at \
             most {}",
            all.len(),
            scene.replicas,
            scene.engines.len(),
            all.len()
        );
    }
    Ok(deal(&[scene], m)?.into_iter().map(|mut runs| runs.swap_remove(0)).collect())
}

/// The tasks of several runs (a command made of runs: a report of
/// several scenes, a calibration) dealt together into `m` shards, by the
/// rule of the module notes: `[shard][run]` → that run's tasks in that
/// shard, in run order. Refuses more shards than tasks.
pub fn deal(scenes: &[&Scene], m: usize) -> anyhow::Result<Vec<Vec<Vec<PlannedTask>>>> {
    let all: Vec<(usize, PlannedTask)> =
        scenes.iter().enumerate().flat_map(|(r, s)| tasks(s).into_iter().map(move |t| (r, t))).collect();
    if m == 0 || m > all.len() {
        anyhow::bail!("--shard K/{m}: the runs have {} tasks in all; M can be 1 to {}", all.len(), all.len());
    }
    let state_s: Vec<f64> = scenes.iter().map(|s| state_work(s).seconds()).collect();
    let mut order: Vec<usize> = (0..all.len()).collect();
    order.sort_by(|&a, &b| all[b].1.cost_s.total_cmp(&all[a].1.cost_s).then(a.cmp(&b)));
    let mut load = vec![0.0f64; m];
    let mut replicas: Vec<BTreeSet<(usize, usize)>> = vec![BTreeSet::new(); m];
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); m];
    for i in order {
        let (r, t) = &all[i];
        let state = (*r, t.replica);
        let after = |s: usize| load[s] + t.cost_s + if replicas[s].contains(&state) { 0.0 } else { state_s[*r] };
        // Every shard gets a task before any gets a second.
        let s = match members.iter().position(Vec::is_empty) {
            Some(empty) => empty,
            None => (0..m).min_by(|&a, &b| after(a).total_cmp(&after(b)).then(a.cmp(&b))).expect("m ≥ 1"),
        };
        load[s] = after(s);
        replicas[s].insert(state);
        members[s].push(i);
    }
    Ok(members
        .into_iter()
        .map(|mut idx| {
            idx.sort_unstable();
            let mut runs = vec![Vec::new(); scenes.len()];
            for i in idx {
                runs[all[i].0].push(all[i].1.clone());
            }
            runs
        })
        .collect())
}

/// The tasks of one run in one shard of a deal over several runs
/// ([`deal`]), as `hardsoft run` is given them: their keys, and which of
/// the M shards hold tasks of this run (the others have no folder of it).
#[derive(Clone, Debug, PartialEq)]
pub struct Deal {
    pub tasks: Vec<String>,
    pub holders: Vec<usize>,
}

impl Deal {
    /// Shard `k`'s part of run `run` in `dealt` (from [`deal`]).
    pub fn of(dealt: &[Vec<Vec<PlannedTask>>], run: usize, k: usize) -> Self {
        Self {
            tasks: dealt[k - 1][run].iter().map(PlannedTask::key).collect(),
            holders: (1..=dealt.len()).filter(|&j| !dealt[j - 1][run].is_empty()).collect(),
        }
    }
}

/// The tasks of shard `shard` of `scene`.
pub fn shard_tasks(scene: &Scene, shard: Shard) -> anyhow::Result<Vec<PlannedTask>> {
    Ok(partition(scene, shard.m)?.swap_remove(shard.k - 1))
}

/// Which tasks one process runs: all of them, one shard's, or none (a
/// merge, which assembles the run from the shards' records).
#[derive(Clone, Debug)]
pub(crate) struct Selection {
    pub shard: Option<Shard>,
    /// The shards (1..M) that hold tasks of this run.
    pub holders: Vec<usize>,
    /// The shard's tasks (`None`: every task).
    pub tasks: Option<Vec<PlannedTask>>,
    /// Every task must come from its record; none is run.
    pub records_only: bool,
}

impl Selection {
    pub fn all() -> Self {
        Self { shard: None, holders: Vec::new(), tasks: None, records_only: false }
    }

    pub fn records() -> Self {
        Self { records_only: true, ..Self::all() }
    }

    /// Shard `shard` of the scene's own deal, or of a deal over several
    /// runs (`dealt`).
    pub fn of_shard(scene: &Scene, shard: Shard, dealt: Option<&Deal>) -> anyhow::Result<Self> {
        let (tasks, holders) = match dealt {
            None => (shard_tasks(scene, shard)?, (1..=shard.m).collect()),
            Some(d) => {
                let all = self::tasks(scene);
                let picked: Vec<PlannedTask> = all.iter().filter(|t| d.tasks.contains(&t.key())).cloned().collect();
                if picked.len() != d.tasks.len() {
                    bail!("shard {shard}: the tasks {:?} are not all tasks of the scene", d.tasks);
                }
                (picked, d.holders.clone())
            }
        };
        Ok(Self { shard: Some(shard), holders, tasks: Some(tasks), records_only: false })
    }

    pub fn wants(&self, case: usize, replica: usize, engine: EngineKind) -> bool {
        self.tasks.as_ref().is_none_or(|ts| ts.iter().any(|t| (t.case, t.replica, t.engine) == (case, replica, engine)))
    }

    /// Whether any task of replica `k` (of case `case`, or of any) is run.
    pub fn wants_replica(&self, case: Option<usize>, k: usize) -> bool {
        self.tasks.as_ref().is_none_or(|ts| ts.iter().any(|t| t.replica == k && case.is_none_or(|c| t.case == c)))
    }

    pub fn wants_engine(&self, engine: EngineKind) -> bool {
        self.tasks.as_ref().is_none_or(|ts| ts.iter().any(|t| t.engine == engine))
    }

    /// The resource guard's estimate of what this process runs.
    pub fn estimate(&self, scene: &Scene, threads: usize) -> crate::limits::Estimate {
        match &self.tasks {
            None => crate::limits::estimate(scene, threads),
            Some(ts) => {
                let replicas: BTreeSet<usize> = ts.iter().map(|t| t.replica).collect();
                let mut work = crate::limits::Work::default();
                let cases = scene.cases();
                for t in ts {
                    work.add(engine_work(&cases[t.case].scene, t.engine));
                }
                for _ in &replicas {
                    work.add(state_work(scene));
                }
                crate::limits::estimate_of(scene, threads, replicas.len(), work)
            }
        }
    }
}

/// A shard's tasks are done: its checkpoint records are kept for the merge
/// ([`TASKS_DIR`]) and `shard.json` says what the folder holds. An engine
/// error is recorded like any outcome (the merge writes the failed
/// summary a single run would) and returned.
pub(crate) fn finish(
    ck: &Checkpoints,
    name: &str,
    scene: &Scene,
    selection: &Selection,
    states: Vec<(usize, String)>,
    done: Vec<((usize, usize, EngineKind), Option<String>)>,
    started: Instant,
) -> anyhow::Result<ShardRecord> {
    let shard = selection.shard.expect("a shard's selection");
    let planned = selection.tasks.clone().unwrap_or_default();
    let mut tasks = Vec::new();
    let mut failure = None;
    for t in &planned {
        let error = done
            .iter()
            .find(|(id, _)| *id == (t.case, t.replica, t.engine))
            .map(|(_, e)| e.clone())
            .with_context(|| format!("task {} of shard {shard} did not run", t.key()))?;
        if let Some(e) = &error {
            failure.get_or_insert_with(|| {
                format!("{} engine (replica {}, task {}): {e}", t.engine.name(), t.replica, t.key())
            });
        }
        tasks.push(ShardTask {
            case: t.label.clone(),
            engine: t.engine.name().to_string(),
            estimated_s: t.cost_s,
            key: t.key(),
            replica: t.replica,
            status: Status::from_failed(error.is_some()),
        });
    }
    let record = ShardRecord {
        build: RunIdentity::this_build(),
        command_line: ck.identity.command_line.clone(),
        cpu: Some(hardsoft_core::cpu_description()),
        format_version: FORMAT_VERSION,
        initial_states: states.into_iter().map(|(replica, sha256)| ShardState { replica, sha256 }).collect(),
        k: shard.k,
        m: shard.m,
        machine: Machine::this(),
        scene: name.to_string(),
        scene_sha256: scene_sha256(scene),
        shards_of_run: selection.holders.clone(),
        simd: Some(crate::run::simd_name()),
        status: Status::from_failed(failure.is_some()),
        tasks,
        tasks_of_run: self::tasks(scene).len(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    // The records first, then the file that says the shard is done: a
    // crash between the two is mended by `--resume` (see `before_resume`).
    ck.keep_for_merge()?;
    write_record(&ck.out().join(SHARD_FILE), &record)?;
    if let Some(f) = failure {
        bail!("{f}\n(the shard in {} is complete; shard.json says what happened)", ck.out().display());
    }
    Ok(record)
}

/// SHA-256 of the resolved scene, as `scene.toml` holds it.
pub fn scene_sha256(scene: &Scene) -> String {
    hardsoft_core::state::sha256_hex(scene.to_toml().as_bytes())
}

/// Before `--resume DIR`: a finished shard has nothing to resume; a shard
/// stopped between keeping its records and writing `shard.json` gets its
/// records back as its checkpoint (and then only writes `shard.json`).
pub(crate) fn before_resume(out: &Path) -> anyhow::Result<()> {
    if out.join(SHARD_FILE).exists() {
        bail!(
            "{} holds a finished shard (shard.json): nothing to resume; put the shards together with `hardsoft merge`",
            out.display()
        );
    }
    let kept = out.join(TASKS_DIR);
    let ck = out.join(crate::checkpoint::DIR);
    if kept.is_dir() && !ck.exists() {
        std::fs::rename(&kept, &ck).with_context(|| format!("cannot rename {} to {}", kept.display(), ck.display()))?;
    }
    Ok(())
}

/// Removes what an earlier shard left in `out` (`--force`).
pub(crate) fn remove_record(out: &Path) -> anyhow::Result<()> {
    let kept = out.join(TASKS_DIR);
    if kept.is_dir() {
        std::fs::remove_dir_all(&kept).with_context(|| format!("cannot remove {}", kept.display()))?;
    }
    let file = out.join(SHARD_FILE);
    if file.exists() {
        std::fs::remove_file(&file).with_context(|| format!("cannot remove {}", file.display()))?;
    }
    Ok(())
}

/// A few lines for the terminal after a shard.
pub fn describe(out: &Path, r: &ShardRecord) -> String {
    let cost: f64 = r.tasks.iter().map(|t| t.estimated_s).sum();
    let mut s = format!(
        "shard {} of {} written to {}: {} of the run's {} tasks (estimated {cost:.1} s at the guard's rates), wall \
         {:.2} s",
        r.label(),
        r.scene,
        out.display(),
        r.tasks.len(),
        r.tasks_of_run,
        r.wall_s
    );
    for t in &r.tasks {
        s.push_str(&format!("\n  {} ({} replica {}{}): {}", t.key, t.engine, t.replica, case_note(&t.case), t.status));
    }
    s.push_str("\nput the shards together with `hardsoft merge OUT SHARD_DIR...`");
    s
}

fn case_note(label: &str) -> String {
    if label.is_empty() {
        String::new()
    } else {
        format!(", case {label}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(extra: &str) -> Scene {
        let toml = format!(
            "dim = 3\nparticles = 400\nvolume_fraction = 0.25\nrestitution = 0.9\nseed = 1\nengines = [\"ed\", \
             \"md\"]\nreplicas = 2\n[stop]\ntau = 2.0\n[ed]\ntau_c0 = 0.05\n[md]\ntau_c0 = [0.05, 0.1]\n{extra}"
        );
        Scene::from_toml(&toml).unwrap()
    }

    #[test]
    fn k_of_m_is_parsed_and_bad_values_named() {
        assert_eq!("2/3".parse::<Shard>().unwrap(), Shard { k: 2, m: 3 });
        for (bad, says) in [("0/3", "K = 0 is outside 1..3"), ("4/3", "K = 4 is outside 1..3"), ("1/0", "M = 0")] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
        for bad in ["3", "a/b", "1/2/3", "-1/2"] {
            assert!(bad.parse::<Shard>().unwrap_err().to_string().contains("give K/M"), "{bad}");
        }
    }

    #[test]
    fn every_task_is_in_exactly_one_shard_and_more_shards_than_tasks_are_refused() {
        let s = scene("");
        let all: Vec<String> = tasks(&s).iter().map(PlannedTask::key).collect();
        assert_eq!(all.len(), 8, "2 cases × 2 replicas × 2 engines");
        for m in 1..=8 {
            let parts = partition(&s, m).unwrap();
            assert!(parts.iter().all(|p| !p.is_empty()), "m = {m}: an empty shard");
            let mut keys: Vec<String> = parts.iter().flatten().map(PlannedTask::key).collect();
            keys.sort();
            let mut expected = all.clone();
            expected.sort();
            assert_eq!(keys, expected, "m = {m}");
            assert_eq!(partition(&s, m).unwrap(), parts, "m = {m}: the deal is deterministic");
        }
        let e = partition(&s, 9).unwrap_err().to_string();
        assert!(e.contains("8 tasks") && e.contains("at most 8"), "{e}");
    }

    #[test]
    fn shards_are_balanced_by_cost_not_by_count() {
        // ED costs collisions, MD steps: with 20 steps per contact the MD
        // runs dominate, so an even split by count would put unequal work
        // on the shards; the deal's largest load stays within one task of
        // the mean (the bound of dealing the costliest first).
        let s = scene("steps_per_contact = 40");
        let all = tasks(&s);
        let costs: Vec<f64> = all.iter().map(|t| t.cost_s).collect();
        let max_task = costs.iter().copied().fold(0.0, f64::max);
        let min_task = costs.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(max_task > 3.0 * min_task, "the tasks' costs differ: {costs:?}");
        let state_s = state_work(&s).seconds();
        for m in 2..=4 {
            let parts = partition(&s, m).unwrap();
            let loads: Vec<f64> = parts.iter().map(|p| p.iter().map(|t| t.cost_s).sum::<f64>()).collect();
            let mean = costs.iter().sum::<f64>() / m as f64;
            let worst = loads.iter().copied().fold(0.0, f64::max);
            assert!(worst <= mean + max_task + 2.0 * state_s, "m = {m}: loads {loads:?}, mean {mean}");
            if m == 2 {
                // Split by count in run order, the first case (half the MD
                // step, twice the steps) would land on one shard.
                let by_count = all.chunks(all.len() / 2).map(|c| c.iter().map(|t| t.cost_s).sum::<f64>());
                let by_count = by_count.fold(0.0, f64::max);
                assert!(worst < 0.9 * by_count, "deal {loads:?}, by count worst {by_count}");
            }
        }
    }
}
