//! LAMMPS and LIGGGHTS text dumps (`dump custom`), one or more frames:
//!
//! ```text
//! ITEM: TIMESTEP
//! 0
//! ITEM: NUMBER OF ATOMS
//! 512
//! ITEM: BOX BOUNDS pp pp pp
//! 0 10.5
//! …
//! ITEM: ATOMS id x y z vx vy vz radius
//! 1 …
//! ```
//!
//! Columns are found by name: `id` (optional; rows are sorted by it),
//! positions `x y z` (or unwrapped `xu yu zu`, or scaled `xs ys zs`),
//! velocities `vx vy vz` (optional), `radius` or `diameter` (optional).
//! `ITEM: UNITS` and `ITEM: TIME` (from `dump_modify units/time yes`,
//! written before a frame's `ITEM: TIMESTEP`) are skipped; a triclinic box
//! is refused.

use super::{choose_frame, missing, number, printed_resolution, syntax, Configuration, Format, ImportError};

const FORMAT: Format = Format::LammpsDump;

/// The first line of every frame.
const FRAME_START: &str = "ITEM: TIMESTEP";

struct Columns {
    id: Option<usize>,
    /// Column of x, y, z and how to read it.
    pos: [usize; 3],
    scaled: bool,
    vel: Option<[usize; 3]>,
    radius: Option<(usize, f64)>,
    width: usize,
}

fn columns(names: &[&str], no: usize) -> Result<Columns, ImportError> {
    let find = |n: &str| names.iter().position(|c| *c == n);
    let triple = |a: [&str; 3]| -> Option<[Option<usize>; 3]> {
        let t = [find(a[0]), find(a[1]), find(a[2])];
        t.iter().any(Option::is_some).then_some(t)
    };
    let (pos, scaled) = match (triple(["x", "y", "z"]), triple(["xu", "yu", "zu"]), triple(["xs", "ys", "zs"])) {
        (Some(t), _, _) => (t, false),
        (None, Some(t), _) => (t, false),
        (None, None, Some(t)) => (t, true),
        (None, None, None) => {
            return Err(missing(
                FORMAT,
                "x",
                format!("line {no}: `ITEM: ATOMS` names no positions (x y z, xu yu zu or xs ys zs)"),
            ))
        }
    };
    let axes = ["x", "y", "z"];
    let mut p = [0usize; 3];
    for k in 0..3 {
        p[k] = match pos[k] {
            Some(c) => c,
            None => {
                return Err(missing(
                    FORMAT,
                    axes[k],
                    format!("line {no}: `ITEM: ATOMS` has other position columns but not this one"),
                ))
            }
        };
    }
    let vel = match triple(["vx", "vy", "vz"]) {
        None => None,
        Some(t) => {
            let mut v = [0usize; 3];
            for k in 0..3 {
                v[k] = t[k].ok_or_else(|| {
                    missing(
                        FORMAT,
                        ["vx", "vy", "vz"][k],
                        format!("line {no}: `ITEM: ATOMS` has other velocity columns but not this one"),
                    )
                })?;
            }
            Some(v)
        }
    };
    let radius = find("radius").map(|c| (c, 1.0)).or_else(|| find("diameter").map(|c| (c, 0.5)));
    Ok(Columns { id: find("id"), pos: p, scaled, vel, radius, width: names.len() })
}

/// One line, or a message that the frame ends early.
fn line<'a>(lines: &[&'a str], i: usize, what: &str) -> Result<&'a str, ImportError> {
    lines.get(i).copied().ok_or_else(|| syntax(FORMAT, i + 1, format!("the file ends where {what} was expected")))
}

/// The frame starting at `lines[start]`.
fn frame(lines: &[&str], start: usize, end: usize) -> Result<Configuration, ImportError> {
    let mut i = start + 2; // past `ITEM: TIMESTEP` and the step
    let _step: u64 = line(lines, start + 1, "the timestep")?
        .trim()
        .parse()
        .map_err(|_| syntax(FORMAT, start + 2, "the timestep is not a whole number"))?;
    let mut natoms = None;
    let mut bounds = None;
    loop {
        let l = line(lines, i, "`ITEM: ATOMS`")?.trim();
        let no = i + 1;
        if l == "ITEM: NUMBER OF ATOMS" {
            let t = line(lines, i + 1, "the atom count")?.trim();
            natoms =
                Some(t.parse::<usize>().map_err(|_| syntax(FORMAT, no + 1, format!("`{t}` is not an atom count")))?);
            i += 2;
        } else if let Some(kind) = l.strip_prefix("ITEM: BOX BOUNDS") {
            if kind.contains("xy") {
                return Err(syntax(FORMAT, no, "a triclinic box (xy xz yz) is not read: boxes are orthogonal"));
            }
            let mut b = [(0.0, 0.0); 3];
            let mut res = [0.0; 3];
            for (k, bk) in b.iter_mut().enumerate() {
                let row = line(lines, i + 1 + k, "box bounds")?;
                let t: Vec<&str> = row.split_whitespace().collect();
                if t.len() != 2 {
                    return Err(syntax(FORMAT, no + 1 + k, "box bounds are two numbers, lo hi"));
                }
                *bk = (number(FORMAT, no + 1 + k, t[0])?, number(FORMAT, no + 1 + k, t[1])?);
                res[k] = printed_resolution(t[0]) + printed_resolution(t[1]);
            }
            bounds = Some((b, res));
            i += 4;
        } else if let Some(names) = l.strip_prefix("ITEM: ATOMS") {
            let names: Vec<&str> = names.split_whitespace().collect();
            let n =
                natoms.ok_or_else(|| syntax(FORMAT, no, "`ITEM: NUMBER OF ATOMS` must come before `ITEM: ATOMS`"))?;
            let b = bounds.ok_or_else(|| syntax(FORMAT, no, "`ITEM: BOX BOUNDS` must come before `ITEM: ATOMS`"))?;
            let rows = end - i - 1;
            if n != rows {
                return Err(syntax(FORMAT, no, format!("the frame declares {n} atoms but has {rows} atom lines")));
            }
            let c = columns(&names, no)?;
            let mut config = atoms(lines, i + 1, n, &c, b.0)?;
            config.side_resolution = b.1;
            return Ok(config);
        } else {
            return Err(syntax(FORMAT, no, format!("unexpected `{l}` (an `ITEM:` line was expected)")));
        }
    }
}

fn atoms(
    lines: &[&str],
    first: usize,
    n: usize,
    c: &Columns,
    b: [(f64, f64); 3],
) -> Result<Configuration, ImportError> {
    let mut rows: Vec<(u64, [f64; 3], [f64; 3], f64)> = Vec::with_capacity(n);
    for (r, l) in lines[first..first + n].iter().enumerate() {
        let no = first + r + 1;
        let t: Vec<&str> = l.split_whitespace().collect();
        if t.len() != c.width {
            return Err(syntax(FORMAT, no, format!("{} columns, `ITEM: ATOMS` names {}", t.len(), c.width)));
        }
        let id = match c.id {
            Some(k) => t[k].parse::<u64>().map_err(|_| syntax(FORMAT, no, format!("`{}` is not an atom id", t[k])))?,
            None => r as u64,
        };
        let mut x = [0.0; 3];
        for k in 0..3 {
            let v = number(FORMAT, no, t[c.pos[k]])?;
            x[k] = if c.scaled { b[k].0 + v * (b[k].1 - b[k].0) } else { v };
        }
        let mut v = [0.0; 3];
        if let Some(vc) = c.vel {
            for k in 0..3 {
                v[k] = number(FORMAT, no, t[vc[k]])?;
            }
        }
        let radius = match c.radius {
            Some((k, f)) => f * number(FORMAT, no, t[k])?,
            None => 0.0,
        };
        rows.push((id, x, v, radius));
    }
    rows.sort_by_key(|r| r.0);
    if let Some(w) = rows.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(syntax(FORMAT, first, format!("atom id {} appears twice", w[0].0)));
    }
    Ok(Configuration {
        format: FORMAT,
        frames: 0,
        frame: 0,
        bounds: b,
        side_resolution: [0.0; 3],
        positions: rows.iter().map(|r| r.1).collect(),
        velocities: c.vel.map(|_| rows.iter().map(|r| r.2).collect()),
        radii: c.radius.map(|_| rows.iter().map(|r| r.3).collect()),
        meta: Vec::new(),
        time: None,
    })
}

pub(super) fn read(text: &str, frame_asked: Option<usize>) -> Result<Configuration, ImportError> {
    let lines: Vec<&str> = text.lines().collect();
    let steps: Vec<usize> = lines.iter().enumerate().filter(|(_, l)| l.trim() == FRAME_START).map(|(i, _)| i).collect();
    // `ITEM: UNITS` and `ITEM: TIME` (dump_modify units/time yes) come
    // before a frame's timestep: they belong to that frame.
    let begin = |i: usize| {
        let mut b = i;
        while b >= 2 && matches!(lines[b - 2].trim(), "ITEM: TIME" | "ITEM: UNITS") {
            b -= 2;
        }
        b
    };
    if steps.first().map(|&s| begin(s)) != Some(0) {
        return Err(syntax(
            FORMAT,
            1,
            format!("a dump starts with `{FRAME_START}` (after `ITEM: UNITS`, `ITEM: TIME`)"),
        ));
    }
    let k = choose_frame(FORMAT, steps.len(), frame_asked)?;
    let mut end = steps.get(k + 1).map_or(lines.len(), |&s| begin(s));
    while end > steps[k] && lines[end - 1].trim().is_empty() {
        end -= 1;
    }
    let mut c = frame(&lines[..end], steps[k], end)?;
    c.frames = steps.len();
    c.frame = k;
    Ok(c)
}
