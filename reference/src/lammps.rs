//! LAMMPS specifics (the Debian package `lammps`, `lmp`, 29 Sep 2021):
//! mass convention and the pair-style lines.

use super::{Code, DeckParameters, PairStyle, ReferenceOptions};
use crate::code::{Names, OverlapDump, OverlapValue};
use hardsoft_core::scene::EngineKind;
use hardsoft_core::Scene;
use hardsoft_series::num;
use std::fmt::Write as _;

/// The mass LAMMPS' `atom_style sphere` gives an atom of `density` and
/// `diameter`: `AtomVecSphere::data_atom_post` sets `rmass = density ·
/// (4π/3 · a·a·a)` with `a = 0.5 · diameter`, in 2D as well (the sphere
/// volume, not the disc area); this is that product in the same order of
/// operations.
pub fn mass_from_density(density: f64, diameter: f64) -> f64 {
    let a = 0.5 * diameter;
    density * (4.0 * std::f64::consts::PI / 3.0 * a * a * a)
}

fn pair_lines(s: &mut String, style: PairStyle, p: &DeckParameters) {
    let k = num(p.stiffness);
    let g = num(p.damping_per_reduced_mass);
    match style {
        PairStyle::GranHooke => {
            let _ = writeln!(
                s,
                "# pair_style gran/hooke Kn Kt gamma_n gamma_t xmu dampflag: normal force Kn delta - m_eff gamma_n v_n\n\
                 # (m_eff = m_i m_j/(m_i + m_j) = m_red), no tangential force (Kt = 0, gamma_t = 0, xmu = 0)\n\
                 # {}",
                clamp_note(p.clamp)
            );
            let clamp = if p.clamp { " limit_damping" } else { "" };
            let _ = writeln!(s, "pair_style      gran/hooke {k} 0.0 {g} 0.0 0.0 0{clamp}");
            let _ = writeln!(s, "pair_coeff      * *");
        }
        PairStyle::Granular => {
            let _ = writeln!(
                s,
                "# pair_style granular, hooke Kn gamma_n with damping mass_velocity: normal force\n\
                 # Kn delta - m_eff gamma_n v_n. NOT the default damping viscoelastic, which scales with\n\
                 # sqrt(R delta) even for hooke (r = 0.999 for a target of 0.9). No tangential force\n\
                 # (linear_nohistory 0 0).\n\
                 # {}",
                clamp_note(p.clamp)
            );
            let clamp = if p.clamp { " limit_damping" } else { "" };
            let _ = writeln!(s, "pair_style      granular");
            let _ = writeln!(
                s,
                "pair_coeff      * * hooke {k} {g} tangential linear_nohistory 0.0 0.0 damping mass_velocity{clamp}"
            );
        }
    }
}

fn clamp_note(clamp: bool) -> &'static str {
    if clamp {
        "limit_damping: the normal force is clamped to F >= 0 ([md] clamp = true)"
    } else {
        "no limit_damping: the force turns slightly attractive at the end of a contact, as in hardsoft's MD"
    }
}

/// LAMMPS (`lmp`).
pub struct Lammps;

const NAMES: Names = Names {
    name: "lammps",
    display_name: "LAMMPS",
    default_binary: "lmp",
    debian_package: "lammps",
    log_file: "log.lammps",
    atom_style: "sphere",
    comm_line: "comm_modify     vel yes",
};

/// `pair/local` lists the pairs of the pair style's neighbour list closer
/// than its cutoff, which for `gran/hooke` and `granular` is the contact
/// distance σ: exactly the open contacts, each once across MPI ranks.
const OVERLAPS: OverlapDump = OverlapDump {
    compute: "pair/local dist",
    column: "c_hsOv",
    format: "format line \"%.17g\"",
    value: OverlapValue::Distance,
};

impl Code for Lammps {
    fn names(&self) -> &'static Names {
        &NAMES
    }
    fn engine(&self) -> EngineKind {
        EngineKind::Lammps
    }
    fn mass_from_density(&self, _dim: usize, density: f64, diameter: f64) -> f64 {
        mass_from_density(density, diameter)
    }
    fn mass_convention(&self, _dim: usize) -> &'static str {
        "LAMMPS' sphere volume 4 pi a^3/3 (used even in 2D)"
    }
    fn has_pair_styles(&self) -> bool {
        true
    }
    fn pair_lines(&self, s: &mut String, style: PairStyle, p: &DeckParameters) {
        pair_lines(s, style, p)
    }
    fn options(&self, scene: &Scene) -> anyhow::Result<ReferenceOptions> {
        Ok(ReferenceOptions {
            binary: scene.lammps.binary.clone(),
            mpi_ranks: scene.lammps.mpi_ranks,
            pair_style: scene.lammps.pair_style.parse::<PairStyle>()?,
        })
    }
    fn overlap_dump(&self) -> &'static OverlapDump {
        &OVERLAPS
    }
}
