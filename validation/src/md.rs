//! The soft-sphere engine's part of `hardsoft run`.

use crate::run::Grid;
use hardsoft_core::{EngineError, Scene, State};
use serde_json::Value;
use std::path::Path;

pub fn run_md<const D: usize>(
    _scene: &Scene,
    _state: &State<D>,
    _grid: &Grid,
    _out: &Path,
    _progress: bool,
) -> anyhow::Result<(Value, Option<EngineError>)> {
    anyhow::bail!("the md engine is being wired in")
}
