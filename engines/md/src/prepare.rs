//! The soft-sphere start `[md] start = "soft-thermalized"`: the shared
//! hard-sphere state run elastically as soft spheres, so that the
//! dissipative run begins with the contacts a soft-sphere gas in
//! equilibrium holds (docs/physics.md, "The soft spheres' start").

use crate::{ContactLaw, MdConfig, MdEngine};
use hardsoft_core::{Engine, EngineError, State, Target};
use std::f64::consts::PI;

/// A soft-thermalized start and how it was made.
#[derive(Clone, Debug)]
pub struct SoftStart<const D: usize> {
    /// Positions and velocities after the elastic run, velocities rescaled
    /// to the temperature.
    pub state: State<D>,
    /// Duration of the elastic run's binary contacts, `π/ω0` with the
    /// dissipative law's `ω0 = √(k/m_red)`: the same spring, no dashpot.
    pub contact_time: f64,
    /// Contacts begun during the elastic run.
    pub contacts_begun: u64,
    /// Steps of the elastic run.
    pub steps: u64,
    /// Simulated time of the elastic run.
    pub time: f64,
    /// `U/K` at the start of the dissipative run: the springs' share.
    pub elastic_over_kinetic: f64,
    /// Open contacts per particle at the start of the dissipative run.
    pub contacts_per_particle: f64,
    /// The velocity factor of the rescaling (round-off and the springs'
    /// share of the energy move `T` during the elastic run).
    pub rescale: f64,
}

/// Runs `state` elastically (r = 1) with the spring of `config` (same `k`,
/// so the same overlaps at a given speed) and the same step, until
/// `contacts` contacts have begun in all, then scales the velocities so
/// that `T = 2K/(D N)` is `temperature`.
pub fn soft_thermalize<const D: usize>(
    state: &State<D>,
    config: MdConfig,
    contacts: u64,
    temperature: f64,
) -> Result<SoftStart<D>, EngineError> {
    let law = ContactLaw::new(config.contact_time, config.restitution, state.mass, config.clamp)?;
    let contact_time = PI / law.natural_frequency();
    let elastic = MdConfig { contact_time, restitution: 1.0, contact_stats: false, ..config };
    let mut md = MdEngine::new(state, elastic)?;
    md.advance(Target::Collisions(contacts))?;
    let mut start = md.state();
    let rescale = (temperature / start.temperature()).sqrt();
    if !(rescale.is_finite() && rescale > 0.0) {
        return Err(EngineError::Unphysical {
            time: md.time(),
            detail: format!("the elastic soft-sphere run left T = {}, which cannot be rescaled", start.temperature()),
        });
    }
    for v in &mut start.velocities {
        *v *= rescale;
    }
    // The dissipative run's clock starts here.
    let elastic_time = start.time;
    start.time = 0.0;
    start.meta.extend([
        "md_start=soft-thermalized".to_string(),
        format!("soft_thermalize_contacts={}", md.collisions()),
        format!("soft_thermalize_contact_time={contact_time}"),
    ]);
    // U is untouched by the rescaling, K scales with its square.
    let elastic_over_kinetic = md.elastic_energy() / (md.kinetic_energy() * rescale * rescale);
    Ok(SoftStart {
        state: start,
        contact_time,
        contacts_begun: md.collisions(),
        steps: md.steps(),
        time: elastic_time,
        elastic_over_kinetic,
        contacts_per_particle: md.contacts_per_particle(),
        rescale,
    })
}
