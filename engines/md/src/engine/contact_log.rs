//! The contact statistics of `[observe] contacts` (`MdConfig::contact_stats`):
//! how long each contact lasts, from the step it opens (overlap > 0) to
//! the step it closes, and the time between a particle's successive
//! contact openings (comparable with ED's time between collisions), both
//! over `t_c`. Recorded in the serial commit of a step from the contacts
//! before and after it, so the counts do not depend on the threads; they
//! read the contacts and change nothing else.

use super::kernels::Contact;
use hardsoft_core::{CheckpointError, Dec, Enc, TimeHistogram};
use std::collections::BTreeMap;

/// No opening yet.
const NEVER: u64 = u64::MAX;

#[derive(Clone, Debug, PartialEq)]
pub(super) struct ContactLog {
    /// `dt / t_c`: a number of steps to a time over `t_c`.
    step_over_tc: f64,
    /// The step each open contact `(i, j)` opened at (key `i << 32 | j`);
    /// contacts open at the start are not in it: their duration is unknown.
    open_since: BTreeMap<u64, u64>,
    /// The step of each particle's last contact opening.
    last_opening: Vec<u64>,
    pub(super) durations: TimeHistogram,
    pub(super) between_openings: TimeHistogram,
}

fn key(i: u32, j: u32) -> u64 {
    u64::from(i) << 32 | u64::from(j)
}

impl ContactLog {
    pub(super) fn new(n: usize, dt: f64, contact_time: f64) -> Self {
        Self {
            step_over_tc: dt / contact_time,
            open_since: BTreeMap::new(),
            last_opening: vec![NEVER; n],
            durations: TimeHistogram::default(),
            between_openings: TimeHistogram::default(),
        }
    }

    /// The step `step` just committed: `before` and `after` are its open
    /// contacts before and after it, each sorted by pair index in the same
    /// list (a rebuild renumbers `before` to the new one).
    pub(super) fn record<const D: usize>(&mut self, before: &[Contact<D>], after: &[Contact<D>], step: u64) {
        let mut k = 0;
        for c in before {
            while k < after.len() && after[k].pair < c.pair {
                k += 1;
            }
            if k < after.len() && after[k].pair == c.pair {
                continue;
            }
            if let Some(s) = self.open_since.remove(&key(c.i, c.j)) {
                self.durations.add((step - s) as f64 * self.step_over_tc);
            }
        }
        for c in after.iter().filter(|c| c.opened) {
            self.open_since.insert(key(c.i, c.j), step);
            for p in [c.i as usize, c.j as usize] {
                let last = std::mem::replace(&mut self.last_opening[p], step);
                if last != NEVER {
                    self.between_openings.add((step - last) as f64 * self.step_over_tc);
                }
            }
        }
    }

    pub(super) fn save(&self, e: &mut Enc) {
        e.f64(self.step_over_tc);
        e.u64s(&self.open_since.keys().copied().collect::<Vec<_>>());
        e.u64s(&self.open_since.values().copied().collect::<Vec<_>>());
        e.u64s(&self.last_opening);
        self.durations.save(e);
        self.between_openings.save(e);
    }

    pub(super) fn load(d: &mut Dec, n: usize) -> Result<Self, CheckpointError> {
        let bad = |what: String| CheckpointError::Invalid(format!("MD contact statistics: {what}"));
        let step_over_tc = d.f64()?;
        let (keys, since, last_opening) = (d.u64s()?, d.u64s()?, d.u64s()?);
        if !(step_over_tc.is_finite() && step_over_tc > 0.0) {
            return Err(bad(format!("dt/t_c = {step_over_tc}")));
        }
        if keys.len() != since.len() || last_opening.len() != n {
            return Err(bad(format!(
                "{} contacts with {} times, {} particles of {n}",
                keys.len(),
                since.len(),
                last_opening.len()
            )));
        }
        Ok(Self {
            step_over_tc,
            open_since: keys.into_iter().zip(since).collect(),
            last_opening,
            durations: TimeHistogram::load(d)?,
            between_openings: TimeHistogram::load(d)?,
        })
    }
}
