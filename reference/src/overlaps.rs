//! The elastic energy of the open contacts in a LAMMPS or LIGGGHTS run.
//! Their `pe` is zero for granular pair styles, so the deck dumps one
//! number per open contact at the output steps ([`crate::OVERLAPS_FILE`],
//! a `dump local`), and `U = ½ k Σ δ²` is summed here, as our MD sums it
//! (`MdEngine::elastic_energy`). Summing `δ²` per contact keeps the 17
//! digits of each overlap; the sums `Σ d` and `Σ d²` of `compute reduce`
//! would cancel to about `ε/δ²` relative.

use crate::code::OverlapValue;
use anyhow::{bail, Context};
use std::collections::BTreeMap;
use std::path::Path;

/// The dumped contacts, by step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overlaps {
    by_step: BTreeMap<u64, Vec<f64>>,
}

/// What turns the dumped numbers into an energy.
#[derive(Clone, Copy, Debug)]
pub struct Elastic<'a> {
    pub overlaps: &'a Overlaps,
    pub value: OverlapValue,
    /// σ, the contact distance.
    pub diameter: f64,
    /// `k` of the contact law.
    pub stiffness: f64,
}

impl Overlaps {
    /// Reads a `dump local` file of one column.
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        Self::parse(&text).with_context(|| format!("{} is not a dump of the open contacts", path.display()))
    }

    /// Parses the text of a `dump local` file of one column: blocks of
    /// `ITEM: TIMESTEP`, `ITEM: NUMBER OF ENTRIES`, `ITEM: BOX BOUNDS` and
    /// `ITEM: ENTRIES` with one number per line.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let mut by_step = BTreeMap::new();
        let mut lines = text.lines().enumerate();
        let (mut step, mut entries) = (None, None);
        while let Some((k, line)) = lines.next() {
            let mut next = |what: &str| -> anyhow::Result<&str> {
                lines.next().map(|(_, l)| l.trim()).with_context(|| format!("line {}: {what} is missing", k + 1))
            };
            match line.trim_end() {
                "ITEM: TIMESTEP" => {
                    let s = next("the step")?;
                    step = Some(s.parse::<u64>().with_context(|| format!("line {}: step `{s}`", k + 2))?);
                }
                "ITEM: NUMBER OF ENTRIES" => {
                    let s = next("the number of entries")?;
                    entries = Some(s.parse::<usize>().with_context(|| format!("line {}: entries `{s}`", k + 2))?);
                }
                l if l.starts_with("ITEM: ENTRIES") => {
                    let (Some(s), Some(n)) = (step.take(), entries.take()) else {
                        bail!("line {}: entries without their step and count", k + 1)
                    };
                    let mut values = Vec::with_capacity(n);
                    for _ in 0..n {
                        let v = next("an entry")?;
                        values.push(v.parse::<f64>().with_context(|| format!("after line {}: entry `{v}`", k + 1))?);
                    }
                    if by_step.insert(s, values).is_some() {
                        bail!("step {s} is dumped twice");
                    }
                }
                _ => {}
            }
        }
        Ok(Self { by_step })
    }

    /// The numbers dumped at `step`.
    pub fn at(&self, step: u64) -> Option<&[f64]> {
        self.by_step.get(&step).map(Vec::as_slice)
    }

    /// Steps dumped.
    pub fn len(&self) -> usize {
        self.by_step.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_step.is_empty()
    }
}

impl Elastic<'_> {
    /// `(open contacts, U)` at `step`.
    pub fn at(&self, step: u64) -> anyhow::Result<(usize, f64)> {
        let values = self.overlaps.at(step).with_context(|| {
            format!(
                "the dump of the open contacts has no entries for step {step} ({} steps dumped)",
                self.overlaps.len()
            )
        })?;
        let sum: f64 = values
            .iter()
            .map(|&v| {
                let delta = match self.value {
                    OverlapValue::Distance => self.diameter - v,
                    OverlapValue::Overlap => v,
                };
                delta * delta
            })
            .sum();
        Ok((values.len(), 0.5 * self.stiffness * sum))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DUMP: &str = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n0\nITEM: BOX BOUNDS pp pp pp\n0 8\n0 8\n0 8\n\
        ITEM: ENTRIES c_hsOv \nITEM: TIMESTEP\n23\nITEM: NUMBER OF ENTRIES\n2\nITEM: BOX BOUNDS pp pp pp\n0 8\n0 8\n\
        0 8\nITEM: ENTRIES c_hsOv \n0.99 \n0.875 \n";

    #[test]
    fn a_local_dump_gives_half_k_times_the_summed_squared_overlaps() {
        let o = Overlaps::parse(DUMP).unwrap();
        assert_eq!(o.len(), 2);
        assert_eq!(o.at(0), Some(&[][..]));
        let e = Elastic { overlaps: &o, value: OverlapValue::Distance, diameter: 1.0, stiffness: 4.0 };
        let (n, u) = e.at(23).unwrap();
        assert_eq!(n, 2);
        let want = 0.5 * 4.0 * ((1.0f64 - 0.99).powi(2) + 0.125f64.powi(2));
        assert_eq!(u, want);
        assert_eq!(e.at(0).unwrap(), (0, 0.0));
        let e = Elastic { value: OverlapValue::Overlap, ..e };
        assert_eq!(e.at(23).unwrap().1, 0.5 * 4.0 * (0.99f64 * 0.99 + 0.875 * 0.875));
        assert!(e.at(5).unwrap_err().to_string().contains("no entries for step 5"));
    }

    #[test]
    fn a_cut_or_garbled_dump_is_refused() {
        let cut = &DUMP[..DUMP.len() - 8];
        assert!(Overlaps::parse(cut).unwrap_err().to_string().contains("an entry is missing"));
        let garbled = DUMP.replace("0.875", "x");
        assert!(format!("{:#}", Overlaps::parse(&garbled).unwrap_err()).contains("entry `x`"));
        let twice = format!("{DUMP}{}", &DUMP[DUMP.find("ITEM: TIMESTEP\n23").unwrap()..]);
        assert!(Overlaps::parse(&twice).unwrap_err().to_string().contains("step 23 is dumped twice"));
    }
}
