//! What differs between the reference codes. Everything else of a deck, a
//! run and its log is shared (the crate root); each code's file
//! (`lammps.rs`, `liggghts.rs`) implements this trait and nothing else
//! needs to know which code it is.

use crate::{DeckParameters, PairStyle, ReferenceOptions};
use hardsoft_core::scene::EngineKind;
use hardsoft_core::Scene;

/// The fixed words of a reference code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Names {
    /// The engine name of the scene, also the stem of its CSV file.
    pub name: &'static str,
    /// How people write it.
    pub display_name: &'static str,
    /// The binary of the Debian package.
    pub default_binary: &'static str,
    /// The Debian package that provides the binary.
    pub debian_package: &'static str,
    /// The log file the run writes (`-log`).
    pub log_file: &'static str,
    /// `atom_style` of the deck.
    pub atom_style: &'static str,
    /// The line that makes ghost atoms carry velocities.
    pub comm_line: &'static str,
}

/// One reference code: its names, its mass convention, the lines of a
/// deck that differ, and its scene section.
pub trait Code: Sync {
    /// Its names and the fixed words of its deck.
    fn names(&self) -> &'static Names;
    /// The scene's engine of this code.
    fn engine(&self) -> EngineKind;
    /// The mass the code computes from `density` and `diameter`, as its
    /// own product in its order of operations.
    fn mass_from_density(&self, dim: usize, density: f64, diameter: f64) -> f64;
    /// The per-atom density that makes the code's mass exactly `mass`.
    fn density_for_mass(&self, dim: usize, mass: f64, diameter: f64) -> anyhow::Result<f64> {
        crate::data::exact_factor(mass, |rho| self.mass_from_density(dim, rho, diameter))
    }
    /// The mass convention, as the deck's comment names it.
    fn mass_convention(&self, dim: usize) -> &'static str;
    /// Whether the code has a choice of pair style (`[lammps] pair_style`).
    fn has_pair_styles(&self) -> bool;
    /// The pair-style lines of the deck: the same linear spring-dashpot
    /// ([`hardsoft_md::ContactLaw`]) in the code's own syntax.
    fn pair_lines(&self, s: &mut String, style: PairStyle, p: &DeckParameters);
    /// The code's section of the scene (`[lammps]`, `[liggghts]`).
    fn options(&self, scene: &Scene) -> anyhow::Result<ReferenceOptions>;
    /// How the deck dumps the open contacts at the output steps, for the
    /// elastic energy the codes' `pe` leaves out.
    fn overlap_dump(&self) -> &'static OverlapDump;
}

/// The local compute and dump of the open contacts: one number per
/// contact, at the output steps (`[crate::OVERLAPS_FILE]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OverlapDump {
    /// The compute style and its keyword (`pair/local dist`).
    pub compute: &'static str,
    /// The dumped column of the compute `hsOv`.
    pub column: &'static str,
    /// The `dump_modify` words that print 17 significant digits.
    pub format: &'static str,
    /// What the number is.
    pub value: OverlapValue,
}

/// What an overlap dump holds per contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OverlapValue {
    /// The centre distance `|r_ij|` (LAMMPS `pair/local dist`); the overlap
    /// is `σ − |r_ij|`.
    Distance,
    /// The overlap `δ = σ − |r_ij|` itself (LIGGGHTS `pair/gran/local delta`).
    Overlap,
}
