//! The small interface both engines expose, so that runners, observables and
//! reports are written once.

use crate::{State, Vector};

/// How far to advance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Up to this simulated time.
    Time(f64),
    /// Until at least this many binary collisions (contacts begun) in total.
    Collisions(u64),
}

/// A run that cannot go on; carries a diagnosis for the user.
#[derive(Debug, Clone, thiserror::Error)]
pub enum EngineError {
    #[error("inelastic collapse at t = {time}: {detail}")]
    InelasticCollapse { time: f64, detail: String },
    #[error("unphysical state at t = {time}: {detail}")]
    Unphysical { time: f64, detail: String },
    #[error("{0}")]
    Config(String),
    /// Asked to stop (a checkpoint on a signal): not a failure of the run.
    #[error("stopped on request")]
    Stopped,
}

/// Both engines: advance, observe, count.
pub trait Engine<const D: usize> {
    /// Short engine name, used for file names (`ed`, `md`, …).
    fn name(&self) -> &'static str;
    /// Current simulated time.
    fn time(&self) -> f64;
    /// Advances until `target` is reached (exactly, for a time target).
    fn advance(&mut self, target: Target) -> Result<(), EngineError>;
    /// At most `budget` events (ED) or steps (MD) towards `target`; true
    /// once it is reached. Calling again continues exactly as a single
    /// [`Engine::advance`] would, which is what lets a run stop for a
    /// checkpoint anywhere.
    fn advance_some(&mut self, target: Target, budget: u64) -> Result<bool, EngineError> {
        let _ = budget;
        self.advance(target).map(|()| true)
    }
    /// Kinetic energy `Σ m v²/2` now.
    fn kinetic_energy(&self) -> f64;
    /// Total momentum now.
    fn momentum(&self) -> Vector<D>;
    /// Binary collisions (ED) or contacts begun (MD) since the start.
    fn collisions(&self) -> u64;
    /// Per-particle collision counts since the start (each collision counts
    /// for both partners), in the order of the initial state.
    fn particle_collisions(&self) -> Vec<u64>;
    /// Positions and velocities now.
    fn state(&self) -> State<D>;
}
