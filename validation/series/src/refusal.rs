//! What kind of error ended a command, for its exit status
//! (docs/manual.md#exit-status): the places that refuse bad input or stop
//! a run on a guard mark their error with one of these types; everything
//! unmarked is an internal or I/O error.

use std::fmt;

/// Bad input or usage (a scene, a state file, an option, a folder that
/// cannot be used): exit status 2. Displays as the error it wraps.
#[derive(Debug)]
pub struct BadInput(pub anyhow::Error);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for BadInput {}

/// `err` marked as bad input (its message unchanged).
pub fn bad_input(err: impl Into<anyhow::Error>) -> anyhow::Error {
    let err = err.into();
    if is_bad_input(&err) {
        return err;
    }
    BadInput(err).into()
}

/// A refusal with `message`, marked as bad input.
pub fn refuse(message: impl fmt::Display) -> anyhow::Error {
    BadInput(anyhow::anyhow!("{message}")).into()
}

/// Whether `err` (anywhere in its chain) is marked as bad input.
pub fn is_bad_input(err: &anyhow::Error) -> bool {
    err.chain().any(|e| e.is::<BadInput>())
}

/// A run stopped by one of its guards (inelastic collapse, overlap,
/// instability): exit status 3. The rows up to the stop are kept.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct GuardStop(pub String);

/// Whether `err` (anywhere in its chain) is a stop by a guard.
pub fn is_guard_stop(err: &anyhow::Error) -> bool {
    err.chain().any(|e| e.is::<GuardStop>())
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn a_marked_error_reads_as_before_and_is_found_under_context() {
        let e = bad_input(anyhow::anyhow!("`restitution = 1.5` must lie in [0, 1]").context("scene file a.toml"));
        assert_eq!(format!("{e:#}"), "scene file a.toml: `restitution = 1.5` must lie in [0, 1]");
        let wrapped = Err::<(), _>(e).context("outer").unwrap_err();
        assert!(is_bad_input(&wrapped) && !is_guard_stop(&wrapped));
        assert!(!is_bad_input(&anyhow::anyhow!("disk full")));
        let g: anyhow::Error = GuardStop("inelastic collapse".into()).into();
        assert!(is_guard_stop(&g.context("run")));
    }
}
