//! The stamp of a deck: what `hardsoft import` needs to turn the log of a
//! run made anywhere (any machine, any rank count) back into the series an
//! in-process run writes. The deck carries it as comment lines, which
//! LAMMPS and LIGGGHTS echo into their log (`echo log`, their default):
//!
//! ```text
//! # hardsoft: code = "lammps"
//! # hardsoft: scene_name = "fig2-right"
//! # hardsoft: initial_state_sha256 = "…"
//! # hardsoft: time0 = 0
//! # hardsoft-scene: dim = 3
//! # hardsoft-scene: …                (the resolved scene, one TOML line each)
//! ```
//!
//! The `hardsoft:` lines together are a TOML document ([`Stamp`]); the
//! `hardsoft-scene:` lines are the scene's TOML.

use anyhow::{bail, Context};
use hardsoft_core::Scene;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

const KEY: &str = "# hardsoft:";
const SCENE: &str = "# hardsoft-scene:";

/// The `hardsoft:` lines of a deck.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stamp {
    /// `lammps` or `liggghts`.
    pub code: String,
    /// The name the scene was loaded by (absent in the decks of runs
    /// started by `hardsoft run`, which do not pass it down).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_name: Option<String>,
    /// SHA-256 of the initial-state file's text, as `provenance.json` and
    /// `summary.json` record it.
    pub initial_state_sha256: String,
    /// Simulated time of step 0 (the state's time).
    pub time0: f64,
    /// σ and the spring's `k` of the deck, for the elastic energy of the
    /// dumped contacts (absent in decks from before the dump).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// The hardsoft that wrote the deck.
    pub hardsoft_version: String,
    pub hardsoft_commit: String,
}

/// A stamp read back from a log, with the scene it carries.
#[derive(Clone, Debug)]
pub struct ReadStamp {
    pub stamp: Stamp,
    /// The scene text of the `hardsoft-scene:` lines.
    pub scene_toml: String,
    pub scene: Scene,
}

/// The comment lines of the stamp, for the deck.
pub fn stamp_lines(stamp: &Stamp, scene: &Scene) -> String {
    let mut s = String::new();
    let text = toml::to_string(stamp).expect("a stamp serializes");
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let _ = writeln!(s, "{KEY} {}", ascii(line));
    }
    for line in scene.to_toml().lines() {
        if line.trim().is_empty() {
            let _ = writeln!(s, "{SCENE}");
        } else {
            let _ = writeln!(s, "{SCENE} {}", ascii(line));
        }
    }
    s
}

/// ASCII only: the codes' input readers are byte based (a non-ASCII
/// character of a description becomes `?`, which the comparison of scenes
/// ignores: it leaves the description out).
fn ascii(line: &str) -> String {
    line.trim_end().chars().map(|c| if c.is_ascii() { c } else { '?' }).collect()
}

/// Reads the stamp back from a log (or a deck). Refused when there is none,
/// or two different ones (two decks in one log).
pub fn read_stamp(text: &str) -> anyhow::Result<ReadStamp> {
    let (mut keys, mut scene) = (String::new(), String::new());
    for line in text.lines().map(str::trim) {
        if let Some(rest) = line.strip_prefix(SCENE) {
            scene.push_str(rest.strip_prefix(' ').unwrap_or(rest));
            scene.push('\n');
        } else if let Some(rest) = line.strip_prefix(KEY) {
            keys.push_str(rest.trim());
            keys.push('\n');
        }
    }
    if keys.is_empty() {
        bail!(
            "no `{KEY}` lines: the deck was not written by `hardsoft export` of this version, or the code ran with \
             its echo off (`-echo none`; the default, `echo log`, copies the deck's comments into the log)"
        );
    }
    let stamp: Stamp = toml::from_str(&keys).map_err(|e| {
        anyhow::anyhow!("the `{KEY}` lines do not form one stamp (a log of two decks, or edited lines): {e}")
    })?;
    let scene_value = Scene::from_toml(&scene).context("the scene in the `# hardsoft-scene:` lines")?;
    Ok(ReadStamp { stamp, scene_toml: scene, scene: scene_value })
}

/// Whether two scenes give the same run of `code` whatever the machine:
/// equal once reduced to the code ([`crate::recorded::reduced_scene`]), with
/// the code's binary and rank count left out (they say where and how it
/// ran, not what it computes; the rank count changes the sums' rounding
/// only, at about 1e-13 relative).
pub fn same_work(a: &Scene, b: &Scene, code: crate::ReferenceCode) -> bool {
    let strip = |s: &Scene| {
        let mut s = crate::recorded::reduced_scene(s, code);
        s.lammps.binary = None;
        s.lammps.mpi_ranks = 1;
        s.liggghts.binary = None;
        s.liggghts.mpi_ranks = 1;
        s
    };
    strip(a) == strip(b)
}

/// The rank count of a log: `Loop time of … on P procs for …`, the same in
/// every block.
pub fn ranks(loop_lines: &[&str]) -> anyhow::Result<usize> {
    let mut found = None;
    for l in loop_lines {
        let p = l
            .split(" on ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|p| p.parse::<usize>().ok())
            .with_context(|| format!("`{l}` does not say on how many processes the code ran"))?;
        if found.is_some_and(|f| f != p) {
            bail!("the log's runs ran on different numbers of processes ({} and {p})", found.unwrap_or(0));
        }
        found = Some(p);
    }
    found.context("the log has no `Loop time of` line")
}

/// The atom count of a `Loop time of … with N atoms` line.
pub fn atoms(loop_line: &str) -> Option<usize> {
    let rest = loop_line.split(" with ").nth(1)?;
    rest.split_whitespace().next()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene::from_toml(
            "description = \"a gas, τ to 1\"\ndim = 2\nparticles = 64\nvolume_fraction = 0.25\nrestitution = 0.9\n\
             engines = [\"ed\"]\n[stop]\ntau = 1.0\n[md]\ntau_c0 = 0.1\n",
        )
        .unwrap()
    }

    fn stamp() -> Stamp {
        Stamp {
            code: "lammps".into(),
            scene_name: Some("gas".into()),
            initial_state_sha256: "ab".repeat(32),
            time0: 0.1 + 0.2,
            diameter: Some(1.0),
            stiffness: Some(2.0f64.sqrt() * 1e7),
            hardsoft_version: "0.1.0".into(),
            hardsoft_commit: "abc".into(),
        }
    }

    /// The lines read back, as a log echoes them (among other lines), give
    /// the stamp and the scene again: time0 to the last bit, the non-ASCII
    /// description as `?` (which the comparison ignores).
    #[test]
    fn a_stamp_reads_back_from_a_log() {
        let log = format!("LAMMPS (29 Sep 2021)\n{}units lj\n# a comment\nLoop time of 1 on 2 procs\n", {
            stamp_lines(&stamp(), &scene())
        });
        let read = read_stamp(&log).unwrap();
        assert_eq!(read.stamp, stamp());
        assert_eq!(read.stamp.time0.to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(read.scene.description.as_deref(), Some("a gas, ? to 1"));
        assert!(same_work(&read.scene, &scene(), crate::ReferenceCode::Lammps));
        let mut other = scene();
        other.restitution = 0.8;
        assert!(!same_work(&read.scene, &other, crate::ReferenceCode::Lammps));
        let mut ranks2 = scene();
        ranks2.lammps.mpi_ranks = 2;
        assert!(same_work(&read.scene, &ranks2, crate::ReferenceCode::Lammps));
    }

    #[test]
    fn no_stamp_or_two_stamps_are_refused() {
        let e = read_stamp("LAMMPS (29 Sep 2021)\nunits lj\n").unwrap_err().to_string();
        assert!(e.contains("no `# hardsoft:` lines"), "{e}");
        let one = stamp_lines(&stamp(), &scene());
        let e = read_stamp(&format!("{one}{one}")).unwrap_err().to_string();
        assert!(e.contains("do not form one stamp"), "{e}");
    }

    #[test]
    fn ranks_and_atoms_from_loop_lines() {
        let a = "Loop time of 2.05071 on 2 procs for 10527 steps with 400 atoms";
        assert_eq!(ranks(&[a, a]).unwrap(), 2);
        assert_eq!(atoms(a), Some(400));
        let b = "Loop time of 2.05071 on 1 procs for 10527 steps with 400 atoms";
        assert!(ranks(&[a, b]).is_err());
        assert!(ranks(&[]).is_err());
    }
}
