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
#[cfg(target_arch = "x86_64")]
mod lanes;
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
    /// The contact times (absolute, `∞` for none) of the scanning particle
    /// (at `f.xi` at `f.now`, with velocity `f.vi`) with the `LANES` bodies
    /// `lane`: each body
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
    unsafe fn lane_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; LANES],
        f: &Frame<D>,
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
    unsafe fn batch_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; MAX_NEIGHBOURS],
        n: usize,
        f: &Frame<D>,
    ) -> [f64; MAX_NEIGHBOURS] {
        let mut times = [f64::INFINITY; MAX_NEIGHBOURS];
        for start in (0..n.div_ceil(LANES)).map(|c| c * LANES) {
            let eight: &[u32; LANES] = lane[start..start + LANES].try_into().unwrap();
            // SAFETY: the caller's contract.
            let t = unsafe { Self::lane_times::<D, MIN_IMAGE>(body, eight, f) };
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

/// What a scan times its candidates from: the particle `i` at `xi` with
/// velocity `vi` at time `now`, contact at distance `sigma`, in a box of
/// side `length`.
#[derive(Clone, Copy)]
pub(crate) struct Frame<const D: usize> {
    pub(crate) i: u32,
    pub(crate) now: f64,
    pub(crate) xi: Vector<D>,
    pub(crate) vi: Vector<D>,
    pub(crate) sigma: f64,
    pub(crate) length: f64,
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
    use crate::scan::rank;
    use crate::types::{Body, Pending, LANES, NONE, NO_EVENT, NO_SLOT};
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

    /// `n` bodies anywhere in `[0, spread)` per axis, velocities in
    /// `(−1, 1)`, each at its own clock in `(−clock, clock)`.
    fn bodies<const D: usize>(u: &mut impl FnMut() -> f64, n: usize, spread: f64, clock: f64) -> Vec<Body<D>> {
        (0..n)
            .map(|k| Body {
                x: Vector::<D>::from_fn(|_, _| spread * u().abs()),
                v: Vector::<D>::from_fn(|_, _| u()),
                t: clock * u(),
                next: NONE,
                cell: k as u32,
            })
            .collect()
    }

    /// The scanning particle `i` of `body` at `now`.
    fn frame<const D: usize>(body: &[Body<D>], i: usize, now: f64, length: f64) -> Frame<D> {
        let b = &body[i];
        Frame { i: i as u32, now, xi: b.x + b.v * (now - b.t), vi: b.v, sigma: 1.0, length }
    }

    #[test]
    fn lane_times_are_the_pair_times_to_the_bit_on_every_path() {
        on_every_path!(lane_times_case);
    }

    fn lane_times_case<K: Kernels>(path: SimdPath) {
        let mut u = crate::collision::uniform(13);
        let length = 4.0;
        // Up to a box length off at their own clock, so that the minimum
        // image matters.
        let body = bodies::<3>(&mut u, 64, 2.0 * length, 0.3);
        for round in 0..2000 {
            let i = round % 64;
            let f = frame(&body, i, 0.25, length);
            let lane: [u32; LANES] = core::array::from_fn(|_| (32.0 * (u() + 1.0)) as u32);
            // SAFETY: `K` is a path this CPU has.
            let (folded, shifted) =
                unsafe { (K::lane_times::<3, true>(&body, &lane, &f), K::lane_times::<3, false>(&body, &lane, &f)) };
            for l in 0..LANES {
                let bj = &body[lane[l] as usize];
                let xj = bj.x + bj.v * (f.now - bj.t);
                let r12 = (xj - f.xi).map(|r| minimum_image(r, 0.5 * length, length));
                let t = f.now + pair_time_or_inf(&r12, &(bj.v - f.vi), f.sigma);
                assert_eq!(folded[l].to_bits(), t.to_bits(), "{path}: lane {l} of {lane:?} from {i}");
                // Cells: the own position shifted towards the body's image,
                // as a scan shifting it per neighbour cell computes.
                let own = Vector::<3>::from_fn(|k, _| {
                    let r = xj[k] - f.xi[k];
                    let shift = if r > 0.5 * length {
                        -length
                    } else if r < -0.5 * length {
                        length
                    } else {
                        0.0
                    };
                    f.xi[k] - shift
                });
                let t = f.now + pair_time_or_inf(&(xj - own), &(bj.v - f.vi), f.sigma);
                assert_eq!(shifted[l].to_bits(), t.to_bits(), "{path}: lane {l} of {lane:?} from {i}, shifted");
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
        let body = bodies::<2>(&mut u, 40, length, 0.1);
        for round in 0..3000 {
            let (i, n) = (round % 40, round % (MAX_NEIGHBOURS + 1));
            let f = frame(&body, i, 0.2, length);
            // Slots past `n` hold the particle itself, as lists and batches do.
            let lane: [u32; MAX_NEIGHBOURS] =
                core::array::from_fn(|l| if l < n { (20.0 * (u() + 1.0)) as u32 } else { i as u32 });
            // SAFETY: `K` is a path this CPU has; the portable one runs anywhere.
            let (got, want) = unsafe {
                (K::batch_times::<2, true>(&body, &lane, n, &f), Portable::batch_times::<2, true>(&body, &lane, n, &f))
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
        let mut u = crate::collision::uniform(17);
        let stamp = vec![0u32; MAX_NEIGHBOURS];
        for round in 0..20_000 {
            // Few distinct values, so that ties are common; some never,
            // some NaN, some beyond the horizon.
            let times: [f64; MAX_NEIGHBOURS] = core::array::from_fn(|_| match (8.0 * (u() + 1.0)) as u32 {
                0 => f64::INFINITY,
                1 if round % 7 == 0 => f64::NAN,
                k => f64::from(k % 5) * 0.5 + 1.0,
            });
            let horizon = 1.0 + 2.5 * (u() + 1.0) / 2.0;
            // The reference: the scans' `rank`, one slot after the other.
            let (mut first, mut second) =
                (Pending { time: horizon, ..NO_EVENT }, Pending { time: horizon, ..NO_EVENT });
            for (k, &t) in times.iter().enumerate() {
                rank(&mut first, &mut second, t, k as u32, &stamp);
            }
            let slot = |p: Pending| if p.partner == NONE { NO_SLOT } else { p.partner as usize };
            let expect = [(first.time, slot(first)), (second.time, slot(second))];
            // SAFETY: `K` is a path this CPU has.
            assert_eq!(unsafe { K::earliest_two(&times, horizon) }, expect, "{path}: {times:?} before {horizon}");
        }
    }
}
