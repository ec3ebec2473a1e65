//! The pair-time formula once, over a register of f64 lanes: the AVX2
//! (four lanes) and AVX-512 (eight lanes) kernels differ only in how they
//! load the bodies' columns and in the intrinsics behind [`Lanes`], so the
//! arithmetic that the AVX2 kernel tests check bit for bit against the
//! portable form is the arithmetic the AVX-512 form runs too.

use super::Frame;
use crate::collision::ROUND_OFF_APPROACH;
use core::arch::x86_64::*;

/// A register of f64 lanes and its lane masks: the operations of
/// [`pair_times_or_inf`](crate::collision::pair_times_or_inf), lane by
/// lane, each one IEEE operation (no fused multiply-add), so every form
/// gives the portable form's bits.
///
/// # Safety
///
/// The methods run only on a CPU with the form's instructions, inlined
/// into code compiled for them (see [`Kernels`](super::Kernels)).
pub(crate) trait Lanes: Copy {
    type Mask: Copy;
    unsafe fn splat(x: f64) -> Self;
    unsafe fn add(self, o: Self) -> Self;
    unsafe fn sub(self, o: Self) -> Self;
    unsafe fn mul(self, o: Self) -> Self;
    unsafe fn div(self, o: Self) -> Self;
    unsafe fn sqrt(self) -> Self;
    /// `max(self, o)`, `o` where either is NaN (as `maxpd`, and as
    /// `f64::max` for `o = 0`).
    unsafe fn max(self, o: Self) -> Self;
    /// The lanes where `self P o` (`P` an ordered `_CMP_*_OQ`: false
    /// where either is NaN).
    unsafe fn cmp<const P: i32>(self, o: Self) -> Self::Mask;
    unsafe fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    unsafe fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` in the lanes of `m`, `b` in the others.
    unsafe fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `self` in the lanes of `m`, 0 in the others.
    unsafe fn only(self, m: Self::Mask) -> Self;
}

/// The contact times (absolute, `∞` for none) of the scanning particle of
/// `f` with the bodies whose columns are `x`, `v` (per axis) and `t` (their
/// clocks): each body moved to now, the separation at the nearest image
/// (see [`Kernels::lane_times`](super::Kernels::lane_times) for
/// `MIN_IMAGE`), then the root of Eq. (1)'s contact condition in the
/// portable form's order of operations.
///
/// # Safety
///
/// See [`Lanes`].
#[inline(always)]
pub(crate) unsafe fn pair_times<L: Lanes, const D: usize, const MIN_IMAGE: bool>(
    x: [L; D],
    v: [L; D],
    t: L,
    f: &Frame<D>,
) -> L {
    let Frame { now, xi, vi, sigma, length, .. } = *f;
    // SAFETY: the caller's contract.
    unsafe {
        let half = 0.5 * length;
        let now = L::splat(now);
        let zero = L::splat(0.0);
        let dt = now.sub(t);
        let lengths = L::splat(length);
        let (mut b, mut r2, mut v2) = (zero, zero, zero);
        for k in 0..D {
            let xj = x[k].add(v[k].mul(dt));
            let own = L::splat(xi[k]);
            let r = xj.sub(own);
            let below = r.cmp::<_CMP_LT_OQ>(L::splat(-half));
            let above = r.cmp::<_CMP_GT_OQ>(L::splat(half));
            let r = if MIN_IMAGE {
                // minimum_image: (r + (L if r < −L/2)) − (L if r > L/2).
                r.add(lengths.only(below)).sub(lengths.only(above))
            } else {
                // x_j − (x_i − s), s = −L above, +L below, else 0.
                let shift = L::select(above, L::splat(-length), lengths.only(below));
                xj.sub(own.sub(shift))
            };
            let w = v[k].sub(L::splat(vi[k]));
            // Left to right from the first term, as pair_times_or_inf sums.
            if k == 0 {
                (b, r2, v2) = (r.mul(w), r.mul(r), w.mul(w));
            } else {
                b = b.add(r.mul(w));
                r2 = r2.add(r.mul(r));
                v2 = v2.add(w.mul(w));
            }
        }
        let c = r2.sub(L::splat(sigma * sigma));
        let bb = b.mul(b);
        let disc = bb.sub(v2.mul(c));
        let approaching =
            L::and(b.cmp::<_CMP_LT_OQ>(zero), bb.cmp::<_CMP_GE_OQ>(L::splat(ROUND_OFF_APPROACH).mul(r2).mul(v2)));
        let touching = c.cmp::<_CMP_LE_OQ>(zero);
        // max(disc, 0) is 0 for NaN (the second operand), as f64::max.
        let root = disc.max(zero).sqrt();
        let t = L::select(touching, zero, c.div(root.sub(b)));
        let meets = L::and(approaching, L::or(touching, disc.cmp::<_CMP_GE_OQ>(zero)));
        now.add(L::select(meets, t, L::splat(f64::INFINITY)))
    }
}

/// Writes the [`Lanes`] of a register type from its intrinsics.
macro_rules! impl_lanes {
    ($reg:ty, $mask:ty, splat: $set1:ident, sqrt: $sqrt:ident, binary: { $($op:ident: $intr:ident),* },
     cmp: $cmp:ident,
     and: |$ma:ident, $mb:ident| $and:expr,
     or: |$oa:ident, $ob:ident| $or:expr,
     select: |$m:ident, $x:ident, $y:ident| $select:expr,
     only: |$r:ident, $k:ident| $only:expr) => {
        impl Lanes for $reg {
            type Mask = $mask;
            #[inline(always)]
            unsafe fn splat(x: f64) -> Self {
                unsafe { $set1(x) }
            }
            #[inline(always)]
            unsafe fn sqrt(self) -> Self {
                unsafe { $sqrt(self) }
            }
            $(
                #[inline(always)]
                unsafe fn $op(self, o: Self) -> Self {
                    unsafe { $intr(self, o) }
                }
            )*
            #[inline(always)]
            unsafe fn cmp<const P: i32>(self, o: Self) -> $mask {
                unsafe { $cmp::<P>(self, o) }
            }
            // (AVX-512 masks are integers: `&` and `|` need no `unsafe`.)
            #[inline(always)]
            #[allow(unused_unsafe)]
            unsafe fn and($ma: $mask, $mb: $mask) -> $mask {
                unsafe { $and }
            }
            #[inline(always)]
            #[allow(unused_unsafe)]
            unsafe fn or($oa: $mask, $ob: $mask) -> $mask {
                unsafe { $or }
            }
            #[inline(always)]
            unsafe fn select($m: $mask, $x: Self, $y: Self) -> Self {
                unsafe { $select }
            }
            #[inline(always)]
            unsafe fn only(self, $k: $mask) -> Self {
                let $r = self;
                unsafe { $only }
            }
        }
    };
}

impl_lanes!(__m256d, __m256d, splat: _mm256_set1_pd, sqrt: _mm256_sqrt_pd,
    binary: { add: _mm256_add_pd, sub: _mm256_sub_pd, mul: _mm256_mul_pd, div: _mm256_div_pd, max: _mm256_max_pd },
    cmp: _mm256_cmp_pd,
    and: |a, b| _mm256_and_pd(a, b),
    or: |a, b| _mm256_or_pd(a, b),
    // blendv takes its second operand where the mask is set.
    select: |m, x, y| _mm256_blendv_pd(y, x, m),
    only: |r, m| _mm256_and_pd(m, r));

impl_lanes!(__m512d, __mmask8, splat: _mm512_set1_pd, sqrt: _mm512_sqrt_pd,
    binary: { add: _mm512_add_pd, sub: _mm512_sub_pd, mul: _mm512_mul_pd, div: _mm512_div_pd, max: _mm512_max_pd },
    cmp: _mm512_cmp_pd_mask,
    and: |a, b| a & b,
    or: |a, b| a | b,
    select: |m, x, y| _mm512_mask_mov_pd(y, m, x),
    only: |r, m| _mm512_maskz_mov_pd(m, r));
