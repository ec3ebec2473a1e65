//! LAMMPS data files of `atom_style sphere` (LIGGGHTS: `granular`, the same
//! layout): a title line, header lines (`N atoms`, `lo hi xlo xhi`, …),
//! then sections. `Atoms` lines are `id type diameter density x y z`,
//! optionally followed by three image flags; `Velocities` lines
//! `id vx vy vz wx wy wz` (or `id vx vy vz`). Other sections (`Masses`, …)
//! are skipped; `#` starts a comment. Particles are ordered by id.
//! hardsoft's own export puts the state's `meta` lines and time into the
//! header as comments ([`super::META_COMMENT`], [`super::TIME_COMMENT`]),
//! which are read back, so that an exported state imports to the same file.

use super::{
    choose_frame, missing, number, printed_resolution, syntax, Configuration, Format, ImportError, META_COMMENT,
    TIME_COMMENT,
};

const FORMAT: Format = Format::LammpsData;

/// Section keywords LAMMPS knows (the ones this reader skips included).
const SECTIONS: [&str; 22] = [
    "Atoms",
    "Velocities",
    "Masses",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Pair",
    "PairIJ",
    "Bond",
    "Angle",
    "Dihedral",
    "Improper",
    "BondBond",
    "BondAngle",
    "MiddleBondTorsion",
    "EndBondTorsion",
    "AngleTorsion",
];

#[derive(Default)]
struct Parsed {
    natoms: Option<usize>,
    bounds: [Option<(f64, f64)>; 3],
    side_resolution: [f64; 3],
    atoms: Vec<(u64, f64, [f64; 3])>,
    velocities: Vec<(u64, [f64; 3])>,
    meta: Vec<String>,
    time: Option<f64>,
}

fn header_line(p: &mut Parsed, toks: &[&str], no: usize) -> Result<(), ImportError> {
    match toks {
        [n, "atoms"] => {
            let n: usize = n.parse().map_err(|_| syntax(FORMAT, no, format!("`{n}` is not an atom count")))?;
            p.natoms = Some(n);
        }
        [lo, hi, axis, _] if axis.ends_with("lo") => {
            let k = match *axis {
                "xlo" => 0,
                "ylo" => 1,
                "zlo" => 2,
                _ => return Err(syntax(FORMAT, no, format!("unknown bounds `{axis}`"))),
            };
            p.bounds[k] = Some((number(FORMAT, no, lo)?, number(FORMAT, no, hi)?));
            p.side_resolution[k] = printed_resolution(lo) + printed_resolution(hi);
        }
        [_, _, _, "xy", "xz", "yz"] => {
            return Err(syntax(FORMAT, no, "a triclinic box (xy xz yz) is not read: boxes are orthogonal"))
        }
        // Other counts (`1 atom types`, `0 bonds`, …) say nothing about particles.
        [n, ..] if n.parse::<f64>().is_ok() => {}
        _ => return Err(syntax(FORMAT, no, format!("unexpected header line `{}`", toks.join(" ")))),
    }
    Ok(())
}

fn atom_line(p: &mut Parsed, toks: &[&str], no: usize) -> Result<(), ImportError> {
    // id type diameter density x y z [ix iy iz]
    if toks.len() != 7 && toks.len() != 10 {
        return Err(missing(
            FORMAT,
            if toks.len() < 7 { "x y z" } else { "Atoms" },
            format!(
                "line {no}: {} columns; atom_style sphere has `id type diameter density x y z` and optionally three \
                 image flags",
                toks.len()
            ),
        ));
    }
    let id: u64 = toks[0].parse().map_err(|_| syntax(FORMAT, no, format!("`{}` is not an atom id", toks[0])))?;
    let d = number(FORMAT, no, toks[2])?;
    let x = [number(FORMAT, no, toks[4])?, number(FORMAT, no, toks[5])?, number(FORMAT, no, toks[6])?];
    p.atoms.push((id, d, x));
    Ok(())
}

fn velocity_line(p: &mut Parsed, toks: &[&str], no: usize) -> Result<(), ImportError> {
    if toks.len() != 7 && toks.len() != 4 {
        return Err(missing(
            FORMAT,
            "vx vy vz",
            format!("line {no}: {} columns; Velocities lines are `id vx vy vz wx wy wz`", toks.len()),
        ));
    }
    let id: u64 = toks[0].parse().map_err(|_| syntax(FORMAT, no, format!("`{}` is not an atom id", toks[0])))?;
    let v = [number(FORMAT, no, toks[1])?, number(FORMAT, no, toks[2])?, number(FORMAT, no, toks[3])?];
    p.velocities.push((id, v));
    Ok(())
}

fn parse(text: &str) -> Result<Parsed, ImportError> {
    let mut p = Parsed::default();
    let mut section: Option<&str> = None;
    for (i, raw) in text.lines().enumerate().skip(1) {
        let no = i + 1;
        if section.is_none() {
            if let Some(m) = raw.strip_prefix(META_COMMENT) {
                p.meta.push(m.to_string());
                continue;
            }
            if let Some(t) = raw.strip_prefix(TIME_COMMENT) {
                p.time = Some(number(FORMAT, no, t.trim())?);
                continue;
            }
        }
        let (body, comment) = raw.split_once('#').unwrap_or((raw, ""));
        let toks: Vec<&str> = body.split_whitespace().collect();
        let Some(first) = toks.first() else { continue };
        if let Some(&name) = SECTIONS.iter().find(|s| *s == first) {
            if name == "Atoms" {
                let style = comment.trim();
                if !(style.is_empty() || style == "sphere" || style == "granular") {
                    return Err(syntax(
                        FORMAT,
                        no,
                        format!("`Atoms # {style}`: only atom_style sphere (LIGGGHTS: granular) is read"),
                    ));
                }
            }
            section = Some(name);
            continue;
        }
        match section {
            None => header_line(&mut p, &toks, no)?,
            Some("Atoms") => atom_line(&mut p, &toks, no)?,
            Some("Velocities") => velocity_line(&mut p, &toks, no)?,
            Some(_) => {}
        }
    }
    Ok(p)
}

/// Sorts `(id, value)` by id and refuses a repeated id.
fn by_id<T>(mut items: Vec<(u64, T)>, what: &str) -> Result<Vec<(u64, T)>, ImportError> {
    items.sort_by_key(|(id, _)| *id);
    if let Some(w) = items.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(syntax(FORMAT, 0, format!("atom id {} appears twice in {what}", w[0].0)));
    }
    Ok(items)
}

pub(super) fn read(text: &str, frame: Option<usize>) -> Result<Configuration, ImportError> {
    let k = choose_frame(FORMAT, 1, frame)?;
    let p = parse(text)?;
    let natoms = p.natoms.ok_or_else(|| syntax(FORMAT, 2, "the header lacks `N atoms`"))?;
    if p.atoms.len() != natoms {
        return Err(syntax(
            FORMAT,
            0,
            format!("the header says {natoms} atoms, the Atoms section has {}", p.atoms.len()),
        ));
    }
    let mut bounds = [(0.0, 0.0); 3];
    for (k, b) in p.bounds.iter().enumerate() {
        bounds[k] =
            b.ok_or_else(|| syntax(FORMAT, 2, format!("the header lacks `lo hi {0}lo {0}hi`", ["x", "y", "z"][k])))?;
    }
    let atoms: Vec<(u64, (f64, [f64; 3]))> = p.atoms.into_iter().map(|(id, d, x)| (id, (d, x))).collect();
    let atoms = by_id(atoms, "Atoms")?;
    let velocities = if p.velocities.is_empty() {
        None
    } else {
        let v = by_id(p.velocities, "Velocities")?;
        if v.len() != atoms.len() || v.iter().zip(&atoms).any(|(a, b)| a.0 != b.0) {
            return Err(missing(
                FORMAT,
                "Velocities",
                format!("{} Velocities lines for {} atoms: every atom id needs one", v.len(), atoms.len()),
            ));
        }
        Some(v.into_iter().map(|(_, v)| v).collect())
    };
    Ok(Configuration {
        format: FORMAT,
        frames: 1,
        frame: k,
        bounds,
        side_resolution: p.side_resolution,
        positions: atoms.iter().map(|(_, (_, x))| *x).collect(),
        velocities,
        radii: Some(atoms.iter().map(|(_, (d, _))| 0.5 * d).collect()),
        meta: p.meta,
        time: p.time,
    })
}
