//! Shared pieces of the hardsoft engines.
//!
//! Data flows one way: [`scene::Scene`] → [`state::State`] (the shared
//! initial state, [`lattice`] + velocities, thermalized by the ED engine) →
//! an [`engine::Engine`] → time series. Engines depend on this crate, never
//! on each other, and never on validation or plotting.

pub mod checkpoint;
pub mod clusters;
pub mod config;
pub mod contact_stats;
pub mod engine;
pub mod geometry;
pub mod import;
pub mod lattice;
pub mod scene;
pub mod simd;
pub mod state;
pub mod theory;
pub mod xyz;

/// A `D`-dimensional vector of `f64`; `D ∈ {2, 3}`.
pub type Vector<const D: usize> = nalgebra::SVector<f64, D>;

pub use checkpoint::{Checkpoint, CheckpointError, Dec, Enc};
pub use config::{InitConfig, MdConfig};
pub use contact_stats::TimeHistogram;
pub use engine::{Engine, EngineError, Target};
pub use geometry::PeriodicBox;
pub use scene::{Scene, SceneError};
pub use simd::{cpu_description, SimdError, SimdPath};
pub use state::State;

/// Bytes a vector holds on the heap (its capacity), for the engines'
/// memory figures.
pub fn heap_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}
