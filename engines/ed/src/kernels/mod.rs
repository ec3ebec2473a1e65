//! The pair-time kernels of the scans: the contact times of one particle
//! with eight bodies at once ([`Kernels::lane_times`]), and the two
//! earliest of a scan's times ([`Kernels::earliest_two`]). Each has a
//! portable form, the reference, an AVX2 form (two registers of four) and
//! an AVX-512 form (one register of eight); all give the same bits. The
//! engine picks the widest form the CPU has at set-up
//! ([`SimdPath::chosen`](hardsoft_core::SimdPath::chosen)), and the scans
//! are compiled once per form (`scan.rs`), so that the kernels inline into
//! code built for their instructions.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod portable;

use crate::types::{Body, LANES, MAX_NEIGHBOURS};
use hardsoft_core::Vector;

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::Avx2;
#[cfg(target_arch = "x86_64")]
pub(crate) use avx512::Avx512;
pub(crate) use portable::Portable;

/// One form of the kernels.
///
/// # Safety
///
/// The methods of a form may only run on a CPU that has its instructions
/// ([`hardsoft_core::SimdPath::supported`]), and from code compiled with
/// them enabled (a `#[target_feature]` function they inline into).
pub(crate) trait Kernels {
    /// The contact times (absolute, `∞` for none) of the particle at `xi`
    /// now with velocity `vi`, with the `LANES` bodies `lane`: each body
    /// moved to now, `r12 = x_j − x_i` at the nearest image, and
    /// [`pair_times_or_inf`](crate::collision::pair_times_or_inf). With
    /// `MIN_IMAGE` (lists) the separation is folded, `minimum_image(x_j −
    /// x_i)`; without (cells) the own position is shifted by `∓L` towards
    /// the body's image first, `x_j − (x_i − s)`, the arithmetic of a scan
    /// that shifts it per neighbour cell: the same image, as with at least
    /// five cells per side a neighbour cell lies within `2L/5` and a
    /// wrapped one beyond `3L/5`.
    ///
    /// # Safety
    ///
    /// See [`Kernels`]; every `lane` index is checked against `body`.
    #[allow(clippy::too_many_arguments)]
    unsafe fn lane_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; LANES],
        now: f64,
        xi: &Vector<D>,
        vi: &Vector<D>,
        sigma: f64,
        length: f64,
    ) -> [f64; LANES];

    /// The contact times of the first `n` slots of `lane` ([`Self::lane_times`]),
    /// `∞` in the slots past them: in chunks of the form's width, the
    /// slots past `n` up to the chunk's end holding bodies with no contact
    /// (the scanning particle itself), so the same times on every form.
    ///
    /// # Safety
    ///
    /// See [`Kernels`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn batch_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; MAX_NEIGHBOURS],
        n: usize,
        now: f64,
        xi: &Vector<D>,
        vi: &Vector<D>,
        sigma: f64,
        length: f64,
    ) -> [f64; MAX_NEIGHBOURS] {
        let mut times = [f64::INFINITY; MAX_NEIGHBOURS];
        for start in (0..n.div_ceil(LANES)).map(|c| c * LANES) {
            let eight: &[u32; LANES] = lane[start..start + LANES].try_into().unwrap();
            // SAFETY: the caller's contract.
            let t = unsafe { Self::lane_times::<D, MIN_IMAGE>(body, eight, now, xi, vi, sigma, length) };
            times[start..start + LANES].copy_from_slice(&t);
        }
        times
    }

    /// The earliest and the second earliest of `times` that come before
    /// `horizon`, as `(time, slot)`, ties to the lower slot: what `rank` of
    /// the scans gives taking the slots one by one in order.
    ///
    /// # Safety
    ///
    /// See [`Kernels`].
    unsafe fn earliest_two(times: &[f64; MAX_NEIGHBOURS], horizon: f64) -> [(f64, usize); 2];
}

/// Candidates of a cell scan gathered for [`Kernels::lane_times`] (which
/// finds each one's image from its position).
pub(crate) struct Batch {
    pub(crate) lane: [u32; MAX_NEIGHBOURS],
    pub(crate) len: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{minimum_image, pair_time_or_inf};
    use crate::types::{Body, LANES, NONE};
    use hardsoft_core::{SimdPath, Vector};

    /// Runs `check::<K>` for the kernels `K` of every path this CPU has.
    /// (Called from plain code the intrinsics run out of line: slower, the
    /// same bits.)
    macro_rules! on_every_path {
        ($check:ident) => {
            for path in SimdPath::available() {
                match path {
                    #[cfg(target_arch = "x86_64")]
                    SimdPath::Avx2 => $check::<Avx2>(path),
                    #[cfg(target_arch = "x86_64")]
                    SimdPath::Avx512 => $check::<Avx512>(path),
                    _ => $check::<Portable>(path),
                }
            }
        };
    }

    #[test]
    fn lane_times_are_the_pair_times_to_the_bit_on_every_path() {
        on_every_path!(lane_times_case);
    }

    fn lane_times_case<K: Kernels>(path: SimdPath) {
        {
            let mut u = crate::collision::uniform(13);
            let length = 4.0;
            let body: Vec<Body<3>> = (0..64)
                .map(|k| Body {
                    // Anywhere in the box, up to a box length off at their
                    // own clock (so that the minimum image matters).
                    x: Vector::<3>::from_fn(|_, _| 2.0 * length * u().abs()),
                    v: Vector::<3>::from_fn(|_, _| u()),
                    t: 0.3 * u(),
                    next: NONE,
                    cell: k,
                })
                .collect();
            let (now, sigma) = (0.25, 1.0);
            for round in 0..2000 {
                let i = round % 64;
                let b = &body[i];
                let (xi, vi) = (b.x + b.v * (now - b.t), b.v);
                let lane: [u32; LANES] = core::array::from_fn(|_| (32.0 * (u() + 1.0)) as u32);
                // SAFETY: `K` is a path this CPU has.
                let times = unsafe { K::lane_times::<3, true>(&body, &lane, now, &xi, &vi, sigma, length) };
                for l in 0..LANES {
                    let bj = &body[lane[l] as usize];
                    let r12 = (bj.x + bj.v * (now - bj.t) - xi).map(|r| minimum_image(r, 0.5 * length, length));
                    let t = now + pair_time_or_inf(&r12, &(bj.v - vi), sigma);
                    assert_eq!(times[l].to_bits(), t.to_bits(), "{path}: lane {l} of {lane:?} from {i}");
                }
                // Cells: the own position shifted towards the body's image,
                // as a scan shifting it per neighbour cell computes.
                // SAFETY: as above.
                let times = unsafe { K::lane_times::<3, false>(&body, &lane, now, &xi, &vi, sigma, length) };
                for l in 0..LANES {
                    let bj = &body[lane[l] as usize];
                    let xj = bj.x + bj.v * (now - bj.t);
                    let own = Vector::<3>::from_fn(|k, _| {
                        let r = xj[k] - xi[k];
                        let shift = if r > 0.5 * length {
                            -length
                        } else if r < -0.5 * length {
                            length
                        } else {
                            0.0
                        };
                        xi[k] - shift
                    });
                    let t = now + pair_time_or_inf(&(xj - own), &(bj.v - vi), sigma);
                    assert_eq!(times[l].to_bits(), t.to_bits(), "{path}: lane {l} of {lane:?} from {i}, shifted");
                }
            }
        }
    }

    #[test]
    fn batch_times_are_the_portable_ones_for_every_count() {
        on_every_path!(batch_times_case);
    }

    fn batch_times_case<K: Kernels>(path: SimdPath) {
        let mut u = crate::collision::uniform(29);
        let length = 5.0;
        let body: Vec<Body<2>> = (0..40)
            .map(|k| Body {
                x: Vector::<2>::from_fn(|_, _| length * u().abs()),
                v: Vector::<2>::from_fn(|_, _| u()),
                t: 0.1 * u(),
                next: NONE,
                cell: k,
            })
            .collect();
        for round in 0..3000 {
            let (i, n) = (round % 40, round % (MAX_NEIGHBOURS + 1));
            let b = &body[i];
            let (now, sigma) = (0.2, 1.0);
            let (xi, vi) = (b.x + b.v * (now - b.t), b.v);
            // Slots past `n` hold the particle itself, as lists and batches do.
            let lane: [u32; MAX_NEIGHBOURS] =
                core::array::from_fn(|l| if l < n { (20.0 * (u() + 1.0)) as u32 } else { i as u32 });
            // SAFETY: `K` is a path this CPU has; the portable one runs anywhere.
            let (got, want) = unsafe {
                (
                    K::batch_times::<2, true>(&body, &lane, n, now, &xi, &vi, sigma, length),
                    Portable::batch_times::<2, true>(&body, &lane, n, now, &xi, &vi, sigma, length),
                )
            };
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{path}: {n} slots from {i}");
            assert!(got[n..].iter().all(|t| *t == f64::INFINITY), "{path}: a slot past {n} has a time");
        }
    }

    #[test]
    fn earliest_two_is_ranking_in_order_on_every_path() {
        on_every_path!(earliest_two_case);
    }

    fn earliest_two_case<K: Kernels>(path: SimdPath) {
        {
            let mut u = crate::collision::uniform(17);
            for round in 0..20_000 {
                // Few distinct values, so that ties are common; some never,
                // some NaN, some beyond the horizon.
                let times: [f64; MAX_NEIGHBOURS] = core::array::from_fn(|_| match (8.0 * (u() + 1.0)) as u32 {
                    0 => f64::INFINITY,
                    1 if round % 7 == 0 => f64::NAN,
                    k => f64::from(k % 5) * 0.5 + 1.0,
                });
                let horizon = 1.0 + 2.5 * (u() + 1.0) / 2.0;
                // The reference (itself held to ranking one by one in
                // `scan.rs`).
                // SAFETY: the portable form runs anywhere.
                let expect = unsafe { Portable::earliest_two(&times, horizon) };
                // SAFETY: `K` is a path this CPU has.
                assert_eq!(unsafe { K::earliest_two(&times, horizon) }, expect, "{path}: {times:?} before {horizon}");
            }
        }
    }
}
