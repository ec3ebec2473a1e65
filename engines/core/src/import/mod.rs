//! Starting configurations written by other programs: extended XYZ (ASE,
//! OVITO, hardsoft's own snapshots and trajectories), LAMMPS data files
//! (`atom_style sphere`, as `write_data` and `hardsoft export` write them)
//! and LAMMPS/LIGGGHTS text dumps (`dump custom`). The format is recognised
//! from the content, never from the file name ([`recognise`]).
//!
//! A file is read in two steps: [`read`] parses it into a [`Configuration`]
//! (what the file says, in its own terms: box bounds, positions, optional
//! velocities and radii), then [`Configuration::to_state`] checks it against
//! the scene (count, box, diameters, the 2D plane) and makes the
//! [`State`] the engines start from, drawing missing velocities from the
//! scene's temperature and seed. Overlaps are judged by [`check_overlaps`],
//! which knows which engines will run.
//!
//! Every refusal has its own [`ImportError`] variant and message. Counts
//! declared in a file (atoms, frames, rows) are checked against the lines
//! the file has before anything is allocated for them, so a corrupted
//! count cannot make the reader allocate without bound.

mod data;
mod dump;
mod extxyz;

use crate::lattice::maxwellian_velocities;
use crate::scene::EngineKind;
use crate::{PeriodicBox, Scene, State, Vector};

/// Comment prefix of a state's `meta` line in an exported LAMMPS data file.
pub const META_COMMENT: &str = "# hardsoft meta ";
/// Comment prefix of a state's time in an exported LAMMPS data file.
pub const TIME_COMMENT: &str = "# hardsoft time ";

/// Largest overlap, in σ, an ED engine accepts: round-off of particles at
/// contact (about 10⁻¹⁵ σ) passes, anything physical does not. The same
/// bound the generator puts on its own compressed states.
pub const ED_OVERLAP_TOLERANCE: f64 = 1e-9;

/// Relative tolerance of the box side and the diameters against the scene:
/// a few ulps of the scene's own `L = (N v / ν)^(1/D)` (printed to 17
/// digits by the codes, so read back exactly; other programs may round the
/// last digit).
const MATCH_TOLERANCE: f64 = 1e-12;
/// How many box sides from the box a position may lie (see
/// `Configuration::check_near`).
pub const FAR_SIDES: f64 = 1e6;

/// The formats a starting configuration may have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// hardsoft's own `initial_state.txt` (`hardsoft-state 1`).
    HardsoftState,
    /// Extended XYZ (one or more frames).
    ExtendedXyz,
    /// A LAMMPS data file (`read_data` / `write_data`).
    LammpsData,
    /// A LAMMPS or LIGGGHTS text dump (`dump custom`), one or more frames.
    LammpsDump,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::HardsoftState => "hardsoft-state",
            Format::ExtendedXyz => "extxyz",
            Format::LammpsData => "lammps-data",
            Format::LammpsDump => "lammps-dump",
        }
    }
}

/// What a configuration file was refused for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportError {
    #[error(
        "not a format hardsoft reads: expected a hardsoft state file (first line `hardsoft-state 1`), extended XYZ \
         (a particle count, then a comment line with Lattice= and Properties=), a LAMMPS data file (a title line, \
         then `N atoms` and an Atoms section) or a LAMMPS/LIGGGHTS dump (`ITEM: TIMESTEP`)"
    )]
    Unrecognised,
    #[error("{format}, line {line}: {detail}")]
    Syntax { format: &'static str, line: usize, detail: String },
    #[error("{format}: the column `{column}` is missing ({detail})")]
    MissingColumn { format: &'static str, column: String, detail: String },
    #[error("{format}: frame {asked} asked for, but the file holds {frames} frame(s), numbered from 0")]
    NoSuchFrame { format: &'static str, asked: usize, frames: usize },
    #[error("the file holds {file} particles but the scene says particles = {scene}")]
    CountMismatch { file: usize, scene: usize },
    #[error(
        "the file's box ({detail}) does not match the scene's {dim}D box of side {scene} (from particles, diameter \
         and volume_fraction = {volume_fraction}; boxes are square/cubic with every side equal)"
    )]
    BoxMismatch { detail: String, dim: usize, scene: f64, volume_fraction: f64 },
    #[error("particle {particle} (in file order) has diameter {file}, but the scene says diameter = {scene}")]
    DiameterMismatch { particle: usize, file: f64, scene: f64 },
    #[error("particle {particle} (in file order) has {what} = {value}: a 2D scene takes particles in the plane z = 0 with vz = 0")]
    NotPlanar { particle: usize, what: &'static str, value: f64 },
    #[error(
        "particle {particle} (in file order) has {axis} = {value:e}, more than {limit:e} box sides from the box: \
         positions outside the box are wrapped in (unwrapped coordinates), but not from this far, where the \
         wrapped coordinate would be round-off"
    )]
    FarPosition { particle: usize, axis: &'static str, value: f64, limit: f64 },
    #[error(
        "particles {i} and {j} (from 0, in the order of the state) overlap by {overlap:e} σ, more than {limit:e} σ \
         {reason}"
    )]
    Overlap { i: usize, j: usize, overlap: f64, limit: f64, reason: String },
}

fn syntax(format: Format, line: usize, detail: impl Into<String>) -> ImportError {
    ImportError::Syntax { format: format.name(), line, detail: detail.into() }
}

fn missing(format: Format, column: &str, detail: impl Into<String>) -> ImportError {
    ImportError::MissingColumn { format: format.name(), column: column.to_string(), detail: detail.into() }
}

/// A finite number, or a message naming the token.
fn number(format: Format, line: usize, tok: &str) -> Result<f64, ImportError> {
    tok.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| syntax(format, line, format!("`{tok}` is not a finite number")))
}

/// Half a unit of the last digit `tok` is printed with (`10.2355` → 5e-5,
/// `1.25e3` → 5), but never more than six significant digits allow (`%g`,
/// the shortest form any of the codes prints; `10` → 5e-5), and 0 for
/// zero (printed exactly by every format): how far the number it stands
/// for may lie from it. LIGGGHTS writes dump box bounds with `%g`, so its
/// box is matched to that precision, not beyond.
fn printed_resolution(tok: &str) -> f64 {
    let x = tok.parse::<f64>().unwrap_or(f64::NAN).abs();
    if x == 0.0 {
        return 0.0;
    }
    let (mantissa, exp) = match tok.find(['e', 'E']) {
        Some(i) => (&tok[..i], tok[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (tok, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, f)| f.len()).min(400) as i32;
    (0.5 * 10f64.powi(exp.clamp(-400, 400) - decimals)).min(5e-6 * x)
}

/// Picks frame `asked` (the last when `None`) of `frames`.
fn choose_frame(format: Format, frames: usize, asked: Option<usize>) -> Result<usize, ImportError> {
    match asked {
        None if frames > 0 => Ok(frames - 1),
        Some(k) if k < frames => Ok(k),
        _ => Err(ImportError::NoSuchFrame { format: format.name(), asked: asked.unwrap_or(0), frames }),
    }
}

/// The format of `text`, from its first lines.
pub fn recognise(text: &str) -> Option<Format> {
    let mut lines = text.lines();
    let first = lines.next()?.trim();
    if first == "hardsoft-state 1" {
        return Some(Format::HardsoftState);
    }
    if first.starts_with("ITEM:") {
        return Some(Format::LammpsDump);
    }
    if first.parse::<usize>().is_ok() {
        let second = lines.next().unwrap_or("");
        if second.contains("Properties=") || second.contains("Lattice=") {
            return Some(Format::ExtendedXyz);
        }
    }
    // A data file: a free title line, then header lines, among them `N atoms`.
    let atoms_line = |l: &str| {
        let l = l.split('#').next().unwrap_or("");
        let t: Vec<&str> = l.split_whitespace().collect();
        t.len() == 2 && t[1] == "atoms" && t[0].parse::<u64>().is_ok()
    };
    text.lines().skip(1).take(200).any(atoms_line).then_some(Format::LammpsData)
}

/// One configuration as its file gives it (three components always; the
/// third is `z`, 0 for a 2D state written by hardsoft or LAMMPS).
#[derive(Clone, Debug, PartialEq)]
pub struct Configuration {
    pub format: Format,
    /// Frames in the file and the one read (from 0).
    pub frames: usize,
    pub frame: usize,
    /// Box bounds `(lo, hi)` per axis.
    pub bounds: [(f64, f64); 3],
    /// How far each side may be from the true one through the digits the
    /// file prints its bounds with (0 for a cell given exactly).
    pub side_resolution: [f64; 3],
    /// In the order of the particles' ids where the file has ids.
    pub positions: Vec<[f64; 3]>,
    pub velocities: Option<Vec<[f64; 3]>>,
    pub radii: Option<Vec<f64>>,
    /// A hardsoft state's `meta` lines, where the file carries them.
    pub meta: Vec<String>,
    /// A hardsoft state's time, where the file carries it.
    pub time: Option<f64>,
}

/// Reads frame `frame` (the last when `None`) of a file in any of the
/// formats but hardsoft's own state file (read by [`State::from_text`]).
pub fn read(text: &str, frame: Option<usize>) -> Result<Configuration, ImportError> {
    match recognise(text) {
        Some(Format::ExtendedXyz) => extxyz::read(text, frame),
        Some(Format::LammpsData) => data::read(text, frame),
        Some(Format::LammpsDump) => dump::read(text, frame),
        Some(Format::HardsoftState) | None => Err(ImportError::Unrecognised),
    }
}

/// How a state was made from a configuration, for the state file and the
/// run's provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct Imported {
    pub format: Format,
    pub frame: usize,
    pub frames: usize,
    /// Velocities drawn from the scene's temperature and seed (the file had
    /// none).
    pub velocities_drawn: bool,
}

impl Configuration {
    /// The state the engines start from, checked against `scene`: count,
    /// box (square/cubic, the scene's side), diameters, the plane in 2D.
    /// Positions move by the box origin and wrap into `[0, L)` (exact for
    /// an origin at 0 and positions inside); missing velocities are drawn
    /// from `scene.temperature` and `scene.seed` as the generator draws
    /// them. Nothing is re-thermalized.
    pub fn to_state<const D: usize>(&self, scene: &Scene) -> Result<(State<D>, Imported), ImportError> {
        let n = self.positions.len();
        if n != scene.particles {
            return Err(ImportError::CountMismatch { file: n, scene: scene.particles });
        }
        let l = scene.pbox().length;
        let close = |a: f64, b: f64| (a - b).abs() <= MATCH_TOLERANCE * b.abs();
        let side_ok = |k: usize| {
            let (lo, hi) = self.bounds[k];
            close(hi - lo, l) || (hi - lo - l).abs() <= self.side_resolution[k]
        };
        if !(0..D).all(side_ok) {
            let detail = ["x", "y", "z"]
                .iter()
                .zip(&self.bounds)
                .take(D)
                .map(|(a, (lo, hi))| format!("{a} from {lo} to {hi}, side {}", hi - lo))
                .collect::<Vec<_>>()
                .join("; ");
            return Err(ImportError::BoxMismatch { detail, dim: D, scene: l, volume_fraction: scene.volume_fraction });
        }
        if let Some(radii) = &self.radii {
            for (i, r) in radii.iter().enumerate() {
                if !close(2.0 * r, scene.diameter) {
                    return Err(ImportError::DiameterMismatch { particle: i, file: 2.0 * r, scene: scene.diameter });
                }
            }
        }
        if D == 2 {
            self.check_planar()?;
        }
        self.check_near(D, l)?;
        let pbox = PeriodicBox::new(l);
        let positions =
            self.positions.iter().map(|p| pbox.wrap(Vector::<D>::from_fn(|k, _| p[k] - self.bounds[k].0))).collect();
        let drawn = self.velocities.is_none();
        let velocities = match &self.velocities {
            Some(v) => v.iter().map(|v| Vector::<D>::from_fn(|k, _| v[k])).collect(),
            None => maxwellian_velocities::<D>(n, scene.temperature, scene.mass, scene.seed),
        };
        let mut meta = self.meta.clone();
        if meta.is_empty() {
            meta.push(format!("imported={} frame {} of {}", self.format.name(), self.frame, self.frames));
            if drawn {
                meta.push(format!(
                    "velocities=drawn (Gaussian, zero momentum, T = {}, seed = {})",
                    scene.temperature, scene.seed
                ));
            }
            meta.push("thermalize_binary_collisions=0 (imported states are not re-thermalized)".into());
        }
        let state = State {
            pbox,
            diameter: scene.diameter,
            mass: scene.mass,
            time: self.time.unwrap_or(0.0),
            positions,
            velocities,
            meta,
        };
        let how = Imported { format: self.format, frame: self.frame, frames: self.frames, velocities_drawn: drawn };
        Ok((state, how))
    }

    /// Unwrapped positions are wrapped into the box, but `x − L⌊x/L⌋`
    /// loses a digit per decade of `x/L`, and `x` minus the origin may
    /// overflow: positions more than [`FAR_SIDES`] sides from the box are
    /// refused (the wrapped coordinate there has at most 6 correct digits
    /// fewer than the file's, and from ~10^16 sides none).
    fn check_near(&self, dim: usize, l: f64) -> Result<(), ImportError> {
        let limit = FAR_SIDES * l;
        for (i, p) in self.positions.iter().enumerate() {
            for (k, axis) in ["x", "y", "z"].into_iter().enumerate().take(dim) {
                let d = p[k] - self.bounds[k].0;
                if d.is_nan() || d.abs() > limit {
                    return Err(ImportError::FarPosition { particle: i, axis, value: p[k], limit: FAR_SIDES });
                }
            }
        }
        Ok(())
    }

    fn check_planar(&self) -> Result<(), ImportError> {
        for (i, p) in self.positions.iter().enumerate() {
            if p[2] != 0.0 {
                return Err(ImportError::NotPlanar { particle: i, what: "z", value: p[2] });
            }
        }
        for (i, v) in self.velocities.iter().flatten().enumerate() {
            if v[2] != 0.0 {
                return Err(ImportError::NotPlanar { particle: i, what: "vz", value: v[2] });
            }
        }
        Ok(())
    }
}

/// The overlap a state may have for the scene's engines: round-off only
/// when an ED engine runs ([`ED_OVERLAP_TOLERANCE`]), else `[md]
/// max_overlap`; `None` when anything goes.
pub fn overlap_limit(scene: &Scene) -> (f64, String) {
    if scene.has_engine(EngineKind::Ed) {
        (
            ED_OVERLAP_TOLERANCE,
            "(an ED engine is to run: hard spheres may not overlap; `[init] relax_overlaps = true` relaxes them by \
             an elastic ED growth run first)"
                .to_string(),
        )
    } else {
        (
            scene.md.max_overlap,
            format!("(`[md] max_overlap` = {}: soft spheres may overlap up to it)", scene.md.max_overlap),
        )
    }
}

/// Refuses a state whose worst pair overlaps more than the scene's engines
/// accept ([`overlap_limit`]), naming the pair and its overlap.
pub fn check_overlaps<const D: usize>(state: &State<D>, scene: &Scene) -> Result<(), ImportError> {
    let (limit, reason) = overlap_limit(scene);
    match state.worst_pair() {
        Some((i, j, overlap)) if overlap > limit => Err(ImportError::Overlap { i, j, overlap, limit, reason }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_are_recognised_by_content() {
        assert_eq!(recognise("hardsoft-state 1\ndim 3\n"), Some(Format::HardsoftState));
        assert_eq!(recognise("ITEM: TIMESTEP\n0\n"), Some(Format::LammpsDump));
        assert_eq!(recognise("2\nLattice=\"1 0 0 0 1 0 0 0 1\" Properties=pos:R:3\n"), Some(Format::ExtendedXyz));
        assert_eq!(recognise("title\n\n4 atoms\n1 atom types\n"), Some(Format::LammpsData));
        assert_eq!(recognise("2\nplain xyz without a cell\n"), None);
        assert_eq!(recognise(""), None);
    }

    #[test]
    fn printed_resolution_is_half_the_last_digit() {
        assert!((printed_resolution("10.2355") - 0.5e-4).abs() < 1e-18);
        assert_eq!(printed_resolution("0"), 0.0);
        assert_eq!(printed_resolution("0.000"), 0.0);
        assert!((printed_resolution("1.25e3") - 5e-6 * 1250.0).abs() < 1e-12);
        assert!((printed_resolution("10") - 5e-5).abs() < 1e-18);
        assert!(printed_resolution("1.0235510894280068e+01") < 1e-15);
    }

    #[test]
    fn frames_are_numbered_from_zero_and_the_last_is_the_default() {
        let f = Format::LammpsDump;
        assert_eq!(choose_frame(f, 3, None), Ok(2));
        assert_eq!(choose_frame(f, 3, Some(0)), Ok(0));
        let e = choose_frame(f, 3, Some(3)).unwrap_err().to_string();
        assert!(e.contains("frame 3 asked for, but the file holds 3"), "{e}");
        assert!(choose_frame(f, 0, None).is_err());
    }
}
