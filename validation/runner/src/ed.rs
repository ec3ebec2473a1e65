//! The event-driven engine's part of `hardsoft run`: `ed.csv` with the base
//! columns plus the pressure, the TC fraction and the spatial observables.

use crate::checkpoint::Task;
use crate::contacts;
use crate::driver::{sample_series, Columns, EngineRun, Sampled};
use hardsoft_core::scene::EngineKind;
use hardsoft_core::{CheckpointError, Dec, Enc, Engine, Scene, State};
use hardsoft_ed::{EdConfig, EdEngine};
use hardsoft_series::folder::{contacts_file, INTERCOLLISION_TIME};
use hardsoft_series::summary::EngineSummary;
use hardsoft_series::{Cell, Grid};
use serde_json::json;
use std::path::Path;

/// Events per chunk between checkpoint checks (about 20 ms).
const ED_BUDGET: u64 = 1 << 16;

/// The ED columns: the pressure when asked for, and the fraction of
/// collisions made elastic by the TC rule whenever TC is on.
struct EdColumns {
    pressure: bool,
    tc: bool,
    prev_t: f64,
    prev_w: f64,
    prev_k: f64,
    prev_c: u64,
    prev_tc: u64,
}

impl<const D: usize> Columns<EdEngine<D>> for EdColumns {
    fn names(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.pressure {
            v.push("pressure");
        }
        if self.tc {
            v.push("tc_elastic_fraction");
        }
        v
    }

    fn start(&mut self, ed: &EdEngine<D>) {
        (self.prev_t, self.prev_w, self.prev_k) = (ed.time(), ed.virial(), ed.kinetic_energy());
        (self.prev_c, self.prev_tc) = (ed.counters().collisions, ed.counters().tc_elastic);
    }

    fn row(&mut self, ed: &mut EdEngine<D>) -> Vec<Cell> {
        let (t, w, k, c) = (ed.time(), ed.virial(), ed.kinetic_energy(), ed.counters());
        let mut row = Vec::new();
        if self.pressure {
            // P = ΔW / (D N T̄ Δt) with T̄ = (K_a + K_b)/(D N), the
            // trapezoidal mean over the interval: P = ΔW / ((K_a + K_b) Δt).
            let p = (t > self.prev_t).then(|| (w - self.prev_w) / ((self.prev_k + k) * (t - self.prev_t)));
            row.push(Cell::from(p));
        }
        if self.tc {
            let dc = c.collisions - self.prev_c;
            row.push(Cell::from((dc > 0).then(|| (c.tc_elastic - self.prev_tc) as f64 / dc as f64)));
        }
        (self.prev_t, self.prev_w, self.prev_k, self.prev_c, self.prev_tc) = (t, w, k, c.collisions, c.tc_elastic);
        row
    }

    fn save(&self, e: &mut Enc) {
        for x in [self.prev_t, self.prev_w, self.prev_k] {
            e.f64(x);
        }
        e.u64(self.prev_c);
        e.u64(self.prev_tc);
    }

    fn load(&mut self, d: &mut Dec) -> Result<(), CheckpointError> {
        (self.prev_t, self.prev_w, self.prev_k) = (d.f64()?, d.f64()?, d.f64()?);
        (self.prev_c, self.prev_tc) = (d.u64()?, d.u64()?);
        Ok(())
    }
}

pub fn run_ed<const D: usize>(
    scene: &Scene,
    state: &State<D>,
    grid: &Grid,
    out: &Path,
    progress: bool,
    break_tc_rule: bool,
    task: &mut Task,
) -> EngineRun {
    let contact_time = if break_tc_rule { 0.0 } else { scene.ed_contact_time() };
    let unit = contacts_unit(scene, contact_time);
    let config = EdConfig { restitution: scene.restitution, contact_time, contact_stats: unit };
    let columns = EdColumns {
        pressure: scene.observe.pressure,
        tc: config.contact_time > 0.0,
        prev_t: 0.0,
        prev_w: 0.0,
        prev_k: 0.0,
        prev_c: 0,
        prev_tc: 0,
    };
    let make = || Ok(EdEngine::new(state, config)?);
    let Sampled { engine: ed, table, error, wall_s, spatial, trajectory, .. } =
        sample_series::<D, _, _>(make, columns, EngineKind::Ed, scene, grid, ED_BUDGET, progress, task, out)?;
    let c = ed.counters();
    let mut summary = EngineSummary::new(
        &table,
        json!({
        "contact_time": config.contact_time,
        "tau_c0": config.contact_time / scene.enskog_time0(),
        "collisions": c.collisions,
        "tc_elastic_collisions": c.tc_elastic,
        "cell_crossings": c.crossings,
        "stale_events": c.stale,
        "collisions_per_s": c.collisions as f64 / wall_s,
        "final_momentum_per_particle": ed.momentum().norm() / scene.particles as f64,
        }),
    );
    if let Some(o) = spatial {
        summary.extra.insert("spatial".into(), o);
    }
    if let Some(o) = trajectory {
        summary.extra.insert("trajectory".into(), o);
    }
    if let (Some(h), Some(unit)) = (ed.intercollision_times(), unit) {
        let mut t = contacts::new_table();
        contacts::push_times(&mut t, INTERCOLLISION_TIME, h);
        t.write(&out.join(contacts_file("ed")))?;
        let tc_share = (c.collisions > 0).then(|| c.tc_elastic as f64 / c.collisions as f64);
        let figures = json!({
            "unit": unit,
            INTERCOLLISION_TIME: contacts::time_summary(h),
            "tc_elastic": { "count": c.collisions, "share": tc_share },
        });
        summary.extra.insert("contacts".into(), figures);
    }
    Ok((summary, table, error))
}

/// The time ED's intervals are counted in with `[observe] contacts`: the
/// run's TC `t_c`; with TC off the scene's MD `t_c` (what the MD side of
/// the same scene counts in), else `t_E(0)`.
fn contacts_unit(scene: &Scene, contact_time: f64) -> Option<f64> {
    scene.observe.contacts.then(|| {
        if contact_time > 0.0 {
            contact_time
        } else {
            scene.md_contact_time().unwrap_or_else(|| scene.enskog_time0())
        }
    })
}
