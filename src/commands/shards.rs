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
use hardsoft_runner::shard::{deal, Deal, Shard};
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

/// Runs shard `shard` of the runs `runs` of a command whose output folder
/// is `out`; runs already finished (merged) are left alone. Returns what
/// to print: the merge commands, one per run, and `then` (the command
/// that renders or fits once they are merged).
pub fn run_share(
    out: &Path,
    runs: &[Planned],
    shard: Shard,
    progress: bool,
    rerun_references: bool,
    then: &str,
) -> anyhow::Result<String> {
    let scenes: Vec<&Scene> = runs.iter().map(|r| &r.scene).collect();
    // The deal depends on the scenes alone, never on what is done, so
    // every shard process computes the same one.
    let dealt = deal(&scenes, shard.m)?;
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
        run::run(&r.name, &r.scene, &opts).with_context(|| format!("shard {shard} of {}", r.dir.display()))?;
        Ok(())
    })?;
    let mut s = format!(
        "shard {shard} done in {}; once all {} shards are done, merge each run and then run the command again \
         without --shard:",
        out.join("shards").join(shard.k.to_string()).display(),
        shard.m
    );
    for (i, r) in runs.iter().enumerate() {
        if finished_run_of(&r.dir, &r.scene) {
            s.push_str(&format!("\n  ({} is finished already)", r.dir.display()));
            continue;
        }
        let holders = Deal::of(&dealt, i, shard.k).holders;
        let dirs: Vec<String> = holders.iter().map(|&k| shard_dir(out, k, &r.dir).display().to_string()).collect();
        s.push_str(&format!("\n  hardsoft merge {} {}", r.dir.display(), dirs.join(" ")));
    }
    s.push_str(&format!("\n  {then}"));
    Ok(s)
}

fn scene_sha(scene: &Scene) -> String {
    hardsoft_runner::shard::scene_sha256(scene)
}
