//! Time-stepped soft spheres (3D) and disks (2D) with a linear
//! spring-dashpot normal contact, frictionless (docs/physics.md, "Soft spheres:
//! linear spring-dashpot").
//!
//! - [`ContactLaw`]: `k` and `γ` from the contact duration `t_c` and the
//!   restitution `r`, derived in one place.
//! - [`MdEngine`]: velocity Verlet in the form of LAMMPS `fix nve` +
//!   `pair_style gran/hooke`, a Verlet list on a cell grid, guards; it
//!   implements [`hardsoft_core::Engine`].
//! - [`stability`]: the integrator's own single-contact stability limit.
//! - [`check_step`]: the step guard of a run beyond that limit (binary
//!   collisions at the step must not gain energy).
//! - [`prepare`]: the soft-thermalized start (`[md] start`).
//! - [`binary`]: one binary collision with the same integrator and step,
//!   for effective restitution and contact duration (clamp, tests).

pub mod binary;
pub mod engine;
pub mod law;
mod neighbour;
pub mod prepare;
pub mod stability;
mod step_guard;
mod team;

pub use binary::{binary_collision, effective_contact, phase_sweep, BinaryCollision, CollisionOutcome, PhaseSweep};
pub use engine::{MdConfig, MdEngine, TIME_SLACK};
pub use law::ContactLaw;
pub use prepare::{soft_thermalize, SoftStart};
pub use stability::stability_limit;
pub use step_guard::check_step;
