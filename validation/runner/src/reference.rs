//! LAMMPS and LIGGGHTS as engines of a run: a fresh run of the code, or
//! its recording where it is the same work; and `hardsoft export`.

use crate::driver::EngineRun;
use crate::state::obtain_state;
use anyhow::Context;
use hardsoft_core::Scene;
use hardsoft_core::State;
use hardsoft_reference::{self as reference, ReferenceCode, ReferenceOptions};
use hardsoft_series::provenance::ReferenceProvenance;
use hardsoft_series::summary::EngineSummary;
use serde_json::json;
use std::path::Path;

/// `hardsoft export`: the deck and data file of the scene's initial state.
/// The deck carries `name` and the initial state's SHA-256 for `hardsoft
/// import` ([`hardsoft_reference::stamp`]).
pub fn export(
    code: &str,
    name: &str,
    scene: &Scene,
    out: &Path,
    state: Option<&Path>,
    progress: bool,
) -> anyhow::Result<String> {
    let code: ReferenceCode = code.parse().context("hardsoft export CODE")?;
    if scene.is_sweep() || scene.replicas > 1 {
        return Err(hardsoft_series::refuse(
            "export writes one deck: give a scene without sweeps and with replicas = 1",
        ));
    }
    if scene.md_contact_time().is_none() {
        return Err(hardsoft_series::refuse(
            "the deck takes its contact law from [md]: give [md] contact_time or tau_c0",
        ));
    }
    let options = reference_options(scene, code)?;
    // The state first: a refused file leaves no folder behind.
    let deck = match scene.dim {
        2 => {
            let s = obtain_state::<2>(scene, state, progress)?.0;
            create_dir(out)?;
            reference::export_named::<2>(code, Some(name), scene, &s, out, &options)?
        }
        _ => {
            let s = obtain_state::<3>(scene, state, progress)?.0;
            create_dir(out)?;
            reference::export_named::<3>(code, Some(name), scene, &s, out, &options)?
        }
    };
    Ok(format!(
        "wrote {} and {}; run it with: cd {} && {}",
        deck.input.display(),
        deck.data.display(),
        out.display(),
        reference::shell_line(&deck.command)
    ))
}

fn create_dir(out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))
}

/// The `[lammps]` / `[liggghts]` keys as the adapter's options.
pub fn reference_options(scene: &Scene, code: ReferenceCode) -> anyhow::Result<ReferenceOptions> {
    code.code().options(scene)
}

pub fn run_reference<const D: usize>(code: ReferenceCode, scene: &Scene, state: &State<D>, dir: &Path) -> EngineRun {
    let run = reference::run::<D>(code, scene, state, dir, &reference_options(scene, code)?)?;
    run.table.write(&dir.join(code.csv_file()))?;
    let summary = run.summary();
    Ok((summary, run.table, None))
}

/// A recorded run standing in for the code: the same table, written where
/// the run would have written it, with the recording's provenance.
pub fn recorded_reference(
    code: ReferenceCode,
    rec: hardsoft_reference::recorded::RecordedRun,
    dir: &Path,
) -> EngineRun {
    rec.table.write(&dir.join(code.csv_file()))?;
    let mut summary =
        EngineSummary::new(&rec.table, json!({ "source": "recorded", "version": rec.provenance.version }));
    summary.provenance = Some(ReferenceProvenance::Recorded(rec.provenance));
    Ok((summary, rec.table, None))
}

/// The embedded recording of `code` for the scene `name`, if it is of this
/// scene (see [`hardsoft_reference::recorded`]).
pub fn recording(name: &str, scene: &Scene, code: ReferenceCode) -> Option<hardsoft_reference::recorded::Recording> {
    hardsoft_reference::recorded::Recording::embedded(name, code).filter(|r| r.is_of(scene))
}
