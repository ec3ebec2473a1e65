//! Event-driven hard spheres with the TC model (Sec. 2.4 of the paper:
//! Luding, "Structure and cluster formation in granular media").
//!
//! [`EdEngine`] implements [`hardsoft_core::Engine`]; [`init`] is the shared
//! initial-state generator (lattice, Maxwellian velocities, elastic
//! thermalization run) that every engine starts from.

mod cells;
mod checkpoint;
pub mod collision;
pub mod engine;
mod grid;
pub mod init;
mod kernels;
mod lists;
mod permute;
mod prefetch;
pub mod queue;
mod reorder;
mod scan;
mod state;
mod types;

pub use engine::{EdConfig, EdCounters, EdEngine, Strategy};
