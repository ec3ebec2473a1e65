//! One binary collision integrated by [`MdEngine`] itself (same integrator,
//! same step), measured as a hard-sphere collision would be: the contact
//! begins and ends where the free flights before and after cross `|r| = σ`.

use crate::engine::{MdConfig, MdEngine};
use crate::law::ContactLaw;
use hardsoft_core::{Engine, EngineError, PeriodicBox, State, Vector};

/// Whole steps of free flight before the contact begins.
const LEAD_STEPS: f64 = 3.0;

/// Initial conditions of one collision, centre of mass at rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinaryCollision {
    /// Relative speed `|v_1 − v_2|` before the contact.
    pub speed: f64,
    /// Distance of the incoming lines of the centres, `0 ≤ b < σ`.
    pub impact_parameter: f64,
    /// Where in a step the contact begins: `0 ≤ phase < 1`, the fraction of
    /// the step already gone when the surfaces touch.
    pub phase: f64,
}

/// What the collision did, in hard-sphere terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionOutcome {
    /// `−v_n(out)/v_n(in)`, each along the line of centres at touching and
    /// at parting.
    pub restitution: f64,
    /// Time between touching and parting (from the free flights).
    pub contact_duration: f64,
    /// Normal approach speed `−v_n(in)`.
    pub normal_speed: f64,
    /// Tangential relative speed at touching and at parting; frictionless
    /// contacts keep it (central forces conserve the pair's angular momentum).
    pub tangential_before: f64,
    pub tangential_after: f64,
    /// Largest overlap / σ seen at a step.
    pub peak_overlap: f64,
    /// Step boundaries inside the contact.
    pub steps_in_contact: u64,
}

/// Relative position (`x_1 − x_2`, minimum image) and velocity.
fn relative<const D: usize>(e: &MdEngine<D>, pbox: &PeriodicBox) -> (Vector<D>, Vector<D>) {
    let (x, v) = (e.positions(), e.velocities());
    (pbox.minimum_image(x[0] - x[1]), v[0] - v[1])
}

/// Time `s ≥ 0` of free flight from `r` along `±v` to `|r| = σ` (Eq. 2 in its
/// cancellation-free form): forward for an approaching pair, backward for a
/// receding one.
fn flight_to_contact<const D: usize>(r: &Vector<D>, v: &Vector<D>, sigma: f64) -> f64 {
    let b = r.dot(v).abs();
    let c = r.norm_squared() - sigma * sigma;
    let disc = b * b - v.norm_squared() * c;
    c / (b + disc.max(0.0).sqrt())
}

fn tangential<const D: usize>(v: &Vector<D>, n: &Vector<D>) -> f64 {
    (v - n * v.dot(n)).norm()
}

/// Integrates one collision of two particles of `law.mass()` and diameter
/// `diameter` with step `dt` in a box of its own.
pub fn binary_collision<const D: usize>(
    law: &ContactLaw,
    dt: f64,
    diameter: f64,
    spec: &BinaryCollision,
) -> Result<CollisionOutcome, EngineError> {
    let sigma = diameter;
    let BinaryCollision { speed: u, impact_parameter: b, phase } = *spec;
    if D < 2 && b != 0.0 {
        return Err(EngineError::Config("an impact parameter needs at least two dimensions".into()));
    }
    if !(u.is_finite() && u > 0.0 && (0.0..sigma).contains(&b) && (0.0..1.0).contains(&phase)) {
        return Err(EngineError::Config(format!(
            "binary collision needs speed > 0, 0 ≤ impact_parameter < σ, 0 ≤ phase < 1 (got {u}, {b}, {phase})"
        )));
    }
    let pbox = PeriodicBox::new(8.0 * sigma);
    let centre = Vector::<D>::repeat(0.5 * pbox.length);
    let touch = (LEAD_STEPS + phase) * dt;
    let mut r0 = Vector::<D>::zeros();
    r0[0] = -((sigma * sigma - b * b).sqrt() + u * touch);
    if D > 1 {
        r0[1] = -b;
    }
    let mut v12 = Vector::<D>::zeros();
    v12[0] = u;
    let state = State {
        pbox,
        diameter: sigma,
        mass: law.mass(),
        time: 0.0,
        positions: vec![centre + r0 * 0.5, centre - r0 * 0.5],
        velocities: vec![v12 * 0.5, -v12 * 0.5],
        meta: Vec::new(),
    };
    let config = MdConfig {
        contact_time: law.contact_time(),
        restitution: law.restitution(),
        dt,
        clamp: law.clamp(),
        max_overlap: 0.99,
        contact_stats: false,
    };
    let mut engine = MdEngine::new(&state, config)?;
    debug_assert_eq!(engine.contact_law(), law);
    // A contact lasts t_c; allow for slow, strongly damped ones.
    let budget = (20.0 * law.contact_time() / dt) as u64 + 100;
    let stuck = |what: &str| EngineError::Unphysical {
        time: 0.0,
        detail: format!("binary collision: {what} within {budget} steps"),
    };
    let mut before = relative(&engine, &pbox);
    let mut t_before = engine.time();
    while engine.collisions() == 0 {
        if engine.steps() > budget {
            return Err(stuck("no contact began"));
        }
        before = relative(&engine, &pbox);
        t_before = engine.time();
        engine.step()?;
    }
    let first_in = engine.steps();
    while engine.open_contacts() > 0 {
        if engine.steps() > first_in + budget {
            return Err(stuck("the contact did not end"));
        }
        engine.step()?;
    }
    if engine.collisions() != 1 {
        return Err(stuck("the pair touched more than once"));
    }
    let (r_in, v_in) = before;
    let s_in = flight_to_contact(&r_in, &v_in, sigma);
    let t_in = t_before + s_in;
    let n_in = (r_in + v_in * s_in) / sigma;
    let (r_out, v_out) = relative(&engine, &pbox);
    let s_out = flight_to_contact(&r_out, &v_out, sigma);
    let t_out = engine.time() - s_out;
    let n_out = (r_out - v_out * s_out) / sigma;
    let vn_in = v_in.dot(&n_in);
    let vn_out = v_out.dot(&n_out);
    Ok(CollisionOutcome {
        restitution: -vn_out / vn_in,
        contact_duration: t_out - t_in,
        normal_speed: -vn_in,
        tangential_before: tangential(&v_in, &n_in),
        tangential_after: tangential(&v_out, &n_out),
        peak_overlap: engine.max_overlap_run(),
        steps_in_contact: engine.steps() - first_in,
    })
}

/// Collisions at `phases` evenly spread contact phases (`(k + ½)/phases`).
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseSweep {
    pub outcomes: Vec<(f64, CollisionOutcome)>,
}

impl PhaseSweep {
    fn values<F: Fn(&CollisionOutcome) -> f64>(&self, f: F) -> impl Iterator<Item = f64> + use<'_, F> {
        self.outcomes.iter().map(move |(_, o)| f(o))
    }
    /// Smallest and largest restitution over phases.
    pub fn restitution_range(&self) -> (f64, f64) {
        let it = self.values(|o| o.restitution);
        it.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)))
    }
    pub fn mean_restitution(&self) -> f64 {
        self.values(|o| o.restitution).sum::<f64>() / self.outcomes.len() as f64
    }
    /// Shortest and longest contact over phases.
    pub fn duration_range(&self) -> (f64, f64) {
        let it = self.values(|o| o.contact_duration);
        it.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)))
    }
    pub fn mean_duration(&self) -> f64 {
        self.values(|o| o.contact_duration).sum::<f64>() / self.outcomes.len() as f64
    }
    /// Worst `|r_eff/r − 1|` over phases.
    pub fn worst_restitution_error(&self, target: f64) -> f64 {
        self.values(|o| (o.restitution / target - 1.0).abs()).fold(0.0, f64::max)
    }
    /// Worst `|t/t_c − 1|` over phases.
    pub fn worst_duration_error(&self, target: f64) -> f64 {
        self.values(|o| (o.contact_duration / target - 1.0).abs()).fold(0.0, f64::max)
    }
}

/// [`binary_collision`] at `phases` contact phases.
pub fn phase_sweep<const D: usize>(
    law: &ContactLaw,
    dt: f64,
    diameter: f64,
    speed: f64,
    impact_parameter: f64,
    phases: usize,
) -> Result<PhaseSweep, EngineError> {
    let outcomes = (0..phases.max(1))
        .map(|k| {
            let phase = (k as f64 + 0.5) / phases.max(1) as f64;
            let spec = BinaryCollision { speed, impact_parameter, phase };
            binary_collision::<D>(law, dt, diameter, &spec).map(|o| (phase, o))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(PhaseSweep { outcomes })
}

/// Effective restitution and contact duration of this law at this step:
/// head-on collisions over 32 contact phases, at a speed whose peak overlap
/// is about 1 % of σ (for a head-on contact of the linear law, clamped or
/// not, the outcome does not depend on the speed). This is what a clamped
/// law really does, and what a run reports for it.
pub fn effective_contact<const D: usize>(law: &ContactLaw, dt: f64, diameter: f64) -> Result<PhaseSweep, EngineError> {
    let speed = 0.01 * std::f64::consts::PI * diameter / law.contact_time();
    phase_sweep::<D>(law, dt, diameter, speed, 0.0, 32)
}
