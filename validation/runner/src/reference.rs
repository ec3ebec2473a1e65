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
    let (deck, soft) = match scene.dim {
        2 => export_from::<2>(code, name, scene, obtain_state::<2>(scene, state, progress)?.0, out, &options)?,
        _ => export_from::<3>(code, name, scene, obtain_state::<3>(scene, state, progress)?.0, out, &options)?,
    };
    let start = if soft {
        format!(
            " from the soft-thermalized start ([md] start; its state also in {})",
            out.join(hardsoft_series::MD_START_STATE_FILE).display()
        )
    } else {
        String::new()
    };
    Ok(format!(
        "wrote {} and {}{start}; run it with: cd {} && {}",
        deck.input.display(),
        deck.data.display(),
        out.display(),
        reference::shell_line(&deck.command)
    ))
}

/// The deck of `state`, or with `[md] start = "soft-thermalized"` of the
/// soft start made from it, as an in-process run of the code starts.
fn export_from<const D: usize>(
    code: ReferenceCode,
    name: &str,
    scene: &Scene,
    state: State<D>,
    out: &Path,
    options: &ReferenceOptions,
) -> anyhow::Result<(reference::ExportedDeck, bool)> {
    let soft = scene.md.start == hardsoft_core::scene::MdStart::SoftThermalized;
    let existed = out.exists();
    create_dir(out)?;
    let deck = (|| {
        let state = if soft { crate::md::soft_start::<D>(scene, &state, out)?.state } else { state };
        reference::export_named::<D>(code, Some(name), scene, &state, out, options)
    })();
    if deck.is_err() && !existed {
        // An elastic run stopped on a guard: no folder left behind.
        let _ = std::fs::remove_dir_all(out);
    }
    Ok((deck?, soft))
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
