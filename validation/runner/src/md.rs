//! The soft-sphere engine's part of `hardsoft run`: `md.csv` with the base
//! columns plus contact statistics, and the derived contact law in the
//! summary.

use crate::checkpoint::Task;
use crate::driver::{sample_series, Columns, EngineRun, Sampled};
use hardsoft_core::scene::EngineKind;
use hardsoft_core::{Engine, Scene, State};
use hardsoft_md::{effective_contact, MdEngine};
use hardsoft_series::summary::EngineSummary;
use hardsoft_series::Cell;
use hardsoft_series::Grid;
use serde_json::json;
use std::path::Path;

pub use hardsoft_md::check_step;

/// The MD columns: contact statistics.
struct MdColumns;

impl<const D: usize> Columns<MdEngine<D>> for MdColumns {
    fn names(&self) -> Vec<&'static str> {
        vec!["contacts_per_particle", "multi_contact_fraction", "max_overlap"]
    }

    fn row(&mut self, md: &mut MdEngine<D>) -> Vec<Cell> {
        vec![md.contacts_per_particle(), md.multi_contact_fraction(), md.take_max_overlap()]
            .into_iter()
            .map(Cell::Num)
            .collect()
    }

    fn work(&self, md: &MdEngine<D>) -> Option<(&'static str, u64)> {
        Some(("steps", md.steps()))
    }
}

pub fn run_md<const D: usize>(
    scene: &Scene,
    state: &State<D>,
    grid: &Grid,
    out: &Path,
    progress: bool,
    task: &mut Task,
) -> EngineRun {
    let config = scene.md_config()?;
    // Steps per chunk between checkpoint checks: about 2^20 atom-steps.
    let budget = ((1u64 << 20) / scene.particles.max(1) as u64).max(1);
    // The engine's own checks (the linear stability limit) come first.
    let make = || {
        let md = MdEngine::new(state, config)?;
        check_step(md.contact_law(), config.dt, state.diameter)?;
        Ok(md)
    };
    let Sampled { engine: md, table, error, wall_s: wall, spatial, trajectory, .. } =
        sample_series::<D, _, _>(make, MdColumns, EngineKind::Md, scene, grid, budget, progress, task, out)?;
    let law = *md.contact_law();
    let atom_steps = md.steps() as f64 * scene.particles as f64;
    let mut summary = EngineSummary::new(
        &table,
        json!({
        "contact_time": law.contact_time(),
        "tau_c0": law.contact_time() / scene.enskog_time0(),
        "k": law.stiffness(),
        "gamma": law.damping(),
        "dt": md.dt(),
        "steps_per_contact": law.contact_time() / md.dt(),
        "clamp": law.clamp(),
        "steps": md.steps(),
        "contacts_begun": md.collisions(),
        "neighbour_rebuilds": md.neighbour_rebuilds(),
        "atom_steps_per_s": atom_steps / wall,
        "max_overlap": md.max_overlap_run(),
        "stability_limit_dt": law.stability_limit(),
        }),
    );
    if let Some(o) = spatial {
        summary.extra.insert("spatial".into(), o);
    }
    if let Some(o) = trajectory {
        summary.extra.insert("trajectory".into(), o);
    }
    if law.clamp() {
        // The clamp changes the outcome of a contact: report what it gives.
        let sweep = effective_contact::<D>(&law, md.dt(), scene.diameter)?;
        let (r_lo, r_hi) = sweep.restitution_range();
        let effective = json!({
            "restitution_mean": sweep.mean_restitution(),
            "restitution_range": [r_lo, r_hi],
            "contact_time_range": sweep.duration_range(),
        });
        summary.extra.insert("clamp_effective".into(), effective);
    }
    Ok((summary, table, error))
}
