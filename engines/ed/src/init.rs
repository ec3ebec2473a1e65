//! The shared initial-state generator (Sec. 2.1): particles on a regular
//! lattice, Gaussian velocities with zero total momentum scaled to `T0`, then
//! an elastic ED run of `thermalize_collisions` collisions per particle so
//! that positions are homogeneous and velocities Maxwellian.
//!
//! Where no lattice with every site pair farther apart than σ holds N sites
//! in the box (small or awkward counts at high ν), the start is made on the
//! best lattice with smaller diameters, which then grow during an elastic ED
//! run (Lubachevsky–Stillinger compression) until they reach σ.

use crate::state::{EdConfig, EdEngine};
use hardsoft_core::lattice::{self, maxwellian_velocities};
use hardsoft_core::{Engine, EngineError, InitConfig, State, Target};

/// Diameter growth rate during compression, in units of the thermal speed
/// `√(T0/m)`: slow enough that the gas stays near equilibrium.
const GROWTH_RATE: f64 = 0.02;
/// Compression steps; velocities are scaled back to `T0` after each, since
/// growing spheres heat the gas.
const GROWTH_STAGES: usize = 50;
/// Collisions per particle after which a compression is declared jammed.
const JAM_COLLISIONS: u64 = 20_000;

/// How the start was made, for the state file and the run's provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct Preparation {
    pub lattice: String,
    /// Volume fraction of the lattice start when it had to be compressed.
    pub compressed_from: Option<f64>,
    pub thermalize_collisions: u64,
}

/// Builds the initial state of `scene` ([`hardsoft_core::Scene::init_config`]). `progress(done, total)` is called now
/// and then during the thermalization (binary collisions); when it returns
/// false the thermalization stops with [`EngineError::Stopped`].
pub fn initial_state<const D: usize>(
    scene: &InitConfig,
    progress: &mut dyn FnMut(u64, u64) -> bool,
) -> Result<(State<D>, Preparation), EngineError> {
    assert_eq!(scene.dim, D, "dispatch on scene.dim first");
    let n = scene.particles;
    let pbox = scene.pbox;
    let sigma = scene.diameter;
    let (lat, fits) = match lattice::choose_kind(D, n, sigma, &pbox, scene.crystal) {
        Ok(l) => (l, true),
        Err(e) => (e.best, false),
    };
    let mut state = State::<D> {
        pbox,
        diameter: sigma,
        mass: scene.mass,
        time: 0.0,
        positions: lat.positions::<D>(&pbox, n),
        velocities: maxwellian_velocities::<D>(n, scene.temperature, scene.mass, scene.seed),
        meta: Vec::new(),
    };
    let mut prep = Preparation {
        lattice: lat.describe(n),
        compressed_from: None,
        thermalize_collisions: scene.thermalize_collisions,
    };
    let elastic = EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None };
    // A compressed start grows from the diameters of a dilute fluid.
    let from = scene.compress_from.map(|nu0| sigma * (nu0 / scene.volume_fraction).powf(1.0 / D as f64));
    if !fits || from.is_some() {
        let sigma0 = from.unwrap_or(f64::INFINITY).min(lat.nearest * (1.0 - 1e-6));
        prep.compressed_from = Some(scene.volume_fraction * (sigma0 / sigma).powi(D as i32));
        state = compress(state, sigma0, scene, elastic)?;
    }
    // The engines take the state and give it back: a large gas is held once.
    let mut ed = EdEngine::from_state(state, elastic)?;
    let total = prep.thermalize_collisions;
    let chunks = 100u64;
    for k in 1..=chunks {
        ed.advance(Target::Collisions(total * k / chunks))?;
        if !progress(ed.collisions(), total) {
            return Err(EngineError::Stopped);
        }
    }
    let mut out = ed.into_state();
    restore_temperature(&mut out, scene.temperature);
    out.time = 0.0;
    out.meta = vec![
        format!("lattice={}", prep.lattice),
        match prep.compressed_from {
            Some(nu0) => format!("compression=Lubachevsky-Stillinger from volume_fraction {nu0:.6}"),
            None => "compression=none".into(),
        },
        format!("thermalize_binary_collisions={}", prep.thermalize_collisions),
        format!("seed={}", scene.seed),
        format!("volume_fraction={}", scene.volume_fraction),
        format!("temperature={}", scene.temperature),
    ];
    Ok((out, prep))
}

fn compress<const D: usize>(
    state: State<D>,
    sigma0: f64,
    scene: &InitConfig,
    elastic: EdConfig,
) -> Result<State<D>, EngineError> {
    let sigma = scene.diameter;
    let speed = (scene.temperature / scene.mass).sqrt();
    let growth = GROWTH_RATE * speed;
    let t_end = (sigma - sigma0) / growth;
    let mut ed = EdEngine::from_state_with_growth(state, elastic, sigma0, growth)?;
    let jam = JAM_COLLISIONS * scene.particles as u64;
    let jammed = |ed: &EdEngine<D>| {
        let nu = scene.volume_fraction * (ed.diameter() / sigma).powi(D as i32);
        EngineError::Config(format!(
            "volume_fraction = {} could not be reached: the compression of {} particles jammed near volume_fraction \
             {nu:.4}; choose a lower volume_fraction or a particle count that fills a lattice",
            scene.volume_fraction, scene.particles
        ))
    };
    for stage in 1..=GROWTH_STAGES {
        let t = t_end * stage as f64 / GROWTH_STAGES as f64;
        // Advance in slices so a jam is caught after a bounded number of events.
        while ed.time() < t {
            let before = ed.collisions();
            match ed.advance(Target::Collisions(before + scene.particles as u64)) {
                Ok(()) => {}
                Err(EngineError::InelasticCollapse { .. }) => return Err(jammed(&ed)),
                Err(e) => return Err(e),
            }
            if ed.time() > t {
                break;
            }
            if ed.collisions() > jam {
                return Err(jammed(&ed));
            }
        }
        let k = 2.0 * ed.kinetic_energy() / (D as f64 * scene.particles as f64);
        ed.scale_velocities((scene.temperature / k).sqrt());
    }
    // The last slice overshoots t_end a little, so the spheres are slightly
    // larger than σ: shrinking them back to σ cannot create an overlap.
    let time = ed.time();
    let mut s = ed.into_state();
    s.diameter = s.diameter.min(sigma);
    let overlap = s.max_overlap();
    if overlap > 1e-9 {
        return Err(EngineError::Unphysical {
            time,
            detail: format!("compression left an overlap of {overlap:.3e} σ"),
        });
    }
    s.diameter = sigma;
    Ok(s)
}

/// Scales velocities so that `T = 2K/(D N)` is `temperature` again (removes
/// the round-off drift of the thermalization).
fn restore_temperature<const D: usize>(state: &mut State<D>, temperature: f64) {
    let t = state.temperature();
    let f = (temperature / t).sqrt();
    for v in &mut state.velocities {
        *v *= f;
    }
}
