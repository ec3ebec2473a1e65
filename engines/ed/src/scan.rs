//! The scans that predict a particle's next collisions: over the
//! neighbour cells, over its neighbour list, or over a one-cell box. The
//! cell and list scans are compiled once per SIMD path, each inside a
//! function built for that path's instructions, and [`EdEngine::scan`]
//! calls the one of the engine's path (one predictable branch per scan).

use crate::collision::{minimum_image, pair_time, pair_time_within};
#[cfg(target_arch = "x86_64")]
use crate::kernels::{Avx2, Avx512};
use crate::kernels::{Batch, Frame, Kernels, Portable};
use crate::state::{EdEngine, Strategy};
use crate::types::{Body, Events, Pending, MAX_NEIGHBOURS, NONE, NO_SLOT};
use hardsoft_core::SimdPath;

impl<const D: usize> EdEngine<D> {
    /// Looks for the earliest collision of `i` with the particles of the
    /// neighbour cells (all `3^D`, or only the slab entered along `entered`
    /// after a crossing), from the current time; keeps the best in `i`'s
    /// slot (`exit` bounds it with lists: the shell exit).
    pub(crate) fn scan(&mut self, i: usize, entered: Option<usize>, exit: f64) {
        match self.simd {
            // SAFETY: the engine's path is one the CPU has (checked when it
            // was chosen, `SimdPath::chosen` / `set_simd`).
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 => unsafe { self.scan_avx512(i, entered, exit) },
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 => unsafe { self.scan_avx2(i, entered, exit) },
            _ => self.scan_with::<Portable>(i, entered, exit),
        }
    }

    /// [`Self::scan`] compiled for AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2")]
    fn scan_avx512(&mut self, i: usize, entered: Option<usize>, exit: f64) {
        self.scan_with::<Avx512>(i, entered, exit);
    }

    /// [`Self::scan`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn scan_avx2(&mut self, i: usize, entered: Option<usize>, exit: f64) {
        self.scan_with::<Avx2>(i, entered, exit);
    }

    /// [`Self::scan`] with the kernels `K`, inlined into the caller (so
    /// into code compiled for `K`'s instructions).
    #[inline(always)]
    fn scan_with<K: Kernels>(&mut self, i: usize, entered: Option<usize>, exit: f64) {
        if self.strategy == Strategy::NeighbourLists {
            return self.scan_list::<K>(i, exit);
        }
        if self.ncell == 1 {
            return self.scan_box(i);
        }
        self.scan_cells::<K>(i, entered);
    }

    /// [`Self::scan`] over the neighbour cells.
    #[inline(always)]
    fn scan_cells<K: Kernels>(&mut self, i: usize, entered: Option<usize>) {
        let now = self.time;
        let xi = self.position_at(i, now);
        let vi = self.body[i].v;
        let sigma = self.sigma_at(now);
        let growth = self.growth;
        let length = self.length;
        let mut axis = self.neighbour_axes(self.body[i].cell as usize);
        let mut width = [3usize; D];
        // After a crossing only the newly entered layer of cells is new.
        if let Some(dir) = entered {
            let k = dir / 2;
            let [below, _, above] = axis[k];
            axis[k][0] = if dir % 2 == 1 { above } else { below };
            width[k] = 1;
        }
        let Events([mut first, mut second]) = self.events[i];
        let (body, head, stamp) = (&self.body, &self.head, &self.stamp);
        // Without growth the cells' members are gathered (the own cell's
        // `i` too: at its own position it has no contact) and timed in
        // batches of up to 32 (see `scan_list`); while compressing, one by
        // one with the growing diameter.
        let mut batch = Batch { lane: [i as u32; MAX_NEIGHBOURS], len: 0 };
        let frame = Frame { i: i as u32, now, xi, vi, sigma, length };
        // Own position shifted to each neighbour cell's image; in 2D the
        // third axis is a single layer. All heads are read first, without a
        // branch (independent loads that overlap), then only the occupied
        // cells are walked.
        let (zs, nz) = match axis.get(2) {
            Some(z) => (*z, width[2]),
            None => ([(0, 0.0); 3], 1),
        };
        let mut heads = [NONE; 27];
        let mut shifted = [xi; 27];
        let mut m = 0;
        for &(cz, sz) in &zs[..nz] {
            for &(cy, sy) in &axis[1][..width[1]] {
                for &(cx, sx) in &axis[0][..width[0]] {
                    let xs = &mut shifted[m];
                    xs[0] -= sx;
                    xs[1] -= sy;
                    if D == 3 {
                        xs[D - 1] -= sz;
                    }
                    heads[m] = head[cx + cy + cz];
                    m += 1;
                }
            }
        }
        let mut occupied = 0u32;
        for (k, &h) in heads.iter().enumerate() {
            occupied |= u32::from(h != NONE) << k;
        }
        while occupied != 0 {
            let k = occupied.trailing_zeros() as usize;
            occupied &= occupied - 1;
            let (mut j, xs) = (heads[k], shifted[k]);
            while j != NONE {
                let (j0, ju) = (j, j as usize);
                let bj = &body[ju];
                j = bj.next;
                if growth == 0.0 {
                    batch.lane[batch.len] = j0;
                    batch.len += 1;
                    if batch.len == MAX_NEIGHBOURS {
                        flush::<K, D>(&mut batch, &frame, body, stamp, &mut first, &mut second);
                    }
                    continue;
                }
                if ju == i {
                    continue;
                }
                let r12 = bj.x + bj.v * (now - bj.t) - xs;
                let v12 = bj.v - vi;
                if let Some(dt) = pair_time_within(&r12, &v12, sigma, growth, second.time - now) {
                    rank(&mut first, &mut second, now + dt, j0, stamp);
                }
            }
        }
        if batch.len > 0 {
            flush::<K, D>(&mut batch, &frame, body, stamp, &mut first, &mut second);
        }
        self.events[i] = Events([first, second]);
    }

    /// [`Self::scan`] with lists: the list members, collisions before the
    /// shell exit only. Eight members at a time, branch-free (see
    /// [`pair_times_or_inf`](crate::collision::pair_times_or_inf)); only
    /// the few lanes sooner than the runner-up are ranked, in list order,
    /// so the result is that of ranking every member one by one.
    #[inline(always)]
    fn scan_list<K: Kernels>(&mut self, i: usize, exit: f64) {
        let now = self.time;
        let xi = self.position_at(i, now);
        let vi = self.body[i].v;
        let sigma = self.sigma_at(now);
        let length = self.length;
        // Only collisions before the shell exit count.
        let exit = Pending { time: exit, partner: NONE, stamp: 0 };
        let (list, n) = (&self.lists[i].members, self.lists[i].len as usize);
        // All members' times first, then the two earliest: no branch
        // between the chunks, so they overlap in the pipeline.
        // Slots past the end read `i` itself (r12 = 0: no contact).
        // SAFETY: `K` is the engine's path (see `scan`).
        let frame = Frame { i: i as u32, now, xi, vi, sigma, length };
        let times = unsafe { K::batch_times::<D, true>(&self.body, list, n, &frame) };
        let pending = |(t, l): (f64, usize)| match l {
            NO_SLOT => exit,
            l => Pending { time: t, partner: list[l], stamp: self.stamp[list[l] as usize] },
        };
        // SAFETY: as above.
        let [first, second] = unsafe { K::earliest_two(&times, exit.time) };
        self.events[i] = Events([pending(first), pending(second)]);
    }

    /// [`Self::scan`] for a box that is one cell: every particle, at the
    /// `3^D` images around the minimum image (see `cell_exit`).
    fn scan_box(&mut self, i: usize) {
        let now = self.time;
        let xi = self.position_at(i, now);
        let vi = self.body[i].v;
        let sigma = self.sigma_at(now);
        let Events([mut first, mut second]) = self.events[i];
        let (half, length) = (0.5 * self.length, self.length);
        let mut j = self.head[0];
        while j != NONE {
            let ju = j as usize;
            let bj = &self.body[ju];
            j = bj.next;
            if ju == i {
                continue;
            }
            let mut r12 = bj.x + bj.v * (now - bj.t) - xi;
            for k in 0..D {
                r12[k] = minimum_image(r12[k], half, length);
            }
            let v12 = bj.v - vi;
            // A pair may touch at two images; keep its earliest only.
            let t = self
                .images
                .iter()
                .filter_map(|shift| pair_time(&(r12 + shift), &v12, sigma, self.growth))
                .fold(f64::INFINITY, f64::min);
            rank(&mut first, &mut second, now + t, ju as u32, &self.stamp);
        }
        self.events[i] = Events([first, second]);
    }
}

/// Times a cell scan's batch and ranks it after the events so far, then
/// empties it. A function, not a closure, so that it inlines into the
/// scan compiled for `K`'s instructions (a closure is a function of its
/// own, built without them).
#[inline(always)]
fn flush<K: Kernels, const D: usize>(
    batch: &mut Batch,
    f: &Frame<D>,
    body: &[Body<D>],
    stamp: &[u32],
    first: &mut Pending,
    second: &mut Pending,
) {
    // SAFETY: `K` is the engine's path (see `EdEngine::scan`).
    let times = unsafe { K::batch_times::<D, false>(body, &batch.lane, batch.len, f) };
    // SAFETY: as above.
    let found = unsafe { K::earliest_two(&times, second.time) };
    let pending = |(t, l): (f64, usize)| {
        let j = batch.lane[l];
        Pending { time: t, partner: j, stamp: stamp[j as usize] }
    };
    // The batch comes after the events so far: at a tie they stay.
    match found {
        [(_, NO_SLOT), _] => {}
        [a, b] if a.0 < first.time => {
            *second = if b.1 != NO_SLOT && b.0 < first.time { pending(b) } else { *first };
            *first = pending(a);
        }
        [a, _] => *second = pending(a),
    }
    // Empty again: every lane `i` itself (no contact), so that the lanes
    // past the count need no filling.
    *batch = Batch { lane: [f.i; MAX_NEIGHBOURS], len: 0 };
}

/// Keeps the two earliest collisions of a scan. The partner is not told: if
/// the pair's time comes first, this particle's event carries the
/// collision; if the partner collides before, its stamp makes the event
/// stale. (Telling it costs a queue update and one more stale event.)
#[inline(always)]
pub(crate) fn rank(first: &mut Pending, second: &mut Pending, t: f64, j: u32, stamp: &[u32]) {
    if t < second.time {
        let p = Pending { time: t, partner: j, stamp: stamp[j as usize] };
        if t < first.time {
            *second = *first;
            *first = p;
        } else {
            *second = p;
        }
    }
}
