//! The run-folder contract of hardsoft: what a run writes and how it is
//! read back. File and column names, the sampling grid, the check records,
//! atomic writes, stopping on request, and the one statistics module.
//! Every other crate above the engines reads and writes run folders only
//! through this one.

pub mod checks;
pub mod folder;
pub mod grid;
pub mod interrupt;
pub mod lock;
pub mod output;
pub mod provenance;
pub mod read;
pub mod refusal;
pub mod shard;
pub mod stats;
pub mod summary;

pub use checks::GateResult;
pub use folder::{mean_table, BASE_COLUMNS, MD_START_STATE_FILE, STATE_FILE};
pub use grid::{sampling_grid, snapshot_times, trajectory_times, with_snapshot_times, Grid};
pub use lock::FolderLock;
pub use output::{num, write_atomic, write_json, Cell, Table};
pub use read::Series;
pub use refusal::{bad_input, refuse, BadInput, GuardStop};
pub use summary::{read_provenance, read_summary, write_record, Final, Status, Summary};
