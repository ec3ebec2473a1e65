//! Extended-XYZ snapshots (the format of ASE, OVITO and QUIP), with a
//! reader that parses them back.
//!
//! One frame: a line with the particle count, a comment line of
//! `key=value` pairs, one line per particle. The comment line carries
//! `Lattice="L 0 0 0 L 0 0 0 Lz"` (the three cell vectors, quoted),
//! `Properties=species:S:1:pos:R:3:velo:R:3:collision_rate:R:1:radius:R:1`
//! (`name:type:columns` triplets; types `S` string, `R` real, `I` integer,
//! `L` logical), `time=`, `tau=`, `pbc=`, and the diameter. The radius
//! column (σ/2 for every particle) came last, after the others, so that
//! OVITO and ASE draw and read the particle size without a global key;
//! files written before it are still read. Particles are
//! species `X` (the dummy element of ASE, which refuses names that are not
//! chemical symbols; OVITO takes any name).
//!
//! 2D states are written in the plane `z = 0` with a cell one diameter
//! deep in `z` (`Lz = σ`) and `pbc="T T F"`, so a viewer draws a flat slab
//! and never makes a particle touch its own image through `z`.
//! Numbers are written in the shortest form that reads back to the same
//! `f64`, so a write–read round trip is exact.

use crate::{State, Vector};
use std::fmt::Write as _;

/// The per-particle columns this project writes, in order.
pub const PROPERTIES: &str = "species:S:1:pos:R:3:velo:R:3:collision_rate:R:1:radius:R:1";

/// The columns of files written before the radius column (still read).
pub const PROPERTIES_WITHOUT_RADIUS: &str = "species:S:1:pos:R:3:velo:R:3:collision_rate:R:1";

/// Species name of every particle.
pub const SPECIES: &str = "X";

/// One snapshot as written and read back (always three components; `z = 0`
/// in 2D).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// The nine numbers of `Lattice`, cell vectors one after the other.
    pub lattice: [f64; 9],
    pub pbc: [bool; 3],
    pub time: f64,
    pub tau: f64,
    pub diameter: f64,
    pub species: Vec<String>,
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
    /// Collisions per particle and unit time over the window before `time`.
    pub collision_rate: Vec<f64>,
    /// Particle radii (σ/2; from `diameter` for a file without the column).
    pub radius: Vec<f64>,
    /// Further `key=value` pairs of the comment line, in order.
    pub info: Vec<(String, String)>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("extended XYZ, line {line}: {detail}")]
pub struct XyzError {
    pub line: usize,
    pub detail: String,
}

fn err(line: usize, detail: impl Into<String>) -> XyzError {
    XyzError { line, detail: detail.into() }
}

fn to3<const D: usize>(v: &Vector<D>) -> [f64; 3] {
    let mut a = [0.0; 3];
    for k in 0..D.min(3) {
        a[k] = v[k];
    }
    a
}

impl Snapshot {
    /// A snapshot of `state` with per-particle collision rates; `info`
    /// adds `key=value` pairs (values without spaces or quotes).
    pub fn from_state<const D: usize>(
        state: &State<D>,
        tau: f64,
        collision_rate: &[f64],
        info: &[(&str, String)],
    ) -> Self {
        assert_eq!(collision_rate.len(), state.len(), "one collision rate per particle");
        let l = state.pbox.length;
        let lz = if D == 2 { state.diameter } else { l };
        Snapshot {
            lattice: [l, 0.0, 0.0, 0.0, l, 0.0, 0.0, 0.0, lz],
            pbc: [true, true, D != 2],
            time: state.time,
            tau,
            diameter: state.diameter,
            species: vec![SPECIES.to_string(); state.len()],
            positions: state.positions.iter().map(|x| to3(&state.pbox.wrap(*x))).collect(),
            velocities: state.velocities.iter().map(to3).collect(),
            collision_rate: collision_rate.to_vec(),
            radius: vec![0.5 * state.diameter; state.len()],
            info: info.iter().map(|(k, v)| (k.to_string(), v.clone())).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The comment (second) line.
    pub fn comment_line(&self) -> String {
        self.comment_line_with_time_key("time")
    }

    /// The comment line with the time under `time_key` (`time` in a
    /// snapshot; `Time` in a trajectory frame, the key OVITO shows as the
    /// frame's time).
    pub fn comment_line_with_time_key(&self, time_key: &str) -> String {
        let lat: Vec<String> = self.lattice.iter().map(|x| format!("{x:?}")).collect();
        let pbc: Vec<&str> = self.pbc.iter().map(|&p| if p { "T" } else { "F" }).collect();
        let mut s = format!(
            "Lattice=\"{}\" Properties={PROPERTIES} {time_key}={:?} tau={:?} pbc=\"{}\" diameter={:?}",
            lat.join(" "),
            self.time,
            self.tau,
            pbc.join(" "),
            self.diameter
        );
        for (k, v) in &self.info {
            let _ = write!(s, " {k}={v}");
        }
        s
    }

    /// The file text.
    pub fn to_text(&self) -> String {
        self.to_text_with_time_key("time")
    }

    /// The text of one frame with the time under `time_key` (see
    /// [`Self::comment_line_with_time_key`]).
    pub fn to_text_with_time_key(&self, time_key: &str) -> String {
        let mut s = String::with_capacity(80 + self.len() * 180);
        let _ = writeln!(s, "{}", self.len());
        let _ = writeln!(s, "{}", self.comment_line_with_time_key(time_key));
        for i in 0..self.len() {
            let (x, v) = (self.positions[i], self.velocities[i]);
            let _ = writeln!(
                s,
                "{} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
                self.species[i], x[0], x[1], x[2], v[0], v[1], v[2], self.collision_rate[i], self.radius[i]
            );
        }
        s
    }

    /// Parses a file of this project (the first frame), checking the
    /// `Properties` it declares (with or without the radius column).
    pub fn from_text(text: &str) -> Result<Self, XyzError> {
        let frame = Frame::parse(text)?;
        let with_radius = parse_properties(PROPERTIES).expect("valid");
        let without = parse_properties(PROPERTIES_WITHOUT_RADIUS).expect("valid");
        let has_radius = frame.properties == with_radius;
        if !has_radius && frame.properties != without {
            return Err(err(2, format!("Properties must be {PROPERTIES}")));
        }
        let get = |key: &str| frame.value(key).ok_or_else(|| err(2, format!("no `{key}=`")));
        let real = |key: &str| -> Result<f64, XyzError> {
            get(key)?.parse::<f64>().map_err(|_| err(2, format!("`{key}` is not a number")))
        };
        let lattice = frame.lattice().ok_or_else(|| err(2, "Lattice must hold nine numbers"))?;
        let pbc_words: Vec<&str> = get("pbc")?.split_whitespace().collect();
        if pbc_words.len() != 3 || !pbc_words.iter().all(|w| *w == "T" || *w == "F") {
            return Err(err(2, "pbc must be three of T/F"));
        }
        let known = ["Lattice", "Properties", "time", "tau", "pbc", "diameter"];
        let mut s = Snapshot {
            lattice,
            pbc: [pbc_words[0] == "T", pbc_words[1] == "T", pbc_words[2] == "T"],
            time: real("time")?,
            tau: real("tau")?,
            diameter: real("diameter")?,
            species: Vec::with_capacity(frame.rows.len()),
            positions: Vec::with_capacity(frame.rows.len()),
            velocities: Vec::with_capacity(frame.rows.len()),
            collision_rate: Vec::with_capacity(frame.rows.len()),
            radius: Vec::with_capacity(frame.rows.len()),
            info: frame.info.iter().filter(|(k, _)| !known.contains(&k.as_str())).cloned().collect(),
        };
        for (i, row) in frame.rows.iter().enumerate() {
            let line = i + 3;
            let f = |k: usize| row[k].parse::<f64>().map_err(|_| err(line, format!("`{}` is not a number", row[k])));
            s.species.push(row[0].clone());
            s.positions.push([f(1)?, f(2)?, f(3)?]);
            s.velocities.push([f(4)?, f(5)?, f(6)?]);
            s.collision_rate.push(f(7)?);
            s.radius.push(if has_radius { f(8)? } else { 0.5 * s.diameter });
        }
        Ok(s)
    }
}

/// One property column group of `Properties`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Property {
    pub name: String,
    /// `S`, `R`, `I` or `L`.
    pub kind: char,
    pub columns: usize,
}

/// A generic extended-XYZ frame: the comment line's pairs, the declared
/// properties and the rows split into tokens, checked against the grammar
/// (row count, tokens per row, numbers where `R`/`I` are declared).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub info: Vec<(String, String)>,
    pub properties: Vec<Property>,
    pub rows: Vec<Vec<String>>,
}

/// `name:type:columns` triplets joined by `:`.
pub fn parse_properties(text: &str) -> Result<Vec<Property>, String> {
    let parts: Vec<&str> = text.split(':').collect();
    if !parts.len().is_multiple_of(3) || parts.is_empty() {
        return Err(format!("`{text}` is not a list of name:type:columns triplets"));
    }
    parts
        .chunks(3)
        .map(|c| {
            let name_ok = !c[0].is_empty()
                && c[0].chars().next().is_some_and(|ch| ch.is_ascii_alphabetic() || ch == '_')
                && c[0].chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_');
            let kind = match c[1] {
                "S" | "R" | "I" | "L" => c[1].chars().next().expect("one letter"),
                t => return Err(format!("property `{}` has type `{t}`, not one of S, R, I, L", c[0])),
            };
            let columns: usize =
                c[2].parse().map_err(|_| format!("property `{}` has column count `{}`", c[0], c[2]))?;
            if !name_ok || columns == 0 {
                return Err(format!("bad property `{}:{}:{}`", c[0], c[1], c[2]));
            }
            Ok(Property { name: c[0].to_string(), kind, columns })
        })
        .collect()
}

/// Splits the comment line into `key=value` pairs; a value is a bare word
/// or a double-quoted string (which may hold spaces). A key without `=`
/// is a logical flag (value `T`).
pub fn parse_comment(line: &str) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let chars: Vec<char> = line.chars().collect();
    let mut i = 0;
    let n = chars.len();
    while i < n {
        while i < n && chars[i].is_whitespace() {
            i += 1;
        }
        if i >= n {
            break;
        }
        let k0 = i;
        while i < n && chars[i] != '=' && !chars[i].is_whitespace() {
            i += 1;
        }
        let key: String = chars[k0..i].iter().collect();
        if key.is_empty() || key.contains('"') {
            return Err(format!("bad key at column {k0}"));
        }
        if i >= n || chars[i] != '=' {
            out.push((key, "T".into()));
            continue;
        }
        i += 1;
        let value = if i < n && chars[i] == '"' {
            let v0 = i + 1;
            i = v0;
            while i < n && chars[i] != '"' {
                i += 1;
            }
            if i >= n {
                return Err(format!("unterminated quote in the value of `{key}`"));
            }
            let v: String = chars[v0..i].iter().collect();
            i += 1;
            v
        } else {
            let v0 = i;
            while i < n && !chars[i].is_whitespace() {
                i += 1;
            }
            let v: String = chars[v0..i].iter().collect();
            if v.contains('"') {
                return Err(format!("stray quote in the value of `{key}`"));
            }
            v
        };
        out.push((key, value));
    }
    Ok(out)
}

impl Frame {
    /// The first frame of `text`.
    pub fn parse(text: &str) -> Result<Self, XyzError> {
        let lines: Vec<&str> = text.lines().collect();
        Self::parse_lines(&lines, 0)
    }

    /// The frame that starts at `lines[start]` (line numbers in errors count
    /// from the start of the file). The declared count sizes nothing before
    /// it is checked against the lines there are.
    pub fn parse_lines(all: &[&str], start: usize) -> Result<Self, XyzError> {
        let at = |i: usize| start + i + 1;
        let mut lines = all.get(start..).unwrap_or(&[]).iter().copied();
        let count_line = lines.next().ok_or_else(|| err(at(0), "empty file"))?;
        let n: usize =
            count_line.trim().parse().map_err(|_| err(at(0), format!("`{count_line}` is not a particle count")))?;
        let comment = lines.next().ok_or_else(|| err(at(1), "no comment line"))?;
        let info = parse_comment(comment).map_err(|d| err(at(1), d))?;
        let props_text = info
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case("Properties"))
            .map(|(_, v)| v.clone())
            .ok_or_else(|| err(at(1), "no Properties="))?;
        let properties = parse_properties(&props_text).map_err(|d| err(at(1), d))?;
        let width: usize = properties.iter().map(|p| p.columns).sum();
        let available = all.len().saturating_sub(start + 2);
        if n > available {
            return Err(err(all.len().max(1), format!("file ends after {available} of {n} particles")));
        }
        let mut rows = Vec::with_capacity(n);
        for i in 0..n {
            let line = lines.next().ok_or_else(|| err(at(i + 2), format!("file ends after {i} of {n} particles")))?;
            let row: Vec<String> = line.split_whitespace().map(str::to_string).collect();
            if row.len() != width {
                return Err(err(at(i + 2), format!("{} columns, Properties declares {width}", row.len())));
            }
            let mut c = 0;
            for p in &properties {
                for tok in &row[c..c + p.columns] {
                    let ok = match p.kind {
                        'R' => tok.parse::<f64>().is_ok(),
                        'I' => tok.parse::<i64>().is_ok(),
                        'L' => ["T", "F", "True", "False"].contains(&tok.as_str()),
                        _ => true,
                    };
                    if !ok {
                        return Err(err(at(i + 2), format!("`{tok}` is not of type {} ({})", p.kind, p.name)));
                    }
                }
                c += p.columns;
            }
            rows.push(row);
        }
        Ok(Frame { info, properties, rows })
    }

    /// The value of a comment-line key (keys compare without case).
    pub fn value(&self, key: &str) -> Option<&str> {
        self.info.iter().find(|(k, _)| k.eq_ignore_ascii_case(key)).map(|(_, v)| v.as_str())
    }

    /// The nine numbers of `Lattice`.
    pub fn lattice(&self) -> Option<[f64; 9]> {
        let v: Vec<f64> =
            self.value("Lattice")?.split_whitespace().map(|w| w.parse::<f64>().ok()).collect::<Option<_>>()?;
        v.try_into().ok()
    }
}
