//! Contact statistics shared by the engines (`[observe] contacts`): a
//! histogram of a time in units of the contact time `t_c`, in fixed
//! log-spaced bins, with the few exact figures a summary reports.
//!
//! The bins are centred on `10^(k/10)`, `k = −30…30` (ten per decade from
//! `10⁻³` to `10³`), with an underflow bin below and an overflow bin above.
//! Centred, not edged, on the decades: a soft contact lasts one `t_c` to
//! within a step, and a contact measured in whole steps lands on
//! `1.0 t_c` itself, which an edge there would split by round-off.

use crate::{CheckpointError, Dec, Enc};

/// Bins per decade.
pub const BINS_PER_DECADE: i32 = 10;
/// The centres of the first and last bins are `10^(FIRST/10)` and `10^(LAST/10)`.
const FIRST: i32 = -3 * BINS_PER_DECADE;
const LAST: i32 = 3 * BINS_PER_DECADE;
/// Log bins plus the underflow and overflow bins.
pub const BINS: usize = (LAST - FIRST + 1) as usize + 2;

/// A time longer than this many `t_c` counts as a long contact in
/// [`TimeHistogram::long`]: a binary contact of the linear law lasts `t_c`
/// (docs/physics.md, "Spring-dashpot"), measured to within a step (`t_c/50`
/// by default), so what lasts a tenth longer had a third particle in it.
pub const LONG_CONTACT: f64 = 1.1;

/// The bin edges `e_0 = 0 < e_1 < … < e_BINS = ∞`: bin `b` holds
/// `e_b ≤ x < e_{b+1}`.
pub fn edges() -> [f64; BINS + 1] {
    let mut e = [0.0; BINS + 1];
    for (b, k) in (FIRST..=LAST + 1).enumerate() {
        e[b + 1] = 10f64.powf((f64::from(k) - 0.5) / f64::from(BINS_PER_DECADE));
    }
    e[BINS] = f64::INFINITY;
    e
}

/// Counts of a time in units of `t_c`, and the exact figures of the
/// summary: the count, the sum, how many were below one `t_c` (the TC
/// rule's window, Sec. 2.4 of the paper) and above [`LONG_CONTACT`].
/// Counts are `u64`; the sum is taken in the order the values come, which
/// both engines make deterministic (ED's events, MD's serial commit).
#[derive(Clone, Debug, PartialEq)]
pub struct TimeHistogram {
    edges: [f64; BINS + 1],
    pub counts: [u64; BINS],
    pub sum: f64,
    pub below_one: u64,
    pub long: u64,
}

impl Default for TimeHistogram {
    fn default() -> Self {
        Self { edges: edges(), counts: [0; BINS], sum: 0.0, below_one: 0, long: 0 }
    }
}

impl TimeHistogram {
    /// Adds `x` (a time over `t_c`, ≥ 0).
    #[inline]
    pub fn add(&mut self, x: f64) {
        // The last edge `e_b ≤ x` (at least the first, 0).
        let b = self.edges.partition_point(|&e| e <= x).clamp(1, BINS) - 1;
        self.counts[b] += 1;
        self.sum += x;
        self.below_one += u64::from(x < 1.0);
        self.long += u64::from(x > LONG_CONTACT);
    }

    /// Values added.
    pub fn count(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// The mean, when something was added.
    pub fn mean(&self) -> Option<f64> {
        let n = self.count();
        (n > 0).then(|| self.sum / n as f64)
    }

    /// `(lo, hi, count)` of each bin, the underflow first.
    pub fn bins(&self) -> impl Iterator<Item = (f64, f64, u64)> + '_ {
        (0..BINS).map(|b| (self.edges[b], self.edges[b + 1], self.counts[b]))
    }

    pub fn save(&self, e: &mut Enc) {
        e.u64s(&self.counts);
        e.f64(self.sum);
        e.u64(self.below_one);
        e.u64(self.long);
    }

    pub fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        let counts = d.u64s()?;
        let counts: [u64; BINS] = counts.try_into().map_err(|c: Vec<u64>| {
            CheckpointError::Invalid(format!("a contact histogram of {} bins, not {BINS}", c.len()))
        })?;
        Ok(Self { edges: edges(), counts, sum: d.f64()?, below_one: d.u64()?, long: d.u64()? })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decades_are_bin_centres_and_the_ends_catch_the_rest() {
        let mut h = TimeHistogram::default();
        for x in [0.0, 1e-4, 1e-3, 0.999_999, 1.0, 1.000_001, 1e3, 1e4, f64::INFINITY] {
            h.add(x);
        }
        let e = edges();
        let bin_of = |x: f64| e.partition_point(|&b| b <= x) - 1;
        assert_eq!(h.counts[0], 2, "0 and 1e-4 underflow");
        assert_eq!(h.counts[BINS - 1], 2, "1e4 and ∞ overflow");
        // 1 t_c and its round-off neighbours share one bin, centred on 1.
        let one = bin_of(1.0);
        assert_eq!(h.counts[one], 3);
        assert!(e[one] < 1.0 && 1.0 < e[one + 1]);
        assert!((e[one] * e[one + 1] - 1.0).abs() < 1e-12, "geometric centre 1");
        assert_eq!(h.count(), 9);
        assert_eq!((h.below_one, h.long), (4, 3));
        let mut enc = Enc::new();
        h.save(&mut enc);
        let bytes = enc.into_bytes();
        assert_eq!(TimeHistogram::load(&mut Dec::new(&bytes)).unwrap(), h);
    }
}
