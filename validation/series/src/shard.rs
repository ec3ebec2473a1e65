//! `shard.json` of a shard folder: which of a run's tasks one
//! `hardsoft run SCENE --shard K/M` holds, and what `hardsoft merge`
//! checks before it puts shards together (scene, build, initial states).
//! Fields in alphabetical order, as in the other records.

use crate::provenance::Machine;
use crate::summary::Status;
use serde::{Deserialize, Serialize};

/// The record of a finished shard.
pub const SHARD_FILE: &str = "shard.json";
/// The folder of a finished shard's task records (its checkpoint folder,
/// kept under this name once the shard is done).
pub const TASKS_DIR: &str = "shard";

/// `shard.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardRecord {
    /// `hardsoft <version> <commit>`: shards of one run come from one build.
    pub build: String,
    pub command_line: Vec<String>,
    pub cpu: Option<String>,
    pub format_version: u32,
    /// The initial states this shard made (the replicas of its tasks).
    pub initial_states: Vec<ShardState>,
    /// K of K/M (1-based).
    pub k: usize,
    /// M of K/M.
    pub m: usize,
    pub machine: Machine,
    pub scene: String,
    /// SHA-256 of the resolved scene (`scene.toml`).
    pub scene_sha256: String,
    /// The shards (K of 1..M) that hold tasks of this run: all M for a
    /// run's own deal; in a deal over several runs (a report of several
    /// scenes, a calibration), those that got some of this run's.
    pub shards_of_run: Vec<usize>,
    pub simd: Option<String>,
    pub status: Status,
    /// This shard's tasks, in run order.
    pub tasks: Vec<ShardTask>,
    /// Every task of the run, over all shards.
    pub tasks_of_run: usize,
    pub wall_s: f64,
}

impl ShardRecord {
    /// `K/M`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.k, self.m)
    }
}

/// One replica's initial state in a shard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardState {
    pub replica: usize,
    pub sha256: String,
}

/// One engine run (case × replica × engine) of a shard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardTask {
    /// The sweep case's folder name (empty without a sweep).
    pub case: String,
    pub engine: String,
    /// The resource guard's estimate of its work, seconds on the
    /// project's 2-core machine (what the shards are balanced by).
    pub estimated_s: f64,
    /// `<case index>-<replica>-<engine>`: the task's name in checkpoints.
    pub key: String,
    pub replica: usize,
    pub status: Status,
}

/// `dir/shard.json`.
pub fn read_shard(dir: &std::path::Path) -> anyhow::Result<ShardRecord> {
    crate::summary::read_record(&dir.join(SHARD_FILE), "shard record")
}
