//! The shared initial state of a run: read from a state file, or made by
//! the generator (lattice, Maxwellian velocities, elastic thermalization).

use crate::driver::progress_bar;
use anyhow::bail;
use hardsoft_core::{Scene, State};
use hardsoft_ed::init::initial_state;
use hardsoft_series::provenance::StateOrigin;
use std::path::Path;

/// The initial state: read from `path` or made by the shared generator.
pub fn obtain_state<const D: usize>(
    scene: &Scene,
    path: Option<&Path>,
    progress: bool,
) -> anyhow::Result<(State<D>, StateOrigin)> {
    if let Some(p) = path {
        let s = State::<D>::read(p).map_err(hardsoft_series::bad_input)?;
        check_state_matches(scene, &s).map_err(hardsoft_series::bad_input)?;
        return Ok((s, StateOrigin::File { source: p.display().to_string() }));
    }
    let pb = progress_bar(progress, 1000, "thermalize");
    let mut lines = crate::progress::Lines::new(format!("initial state (seed {})", scene.seed));
    // Stops on a signal; a resumed run thermalizes again (deterministic).
    let (s, prep) = initial_state::<D>(&scene.init_config(), &mut |done, total| {
        pb.set_position((done * 1000).checked_div(total).unwrap_or(1000));
        lines.tick(Some(0.0), 0.0, "collisions", done, if total > 0 { done as f64 / total as f64 } else { 1.0 });
        !crate::checkpoint::stop_requested()
    })?;
    pb.finish_and_clear();
    Ok((
        s,
        StateOrigin::Generated {
            compressed_from_volume_fraction: prep.compressed_from,
            lattice: prep.lattice,
            source: "generated".to_string(),
            thermalize_binary_collisions: prep.thermalize_collisions,
        },
    ))
}

fn check_state_matches<const D: usize>(scene: &Scene, s: &State<D>) -> anyhow::Result<()> {
    let pbox = scene.pbox();
    let rel = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    if s.len() != scene.particles {
        bail!("the state file has {} particles but the scene says particles = {}", s.len(), scene.particles);
    }
    if !rel(s.pbox.length, pbox.length) || !rel(s.diameter, scene.diameter) || !rel(s.mass, scene.mass) {
        bail!(
            "the state file (box {}, diameter {}, mass {}) does not match the scene (box {} from volume_fraction = {}, diameter {}, mass {})",
            s.pbox.length,
            s.diameter,
            s.mass,
            pbox.length,
            scene.volume_fraction,
            scene.diameter,
            scene.mass
        );
    }
    Ok(())
}

/// The state-file text of a scene's generated initial state.
pub fn initial_state_text(scene: &Scene, progress: bool) -> anyhow::Result<String> {
    Ok(match scene.dim {
        2 => obtain_state::<2>(scene, None, progress)?.0.to_text(),
        _ => obtain_state::<3>(scene, None, progress)?.0.to_text(),
    })
}
