//! Kinetic theory of the freely cooling granular gas: what the validation
//! gates compare the engines with.
//!
//! Equation numbers are those of the paper (Luding, "Structure and
//! cluster formation in granular media", Sec. 2.4–2.6 and 3.2); the formulas
//! and their check values are collected in `docs/physics.md`.
//!
//! - [`contact_probability`] `g_D(ν)`, [`enskog_time`] `t_E` (Eq. 5),
//!   [`dissipation`] `λ = 1 − r²`, [`scaled_time`] / [`time_from_scaled`]
//!   `τ = λ t / (2 D t_E(0))`: re-exported from `hardsoft_core::theory`, the
//!   one definition the engines also use.
//! - Homogeneous cooling state: Haff's law [`haff_energy`] (Eq. 4), the
//!   collision frequency [`collision_frequency`] and the collisions per
//!   particle [`collisions_per_particle`] (Eq. 6), and the first Sonine
//!   correction [`sonine_a2`], [`haff_energy_sonine`] (approximate).
//! - Equation of state: [`pressure_elastic`] `P = 2^(D−1) ν g_D` and the 2D
//!   global equation of state [`pressure_global_2d`].
//! - Multi-particle contacts in the TC model, Eq. (7)–(8): [`JSolution`]
//!   (Dop853, the reference solution) and [`energy_by_quadrature`] (the
//!   independent cross-check), with `Ψ` chosen by [`Psi`].

use ode_solvers::{Dop853, OutputType, System, Vector2};
use serde::{Deserialize, Serialize};
use std::cell::Cell;
use std::f64::consts::PI;

pub use hardsoft_core::theory::{contact_probability, dissipation, enskog_time, scaled_time, time_from_scaled};

/// Bad input or a numerical failure in this module; each names the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TheoryError {
    #[error("τ_c(0) must be finite and ≥ 0, got {0}")]
    InvalidContactTime(f64),
    #[error("τ_max must be finite and ≥ 0, got {0}")]
    InvalidTauMax(f64),
    #[error("τ must be finite and ≥ 0, got {0}")]
    InvalidTau(f64),
    #[error("τ = {tau} lies beyond the solved range [0, {tau_max}]")]
    OutOfRange { tau: f64, tau_max: f64 },
    #[error("the energy E = K/K(0) must lie in (0, 1], got {0}")]
    InvalidEnergy(f64),
    #[error("J = exp(Ψ(x)) must be finite and > 0, but Ψ({x}) = {psi}")]
    InvalidCorrection { x: f64, psi: f64 },
    #[error("the Dop853 integration of Eq. (7) failed: {0}")]
    Integrator(String),
    #[error("adaptive Gauss–Kronrod quadrature on [{a}, {b}] reached an estimated error of {error} (wanted {wanted})")]
    Quadrature { a: f64, b: f64, error: f64, wanted: f64 },
    #[error("root finder: {0}")]
    RootFinder(String),
}

// ---------------------------------------------------------------------------
// Homogeneous cooling state
// ---------------------------------------------------------------------------

/// Haff's law, Eq. (4): `E_τ = (1 + τ)^−2`, with `E = K/K(0)` and the scaled
/// time `τ = λ t / (2 D t_E(0))` ([`scaled_time`]).
pub fn haff_energy(tau: f64) -> f64 {
    let w = 1.0 + tau;
    1.0 / (w * w)
}

/// Collision frequency per particle, Eq. (6): `f_c = √E / t_E(0)` (each
/// binary collision counts for both partners). Holds for any `E`, including
/// the TC solution of Eq. (7), since the TC model changes only dissipation.
pub fn collision_frequency(energy: f64, enskog_time0: f64) -> f64 {
    energy.sqrt() / enskog_time0
}

/// Collision frequency of the HCS, Eq. (4) in Eq. (6): `f_c = 1 / ((1 + τ) t_E(0))`.
pub fn haff_collision_frequency(tau: f64, enskog_time0: f64) -> f64 {
    1.0 / ((1.0 + tau) * enskog_time0)
}

/// Collisions per particle from `τ = 0` up to `τ` in the HCS: the integral of
/// Eq. (6) over `t = 2 D t_E(0) τ / λ`, i.e. `(2D/λ) ln(1 + τ)`. `None` for
/// `r = 1`, where τ does not exist (as [`scaled_time`]).
pub fn collisions_per_particle(dim: usize, restitution: f64, tau: f64) -> Option<f64> {
    let lambda = dissipation(restitution);
    (lambda > 0.0).then(|| 2.0 * dim as f64 / lambda * tau.ln_1p())
}

/// First Sonine coefficient `a2` of the HCS velocity distribution in the first
/// Sonine approximation (van Noije & Ernst 1998; docs/physics.md, "Homogeneous cooling"):
/// `a2 = 16(1−r)(1−2r²) / (9 + 24D − r(41 − 8D) + 30 r²(1−r))`.
///
/// This estimate is known to be only approximate (the true `a2` differs, more
/// so at strong dissipation); use it as a bias estimate, not as a reference.
/// `a2 = 0` at `r = 1`. Panics unless `dim ∈ {2, 3}`.
pub fn sonine_a2(restitution: f64, dim: usize) -> f64 {
    assert!(dim == 2 || dim == 3, "dimension must be 2 or 3, got {dim}");
    let r = restitution;
    let d = dim as f64;
    16.0 * (1.0 - r) * (1.0 - 2.0 * r * r) / (9.0 + 24.0 * d - r * (41.0 - 8.0 * d) + 30.0 * r * r * (1.0 - r))
}

/// Factor `1 + 3 a2/16` on the cooling rate from [`sonine_a2`] (approximate).
pub fn sonine_cooling_factor(restitution: f64, dim: usize) -> f64 {
    1.0 + 3.0 * sonine_a2(restitution, dim) / 16.0
}

/// Haff's law with the first Sonine correction of the cooling rate
/// (approximate, see [`sonine_a2`]): `E = (1 + (1 + 3 a2/16) τ)^−2`.
/// At `r = 0.9`, `τ = 100` it lies about 1.0 % (2D) and 0.5 % (3D) above
/// Eq. (4); at `r = 0.99` the difference is negligible.
pub fn haff_energy_sonine(tau: f64, restitution: f64, dim: usize) -> f64 {
    let w = 1.0 + sonine_cooling_factor(restitution, dim) * tau;
    1.0 / (w * w)
}

// ---------------------------------------------------------------------------
// Equation of state
// ---------------------------------------------------------------------------

/// Packing fraction of the merging function's midpoint in the 2D global
/// equation of state (Luding, PRE 63, 042201, 2001; *recalled*).
pub const NU_C_2D: f64 = 0.699;
/// Width `m0` of the merging function.
pub const M0_2D: f64 = 0.0111;
/// Densest packing of discs, `ν_max = π/(2√3)`.
pub const NU_MAX_2D: f64 = 0.906_899_682_117_108_9;
/// Coefficients of `h(x) = 1 + c1 x + c3 x³` in [`pressure_dense_2d`].
pub const C1_2D: f64 = -0.04;
pub const C3_2D: f64 = 3.25;

/// Reduced pressure `P = p/(nT) − 1` of elastic hard spheres:
/// `P = 2^(D−1) ν g_D(ν)`, i.e. `2 ν g_2` (2D, Henderson) and `4 ν g_3` (3D,
/// Carnahan–Starling). Panics unless `dim ∈ {2, 3}`.
pub fn pressure_elastic(dim: usize, nu: f64) -> f64 {
    2f64.powi(dim as i32 - 1) * nu * contact_probability(dim, nu)
}

/// Effective contact probability from a measured reduced pressure,
/// `g_eff = P / (2^(D−1) ν)`: the factor that replaces `g_D` in Eq. (5) in
/// dense (ordered) systems, since the collision rate follows the pressure.
pub fn effective_contact_probability(dim: usize, nu: f64, pressure: f64) -> f64 {
    pressure / (2f64.powi(dim as i32 - 1) * nu)
}

/// Fluid branch of the 2D global equation of state: `P_fluid = 2 ν g_2(ν)`.
pub fn pressure_fluid_2d(nu: f64) -> f64 {
    pressure_elastic(2, nu)
}

/// Merging function `m(ν) = 1/(1 + exp(−(ν − ν_c)/m0))` of the 2D global
/// equation of state (*recalled*).
pub fn merging_function_2d(nu: f64) -> f64 {
    1.0 / (1.0 + (-(nu - NU_C_2D) / M0_2D).exp())
}

/// Dense (ordered) branch of the 2D global equation of state (*recalled*):
/// `P_dense = 2ν_max/(ν_max − ν) · h(ν_max − ν) − 1`, `h(x) = 1 + c1 x + c3 x³`.
/// Defined for `ν < ν_max`; NaN at and above `ν_max`.
pub fn pressure_dense_2d(nu: f64) -> f64 {
    let x = NU_MAX_2D - nu;
    if x.is_nan() || x <= 0.0 {
        return f64::NAN;
    }
    2.0 * NU_MAX_2D / x * (1.0 + C1_2D * x + C3_2D * x * x * x) - 1.0
}

/// Global equation of state of 2D hard discs (*recalled*, Luding 2001):
/// `P_global = P_fluid + m(ν) (P_dense − P_fluid)`. Defined for `0 ≤ ν < ν_max`
/// (NaN at and above); equals `P_fluid` to better than 1e-6 relative for
/// `ν ≤ 0.5`, where `m(ν) < 2e-8`.
pub fn pressure_global_2d(nu: f64) -> f64 {
    let fluid = pressure_fluid_2d(nu);
    fluid + merging_function_2d(nu) * (pressure_dense_2d(nu) - fluid)
}

/// `C0 ± δC0` and `C1 ± δC1` of the Alder–Hoover–Young hard-disc solid
/// (J. Chem. Phys. 49, 3688 (1968)).
pub const AHY_2D: [(f64, f64); 2] = [(1.90, 0.01), (0.67, 0.07)];

/// Reduced pressure `P = pV/(NkT) − 1` of the hard-disc crystal after Alder,
/// Hoover and Young, `pV/(NkT) = 2/α + C0 + C1 α`, `α = (ν_max − ν)/ν`, with
/// its uncertainty from those of `C0` and `C1` (added in quadrature). An
/// expansion about close packing: NaN at and above `ν_max`.
pub fn pressure_ahy_2d(nu: f64) -> (f64, f64) {
    let a = (NU_MAX_2D - nu) / nu;
    if a.is_nan() || a <= 0.0 {
        return (f64::NAN, f64::NAN);
    }
    let [(c0, dc0), (c1, dc1)] = AHY_2D;
    (2.0 / a + c0 + c1 * a - 1.0, dc0.hypot(dc1 * a))
}

/// Densest packing of spheres (fcc), `ν_max = π/(3√2)`.
pub const NU_MAX_3D: f64 = 0.740_480_489_693_061_1;

/// Constants `a, b, c` of Speedy's fcc hard-sphere crystal (R. J. Speedy,
/// J. Phys.: Condens. Matter 10, 4387 (1998), Eq. 2 and Table 1).
pub const SPEEDY_FCC: [f64; 3] = [0.5921, 0.7072, 0.601];

/// Reduced pressure `P = pV/(NkT) − 1` of the hard-sphere fcc crystal,
/// Speedy's fit `pV/(NkT) = 3/(1 − z) − a (z − b)/(z − c)`, `z = ν/ν_max`,
/// to simulations of the stable and metastable crystal (`ν` from about
/// 0.545, the melting point, to close packing). NaN at and above `ν_max`.
pub fn pressure_fcc_3d(nu: f64) -> f64 {
    let z = nu / NU_MAX_3D;
    if z.is_nan() || z >= 1.0 {
        return f64::NAN;
    }
    let [a, b, c] = SPEEDY_FCC;
    3.0 / (1.0 - z) - a * (z - b) / (z - c) - 1.0
}

/// `g_eff` of [`effective_contact_probability`] from [`pressure_global_2d`]:
/// the contact probability to use in Eq. (5) for dense 2D systems.
pub fn global_contact_probability_2d(nu: f64) -> f64 {
    effective_contact_probability(2, nu, pressure_global_2d(nu))
}

// ---------------------------------------------------------------------------
// Multi-particle contacts: the J(E, t_c) equation, Eq. (7)–(8)
// ---------------------------------------------------------------------------

/// The correction `Ψ(x)` in `J = exp(Ψ(x))`, Eq. (8), with
/// `x = √π τ_c(0) √E = √π τ_c` (3D).
///
/// Both variants are negative and strictly decreasing for `x > 0` (the
/// derivative of the cubic has no real root), so `J` lies between
/// `exp(Ψ(√π τ_c(0)))` at `τ = 0` and 1 as `E → 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Psi {
    /// Third-order series of the paper, Eq. (8):
    /// `Ψ = −1.268 x + 0.01682 x² − 0.0005783 x³ + O(x⁴)`. A truncated
    /// expansion: meant for `x` of order 1 or below (`τ_c(0) ≲ 1`).
    ThirdOrder,
    /// Mean-field estimate of Luding and McNamara, `Ψ_LM = −2x/√π`; neglects
    /// the non-linear terms and underestimates the linear one.
    LudingMcNamara,
}

impl Psi {
    pub const ALL: [Psi; 2] = [Psi::ThirdOrder, Psi::LudingMcNamara];

    /// `Ψ(x)`.
    pub fn eval(self, x: f64) -> f64 {
        match self {
            Psi::ThirdOrder => x * (-1.268 + x * (0.01682 - 0.0005783 * x)),
            Psi::LudingMcNamara => -2.0 * x / PI.sqrt(),
        }
    }

    /// `J = exp(Ψ(√π τ_c(0) √E))`, Eq. (8).
    pub fn j(self, tau_c0: f64, energy: f64) -> f64 {
        self.eval(PI.sqrt() * tau_c0 * energy.sqrt()).exp()
    }

    /// Short name for tables and file names.
    pub fn name(self) -> &'static str {
        match self {
            Psi::ThirdOrder => "third_order",
            Psi::LudingMcNamara => "luding_mcnamara",
        }
    }
}

/// Relative tolerance of the Dop853 integration.
pub const ODE_RTOL: f64 = 1e-10;
/// Spacing of the stored dense output in `s = ln(1 + τ)`. Cubic Hermite
/// interpolation between nodes (with the exact slopes from the ODE) has an
/// error of at most `h⁴/384 · max|v''''|`, about 4e-14 here for `v'''' = O(1)`,
/// far below [`ODE_RTOL`].
const DENSE_STEP: f64 = 2e-3;
/// Largest Dop853 step in `s`. At rtol 1e-10 alone the controller takes
/// steps up to ~0.5 and the local errors of its ~20 steps add up: measured
/// 3e-9 relative in `E` against the quadrature (τ_c(0) = 0.3). Capping the
/// step at 0.1 (≈ 70 steps for τ_max = 10³, still microseconds) brings the
/// measured difference to ≤ 3e-13, and keeps `h·|∂f/∂v| ≈ h` far inside the
/// stability region whatever `τ_max` is.
const ODE_MAX_STEP: f64 = 0.1;

fn check_tau_c0(tau_c0: f64) -> Result<(), TheoryError> {
    if tau_c0.is_finite() && tau_c0 >= 0.0 {
        Ok(())
    } else {
        Err(TheoryError::InvalidContactTime(tau_c0))
    }
}

fn check_tau(tau: f64) -> Result<(), TheoryError> {
    if tau.is_finite() && tau >= 0.0 {
        Ok(())
    } else {
        Err(TheoryError::InvalidTau(tau))
    }
}

/// `J(w)` with `w = E^{−1/2}`, for a user `Ψ`; records the first bad value.
struct Correction<'a, F> {
    psi: &'a F,
    /// `√π τ_c(0)`: `x = x0 √E = x0 / w`.
    x0: f64,
    bad: &'a Cell<Option<(f64, f64)>>,
}

impl<F: Fn(f64) -> f64> Correction<'_, F> {
    fn j(&self, w: f64) -> f64 {
        let x = if self.x0 == 0.0 { 0.0 } else { self.x0 / w };
        let psi = (self.psi)(x);
        let j = psi.exp();
        if !(j.is_finite() && j > 0.0) && self.bad.get().is_none() {
            self.bad.set(Some((x, psi)));
        }
        j
    }

    fn check(&self) -> Result<(), TheoryError> {
        match self.bad.get() {
            Some((x, psi)) => Err(TheoryError::InvalidCorrection { x, psi }),
            None => Ok(()),
        }
    }
}

/// Eq. (7) as integrated: `dv/ds = J(v e^s) − v`, see [`JSolution`], made
/// autonomous: the state is `(v, 1 + s)` with `d(1 + s)/ds = 1`, and the
/// independent variable passed in is ignored. ode_solvers 0.6.2's Dop853 has
/// the node `c_12 = 0` instead of 1 (srenevey/ode-solvers PR #42, open), which
/// evaluates stage 12 at the wrong time and makes the method first order for
/// non-autonomous systems (measured: steps ∝ rtol, then `StiffnessDetected`);
/// for an autonomous system the nodes are never used and the method is the
/// correct 8th-order one. The clock is carried as `1 + s` rather than `s` so
/// that its error scale `rtol·|1 + s|` never vanishes.
struct RatioEquation<'a, F>(Correction<'a, F>);

impl<F: Fn(f64) -> f64> System<f64, Vector2<f64>> for RatioEquation<'_, F> {
    fn system(&self, _s: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) {
        let v = y[0];
        let s = y[1] - 1.0;
        dy[0] = self.0.j(v * s.exp()) - v;
        dy[1] = 1.0;
    }
}

/// Solution `E(τ)` of the third-order equation of the TC model (3D), Eq. (7)–(8):
/// `dE/dτ = −2 I(E, t_c) = −2 J(E, t_c) E^{3/2}`, `E(0) = 1`,
/// `J = exp(Ψ(x))`, `x = √π τ_c(0) √E`, with `τ = λ t / (6 t_E(0))` and
/// `τ_c(0) = t_c / t_E(0)`.
///
/// Solved by Dop853 (`ode_solvers`) at relative tolerance [`ODE_RTOL`] in the
/// variables `s = ln(1 + τ)` and `v = √(E_τ/E) = E^{−1/2} / (1 + τ)`, in which
/// Eq. (7) reads `dv/ds = J − v`, `v(0) = 1`. Why these variables: `E` itself
/// falls by six decades up to `τ = 10³`, so an absolute tolerance on it is
/// meaningless late and a relative one forces steps of `Δτ ∝ 1 + τ` anyway;
/// `w = E^{−1/2}` obeys the benign `dw/dτ = J` but grows like τ. In `s` the
/// decades of τ become a range of ~7, and `v` stays of order 1 and relaxes at
/// rate 1 towards `J → 1` (not stiff), so a relative tolerance on `v` is a
/// relative tolerance on `E/E_τ`, the quantity of Fig. 2, uniformly over τ.
/// The steps are capped at 0.1 in `s` (see `ODE_MAX_STEP`) and the system is
/// made autonomous to avoid a Dop853 coefficient bug of ode_solvers 0.6.2.
/// The dense output (order 7) is stored every 0.002 in `s` together with the
/// exact slope `J − v`, and [`JSolution::energy`] interpolates by cubic
/// Hermite. Measured against [`energy_by_quadrature`]: ≤ 3e-13 relative for
/// `τ_c(0) ≤ 1`, `τ ≤ 10³`.
#[derive(Debug, Clone)]
pub struct JSolution {
    tau_c0: f64,
    tau_max: f64,
    psi: Option<Psi>,
    s: Vec<f64>,
    v: Vec<f64>,
    dv: Vec<f64>,
}

impl JSolution {
    /// Solves Eq. (7)–(8) for `τ ∈ [0, τ_max]` with the given `Ψ`.
    pub fn solve(tau_c0: f64, psi: Psi, tau_max: f64) -> Result<JSolution, TheoryError> {
        let mut solution = Self::solve_with(tau_c0, |x| psi.eval(x), tau_max)?;
        solution.psi = Some(psi);
        Ok(solution)
    }

    /// As [`JSolution::solve`] for any `Ψ(x)` (e.g. a constant for the closed
    /// form `E = (1 + J τ)^−2`). `psi` must give a finite value for
    /// `x ∈ [0, √π τ_c(0)]`.
    pub fn solve_with<F: Fn(f64) -> f64>(tau_c0: f64, psi: F, tau_max: f64) -> Result<JSolution, TheoryError> {
        check_tau_c0(tau_c0)?;
        if !(tau_max.is_finite() && tau_max >= 0.0) {
            return Err(TheoryError::InvalidTauMax(tau_max));
        }
        let bad = Cell::new(None);
        let correction = Correction { psi: &psi, x0: PI.sqrt() * tau_c0, bad: &bad };
        correction.j(1.0);
        correction.check()?;
        // Integrate two dense steps past ln(1 + τ_max) so that the last node
        // lies beyond τ_max whatever the rounding of the output grid.
        let s_end = tau_max.ln_1p() + 2.0 * DENSE_STEP;
        let (s, v) = {
            let mut stepper = Dop853::from_param(
                RatioEquation(Correction { psi: &psi, x0: correction.x0, bad: &bad }),
                0.0,
                s_end,
                DENSE_STEP,
                Vector2::new(1.0, 1.0),
                // The error norm is the RMS over the two components and the
                // clock's error is zero, so √2 restores 1e-10 on v itself.
                ODE_RTOL / 2f64.sqrt(),
                // v > 0 always (v ≥ 1/(1+τ) since E ≤ 1), so the error is
                // controlled by the relative tolerance alone.
                1e-300,
                0.9,
                0.0,
                0.333,
                6.0,
                ODE_MAX_STEP,
                0.0,
                100_000,
                1000,
                OutputType::Dense,
            );
            stepper.integrate().map_err(|e| TheoryError::Integrator(e.to_string()))?;
            // Nodes strictly increasing (the solver may append x_end within
            // 1e-9 of a grid point; a zero-width interval would give NaN).
            let (mut s, mut v) = (Vec::new(), Vec::new());
            for (&sk, yk) in stepper.x_out().iter().zip(stepper.y_out()) {
                if s.last().is_none_or(|&last| sk > last + 1e-3 * DENSE_STEP) {
                    s.push(sk);
                    v.push(yk[0]);
                }
            }
            (s, v)
        };
        correction.check()?;
        if s.len() < 2 || s[0] != 0.0 || s[s.len() - 1] < tau_max.ln_1p() {
            return Err(TheoryError::Integrator(format!(
                "dense output covers s ∈ [{}, {}], not [0, ln(1 + τ_max) = {}]",
                s.first().copied().unwrap_or(f64::NAN),
                s.last().copied().unwrap_or(f64::NAN),
                tau_max.ln_1p()
            )));
        }
        if let Some(k) = v.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(TheoryError::Integrator(format!("v = √(E_τ/E) = {} at τ = {}", v[k], s[k].exp_m1())));
        }
        let dv: Vec<f64> = s.iter().zip(&v).map(|(s, v)| correction.j(v * s.exp()) - v).collect();
        correction.check()?;
        Ok(JSolution { tau_c0, tau_max, psi: None, s, v, dv })
    }

    pub fn tau_c0(&self) -> f64 {
        self.tau_c0
    }

    pub fn tau_max(&self) -> f64 {
        self.tau_max
    }

    /// The `Ψ` it was solved with; `None` for [`JSolution::solve_with`].
    pub fn psi(&self) -> Option<Psi> {
        self.psi
    }

    /// `v = √(E_τ/E)` at `s = ln(1 + τ)`, cubic Hermite between dense nodes.
    fn v_at(&self, s: f64) -> f64 {
        let k = self.s.partition_point(|&sk| sk <= s).clamp(1, self.s.len() - 1) - 1;
        let h = self.s[k + 1] - self.s[k];
        let t = (s - self.s[k]) / h;
        let u = 1.0 - t;
        (1.0 + 2.0 * t) * u * u * self.v[k] + t * u * u * h * self.dv[k] + t * t * (3.0 - 2.0 * t) * self.v[k + 1]
            - t * t * u * h * self.dv[k + 1]
    }

    fn check_range(&self, tau: f64) -> Result<f64, TheoryError> {
        check_tau(tau)?;
        if tau > self.tau_max {
            return Err(TheoryError::OutOfRange { tau, tau_max: self.tau_max });
        }
        Ok(tau.ln_1p())
    }

    /// `E/E_τ` at `τ`, or an error outside `[0, τ_max]`.
    pub fn try_ratio_to_haff(&self, tau: f64) -> Result<f64, TheoryError> {
        let v = self.v_at(self.check_range(tau)?);
        Ok(1.0 / (v * v))
    }

    /// `E(τ)`, or an error outside `[0, τ_max]`.
    pub fn try_energy(&self, tau: f64) -> Result<f64, TheoryError> {
        Ok(self.try_ratio_to_haff(tau)? * haff_energy(tau))
    }

    /// `E(τ) = K/K(0)` of Eq. (7), relative accuracy about 1e-10.
    /// Panics outside `[0, τ_max]` (use [`JSolution::try_energy`] to get an error).
    pub fn energy(&self, tau: f64) -> f64 {
        self.try_energy(tau).unwrap_or_else(|e| panic!("JSolution::energy: {e}"))
    }

    /// `E/E_τ` with `E_τ = (1 + τ)^−2`, the quantity of Fig. 2.
    /// Panics outside `[0, τ_max]` (use [`JSolution::try_ratio_to_haff`]).
    pub fn ratio_to_haff(&self, tau: f64) -> f64 {
        self.try_ratio_to_haff(tau).unwrap_or_else(|e| panic!("JSolution::ratio_to_haff: {e}"))
    }

    /// `J(E(τ))`, the correction of Eq. (8) along the solution, i.e. the
    /// dissipation rate relative to the classical `E^{3/2}`.
    pub fn correction(&self, tau: f64) -> Option<f64> {
        let psi = self.psi?;
        Some(psi.j(self.tau_c0, self.try_energy(tau).ok()?))
    }

    /// The maximum of `E/E_τ` over `[0, τ_max]`: `(τ, E/E_τ)`. Located by a
    /// golden-section search of the interpolant around the smallest stored
    /// `v`; the location is good to ~1e-8 in `ln(1+τ)`, the value to round-off.
    pub fn peak_ratio_to_haff(&self) -> (f64, f64) {
        let s_max = self.tau_max.ln_1p();
        let n = self.s.partition_point(|&sk| sk <= s_max);
        let (k, _) = self.v[..n]
            .iter()
            .enumerate()
            .fold((0, f64::INFINITY), |acc, (k, &v)| if v < acc.1 { (k, v) } else { acc });
        let mut a = self.s[k.saturating_sub(1)];
        let mut b = self.s[(k + 1).min(n.saturating_sub(1))].min(s_max);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..60 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if self.v_at(c) < self.v_at(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let s = 0.5 * (a + b);
        let v = self.v_at(s);
        (s.exp_m1(), 1.0 / (v * v))
    }
}

// ---------------------------------------------------------------------------
// Cross-check by quadrature
// ---------------------------------------------------------------------------

/// Relative accuracy asked of [`scaled_time_by_quadrature`].
const QUAD_RTOL: f64 = 1e-13;

/// The scaled time at which Eq. (7) reaches the energy `E`:
/// `τ(E) = ∫_E^1 dE' / (2 J(E') E'^{3/2})`, by globally adaptive
/// Gauss–Kronrod (7/15) quadrature to a relative accuracy of 1e-13.
/// The integral is evaluated in `s' = ln E'`, where the integrand
/// `e^{−s'/2} / (2 J(e^{s'}))` is smooth and free of the `E'^{−3/2}` growth.
pub fn scaled_time_by_quadrature(tau_c0: f64, psi: Psi, energy: f64) -> Result<f64, TheoryError> {
    scaled_time_by_quadrature_with(tau_c0, |x| psi.eval(x), energy)
}

/// As [`scaled_time_by_quadrature`] for any `Ψ(x)`.
pub fn scaled_time_by_quadrature_with<F: Fn(f64) -> f64>(tau_c0: f64, psi: F, energy: f64) -> Result<f64, TheoryError> {
    check_tau_c0(tau_c0)?;
    if !(energy > 0.0 && energy <= 1.0) {
        return Err(TheoryError::InvalidEnergy(energy));
    }
    let bad = Cell::new(None);
    let correction = Correction { psi: &psi, x0: PI.sqrt() * tau_c0, bad: &bad };
    let tau = tau_of_w(&correction, energy.powf(-0.5))?;
    correction.check()?;
    Ok(tau)
}

/// `τ(w)` for `w = E^{−1/2}`: the quadrature in `s' = ln E' ∈ [−2 ln w, 0]`.
fn tau_of_w<F: Fn(f64) -> f64>(correction: &Correction<'_, F>, w: f64) -> Result<f64, TheoryError> {
    let s_lo = -2.0 * w.ln();
    if s_lo == 0.0 {
        return Ok(0.0);
    }
    // dE'/(2 J E'^{3/2}) with E' = e^{s'}: e^{−s'/2} ds' / (2 J).
    let integrand = |s: f64| 0.5 * (-0.5 * s).exp() / correction.j((-0.5 * s).exp());
    gauss_kronrod(integrand, s_lo, 0.0, QUAD_RTOL)
}

/// `E(τ)` from the quadrature: [`scaled_time_by_quadrature`] inverted by
/// Brent's bracketing root finder in `w = E^{−1/2}`, to about 1e-13 relative.
/// Independent of the Dop853 solution; slower (use [`JSolution`] for many τ).
pub fn energy_by_quadrature(tau_c0: f64, psi: Psi, tau: f64) -> Result<f64, TheoryError> {
    energy_by_quadrature_with(tau_c0, |x| psi.eval(x), tau)
}

/// As [`energy_by_quadrature`] for any `Ψ(x)`.
pub fn energy_by_quadrature_with<F: Fn(f64) -> f64>(tau_c0: f64, psi: F, tau: f64) -> Result<f64, TheoryError> {
    check_tau_c0(tau_c0)?;
    check_tau(tau)?;
    if tau == 0.0 {
        return Ok(1.0);
    }
    let bad = Cell::new(None);
    let correction = Correction { psi: &psi, x0: PI.sqrt() * tau_c0, bad: &bad };
    // dw/dτ = J with J between its values at x = √π τ_c(0) (τ = 0) and x = 0
    // (E → 0) when Ψ is monotone, so w(τ) ∈ [1 + J_lo τ, 1 + J_hi τ]; for
    // any other Ψ the upper end is widened until it brackets.
    let (j0, j_inf) = (correction.j(1.0), correction.j(f64::INFINITY));
    correction.check()?;
    let j_lo = j0.min(j_inf);
    let f = |w: f64| tau_of_w(&correction, w).map(|t| t - tau);
    let lo = 1.0;
    let f_lo = -tau;
    let mut hi = 1.0 + tau / j_lo * (1.0 + 1e-9);
    let mut f_hi = f(hi)?;
    let mut widenings = 0;
    while f_hi < 0.0 {
        widenings += 1;
        if widenings > 200 {
            return Err(TheoryError::RootFinder(format!("no bracket for τ = {tau} up to w = {hi}")));
        }
        hi = 1.0 + 2.0 * (hi - 1.0);
        f_hi = f(hi)?;
    }
    let w = brent(f, lo, hi, f_lo, f_hi)?;
    correction.check()?;
    Ok(1.0 / (w * w))
}

/// Brent's method (van Wijngaarden–Dekker–Brent, as in Numerical Recipes'
/// `zbrent`) on a bracket `[a, b]` with `f(a) f(b) ≤ 0`, to a few ulps of the root.
fn brent<G: FnMut(f64) -> Result<f64, TheoryError>>(
    mut f: G,
    a: f64,
    b: f64,
    fa: f64,
    fb: f64,
) -> Result<f64, TheoryError> {
    if fa * fb > 0.0 {
        return Err(TheoryError::RootFinder(format!("[{a}, {b}] does not bracket a root: f = {fa}, {fb}")));
    }
    let (mut a, mut b, mut fa, mut fb) = (a, b, fa, fb);
    let (mut c, mut fc) = (b, fb);
    let (mut d, mut e) = (b - a, b - a);
    for _ in 0..200 {
        if (fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs();
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol1 || fb == 0.0 {
            return Ok(b);
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            let min1 = 3.0 * xm * q - (tol1 * q).abs();
            let min2 = (e * q).abs();
            if 2.0 * p < min1.min(min2) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(xm) };
        fb = f(b)?;
    }
    Err(TheoryError::RootFinder(format!("no convergence after 200 iterations near w = {b}")))
}

/// Nodes of the 15-point Kronrod rule on [−1, 1] (QUADPACK `qk15`),
/// non-negative half; odd indices are the 7-point Gauss nodes.
#[allow(clippy::excessive_precision)] // QUADPACK digits, kept verbatim.
const XGK: [f64; 8] = [
    0.991_455_371_120_812_639_206_854_697_526_329,
    0.949_107_912_342_758_524_526_189_684_047_851,
    0.864_864_423_359_769_072_789_712_788_640_926,
    0.741_531_185_599_394_439_863_864_773_280_788,
    0.586_087_235_467_691_130_294_144_845_693_013,
    0.405_845_151_377_397_166_906_606_412_076_961,
    0.207_784_955_007_898_467_600_689_403_773_245,
    0.0,
];
/// Kronrod weights for [`XGK`].
#[allow(clippy::excessive_precision)] // QUADPACK digits, kept verbatim.
const WGK: [f64; 8] = [
    0.022_935_322_010_529_224_963_732_008_058_970,
    0.063_092_092_629_978_553_290_700_663_189_204,
    0.104_790_010_322_250_183_839_876_322_541_518,
    0.140_653_259_715_525_918_745_189_590_510_238,
    0.169_004_726_639_267_902_826_583_426_598_550,
    0.190_350_578_064_785_409_913_256_402_421_014,
    0.204_432_940_075_298_892_414_161_999_234_649,
    0.209_482_141_084_727_828_012_999_174_891_714,
];
/// Gauss weights for `XGK[1], XGK[3], XGK[5], XGK[7]`.
#[allow(clippy::excessive_precision)] // QUADPACK digits, kept verbatim.
const WG: [f64; 4] = [
    0.129_484_966_168_869_693_270_611_432_679_082,
    0.279_705_391_489_276_667_901_467_771_423_780,
    0.381_830_050_505_118_944_950_369_775_488_975,
    0.417_959_183_673_469_387_755_102_040_816_327,
];

/// 15-point Kronrod estimate on `[a, b]` and `|K15 − G7|` as its error bound
/// (conservative for smooth integrands, where K15 is far better than G7).
fn kronrod15<G: Fn(f64) -> f64>(g: &G, a: f64, b: f64) -> (f64, f64) {
    let centre = 0.5 * (a + b);
    let half = 0.5 * (b - a);
    let fc = g(centre);
    let mut kronrod = WGK[7] * fc;
    let mut gauss = WG[3] * fc;
    for j in 0..7 {
        let dx = half * XGK[j];
        let pair = g(centre - dx) + g(centre + dx);
        kronrod += WGK[j] * pair;
        if j % 2 == 1 {
            gauss += WG[j / 2] * pair;
        }
    }
    (kronrod * half, ((kronrod - gauss) * half).abs())
}

/// Globally adaptive Gauss–Kronrod quadrature (QUADPACK `qag` strategy):
/// start from unit-length pieces, then bisect the piece with the largest
/// error until the summed error is below `rtol·|I|`.
fn gauss_kronrod<G: Fn(f64) -> f64>(g: G, a: f64, b: f64, rtol: f64) -> Result<f64, TheoryError> {
    const MAX_PIECES: usize = 20_000;
    let n0 = ((b - a).abs().ceil() as usize).clamp(1, 1000);
    let mut pieces: Vec<(f64, f64, f64, f64)> = (0..n0)
        .map(|i| {
            let lo = a + (b - a) * i as f64 / n0 as f64;
            let hi = if i + 1 == n0 { b } else { a + (b - a) * (i + 1) as f64 / n0 as f64 };
            let (v, e) = kronrod15(&g, lo, hi);
            (lo, hi, v, e)
        })
        .collect();
    loop {
        let total: f64 = pieces.iter().map(|p| p.2).sum();
        let error: f64 = pieces.iter().map(|p| p.3).sum();
        if !total.is_finite() || !error.is_finite() {
            return Err(TheoryError::Quadrature { a, b, error, wanted: rtol * total.abs() });
        }
        let wanted = rtol * total.abs();
        if error <= wanted {
            return Ok(total);
        }
        let (k, _) = pieces.iter().enumerate().fold((0, -1.0), |acc, (k, p)| if p.3 > acc.1 { (k, p.3) } else { acc });
        let (lo, hi, _, _) = pieces[k];
        let mid = 0.5 * (lo + hi);
        if pieces.len() >= MAX_PIECES || mid <= lo || mid >= hi {
            return Err(TheoryError::Quadrature { a, b, error, wanted });
        }
        let (v1, e1) = kronrod15(&g, lo, mid);
        let (v2, e2) = kronrod15(&g, mid, hi);
        pieces[k] = (lo, mid, v1, e1);
        pieces.push((mid, hi, v2, e2));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fcc_crystal_melts_at_the_known_pressure_and_jams_at_close_packing() {
        // Melting: ν_m ≈ 0.545 at p σ³/kT ≈ 11.5–11.7 (Hoover and Ree), i.e.
        // pV/(NkT) = p σ³/(kT ρσ³) ≈ 11.1–11.3 with ρσ³ = 6ν/π.
        let z_melt = pressure_fcc_3d(0.545) + 1.0;
        assert!((11.0..11.4).contains(&z_melt), "{z_melt}");
        // Free-volume divergence 3/(1 − z) at close packing, NaN beyond.
        let near = pressure_fcc_3d(NU_MAX_3D * (1.0 - 1e-6));
        assert!((near * 1e-6 / 3.0 - 1.0).abs() < 1e-3, "{near}");
        assert!(pressure_fcc_3d(NU_MAX_3D).is_nan() && pressure_fcc_3d(0.8).is_nan());
        assert!((NU_MAX_3D - std::f64::consts::PI / 18f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn kronrod_rule_is_exact_to_degree_22_and_gauss_to_13() {
        // K15 integrates x^k exactly for k ≤ 22, the embedded G7 for k ≤ 13;
        // on [0, 1] the integral is 1/(k+1). 1e-14: a few ulps of the sum.
        for k in 0..=22 {
            let (v, e) = kronrod15(&|x: f64| x.powi(k), 0.0, 1.0);
            assert!((v - 1.0 / (k as f64 + 1.0)).abs() < 1e-14, "k = {k}: {v}");
            if k <= 13 {
                assert!(e < 1e-14, "k = {k}: G7 error estimate {e}");
            }
        }
        // Degree 23 is exact too (odd about the centre); 24 is the first not.
        let (v, _) = kronrod15(&|x: f64| x.powi(24), -1.0, 1.0);
        assert!((v - 2.0 / 25.0).abs() > 1e-10, "degree 24 should not be exact: {}", v - 2.0 / 25.0);
    }

    #[test]
    fn adaptive_quadrature_of_a_hard_integrand() {
        // ∫_0^1 √x dx = 2/3: endpoint singularity of the derivative, needs
        // many bisections; 1e-12 asked, 1e-12 checked.
        let v = gauss_kronrod(|x: f64| x.sqrt(), 0.0, 1.0, 1e-12).unwrap();
        assert!((v - 2.0 / 3.0).abs() < 1e-12, "{v}");
        // ∫_{−10}^{0} e^{−s/2} ds = 2(e^5 − 1), the shape of the τ(E) integrand.
        let v = gauss_kronrod(|s: f64| (-0.5 * s).exp(), -10.0, 0.0, 1e-13).unwrap();
        let exact = 2.0 * 5f64.exp_m1();
        assert!((v / exact - 1.0).abs() < 1e-13, "{v} vs {exact}");
    }

    #[test]
    fn brent_finds_roots_to_a_few_ulps() {
        let root = brent(|x| Ok(x * x - 2.0), 1.0, 2.0, -1.0, 2.0).unwrap();
        assert!((root - 2f64.sqrt()).abs() < 4.0 * f64::EPSILON * 2f64.sqrt());
        let root = brent(|x| Ok((x - 1.0).powi(3)), 0.0, 3.0, -1.0, 8.0).unwrap();
        assert!((root - 1.0).abs() < 1e-5, "{root}");
        assert!(brent(Ok, 1.0, 2.0, 1.0, 2.0).is_err());
    }

    #[test]
    fn psi_is_negative_and_decreasing() {
        for psi in Psi::ALL {
            let mut last = 0.0;
            for i in 1..1000 {
                let x = i as f64 * 0.02;
                let p = psi.eval(x);
                assert!(p < last, "{psi:?} at x = {x}");
                last = p;
            }
        }
    }
}
