//! LIGGGHTS specifics (the Debian package `liggghts`, 3.8.0): mass
//! convention and the contact model lines.

use super::{Code, DeckParameters, PairStyle, ReferenceOptions};
use crate::code::{Names, OverlapDump, OverlapValue};
use hardsoft_core::scene::EngineKind;
use hardsoft_core::Scene;
use hardsoft_series::num;
use std::fmt::Write as _;

/// The mass LIGGGHTS' `atom_style granular` gives an atom of `density`
/// and `diameter`: `AtomVecSphere::data_atom` sets `rmass = π·a·a·density`
/// in 2D (the disc area) and `4π/3·a·a·a·density` in 3D, `a = 0.5 ·
/// diameter`; this is that product in the same order of operations.
pub fn mass_from_density(dim: usize, density: f64, diameter: f64) -> f64 {
    use std::f64::consts::PI;
    let a = 0.5 * diameter;
    if dim == 2 {
        PI * a * a * density
    } else {
        4.0 * PI / 3.0 * a * a * a * density
    }
}

fn pair_lines(s: &mut String, p: &DeckParameters) {
    let _ = writeln!(
        s,
        "# model hooke/stiffness: normal force kn delta - m_eff gamman v_n (m_eff = m_red; gamman is per\n\
         # effective mass, absolute_damping off), no tangential force (kt = 0, gammat = 0, friction 0);\n\
         # limitForce {}",
        if p.clamp {
            "on: the normal force is clamped to F >= 0 ([md] clamp = true)"
        } else {
            "off: the force turns slightly attractive at the end of a contact, as in hardsoft's MD"
        }
    );
    let clamp = if p.clamp { "on" } else { "off" };
    let _ = writeln!(s, "pair_style      gran model hooke/stiffness tangential no_history limitForce {clamp}");
    let _ = writeln!(s, "pair_coeff      * *");
    for (id, name, value) in [
        ("hsKn", "kn", num(p.stiffness)),
        ("hsKt", "kt", "0.0".into()),
        ("hsGn", "gamman", num(p.damping_per_reduced_mass)),
        ("hsGt", "gammat", "0.0".into()),
        ("hsMu", "coefficientFriction", "0.0".into()),
    ] {
        let _ = writeln!(s, "fix             {id} all property/global {name} peratomtypepair 1 {value}");
    }
}

/// LIGGGHTS (`liggghts`).
pub struct Liggghts;

const NAMES: Names = Names {
    name: "liggghts",
    display_name: "LIGGGHTS",
    default_binary: "liggghts",
    debian_package: "liggghts",
    log_file: "log.liggghts",
    atom_style: "granular",
    comm_line: "communicate     single vel yes",
};

/// LIGGGHTS has no `pair/local` and its `compute reduce` no `sumsq`; its
/// `pair/gran/local delta` gives each open contact's overlap (an array of
/// one column).
const OVERLAPS: OverlapDump = OverlapDump {
    compute: "pair/gran/local delta",
    column: "c_hsOv[1]",
    format: "format \"%.17g\"",
    value: OverlapValue::Overlap,
};

impl Code for Liggghts {
    fn names(&self) -> &'static Names {
        &NAMES
    }
    fn engine(&self) -> EngineKind {
        EngineKind::Liggghts
    }
    fn mass_from_density(&self, dim: usize, density: f64, diameter: f64) -> f64 {
        mass_from_density(dim, density, diameter)
    }
    fn mass_convention(&self, dim: usize) -> &'static str {
        if dim == 2 {
            "LIGGGHTS' disc area pi a^2 (2D)"
        } else {
            "LIGGGHTS' sphere volume 4 pi a^3/3"
        }
    }
    fn has_pair_styles(&self) -> bool {
        false
    }
    /// One contact model: `style` is not used.
    fn pair_lines(&self, s: &mut String, _style: PairStyle, p: &DeckParameters) {
        pair_lines(s, p)
    }
    fn options(&self, scene: &Scene) -> anyhow::Result<ReferenceOptions> {
        Ok(ReferenceOptions {
            binary: scene.liggghts.binary.clone(),
            mpi_ranks: scene.liggghts.mpi_ranks,
            pair_style: PairStyle::default(),
        })
    }
    fn overlap_dump(&self) -> &'static OverlapDump {
        &OVERLAPS
    }
}
