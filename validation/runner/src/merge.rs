//! `hardsoft merge OUT SHARD_DIR...`: the shards of one run put together
//! into the folder a single `hardsoft run` writes.
//!
//! The shards are checked first (one scene, one build, one set of options,
//! the same initial state wherever two shards made the same replica's,
//! every task exactly once); then their files and task records are
//! gathered in a temporary folder beside `OUT`, the run is assembled from
//! the records by the code a single run assembles itself with (replica
//! means, summaries, `sweep.csv`, `provenance.json`), and the folder is
//! renamed to `OUT`. A refused merge writes nothing.

use crate::checkpoint::RunIdentity;
use crate::run::RunResult;
use anyhow::{bail, Context};
use hardsoft_core::Scene;
use hardsoft_series::provenance::MergedShard;
use hardsoft_series::shard::{read_shard, ShardRecord, SHARD_FILE, TASKS_DIR};
use hardsoft_series::{read_provenance, read_summary, write_record, Summary};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One shard folder as given.
struct Given {
    dir: PathBuf,
    record: ShardRecord,
    identity: RunIdentity,
}

impl Given {
    fn read(dir: &Path) -> anyhow::Result<Self> {
        if !dir.is_dir() {
            bail!("{} is not a folder", dir.display());
        }
        if !dir.join(SHARD_FILE).exists() {
            if dir.join(crate::checkpoint::DIR).exists() || dir.join(TASKS_DIR).exists() {
                bail!(
                    "{} is a shard that has not finished (no {SHARD_FILE}): continue it with `hardsoft run --resume {}`",
                    dir.display(),
                    dir.display()
                );
            }
            if dir.join("summary.json").exists() {
                bail!("{} holds a whole run (summary.json), not a shard", dir.display());
            }
            bail!("{} holds no shard (no {SHARD_FILE}): make one with `hardsoft run SCENE --shard K/M`", dir.display());
        }
        let record = read_shard(dir)?;
        let identity =
            RunIdentity::read_shard(dir).with_context(|| format!("the task records of {}", dir.display()))?;
        Ok(Self { dir: dir.to_path_buf(), record, identity })
    }

    /// `DIR (shard K/M)`.
    fn name(&self) -> String {
        format!("{} (shard {})", self.dir.display(), self.record.label())
    }

    fn scene_key(&self) -> (String, String) {
        (self.identity.name.clone(), hardsoft_core::state::sha256_hex(self.identity.scene_toml.as_bytes()))
    }
}

/// The shards to merge, read and checked: one run, every task once.
fn check(out: &Path, dirs: &[PathBuf]) -> anyhow::Result<(Vec<Given>, Scene)> {
    if dirs.is_empty() {
        bail!("give the shard folders to merge: `hardsoft merge OUT SHARD_DIR...`");
    }
    if out.exists() && std::fs::read_dir(out).map_or(true, |mut d| d.next().is_some()) {
        bail!("{} exists and is not empty: merge into a new folder", out.display());
    }
    let given = dirs.iter().map(|d| Given::read(d)).collect::<anyhow::Result<Vec<_>>>()?;
    check_same_run(&given)?;
    let scene = Scene::from_toml(&given[0].identity.scene_toml)
        .with_context(|| format!("the scene stored with {}", given[0].dir.display()))?;
    check_tasks(&scene, &given)?;
    Ok((given, scene))
}

/// Merges the shard folders `dirs` (in any order) into `out`.
pub fn merge(out: &Path, dirs: &[PathBuf]) -> anyhow::Result<RunResult> {
    // Every refusal comes before anything is written, as bad input.
    let (given, scene) = check(out, dirs).map_err(hardsoft_series::bad_input)?;
    let tmp = beside(out)?;
    let result = gather(&tmp, &given).and_then(|()| {
        let identity = RunIdentity {
            shard: None,
            shard_deal: None,
            command_line: std::env::args().collect(),
            ..given[0].identity.clone()
        };
        crate::run::assemble_from_records(&identity.name, &scene, &tmp, &identity)
    });
    // A run whose engines failed is still merged (summary.json says so,
    // as a single run's would); anything else leaves nothing behind.
    if tmp.join("summary.json").exists() {
        let finished = annotate(&tmp, &given).and_then(|()| {
            if out.exists() {
                std::fs::remove_dir(out).with_context(|| format!("cannot replace the empty {}", out.display()))?;
            }
            std::fs::rename(&tmp, out).with_context(|| format!("cannot rename {} to {}", tmp.display(), out.display()))
        });
        if let Err(e) = finished {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    } else {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result.map(|r| RunResult { out: out.to_path_buf(), ..r })
}

/// One scene, one build (this one: the summaries are recomputed here),
/// one set of options, one initial state per replica.
fn check_same_run(given: &[Given]) -> anyhow::Result<()> {
    // The scene most shards hold is the run's; the others are named.
    let mut count: Vec<((String, String), usize)> = Vec::new();
    for g in given {
        match count.iter_mut().find(|(k, _)| *k == g.scene_key()) {
            Some((_, n)) => *n += 1,
            None => count.push((g.scene_key(), 1)),
        }
    }
    let (run_key, _) = count.iter().fold(&count[0], |best, c| if c.1 > best.1 { c } else { best }).clone();
    let others: Vec<String> = given
        .iter()
        .filter(|g| g.scene_key() != run_key)
        .map(|g| format!("{} is of another scene: `{}` (scene SHA-256 {})", g.name(), g.scene_key().0, g.scene_key().1))
        .collect();
    if !others.is_empty() {
        bail!(
            "cannot merge: {}; the other shards are of `{}` (scene SHA-256 {}). Nothing was written.",
            others.join("; "),
            run_key.0,
            run_key.1
        );
    }
    let first = &given[0];
    for g in given {
        if g.record.build != first.record.build || g.identity.build != g.record.build {
            bail!(
                "cannot merge: {} was run by {}, {} by {}. Nothing was written.",
                g.name(),
                g.record.build,
                first.name(),
                first.record.build
            );
        }
        let options = |g: &Given| (g.identity.rerun_references, g.identity.break_tc_rule, g.identity.state.clone());
        if options(g) != options(first) {
            bail!("cannot merge: {} was run with other options than {}. Nothing was written.", g.name(), first.name());
        }
    }
    if first.record.build != RunIdentity::this_build() {
        bail!(
            "cannot merge: the shards were run by {}, this is {}; merge with the build that ran them (the summaries \
             are computed anew). Nothing was written.",
            first.record.build,
            RunIdentity::this_build()
        );
    }
    let mut states: BTreeMap<usize, (&str, &Given)> = BTreeMap::new();
    for g in given {
        for s in &g.record.initial_states {
            match states.get(&s.replica) {
                Some((sha, h)) if *sha != s.sha256 => bail!(
                    "cannot merge: replica {}'s initial state has SHA-256 {} in {} but {sha} in {}. Nothing was written.",
                    s.replica,
                    s.sha256,
                    g.name(),
                    h.name()
                ),
                Some(_) => {}
                None => {
                    states.insert(s.replica, (&s.sha256, g));
                }
            }
        }
    }
    Ok(())
}

/// Every task of the scene exactly once over the shards, each with its
/// record.
fn check_tasks(scene: &Scene, given: &[Given]) -> anyhow::Result<()> {
    let expected: Vec<String> = crate::shard::tasks(scene).iter().map(|t| t.key()).collect();
    let mut held: BTreeMap<&str, Vec<&Given>> = BTreeMap::new();
    for g in given {
        for t in &g.record.tasks {
            held.entry(t.key.as_str()).or_default().push(g);
            let record = g.dir.join(TASKS_DIR).join(format!("{}.done", t.key));
            if !record.is_file() {
                bail!(
                    "cannot merge: {} lacks the record of its task {} ({}). Nothing was written.",
                    g.name(),
                    t.key,
                    record.display()
                );
            }
        }
    }
    let mut problems = Vec::new();
    let missing: Vec<&str> = expected.iter().map(String::as_str).filter(|k| !held.contains_key(k)).collect();
    if !missing.is_empty() {
        let mut s = format!("tasks missing: {} ({} of {})", missing.join(", "), missing.len(), expected.len());
        let (m, holders) = (given[0].record.m, &given[0].record.shards_of_run);
        if given.iter().all(|g| g.record.m == m && g.record.shards_of_run == *holders) {
            let absent: Vec<String> = holders
                .iter()
                .filter(|k| !given.iter().any(|g| g.record.k == **k))
                .map(|k| format!("{k}/{m}"))
                .collect();
            if !absent.is_empty() {
                s.push_str(&format!("; shard {} not given", absent.join(", ")));
            }
        }
        problems.push(s);
    }
    for (i, g) in given.iter().enumerate() {
        let again: Vec<String> = given[i + 1..]
            .iter()
            .filter(|h| (h.record.k, h.record.m) == (g.record.k, g.record.m))
            .map(|h| h.dir.display().to_string())
            .collect();
        let first = given[..i].iter().any(|h| (h.record.k, h.record.m) == (g.record.k, g.record.m));
        if !again.is_empty() && !first {
            problems.push(format!(
                "shard {} is given {} times: {} and {}",
                g.record.label(),
                again.len() + 1,
                g.dir.display(),
                again.join(" and ")
            ));
        }
    }
    for (key, gs) in &held {
        if gs.len() > 1 {
            let names: Vec<String> = gs.iter().map(|g| g.name()).collect();
            problems.push(format!("task {key} is held {} times: by {}", gs.len(), names.join(" and ")));
        }
        if !expected.iter().any(|k| k == key) {
            problems.push(format!("task {key} of {} is not a task of the scene", gs[0].name()));
        }
    }
    if !problems.is_empty() {
        bail!("cannot merge: {}. Nothing was written.", problems.join("; "));
    }
    Ok(())
}

/// A new temporary folder beside `out`.
fn beside(out: &Path) -> anyhow::Result<PathBuf> {
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).with_context(|| format!("cannot create {}", parent.display()))?;
    let name = out.file_name().context("OUT has no folder name")?.to_string_lossy();
    let tmp = parent.join(format!(".{name}.merge.{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("cannot remove {}", tmp.display()))?;
    }
    std::fs::create_dir_all(tmp.join(crate::checkpoint::DIR))
        .with_context(|| format!("cannot create {}", tmp.display()))?;
    Ok(tmp)
}

/// The shards' files and task records into `tmp` (records into its
/// checkpoint folder, where the assembly finds them).
fn gather(tmp: &Path, given: &[Given]) -> anyhow::Result<()> {
    let records = tmp.join(crate::checkpoint::DIR);
    for g in given {
        copy_files(&g.dir, &g.dir, tmp, &g.name())?;
        let from = g.dir.join(TASKS_DIR);
        let keys = g.record.tasks.iter().map(|t| t.key.clone());
        for key in keys.chain(g.record.initial_states.iter().map(|s| format!("state-{}", s.replica))) {
            let to = records.join(format!("{key}.done"));
            // A state two shards made: the hashes agree (checked), either will do.
            if !to.exists() {
                let src = from.join(format!("{key}.done"));
                std::fs::copy(&src, &to).with_context(|| format!("cannot copy {}", src.display()))?;
            }
        }
    }
    Ok(())
}

/// Copies the files under `dir` (of the shard folder `root`) to the same
/// place under `to`; a file two shards hold (the scene, a shared initial
/// state) must be byte-identical.
fn copy_files(root: &Path, dir: &Path, to: &Path, shard: &str) -> anyhow::Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let entry = entry?;
        let path = entry.path();
        let rel = path.strip_prefix(root).expect("below the shard folder");
        let name = entry.file_name().to_string_lossy().into_owned();
        // The shard's own record and task records; temporaries of writers.
        if (dir == root && (name == SHARD_FILE || name == TASKS_DIR)) || name.starts_with('.') {
            continue;
        }
        let target = to.join(rel);
        if entry.file_type()?.is_dir() {
            std::fs::create_dir_all(&target).with_context(|| format!("cannot create {}", target.display()))?;
            copy_files(root, &path, to, shard)?;
        } else if target.exists() {
            if std::fs::read(&target)? != std::fs::read(&path)? {
                bail!(
                    "cannot merge: {} of {shard} differs from the same file of an earlier shard. Nothing was written.",
                    rel.display()
                );
            }
        } else {
            std::fs::copy(&path, &target).with_context(|| format!("cannot copy {}", path.display()))?;
        }
    }
    Ok(())
}

/// The shards in `provenance.json` (`merged_from`), and the CPUs and SIMD
/// paths they ran on in both records.
fn annotate(tmp: &Path, given: &[Given]) -> anyhow::Result<()> {
    let mut sorted: Vec<&Given> = given.iter().collect();
    sorted.sort_by_key(|g| (g.record.m, g.record.k));
    let joined = |f: &dyn Fn(&ShardRecord) -> Option<String>| {
        let mut seen: Vec<String> = Vec::new();
        for g in &sorted {
            if let Some(v) = f(&g.record) {
                if !seen.contains(&v) {
                    seen.push(v);
                }
            }
        }
        (!seen.is_empty()).then(|| seen.join("; "))
    };
    let cpu = joined(&|r| r.cpu.clone());
    let simd = joined(&|r| r.simd.clone());
    let mut p = read_provenance(tmp)?;
    p.merged_from = sorted
        .iter()
        .map(|g| MergedShard {
            command_line: g.record.command_line.clone(),
            cpu: g.record.cpu.clone(),
            folder: g.dir.display().to_string(),
            hostname: g.record.machine.hostname.clone(),
            shard: g.record.label(),
            simd: g.record.simd.clone(),
            tasks: g.record.tasks.len(),
            wall_s: g.record.wall_s,
        })
        .collect();
    p.cpu.clone_from(&cpu);
    p.simd.clone_from(&simd);
    write_record(&tmp.join("provenance.json"), &p)?;
    let mut summary = read_summary(tmp)?;
    match &mut summary {
        Summary::Sweep(s) => {
            s.cpu.clone_from(&cpu);
            s.simd.clone_from(&simd);
        }
        Summary::Case(c) => {
            c.cpu.clone_from(&cpu);
            c.simd.clone_from(&simd);
        }
    }
    write_record(&tmp.join("summary.json"), &summary)
}
