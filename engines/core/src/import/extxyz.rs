//! Extended XYZ as ASE, OVITO and hardsoft write it: frames one after the
//! other, each a count line, a comment line with `Lattice=` (an orthogonal
//! cell, one vector per axis) and `Properties=`, then one row per particle.
//! Positions are `pos:R:3`; velocities `velo:R:3` (also `vel` or
//! `velocities`); radii `radius:R:1` (any case), or a `diameter=` key for
//! all particles.

use super::{choose_frame, missing, number, syntax, Configuration, Format, ImportError};
use crate::xyz::{Frame, XyzError};

const FORMAT: Format = Format::ExtendedXyz;

fn from_xyz(e: XyzError) -> ImportError {
    syntax(FORMAT, e.line, e.detail)
}

/// Line indices where frames start, each frame's count checked against the
/// lines left before it is used.
fn frame_starts(lines: &[&str]) -> Result<Vec<usize>, ImportError> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        if lines[i..].iter().all(|l| l.trim().is_empty()) {
            break;
        }
        let n: usize = lines[i]
            .trim()
            .parse()
            .map_err(|_| syntax(FORMAT, i + 1, format!("`{}` is not a particle count (start of a frame)", lines[i])))?;
        let left = lines.len() - i - 1;
        if n >= left {
            return Err(syntax(
                FORMAT,
                lines.len(),
                format!(
                    "the frame at line {} declares {n} particles, but only {} lines follow its comment line",
                    i + 1,
                    left.saturating_sub(1)
                ),
            ));
        }
        starts.push(i);
        i += n + 2;
    }
    Ok(starts)
}

/// Index and width of the first property called one of `names`.
fn column(frame: &Frame, names: &[&str]) -> Option<(usize, char, usize)> {
    let mut c = 0;
    for p in &frame.properties {
        if names.iter().any(|n| p.name.eq_ignore_ascii_case(n)) {
            return Some((c, p.kind, p.columns));
        }
        c += p.columns;
    }
    None
}

fn vectors(
    frame: &Frame,
    first_line: usize,
    name: &str,
    at: (usize, char, usize),
) -> Result<Vec<[f64; 3]>, ImportError> {
    let (c, kind, width) = at;
    if kind != 'R' || width != 3 {
        return Err(missing(FORMAT, name, format!("Properties declares it {kind}:{width}, not R:3")));
    }
    frame
        .rows
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let line = first_line + i;
            Ok([number(FORMAT, line, &row[c])?, number(FORMAT, line, &row[c + 1])?, number(FORMAT, line, &row[c + 2])?])
        })
        .collect()
}

pub(super) fn read(text: &str, frame: Option<usize>) -> Result<Configuration, ImportError> {
    let lines: Vec<&str> = text.lines().collect();
    let starts = frame_starts(&lines)?;
    let k = choose_frame(FORMAT, starts.len(), frame)?;
    let start = starts[k];
    let f = Frame::parse_lines(&lines, start).map_err(from_xyz)?;
    let first_row_line = start + 3;
    let lattice = match f.value("Lattice") {
        None => return Err(missing(FORMAT, "Lattice", "the cell is needed to check the box against the scene")),
        Some(_) => f.lattice().ok_or_else(|| syntax(FORMAT, start + 2, "Lattice must hold nine finite numbers"))?,
    };
    if lattice.iter().any(|x| !x.is_finite()) {
        return Err(syntax(FORMAT, start + 2, "Lattice must hold nine finite numbers"));
    }
    let words: Vec<&str> = f.value("Lattice").unwrap_or("").split_whitespace().collect();
    let resolution = [0, 4, 8].map(|i| words.get(i).map_or(0.0, |w| super::printed_resolution(w)));
    let off_diagonal = [1, 2, 3, 5, 6, 7];
    if off_diagonal.iter().any(|&i| lattice[i] != 0.0) {
        return Err(syntax(
            FORMAT,
            start + 2,
            format!("the cell {lattice:?} is not orthogonal (cell vectors along x, y and z only are read)"),
        ));
    }
    let pos = column(&f, &["pos"]).ok_or_else(|| missing(FORMAT, "pos", "positions are `pos:R:3` in Properties"))?;
    let positions = vectors(&f, first_row_line, "pos", pos)?;
    let velocities = match column(&f, &["velo", "vel", "velocities"]) {
        Some(at) => Some(vectors(&f, first_row_line, "velo", at)?),
        None => None,
    };
    let radii = match column(&f, &["radius"]) {
        Some((c, 'R', 1)) => Some(
            f.rows
                .iter()
                .enumerate()
                .map(|(i, r)| number(FORMAT, first_row_line + i, &r[c]))
                .collect::<Result<_, _>>()?,
        ),
        Some((_, kind, w)) => {
            return Err(missing(FORMAT, "radius", format!("Properties declares it {kind}:{w}, not R:1")))
        }
        None => match f.value("diameter") {
            Some(d) => {
                let d = number(FORMAT, start + 2, d)?;
                Some(vec![0.5 * d; positions.len()])
            }
            None => None,
        },
    };
    let time = None;
    Ok(Configuration {
        format: FORMAT,
        frames: starts.len(),
        frame: k,
        bounds: [(0.0, lattice[0]), (0.0, lattice[4]), (0.0, lattice[8])],
        side_resolution: resolution,
        positions,
        velocities,
        radii,
        meta: Vec::new(),
        time,
    })
}
