//! `--shard K/M` of the commands made of several runs (`report` of a
//! composite such as `fig1` or `fig2`, `calibrate`): the tasks of all
//! their runs are dealt together into M shards by estimated cost
//! ([`hardsoft_runner::shard::deal`]); shard K runs its part of each run
//! into `OUT/shards/K/<the run's folder under OUT>`. Once every shard is
//! done, `hardsoft merge` of each run into its folder under `OUT` lets the
//! command without `--shard` find the finished runs and only render or fit.

use anyhow::Context;
use hardsoft_core::Scene;
use hardsoft_reports::data::finished_run_of;
use hardsoft_runner::run::{self, RunOptions};
use hardsoft_runner::shard::{deal, Deal, PlannedTask, Shard};
use hardsoft_series::shard::{read_shard, SHARD_FILE};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One run a command is made of.
#[derive(Clone, Debug)]
pub struct Planned {
    pub name: String,
    pub scene: Scene,
    /// Its folder, below the command's output folder.
    pub dir: PathBuf,
}

/// The folder of shard `k`'s part of the run in `dir` (below `out`).
pub fn shard_dir(out: &Path, k: usize, dir: &Path) -> PathBuf {
    out.join("shards").join(k.to_string()).join(dir.strip_prefix(out).unwrap_or(dir))
}

/// A command made of several runs, planned once for both `--shard K/M`
/// (which runs a share of it) and `hardsoft slurm` (whose merge script
/// lists the folders the shards fill): the two can never disagree.
#[derive(Clone, Debug)]
pub struct SharePlan {
    /// `report` or `calibrate`.
    pub command: &'static str,
    /// The scene or composite as the command line names it.
    pub spec: String,
    /// The command's output folder.
    pub out: PathBuf,
    /// Its runs, in the order they are dealt.
    pub runs: Vec<Planned>,
    /// The options that change what it computes (`--quick`, `--set`, …),
    /// passed on to every command line made from the plan.
    pub args: Vec<String>,
}

/// One run's merge: its folder and the shard folders that hold its tasks.
#[derive(Clone, Debug)]
pub struct Merge {
    pub dir: PathBuf,
    pub shards: Vec<PathBuf>,
}

impl SharePlan {
    /// The tasks of all runs together.
    pub fn tasks(&self) -> usize {
        self.runs.iter().map(|r| hardsoft_runner::shard::tasks(&r.scene).len()).sum()
    }

    /// The deal into `m` shards (the one every shard process computes).
    pub fn deal(&self, m: usize) -> anyhow::Result<Vec<Vec<Vec<PlannedTask>>>> {
        let scenes: Vec<&Scene> = self.runs.iter().map(|r| &r.scene).collect();
        deal(&scenes, m)
    }

    /// Each run's merge for `m` shards.
    pub fn merges(&self, m: usize) -> anyhow::Result<Vec<Merge>> {
        let dealt = self.deal(m)?;
        Ok(self
            .runs
            .iter()
            .enumerate()
            .map(|(i, r)| Merge {
                dir: r.dir.clone(),
                shards: Deal::of(&dealt, i, 1).holders.iter().map(|&k| shard_dir(&self.out, k, &r.dir)).collect(),
            })
            .collect())
    }

    /// The command's words after `hardsoft`, without `--shard`.
    pub fn argv(&self) -> Vec<String> {
        let mut v = vec![self.command.to_string(), self.spec.clone(), "--out".into(), self.out.display().to_string()];
        v.extend(self.args.iter().cloned());
        v
    }

    /// The command without `--shard`, for `sh`.
    pub fn then(&self) -> String {
        let words: Vec<String> = self.argv().iter().map(|w| quote(w)).collect();
        format!("hardsoft {}", words.join(" "))
    }
}

/// A word for `sh`, single-quoted unless plain.
pub fn quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:+,@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Runs shard `shard` of the plan's runs into `OUT/shards/K/`; runs
/// already finished (merged) are left alone, a shard folder with a
/// checkpoint is resumed, a finished one skipped. Returns what to print:
/// the merge commands, one per run, and the command that renders or fits
/// once they are merged.
pub fn run_share(plan: &SharePlan, shard: Shard, progress: bool, rerun_references: bool) -> anyhow::Result<String> {
    let (out, runs) = (&plan.out, &plan.runs);
    // The deal depends on the scenes alone, never on what is done, so
    // every shard process computes the same one.
    let dealt = plan.deal(shard.m)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    runs.par_iter().enumerate().try_for_each(|(i, r)| -> anyhow::Result<()> {
        let part = Deal::of(&dealt, i, shard.k);
        if part.tasks.is_empty() || finished_run_of(&r.dir, &r.scene) {
            return Ok(());
        }
        let dir = shard_dir(out, shard.k, &r.dir);
        if dir.join(SHARD_FILE).exists() && read_shard(&dir).is_ok_and(|s| s.scene_sha256 == scene_sha(&r.scene)) {
            return Ok(());
        }
        if dir.join(hardsoft_runner::checkpoint::DIR).exists() {
            run::resume(&dir, progress).with_context(|| format!("resuming {}", dir.display()))?;
            return Ok(());
        }
        let opts = RunOptions {
            force: true,
            progress: progress && runs.len() == 1,
            rerun_references,
            shard: Some(shard),
            shard_deal: Some(part),
            ..RunOptions::new(&dir)
        };
        match run::run(&r.name, &r.scene, &opts) {
            // A run a guard stops (an unphysical soft-sphere overlap of a
            // calibration point) stops early: the command without --shard
            // runs it whole and records the stop, as it would unsharded.
            Err(e) if hardsoft_series::refusal::is_guard_stop(&e) => {
                eprintln!("shard {shard} of {} stopped: {e:#}", r.dir.display());
                Ok(())
            }
            other => other.map(|_| ()).with_context(|| format!("shard {shard} of {}", r.dir.display())),
        }
    })?;
    let mut s = format!(
        "shard {shard} done in {}; once all {} shards are done, merge each run and then run the command again \
         without --shard:",
        out.join("shards").join(shard.k.to_string()).display(),
        shard.m
    );
    for (r, m) in runs.iter().zip(plan.merges(shard.m)?) {
        if finished_run_of(&r.dir, &r.scene) {
            s.push_str(&format!("\n  ({} is finished already)", r.dir.display()));
            continue;
        }
        let dirs: Vec<String> = m.shards.iter().map(|d| quote(&d.display().to_string())).collect();
        s.push_str(&format!("\n  hardsoft merge {} {}", quote(&m.dir.display().to_string()), dirs.join(" ")));
    }
    s.push_str(&format!("\n  {}", plan.then()));
    Ok(s)
}

fn scene_sha(scene: &Scene) -> String {
    hardsoft_runner::shard::scene_sha256(scene)
}
