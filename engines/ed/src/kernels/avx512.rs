//! The kernels in AVX-512 registers, eight lanes: the same operations in
//! the same order as the portable form, so the same bits.

use super::{lanes, Frame, Kernels};
use crate::types::{Body, LANES, MAX_NEIGHBOURS, NO_SLOT};
use core::arch::x86_64::*;

/// AVX-512F (run only where the CPU has it, from code compiled for it).
pub(crate) struct Avx512;

impl Kernels for Avx512 {
    /// [`Portable::lane_times`](super::Portable) in
    /// AVX-512 registers: eight bodies gathered per field, then
    /// [`lanes::pair_times`], the operations of the AVX2 form in the same
    /// order (IEEE arithmetic is exact per lane, and Rust fuses nothing),
    /// so the same times to the bit.
    #[inline(always)]
    unsafe fn lane_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; LANES],
        f: &Frame<D>,
    ) -> [f64; LANES] {
        assert!(lane.iter().all(|&j| (j as usize) < body.len()));
        let mut out = [0.0; LANES];
        // SAFETY: the CPU has AVX-512F and the caller is compiled for it (the
        // contract of `Kernels`), and every index was just checked against the
        // bodies (the gathers read them).
        unsafe {
            const { assert!(LANES == 8 && core::mem::size_of::<Body<D>>() == 64) };
            let base = body.as_ptr().cast::<f64>();
            // Bodies are 64 bytes = 8 doubles apart.
            let idx = _mm256_slli_epi32::<3>(_mm256_loadu_si256(lane.as_ptr().cast()));
            // (No closure calls an intrinsic: a closure is a function of its
            // own, built without AVX-512, and would call it out of line.)
            let field = |offset: usize| -> *const f64 { base.add(offset / 8) };
            let x0 = core::mem::offset_of!(Body<D>, x);
            let v0 = core::mem::offset_of!(Body<D>, v);
            let t = _mm512_i32gather_pd::<8>(idx, field(core::mem::offset_of!(Body<D>, t)));
            let zero = _mm512_setzero_pd();
            let (mut x, mut v) = ([zero; D], [zero; D]);
            for k in 0..D {
                x[k] = _mm512_i32gather_pd::<8>(idx, field(x0 + 8 * k));
                v[k] = _mm512_i32gather_pd::<8>(idx, field(v0 + 8 * k));
            }
            let times = lanes::pair_times::<__m512d, D, MIN_IMAGE>(x, v, t, f);
            _mm512_storeu_pd(out.as_mut_ptr(), times);
        }
        out
    }

    /// [`Portable::earliest_two`](super::Portable) as
    /// two minimum reductions over four AVX-512 registers and a compare for the lowest slot holding each minimum: no
    /// branch per slot. The same result: the minimum of the times is one value
    /// however it is reduced, and the lowest slot holding it is the one a
    /// strict `<` scan in order keeps.
    #[inline(always)]
    unsafe fn earliest_two(times: &[f64; MAX_NEIGHBOURS], horizon: f64) -> [(f64, usize); 2] {
        const { assert!(MAX_NEIGHBOURS == 32) };
        // SAFETY: as in `lane_times`; the four loads read the 32 slots of
        // `times`.
        unsafe {
            let (h, never) = (_mm512_set1_pd(horizon), _mm512_set1_pd(f64::INFINITY));
            // Not before the horizon (or NaN) counts as never.
            let mut v = [never; 4];
            for (q, v) in v.iter_mut().enumerate() {
                let t = _mm512_loadu_pd(times.as_ptr().add(8 * q));
                *v = _mm512_mask_mov_pd(never, _mm512_cmp_pd_mask::<_CMP_LT_OQ>(t, h), t);
            }
            let mut out = [(horizon, NO_SLOT); 2];
            let mut keep = u32::MAX;
            for slot in &mut out {
                let mut w = [never; 4];
                for (q, (w, v)) in w.iter_mut().zip(&v).enumerate() {
                    *w = _mm512_mask_mov_pd(never, (keep >> (8 * q)) as u8, *v);
                }
                let m = _mm512_reduce_min_pd(_mm512_min_pd(_mm512_min_pd(w[0], w[1]), _mm512_min_pd(w[2], w[3])));
                // Every time kept is below the horizon: ∞ means none is left.
                if m == f64::INFINITY {
                    break;
                }
                let mut at = 0u32;
                for (q, w) in w.iter().enumerate() {
                    at |= u32::from(_mm512_cmp_pd_mask::<_CMP_EQ_OQ>(*w, _mm512_set1_pd(m))) << (8 * q);
                }
                let k = at.trailing_zeros() as usize;
                // The slot's own value (the minimum compares equal to it).
                *slot = (times[k], k);
                keep &= !(1 << k);
            }
            out
        }
    }
}
