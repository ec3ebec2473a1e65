//! The shared initial state of a run: read from a file, or made by the
//! generator (lattice, Maxwellian velocities, elastic thermalization).
//!
//! A file is hardsoft's own state file or a configuration of another
//! program (extended XYZ, LAMMPS data, LAMMPS/LIGGGHTS dump; see
//! [`hardsoft_core::import`]), recognised by its content. Either is checked
//! against the scene and, for the engines that will run, against overlaps;
//! an imported state is never re-thermalized.

use crate::driver::progress_bar;
use anyhow::{bail, Context};
use hardsoft_core::import::{self, Format, ED_OVERLAP_TOLERANCE};
use hardsoft_core::scene::EngineKind;
use hardsoft_core::{Engine, EngineError, Scene, State, Target};
use hardsoft_ed::init::initial_state;
use hardsoft_ed::{EdConfig, EdEngine};
use hardsoft_series::provenance::StateOrigin;
use std::path::{Path, PathBuf};

/// A starting configuration on disk and the frame to take from it (the
/// last when `None`).
#[derive(Clone, Debug, PartialEq)]
pub struct StateSource {
    pub path: PathBuf,
    pub frame: Option<usize>,
}

/// The initial state: read from `path` or made by the shared generator.
pub fn obtain_state<const D: usize>(
    scene: &Scene,
    path: Option<&Path>,
    progress: bool,
) -> anyhow::Result<(State<D>, StateOrigin)> {
    let source = path.map(|p| StateSource { path: p.to_path_buf(), frame: None });
    obtain_state_from::<D>(scene, source.as_ref(), progress)
}

/// The initial state: read from `source` (any format hardsoft reads) or
/// made by the shared generator.
pub fn obtain_state_from<const D: usize>(
    scene: &Scene,
    source: Option<&StateSource>,
    progress: bool,
) -> anyhow::Result<(State<D>, StateOrigin)> {
    if let Some(src) = source {
        return read_state::<D>(scene, src, true).map_err(hardsoft_series::bad_input);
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

/// Reads and checks `src` against the scene without keeping it (and
/// without a relaxation run): a run refuses a bad file before it writes
/// anything.
pub fn check_source(scene: &Scene, src: &StateSource) -> anyhow::Result<()> {
    match scene.dim {
        2 => read_state::<2>(scene, src, false).map(|_| ()),
        _ => read_state::<3>(scene, src, false).map(|_| ()),
    }
}

/// `relax`: run the relaxation where the scene asks for it (else the
/// overlaps it would remove are let through unchecked).
fn read_state<const D: usize>(
    scene: &Scene,
    src: &StateSource,
    relax: bool,
) -> anyhow::Result<(State<D>, StateOrigin)> {
    let p = &src.path;
    let name = p.display().to_string();
    let bytes = std::fs::read(p).with_context(|| format!("cannot read the starting configuration {name}"))?;
    let text = String::from_utf8(bytes).map_err(|_| anyhow::anyhow!("{name}: not a text file (not UTF-8)"))?;
    if import::recognise(&text) == Some(Format::HardsoftState) {
        if src.frame.is_some_and(|k| k > 0) {
            bail!("{name}: --frame {}: a hardsoft state file holds one state (frame 0)", src.frame.unwrap_or(0));
        }
        let s = State::<D>::from_text(&text, &name)?;
        check_state_matches(scene, &s)?;
        import::check_overlaps(&s, scene).with_context(|| format!("initial state {name}"))?;
        return Ok((s, StateOrigin::File { source: name }));
    }
    let config = import::read(&text, src.frame).with_context(|| format!("starting configuration {name}"))?;
    let (mut s, how) = config.to_state::<D>(scene).with_context(|| format!("starting configuration {name}"))?;
    let mut relaxed = None;
    let worst = s.max_overlap();
    let relaxing = scene.init.relax_overlaps && worst > ED_OVERLAP_TOLERANCE && scene.has_engine(EngineKind::Ed);
    if relaxing && relax {
        s = relax_overlaps(s).with_context(|| format!("relaxing the overlaps of {name}"))?;
        relaxed = Some(worst);
    }
    if !relaxing || relax {
        import::check_overlaps(&s, scene).with_context(|| format!("starting configuration {name}"))?;
    }
    let velocities = if how.velocities_drawn {
        format!(
            "drawn: Gaussian with zero total momentum, scaled to temperature = {}, seed = {} (the file has none)",
            scene.temperature, scene.seed
        )
    } else {
        "from the file".to_string()
    };
    Ok((
        s,
        StateOrigin::Imported {
            source: name,
            format: how.format.name().to_string(),
            frame: how.frame,
            frames: how.frames,
            velocities,
            thermalized: "no: an imported state is not re-thermalized".to_string(),
            relaxed_overlap: relaxed,
        },
    ))
}

/// Diameter growth rate of the relaxation, in units of the thermal speed
/// `√(T/m)`: as slow as the generator's compression, so the gas stays near
/// equilibrium while the spheres grow.
const RELAX_GROWTH_RATE: f64 = 0.02;
/// Collisions per particle after which a relaxation is declared jammed.
const RELAX_JAM_COLLISIONS: u64 = 20_000;

/// Removes the overlaps of `s` by an elastic ED growth run: the spheres
/// start just below the closest pair distance and grow to σ
/// (Lubachevsky–Stillinger); the velocities are then scaled back to the
/// state's kinetic energy, since growing spheres heat the gas.
fn relax_overlaps<const D: usize>(s: State<D>) -> anyhow::Result<State<D>> {
    let sigma = s.diameter;
    let k0 = s.kinetic_energy();
    let closest = sigma * (1.0 - s.max_overlap());
    let sigma0 = closest * (1.0 - 1e-6);
    if sigma0.is_nan() || sigma0 <= 0.0 {
        bail!("two particles sit at the same place: no growth run can separate them");
    }
    let speed = (s.temperature() / s.mass).sqrt();
    let growth = RELAX_GROWTH_RATE * speed;
    let t_end = (sigma - sigma0) / growth;
    let n = s.len() as u64;
    let elastic = EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None };
    let mut ed = EdEngine::from_state_with_growth(s, elastic, sigma0, growth)?;
    while ed.time() < t_end {
        ed.advance(Target::Collisions(ed.collisions() + n))?;
        if ed.collisions() > RELAX_JAM_COLLISIONS * n {
            return Err(EngineError::Config(format!(
                "the growth run jammed at diameter {} of {sigma} after {} collisions per particle: the \
                 configuration is too dense for the scene's diameter",
                ed.diameter(),
                RELAX_JAM_COLLISIONS
            ))
            .into());
        }
    }
    let mut out = ed.into_state();
    // The last slice overshoots t_end a little: shrinking back to σ cannot
    // create an overlap.
    out.diameter = out.diameter.min(sigma);
    if out.max_overlap() > ED_OVERLAP_TOLERANCE {
        bail!("the growth run left an overlap of {:e} σ", out.max_overlap());
    }
    out.diameter = sigma;
    out.time = 0.0;
    let f = (k0 / out.kinetic_energy()).sqrt();
    for v in &mut out.velocities {
        *v *= f;
    }
    out.meta.push(format!("relaxed=elastic ED growth run from diameter {sigma0:e} to {sigma}"));
    Ok(out)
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
    initial_state_text_from(scene, None, progress)
}

/// The state-file text of a scene's initial state: generated, or read
/// from `source` and checked against the scene.
pub fn initial_state_text_from(scene: &Scene, source: Option<&StateSource>, progress: bool) -> anyhow::Result<String> {
    Ok(match scene.dim {
        2 => obtain_state_from::<2>(scene, source, progress)?.0.to_text(),
        _ => obtain_state_from::<3>(scene, source, progress)?.0.to_text(),
    })
}
