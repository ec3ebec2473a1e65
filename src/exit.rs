//! The exit status of the program (docs/manual.md#exit-status): what kind
//! of error ended a command, read from the error's chain.

use hardsoft_core::scene::SceneError;
use hardsoft_core::state::StateFileError;
use hardsoft_core::{CheckpointError, EngineError, SimdError};
use hardsoft_runner::checkpoint::{is_interrupted, stop_signal};
use hardsoft_series::refusal::{is_bad_input, is_guard_stop};

/// Everything passed.
pub const OK: u8 = 0;
/// A check or gate failed (`validate`; `report`, `calibrate` with `--strict`).
pub const CHECK_FAILED: u8 = 1;
/// Bad input or usage: a scene, a state file, an option, a folder in use.
/// (clap exits with 2 on a usage error as well.)
pub const BAD_INPUT: u8 = 2;
/// A run stopped by a guard: overlap, inelastic collapse, instability.
pub const GUARD_STOP: u8 = 3;
/// An internal or I/O error.
pub const INTERNAL: u8 = 4;
/// SIGINT's number; a stop asked for by the test hook counts as one.
const SIGINT: i32 = 2;

/// The exit status for the error that ended a command: 128 + the signal
/// for a stop on request (after the checkpoint was written).
pub fn status(e: &anyhow::Error) -> u8 {
    let engine = e.chain().find_map(|c| c.downcast_ref::<EngineError>());
    if is_interrupted(e) || matches!(engine, Some(EngineError::Stopped)) {
        return (128 + stop_signal().unwrap_or(SIGINT)).clamp(0, 255) as u8;
    }
    if is_guard_stop(e)
        || matches!(engine, Some(EngineError::InelasticCollapse { .. } | EngineError::Unphysical { .. }))
    {
        return GUARD_STOP;
    }
    let refused = e
        .chain()
        .any(|c| c.is::<SceneError>() || c.is::<StateFileError>() || c.is::<SimdError>() || c.is::<CheckpointError>());
    if is_bad_input(e) || refused || matches!(engine, Some(EngineError::Config(_))) {
        return BAD_INPUT;
    }
    INTERNAL
}

/// Whether `status` is a stop on a signal.
pub fn is_stop(status: u8) -> bool {
    status > 128
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_of_error_has_its_status() {
        let scene: anyhow::Error = SceneError::Parse("x".into()).into();
        assert_eq!(status(&scene.context("scene file a.toml")), BAD_INPUT);
        assert_eq!(status(&hardsoft_series::refuse("in use by process 7")), BAD_INPUT);
        let collapse: anyhow::Error = EngineError::InelasticCollapse { time: 1.0, detail: "d".into() }.into();
        assert_eq!(status(&collapse), GUARD_STOP);
        assert_eq!(status(&hardsoft_series::GuardStop("md engine: overlap".into()).into()), GUARD_STOP);
        let io: anyhow::Error = std::io::Error::other("disk full").into();
        assert_eq!(status(&io.context("cannot write ed.csv")), INTERNAL);
        let stop: anyhow::Error = hardsoft_runner::checkpoint::Interrupted { dir: "run".into() }.into();
        assert_eq!(status(&stop), 130);
    }
}
