//! The soft-sphere engine's part of `hardsoft run`: `md.csv` with the base
//! columns plus contact statistics, and the derived contact law in the
//! summary.

use crate::checkpoint::Task;
use crate::contacts;
use crate::driver::{sample_series, Columns, EngineRun, Sampled};
use hardsoft_core::scene::{EngineKind, MdStart};
use hardsoft_core::{CheckpointError, Dec, Enc, Engine, Scene, State};
use hardsoft_md::{effective_contact, MdEngine};
use hardsoft_series::folder::{contacts_file, CONTACTS_PER_PARTICLE, CONTACT_DURATION, INTERCOLLISION_TIME};
use hardsoft_series::summary::EngineSummary;
use hardsoft_series::Cell;
use hardsoft_series::{Grid, MD_START_STATE_FILE};
use serde_json::json;
use std::path::Path;

pub use hardsoft_md::check_step;

/// The MD columns: contact statistics, and the total energy `E_total =
/// (K + U)/K(0)` with `U = Σ k δ²/2` over the open contacts (the kinetic `E`
/// leaves out what the springs hold; at r = 1 `E_total` is conserved to the
/// integrator's order).
struct MdColumns {
    /// `K(0)`, the same reference as `E`'s.
    k0: f64,
    /// Particle-samples in 0, 1, 2, 3+ contacts, with `[observe] contacts`.
    numbers: Option<[u64; 4]>,
}

impl<const D: usize> Columns<MdEngine<D>> for MdColumns {
    fn names(&self) -> Vec<&'static str> {
        vec!["contacts_per_particle", "multi_contact_fraction", "max_overlap", "E_total"]
    }

    fn start(&mut self, md: &MdEngine<D>) {
        self.k0 = md.kinetic_energy();
    }

    fn row(&mut self, md: &mut MdEngine<D>) -> Vec<Cell> {
        if let Some(numbers) = self.numbers.as_mut() {
            for (n, k) in numbers.iter_mut().zip(md.contact_numbers()) {
                *n += k;
            }
        }
        let e_total = md.total_energy() / self.k0;
        vec![md.contacts_per_particle(), md.multi_contact_fraction(), md.take_max_overlap(), e_total]
            .into_iter()
            .map(Cell::Num)
            .collect()
    }

    fn work(&self, md: &MdEngine<D>) -> Option<(&'static str, u64)> {
        Some(("steps", md.steps()))
    }

    fn save(&self, e: &mut Enc) {
        e.f64(self.k0);
        // Only with the statistics: other checkpoints keep their bytes.
        if let Some(numbers) = &self.numbers {
            e.u64s(numbers);
        }
    }

    fn load(&mut self, d: &mut Dec) -> Result<(), CheckpointError> {
        self.k0 = d.f64()?;
        if self.numbers.is_some() {
            let n = d.u64s()?;
            let n = n
                .try_into()
                .map_err(|n: Vec<u64>| CheckpointError::Invalid(format!("{} contact-number counts, not 4", n.len())))?;
            self.numbers = Some(n);
        }
        Ok(())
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
    let numbers = config.contact_stats.then_some([0; 4]);
    let Sampled { engine: md, columns, table, error, wall_s: wall, spatial, trajectory } = sample_series::<D, _, _>(
        make,
        MdColumns { k0: f64::NAN, numbers },
        EngineKind::Md,
        scene,
        grid,
        budget,
        progress,
        task,
        out,
    )?;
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
    if let (Some((durations, openings)), Some(numbers)) = (md.contact_times(), columns.numbers) {
        let mut t = contacts::new_table();
        contacts::push_times(&mut t, CONTACT_DURATION, durations);
        contacts::push_times(&mut t, INTERCOLLISION_TIME, openings);
        contacts::push_numbers(&mut t, &numbers);
        t.write(&out.join(contacts_file("md")))?;
        let figures = json!({
            "unit": law.contact_time(),
            CONTACT_DURATION: contacts::time_summary(durations),
            INTERCOLLISION_TIME: contacts::time_summary(openings),
            CONTACTS_PER_PARTICLE: contacts::numbers_summary(&numbers),
        });
        summary.extra.insert("contacts".into(), figures);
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

/// The start of the soft spheres, LAMMPS and LIGGGHTS of one case and
/// replica with `[md] start = "soft-thermalized"`: the shared `state` run
/// elastically for `[init] thermalize_collisions` contacts per particle
/// ([`hardsoft_md::soft_thermalize`]), written to `dir/md_start_state.txt`.
pub struct MdStartState<const D: usize> {
    pub state: State<D>,
    pub sha256: String,
    /// What goes into the engines' `summary.json` entries as `start`.
    pub record: serde_json::Value,
}

/// The outcome of an engine whose soft-thermalized start could not be made
/// (the elastic run stopped on a guard): no rows, the diagnosis as its error.
pub fn failed_start(kind: EngineKind, e: hardsoft_core::EngineError) -> crate::driver::EngineRun {
    let header: Vec<&str> = match kind {
        EngineKind::Md => {
            let mut h = hardsoft_series::BASE_COLUMNS.to_vec();
            h.extend_from_slice(&crate::driver::ENGINE_COLUMNS);
            h.extend(<MdColumns as Columns<MdEngine<3>>>::names(&MdColumns { k0: f64::NAN, numbers: None }));
            h
        }
        _ => hardsoft_reference::COLUMNS.to_vec(),
    };
    let table = hardsoft_series::Table::new(&header);
    let error = match e {
        hardsoft_core::EngineError::Unphysical { time, detail } => hardsoft_core::EngineError::Unphysical {
            time,
            detail: format!("in the elastic soft-sphere run of the soft-thermalized start: {detail}"),
        },
        other => other,
    };
    Ok((EngineSummary::new(&table, json!({})), table, Some(error)))
}

/// Makes the soft-thermalized start in `dir` (the same bits on every call:
/// a resumed run or a shard remakes the same file).
pub fn soft_start<const D: usize>(scene: &Scene, state: &State<D>, dir: &Path) -> anyhow::Result<MdStartState<D>> {
    let config = scene.md_config()?;
    let contacts = scene.collisions_total(scene.init.thermalize_collisions);
    let s = hardsoft_md::soft_thermalize(state, config, contacts, scene.temperature)?;
    let text = s.state.to_text();
    hardsoft_series::write_atomic(&dir.join(MD_START_STATE_FILE), text.as_bytes())?;
    let sha256 = hardsoft_core::state::sha256_hex(text.as_bytes());
    let record = json!({
        "kind": MdStart::SoftThermalized.name(),
        "file": MD_START_STATE_FILE,
        "sha256": sha256,
        "from_initial_state": "initial_state.txt (the shared state; ED starts from it)",
        "elastic_contact_time": s.contact_time,
        "elastic_contacts_begun": s.contacts_begun,
        "elastic_steps": s.steps,
        "elastic_time": s.time,
        "velocity_rescale": s.rescale,
        "elastic_over_kinetic": s.elastic_over_kinetic,
        "contacts_per_particle": s.contacts_per_particle,
    });
    Ok(MdStartState { state: s.state, sha256, record })
}
