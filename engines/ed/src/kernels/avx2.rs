//! The kernels in AVX2 registers, two registers of four lanes for the
//! eight bodies: the same operations in the same order as the portable
//! form, so the same bits (no fused multiply-add: Rust fuses nothing).

use super::{lanes, Frame, Kernels};
use crate::types::{Body, LANES, MAX_NEIGHBOURS, NO_SLOT};
use core::arch::x86_64::*;

/// AVX2 (run only where the CPU has it, from code compiled for it).
pub(crate) struct Avx2;

/// Four lanes of [`Portable::lane_times`](super::Portable) for the bodies
/// at `rows` ([`lanes::pair_times`] on their columns). The bodies' leading doubles are read as rows, two at a time
/// (two 16-byte loads per pair of bodies into one register), and turned
/// into columns by unpacking: `x_k` is column `k`, `v_k` column `D + k`,
/// `t` column `2D` (the layout of `Body`). On Zen 3 this is faster than
/// one gather per field (seven gathers of four in 3D).
///
/// # Safety
///
/// AVX2 as for [`Kernels`]; every row points at a body.
#[inline(always)]
unsafe fn four<const D: usize, const MIN_IMAGE: bool>(rows: [*const f64; 4], f: &Frame<D>) -> __m256d {
    const {
        assert!(core::mem::offset_of!(Body<D>, x) == 0);
        assert!(core::mem::offset_of!(Body<D>, v) == 8 * D);
        assert!(core::mem::offset_of!(Body<D>, t) == 16 * D);
    };
    // SAFETY: the caller's contract; each body holds 8 doubles' worth of
    // bytes (64), and the columns read are the first 2D + 2 ≤ 8.
    unsafe {
        let zero = _mm256_setzero_pd();
        let mut col = [zero; 8];
        for q in 0..=D {
            // Lanes 0, 2 in one register and 1, 3 in the other: unpacking
            // gives the columns in lane order 0, 1, 2, 3.
            let (even, odd) = (two_rows(rows[0], rows[2], 2 * q), two_rows(rows[1], rows[3], 2 * q));
            col[2 * q] = _mm256_unpacklo_pd(even, odd);
            col[2 * q + 1] = _mm256_unpackhi_pd(even, odd);
        }
        let (mut x, mut v) = ([zero; D], [zero; D]);
        for k in 0..D {
            (x[k], v[k]) = (col[k], col[D + k]);
        }
        lanes::pair_times::<__m256d, D, MIN_IMAGE>(x, v, col[2 * D], f)
    }
}

/// Doubles `at` and `at + 1` of the rows `a` (low half) and `b` (high).
/// A function, not a closure, so that it inlines into AVX2 code.
///
/// # Safety
///
/// AVX2; both rows hold `at + 2` doubles.
#[inline(always)]
unsafe fn two_rows(a: *const f64, b: *const f64, at: usize) -> __m256d {
    // SAFETY: the caller's contract.
    unsafe { _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(a.add(at))), _mm_loadu_pd(b.add(at))) }
}

/// The times of the first `4 quads` slots of `lane`, stored from `out`.
///
/// # Safety
///
/// AVX2 as for [`Kernels`]; `lane` has `4 quads` slots, each indexing a
/// body, and `out` room for `4 quads` doubles.
#[inline(always)]
unsafe fn quads<const D: usize, const MIN_IMAGE: bool>(
    body: &[Body<D>],
    lane: &[u32],
    quads: usize,
    f: &Frame<D>,
    out: *mut f64,
) {
    const { assert!(core::mem::size_of::<Body<D>>() == 64) };
    let base = body.as_ptr();
    for q in 0..quads {
        // SAFETY: the caller's contract.
        unsafe {
            let row = |l: usize| base.add(lane[4 * q + l] as usize).cast::<f64>();
            let t = four::<D, MIN_IMAGE>([row(0), row(1), row(2), row(3)], f);
            _mm256_storeu_pd(out.add(4 * q), t);
        }
    }
}

impl Kernels for Avx2 {
    #[inline(always)]
    unsafe fn lane_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; LANES],
        f: &Frame<D>,
    ) -> [f64; LANES] {
        assert!(lane.iter().all(|&j| (j as usize) < body.len()));
        let mut out = [0.0; LANES];
        // SAFETY: the CPU has AVX2 and the caller is compiled for it (the
        // contract of `Kernels`); every index was just checked.
        unsafe { quads::<D, MIN_IMAGE>(body, lane, LANES / 4, f, out.as_mut_ptr()) };
        out
    }

    /// Four slots at a time, so that at most three lanes past `n` are
    /// timed (eight-slot chunks waste up to seven of a list's ~16).
    #[inline(always)]
    unsafe fn batch_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; MAX_NEIGHBOURS],
        n: usize,
        f: &Frame<D>,
    ) -> [f64; MAX_NEIGHBOURS] {
        // All 32 slots (those past `n` hold valid indices too): a fixed-size
        // maximum the compiler vectorizes, no branch per slot.
        assert!((lane.iter().fold(0, |m, &j| m.max(j)) as usize) < body.len());
        let mut times = [f64::INFINITY; MAX_NEIGHBOURS];
        // SAFETY: as in `lane_times`.
        unsafe { quads::<D, MIN_IMAGE>(body, lane, n.div_ceil(4), f, times.as_mut_ptr()) };
        times
    }

    /// [`Portable::earliest_two`](super::Portable) as two minimum
    /// reductions over eight registers and a compare for the lowest slot
    /// holding each minimum: no branch per slot (see the AVX-512 form).
    #[inline(always)]
    unsafe fn earliest_two(times: &[f64; MAX_NEIGHBOURS], horizon: f64) -> [(f64, usize); 2] {
        const { assert!(MAX_NEIGHBOURS == 32) };
        // SAFETY: as in `lane_times`; the eight loads read the 32 slots of
        // `times`.
        unsafe {
            let (h, never) = (_mm256_set1_pd(horizon), _mm256_set1_pd(f64::INFINITY));
            // Not before the horizon (or NaN) counts as never.
            let mut w = [never; 8];
            for (q, w) in w.iter_mut().enumerate() {
                let t = _mm256_loadu_pd(times.as_ptr().add(4 * q));
                *w = _mm256_blendv_pd(never, t, _mm256_cmp_pd::<_CMP_LT_OQ>(t, h));
            }
            let lanes = _mm256_set_epi64x(3, 2, 1, 0);
            let mut out = [(horizon, NO_SLOT); 2];
            for slot in &mut out {
                let m4 = _mm256_min_pd(
                    _mm256_min_pd(_mm256_min_pd(w[0], w[1]), _mm256_min_pd(w[2], w[3])),
                    _mm256_min_pd(_mm256_min_pd(w[4], w[5]), _mm256_min_pd(w[6], w[7])),
                );
                let m2 = _mm_min_pd(_mm256_castpd256_pd128(m4), _mm256_extractf128_pd::<1>(m4));
                let m = _mm_cvtsd_f64(_mm_min_sd(m2, _mm_unpackhi_pd(m2, m2)));
                // Every time kept is below the horizon: ∞ means none is left.
                if m == f64::INFINITY {
                    break;
                }
                let mv = _mm256_set1_pd(m);
                let mut at = 0u32;
                for (q, w) in w.iter().enumerate() {
                    at |= (_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(*w, mv)) as u32) << (4 * q);
                }
                let k = at.trailing_zeros() as usize;
                // The slot's own value (the minimum compares equal to it).
                *slot = (times[k], k);
                // Slot k is taken: never for the second round.
                let this = _mm256_castsi256_pd(_mm256_cmpeq_epi64(lanes, _mm256_set1_epi64x((k % 4) as i64)));
                w[k / 4] = _mm256_blendv_pd(w[k / 4], never, this);
            }
            out
        }
    }
}
