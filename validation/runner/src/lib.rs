//! Runs hardsoft scenes: scene → shared initial state → engine(s) → run
//! folder. The ED, MD and reference-code adapters, the observers (clusters,
//! snapshots), replicas and tasks, checkpoints of runs, limits, export,
//! the built-in scenes, the benchmark and the stress suite.

pub mod bench;
pub mod checkpoint;
pub mod clusters;
pub mod contacts;
pub mod driver;
pub mod ed;
pub mod import;
pub mod limits;
pub mod md;
pub mod merge;
pub mod progress;
pub mod reference;
pub mod run;
pub mod shard;
pub mod state;
pub mod stress;
pub mod trajectory;
