//! The portable form of the kernels: the reference the others are tested
//! against, and what a CPU without AVX2 (or another architecture) runs.

use super::{Frame, Kernels};
use crate::collision::{minimum_image, pair_times_or_inf};
use crate::types::{Body, LANES, MAX_NEIGHBOURS, NO_SLOT};

/// Scalar code, one lane after the other.
pub(crate) struct Portable;

impl Kernels for Portable {
    #[inline(always)]
    unsafe fn lane_times<const D: usize, const MIN_IMAGE: bool>(
        body: &[Body<D>],
        lane: &[u32; LANES],
        f: &Frame<D>,
    ) -> [f64; LANES] {
        let Frame { now, xi, vi, sigma, length, .. } = *f;
        let half = 0.5 * length;
        let mut r12 = [[0.0; LANES]; D];
        let mut v12 = [[0.0; LANES]; D];
        for l in 0..LANES {
            let bj = &body[lane[l] as usize];
            let dt = now - bj.t;
            for k in 0..D {
                let xj = bj.x[k] + bj.v[k] * dt;
                let r = xj - xi[k];
                r12[k][l] = if MIN_IMAGE {
                    minimum_image(r, half, length)
                } else {
                    let shift = if r > half {
                        -length
                    } else if r < -half {
                        length
                    } else {
                        0.0
                    };
                    xj - (xi[k] - shift)
                };
                v12[k][l] = bj.v[k] - vi[k];
            }
        }
        pair_times_or_inf(&r12, &v12, sigma).map(|t| now + t)
    }

    #[inline(always)]
    unsafe fn earliest_two(times: &[f64; MAX_NEIGHBOURS], horizon: f64) -> [(f64, usize); 2] {
        let mut out = [(horizon, NO_SLOT); 2];
        for (k, &t) in times.iter().enumerate() {
            if t < out[1].0 {
                if t < out[0].0 {
                    out[1] = out[0];
                    out[0] = (t, k);
                } else {
                    out[1] = (t, k);
                }
            }
        }
        out
    }
}
