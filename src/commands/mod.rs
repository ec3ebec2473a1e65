//! One module per command that composes runs.

pub mod calibrate;
pub mod reference;
pub mod report;
pub mod shards;
pub mod slurm;
pub mod validate;
