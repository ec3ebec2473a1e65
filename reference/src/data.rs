//! The data file (`read_data`) of `atom_style sphere` (LAMMPS) and
//! `atom_style granular` (LIGGGHTS), which share its layout: `Atoms # sphere`
//! lines `id type diameter density x y z`, `Velocities` lines
//! `id vx vy vz wx wy wz`. Numbers have 17 significant digits, so that the
//! codes' `strtod` reads back exactly the state's bits.

use super::{DeckParameters, ReferenceCode};
use anyhow::{bail, Context};
use hardsoft_core::import::{META_COMMENT, TIME_COMMENT};
use hardsoft_core::State;
use std::fmt::Write as _;

/// A number with 17 significant digits (`1.2345678901234567e-3`).
pub fn digits17(x: f64) -> String {
    format!("{x:.16e}")
}

/// A positive `x` with `f(x) == target` exactly: `target / f(1)` or the
/// nearest float within ±16 ulps of it that hits `target`. `f` is the
/// code's own product (e.g. `density · volume`) in its order of operations.
pub fn exact_factor(target: f64, f: impl Fn(f64) -> f64) -> anyhow::Result<f64> {
    let unit = f(1.0);
    if !(target.is_finite() && target > 0.0 && unit.is_finite() && unit > 0.0) {
        bail!("cannot choose a density for mass {target} and particle volume {unit}");
    }
    let guess = target / unit;
    let bits = guess.to_bits();
    for k in 0..=16u64 {
        for b in [bits.wrapping_add(k), bits.wrapping_sub(k)] {
            let x = f64::from_bits(b);
            if x.is_finite() && x > 0.0 && f(x) == target {
                return Ok(x);
            }
        }
    }
    bail!(
        "no density within 16 ulps of {guess:e} gives mass {target} exactly with this code's volume {unit:e}; \
         the mass would be off by round-off"
    )
}

/// The data file text of `state` for `code` (positions wrapped into the box;
/// 2D states get z = 0 in a slab −σ/2 < z < σ/2).
pub fn data_file<const D: usize>(code: ReferenceCode, state: &State<D>, p: &DeckParameters) -> String {
    let n = state.len();
    let l = state.pbox.length;
    let mut s = String::with_capacity(256 + n * 200);
    let _ = writeln!(
        s,
        "hardsoft initial state for {} (atom_style {}): {D}D, N = {n}, box {}, sigma {}, mass {} via density {}, t = {}",
        code.display_name(),
        if code == ReferenceCode::Lammps { "sphere" } else { "granular" },
        digits17(l),
        digits17(state.diameter),
        digits17(state.mass),
        digits17(p.density),
        digits17(state.time),
    );
    // The state's own header, as comments LAMMPS skips and hardsoft reads
    // back (`hardsoft run --state`): an exported state imports to the same
    // state file.
    for m in &state.meta {
        let _ = writeln!(s, "{META_COMMENT}{}", m.replace('\n', " "));
    }
    let _ = writeln!(s, "{TIME_COMMENT}{:?}", state.time);
    s.push('\n');
    let _ = writeln!(s, "{n} atoms");
    let _ = writeln!(s, "1 atom types");
    s.push('\n');
    for axis in ["x", "y", "z"].iter().take(D) {
        let _ = writeln!(s, "{} {} {axis}lo {axis}hi", digits17(0.0), digits17(l));
    }
    if D == 2 {
        let _ = writeln!(s, "{} {} zlo zhi", digits17(-0.5 * state.diameter), digits17(0.5 * state.diameter));
    }
    s.push_str("\nAtoms # sphere\n\n");
    let (d, rho) = (digits17(state.diameter), digits17(p.density));
    for (i, x) in state.positions.iter().enumerate() {
        let x = state.pbox.wrap(*x);
        let _ = write!(s, "{} 1 {d} {rho}", i + 1);
        for k in 0..3 {
            let c = if k < D { x[k] } else { 0.0 };
            let _ = write!(s, " {}", digits17(c));
        }
        s.push('\n');
    }
    s.push_str("\nVelocities\n\n");
    for (i, v) in state.velocities.iter().enumerate() {
        let _ = write!(s, "{}", i + 1);
        for k in 0..3 {
            let c = if k < D { v[k] } else { 0.0 };
            let _ = write!(s, " {}", digits17(c));
        }
        s.push_str(" 0 0 0\n");
    }
    s
}

/// One `Atoms` line.
#[derive(Clone, Debug, PartialEq)]
pub struct DataAtom {
    pub id: usize,
    pub atom_type: usize,
    pub diameter: f64,
    pub density: f64,
    pub position: [f64; 3],
}

/// A data file read back (only what [`data_file`] writes).
#[derive(Clone, Debug, PartialEq)]
pub struct DataFile {
    pub atoms: Vec<DataAtom>,
    /// `Velocities` by atom, in file order: `vx vy vz wx wy wz`.
    pub velocities: Vec<(usize, [f64; 6])>,
    pub bounds: [(f64, f64); 3],
}

/// Parses a data file as [`data_file`] writes it (header counts and
/// bounds, `Atoms`, `Velocities`).
pub fn read_data_file(text: &str) -> anyhow::Result<DataFile> {
    let lines = text.lines().enumerate().skip(1);
    let mut natoms = None;
    let mut bounds = [(f64::NAN, f64::NAN); 3];
    let mut atoms = Vec::new();
    let mut velocities = Vec::new();
    let num = |tok: &str, no: usize| -> anyhow::Result<f64> {
        tok.parse::<f64>().with_context(|| format!("line {}: `{tok}` is not a number", no + 1))
    };
    let mut section = "";
    for (no, raw) in lines {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        match toks.as_slice() {
            ["Atoms"] | ["Velocities"] => {
                section = if toks[0] == "Atoms" { "atoms" } else { "velocities" };
                continue;
            }
            [n, "atoms"] if section.is_empty() => natoms = Some(n.parse::<usize>()?),
            [_, "atom", "types"] if section.is_empty() => {}
            [lo, hi, axis, _] if section.is_empty() && axis.ends_with("lo") => {
                let k = match *axis {
                    "xlo" => 0,
                    "ylo" => 1,
                    "zlo" => 2,
                    _ => bail!("line {}: unknown bounds `{axis}`", no + 1),
                };
                bounds[k] = (num(lo, no)?, num(hi, no)?);
            }
            [id, ty, d, rho, x, y, z] if section == "atoms" => atoms.push(DataAtom {
                id: id.parse()?,
                atom_type: ty.parse()?,
                diameter: num(d, no)?,
                density: num(rho, no)?,
                position: [num(x, no)?, num(y, no)?, num(z, no)?],
            }),
            [id, rest @ ..] if section == "velocities" && rest.len() == 6 => {
                let mut v = [0.0; 6];
                for (k, t) in rest.iter().enumerate() {
                    v[k] = num(t, no)?;
                }
                velocities.push((id.parse()?, v));
            }
            _ => bail!("line {}: unexpected `{line}`", no + 1),
        }
    }
    let natoms = natoms.context("the header lacks `N atoms`")?;
    if atoms.len() != natoms || velocities.len() != natoms {
        bail!("header says {natoms} atoms, Atoms has {} and Velocities {}", atoms.len(), velocities.len());
    }
    Ok(DataFile { atoms, velocities, bounds })
}
