//! Threads: the drift, the contact search and the wrap before a list build
//! run over blocks of fixed size (particles, pairs), each block into its
//! own buffer, combined in block order, on the engine's [`crate::team`]
//! while it advances (as many threads as the current rayon pool has: the
//! caller picks them with `ThreadPoolBuilder::install`); what is combined
//! across blocks is either concatenated, a boolean, an integer or a
//! maximum. The results are therefore bit-identical for any number of
//! threads (`tests/threads.rs`). A system of one block per loop runs
//! serially. (The list build itself splits its cells the same way, in
//! `neighbour.rs`.)

use super::kernels::{dot, Contact, Drift, Flags, Search, Tally};
use crate::neighbour::Pair;
use crate::team::{for_each_mut, parallel};
use hardsoft_core::{PeriodicBox, Vector};

/// Pairs per block of the contact search. A parallel search runs blocks
/// on threads, each into its own contact buffer, and concatenates the
/// buffers in block order: the contact list, and with it every force sum
/// (formed in contact order), is then the same for any thread count.
pub(super) const PAIR_BLOCK: usize = 4096;

/// Particles per block of the integration loops. Blocks only split
/// per-particle work, so their size changes no result; they are large
/// enough that a small system runs serially, without rayon's overhead.
pub(super) const PARTICLE_BLOCK: usize = 8192;

/// The drift of step 1 into `xn`, in blocks of particles (on the current
/// rayon pool when there are several); see [`Drift`].
pub(super) fn drift_blocks<const D: usize>(d: &Drift<'_, D>, xn: &mut [Vector<D>]) -> Flags {
    let b = PARTICLE_BLOCK;
    if parallel(xn.len().div_ceil(b)) {
        let mut parts: Vec<(&mut [Vector<D>], Flags)> = xn.chunks_mut(b).map(|c| (c, Flags::default())).collect();
        for_each_mut(&mut parts, |k, (xn, flags)| *flags = d.block(k * b, xn));
        parts.iter().fold(Flags::default(), |a, p| a.or(p.1))
    } else {
        d.block(0, xn)
    }
}

/// A block of the wrap: its new and build positions, and its largest `|v|²`.
type WrapPart<'a, const D: usize> = ((&'a mut [Vector<D>], &'a mut [Vector<D>]), f64);

/// Wraps the new positions `xn` into the box and copies them to the build
/// positions `xb`, in blocks of particles; returns the largest `|v|²` of
/// `vn` (a maximum is the same in any grouping).
pub(super) fn wrap_blocks<const D: usize>(
    pbox: PeriodicBox,
    xn: &mut [Vector<D>],
    xb: &mut [Vector<D>],
    vn: &[Vector<D>],
) -> f64 {
    let b = PARTICLE_BLOCK;
    let wrap = |xn: &mut [Vector<D>], xb: &mut [Vector<D>], vn: &[Vector<D>]| {
        let mut v_max_sq = 0.0f64;
        for ((xn, xb), v) in xn.iter_mut().zip(xb.iter_mut()).zip(vn) {
            *xn = pbox.wrap(*xn);
            *xb = *xn;
            v_max_sq = v_max_sq.max(dot(v, v));
        }
        v_max_sq
    };
    if parallel(xn.len().div_ceil(b)) {
        let mut parts: Vec<WrapPart<'_, D>> = xn.chunks_mut(b).zip(xb.chunks_mut(b)).map(|c| (c, 0.0)).collect();
        for_each_mut(&mut parts, |k, ((xn, xb), v_max_sq)| {
            *v_max_sq = wrap(xn, xb, &vn[k * b..k * b + xn.len()]);
        });
        parts.iter().fold(0.0, |a, p| a.max(p.1))
    } else {
        wrap(xn, xb, vn)
    }
}

/// The contact search over all `pairs` into `out`, in blocks of
/// [`PAIR_BLOCK`] pairs: on the current rayon pool each block into its own
/// buffer of `block_contacts`, concatenated in block order, which gives the
/// same contact list as the serial search.
pub(super) fn search_blocks<const D: usize>(
    s: &Search<'_, D>,
    pairs: &[Pair],
    block_contacts: &mut Vec<(Vec<Contact<D>>, Tally)>,
    out: &mut Vec<Contact<D>>,
) -> Tally {
    let blocks = pairs.len().div_ceil(PAIR_BLOCK);
    if parallel(blocks) {
        block_contacts.resize_with(blocks, Default::default);
        for_each_mut(&mut block_contacts[..], |k, (out, tally)| {
            let chunk = &pairs[k * PAIR_BLOCK..((k + 1) * PAIR_BLOCK).min(pairs.len())];
            out.clear();
            *tally = s.block(chunk, k * PAIR_BLOCK, out);
        });
        out.clear();
        let mut tally = Tally::EMPTY;
        for (o, t) in block_contacts.iter() {
            out.extend_from_slice(o);
            tally.absorb(t);
        }
        tally
    } else {
        s.serial(pairs, out, PAIR_BLOCK)
    }
}
