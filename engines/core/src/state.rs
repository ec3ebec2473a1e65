//! Particle state and the full-precision initial-state file that every
//! engine (and the LAMMPS/LIGGGHTS exporter) starts from.
//!
//! File format (`hardsoft-state 1`, text): header lines `key value`, free
//! `meta` lines, a `data` line, one line per particle with `D` positions and
//! `D` velocities in 17 significant digits (a read-back is bitwise), and a
//! last line `sha256 <hex>` over every byte before it. A truncated or edited
//! file fails the checksum and is refused.

use crate::{PeriodicBox, Vector};
use sha2::{Digest, Sha256};
use std::fmt::Write as _;
use std::path::Path;

/// Identical particles in a periodic box at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct State<const D: usize> {
    pub pbox: PeriodicBox,
    pub diameter: f64,
    pub mass: f64,
    pub time: f64,
    pub positions: Vec<Vector<D>>,
    pub velocities: Vec<Vector<D>>,
    /// Free-form provenance lines (`key=value`), e.g. the lattice used.
    pub meta: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum StateFileError {
    #[error("cannot read state file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("state file {path}: {detail}")]
    Format { path: String, detail: String },
}

const MAGIC: &str = "hardsoft-state 1";

impl<const D: usize> State<D> {
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.velocities.iter().map(|v| v.norm_squared()).sum::<f64>()
    }

    /// Granular temperature `T = 2K/(D N)`.
    pub fn temperature(&self) -> f64 {
        2.0 * self.kinetic_energy() / (D as f64 * self.len() as f64)
    }

    pub fn momentum(&self) -> Vector<D> {
        self.velocities.iter().fold(Vector::zeros(), |s, v| s + v) * self.mass
    }

    pub fn volume_fraction(&self) -> f64 {
        self.len() as f64 * crate::geometry::particle_volume(D, self.diameter) / self.pbox.volume(D)
    }

    /// Largest overlap `σ − |r_ij|` over all pairs, in units of σ (negative
    /// when nothing touches). Uses a cell grid: O(N).
    pub fn max_overlap(&self) -> f64 {
        self.worst_pair().map_or(f64::NEG_INFINITY, |(_, _, o)| o)
    }

    /// The pair `(i, j)`, `i < j`, of largest overlap `(σ − |r_ij|)/σ`, and
    /// that overlap (negative when nothing touches); `None` for fewer than
    /// two particles. Ties go to the pair found first (cell order).
    pub fn worst_pair(&self) -> Option<(usize, usize, f64)> {
        let l = self.pbox.length;
        let ncell = ((l / self.diameter).floor() as usize).max(1);
        let ncell = if ncell < 3 { 1 } else { ncell };
        let cell_of = |x: &Vector<D>| -> usize {
            let mut c = 0;
            for k in (0..D).rev() {
                let ck = ((x[k] / l * ncell as f64) as usize).min(ncell - 1);
                c = c * ncell + ck;
            }
            c
        };
        let ncells = ncell.pow(D as u32);
        let mut head = vec![usize::MAX; ncells];
        let mut next = vec![usize::MAX; self.len()];
        let wrapped: Vec<Vector<D>> = self.positions.iter().map(|x| self.pbox.wrap(*x)).collect();
        for (i, x) in wrapped.iter().enumerate() {
            let c = cell_of(x);
            next[i] = head[c];
            head[c] = i;
        }
        let mut worst: Option<(usize, usize, f64)> = None;
        let offsets = neighbour_offsets::<D>(ncell);
        for (i, x) in wrapped.iter().enumerate() {
            let c = cell_of(x);
            let mut cc = [0usize; D];
            let mut rest = c;
            for item in cc.iter_mut() {
                *item = rest % ncell;
                rest /= ncell;
            }
            for off in &offsets {
                let mut nc = 0;
                for k in (0..D).rev() {
                    let ck = (cc[k] as isize + off[k]).rem_euclid(ncell as isize) as usize;
                    nc = nc * ncell + ck;
                }
                let mut j = head[nc];
                while j != usize::MAX {
                    if j > i {
                        let d = self.pbox.minimum_image(wrapped[j] - x).norm();
                        let o = (self.diameter - d) / self.diameter;
                        if worst.is_none_or(|(_, _, w)| o > w) {
                            worst = Some((i, j, o));
                        }
                    }
                    j = next[j];
                }
            }
        }
        worst
    }

    /// The file text, checksum included.
    pub fn to_text(&self) -> String {
        let mut s = String::with_capacity(64 + self.len() * D * 2 * 25);
        let _ = writeln!(s, "{MAGIC}");
        let _ = writeln!(s, "dim {D}");
        let _ = writeln!(s, "particles {}", self.len());
        let _ = writeln!(s, "box_length {:.16e}", self.pbox.length);
        let _ = writeln!(s, "diameter {:.16e}", self.diameter);
        let _ = writeln!(s, "mass {:.16e}", self.mass);
        let _ = writeln!(s, "time {:.16e}", self.time);
        for m in &self.meta {
            let _ = writeln!(s, "meta {}", m.replace('\n', " "));
        }
        let _ = writeln!(s, "data");
        for (x, v) in self.positions.iter().zip(&self.velocities) {
            let mut first = true;
            for c in x.iter().chain(v.iter()) {
                if !first {
                    s.push(' ');
                }
                first = false;
                let _ = write!(s, "{c:.16e}");
            }
            s.push('\n');
        }
        let digest = sha256_hex(s.as_bytes());
        let _ = writeln!(s, "sha256 {digest}");
        s
    }

    /// Parses a state file's text; `path` only names it in errors.
    pub fn from_text(text: &str, path: &str) -> Result<Self, StateFileError> {
        let fail = |detail: String| StateFileError::Format { path: path.to_string(), detail };
        let body_end = text
            .trim_end_matches('\n')
            .rfind('\n')
            .map(|p| p + 1)
            .ok_or_else(|| fail("too short to be a state file".into()))?;
        let (body, last) = text.split_at(body_end);
        let claimed = last
            .trim()
            .strip_prefix("sha256 ")
            .ok_or_else(|| fail("last line is not `sha256 <hex>`: the file is truncated or not a state file".into()))?;
        let actual = sha256_hex(body.as_bytes());
        if claimed != actual {
            return Err(fail(format!(
                "checksum mismatch (file says {claimed}, content gives {actual}): the file is corrupted or was edited"
            )));
        }
        let mut lines = body.lines().enumerate();
        match lines.next() {
            Some((_, l)) if l == MAGIC => {}
            _ => return Err(fail(format!("first line must be `{MAGIC}`"))),
        }
        let (mut dim, mut n, mut length, mut diameter, mut mass, mut time) = (None, None, None, None, None, None);
        let mut meta = Vec::new();
        for (no, line) in lines.by_ref() {
            if line == "data" {
                break;
            }
            let (key, value) =
                line.split_once(' ').ok_or_else(|| fail(format!("line {}: expected `key value`", no + 1)))?;
            let num = |v: &str| -> Result<f64, StateFileError> {
                v.parse::<f64>().map_err(|_| fail(format!("line {}: `{key}` is not a number: {v}", no + 1)))
            };
            match key {
                "dim" => dim = Some(value.parse::<usize>().map_err(|_| fail(format!("line {}: bad dim", no + 1)))?),
                "particles" => {
                    n = Some(value.parse::<usize>().map_err(|_| fail(format!("line {}: bad particle count", no + 1)))?)
                }
                "box_length" => length = Some(num(value)?),
                "diameter" => diameter = Some(num(value)?),
                "mass" => mass = Some(num(value)?),
                "time" => time = Some(num(value)?),
                "meta" => meta.push(value.to_string()),
                _ => return Err(fail(format!("line {}: unknown header key `{key}`", no + 1))),
            }
        }
        let missing = |k: &str| fail(format!("header lacks `{k}`"));
        let dim = dim.ok_or_else(|| missing("dim"))?;
        if dim != D {
            return Err(fail(format!("the state is {dim}D but the scene is {D}D")));
        }
        let n = n.ok_or_else(|| missing("particles"))?;
        let length = length.ok_or_else(|| missing("box_length"))?;
        let diameter = diameter.ok_or_else(|| missing("diameter"))?;
        let mass = mass.ok_or_else(|| missing("mass"))?;
        let time = time.ok_or_else(|| missing("time"))?;
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !(positive(length) && positive(diameter) && positive(mass) && time.is_finite()) {
            return Err(fail("box_length, diameter and mass must be positive and finite".into()));
        }
        // The header's count is checked against the data below; it must not
        // size an allocation (a corrupted count would abort the program).
        let rows = body.lines().count();
        let mut positions = Vec::with_capacity(n.min(rows));
        let mut velocities = Vec::with_capacity(n.min(rows));
        for (no, line) in lines {
            let mut vals = [0.0; 6];
            let mut count = 0;
            for tok in line.split_ascii_whitespace() {
                if count == 2 * D {
                    count += 1;
                    break;
                }
                vals[count] = tok
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| fail(format!("line {}: `{tok}` is not a finite number", no + 1)))?;
                count += 1;
            }
            if count != 2 * D {
                return Err(fail(format!("line {}: expected {} numbers per particle", no + 1, 2 * D)));
            }
            positions.push(Vector::<D>::from_fn(|k, _| vals[k]));
            velocities.push(Vector::<D>::from_fn(|k, _| vals[D + k]));
        }
        if positions.len() != n {
            return Err(fail(format!("header says {n} particles, data has {}", positions.len())));
        }
        Ok(State { pbox: PeriodicBox::new(length), diameter, mass, time, positions, velocities, meta })
    }

    pub fn read(path: &Path) -> Result<Self, StateFileError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| StateFileError::Io { path: path.display().to_string(), source })?;
        Self::from_text(&text, &path.display().to_string())
    }
}

/// Reads only the dimension of a state file (to dispatch to `State<2>` or `State<3>`).
pub fn peek_dimension(text: &str) -> Option<usize> {
    text.lines().take(3).find_map(|l| l.strip_prefix("dim ")).and_then(|v| v.trim().parse().ok())
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// Offsets of the `3^D` neighbouring cells (only the cell itself when the
/// grid has one cell per side).
pub fn neighbour_offsets<const D: usize>(ncell: usize) -> Vec<[isize; D]> {
    if ncell == 1 {
        return vec![[0; D]];
    }
    let mut out = Vec::with_capacity(3usize.pow(D as u32));
    for code in 0..3usize.pow(D as u32) {
        let mut off = [0isize; D];
        let mut c = code;
        for o in off.iter_mut() {
            *o = (c % 3) as isize - 1;
            c /= 3;
        }
        out.push(off);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> State<3> {
        State {
            pbox: PeriodicBox::new(3.3),
            diameter: 1.0,
            mass: 1.0,
            time: 0.0,
            positions: vec![Vector::<3>::new(0.1, 0.2, 0.3), Vector::<3>::new(1.0 / 3.0, 2.0, 3.0)],
            velocities: vec![Vector::<3>::new(-0.1, std::f64::consts::PI, 1e-300), Vector::<3>::new(0.1, -1.0, 0.0)],
            meta: vec!["lattice=test".into()],
        }
    }

    #[test]
    fn round_trip_is_bitwise() {
        let s = sample();
        let back = State::<3>::from_text(&s.to_text(), "x").unwrap();
        assert_eq!(s, back);
    }

    #[test]
    fn corruption_and_truncation_are_refused() {
        let text = sample().to_text();
        let edited = text.replacen("e-1 ", "e-2 ", 1);
        let e = State::<3>::from_text(&edited, "x").unwrap_err().to_string();
        assert!(e.contains("checksum mismatch"), "{e}");
        let cut = &text[..text.len() - 30];
        assert!(State::<3>::from_text(cut, "x").is_err());
        let e = State::<2>::from_text(&text, "x").unwrap_err().to_string();
        assert!(e.contains("3D but the scene is 2D"), "{e}");
    }

    #[test]
    fn overlap_of_touching_pair() {
        let mut s = sample();
        s.positions = vec![Vector::<3>::new(0.1, 0.0, 0.0), Vector::<3>::new(3.3 - 0.8, 0.0, 0.0)];
        // distance through the boundary: 0.9 → overlap 0.1 σ
        assert!((s.max_overlap() - 0.1).abs() < 1e-12);
    }
}
