//! The per-element loops of a step, over plain slices: the pair force of
//! `pair_gran_hooke.cpp`, the contact search over a block of pairs, the
//! drift and the half kick of `fix nve`. They read only what they are
//! given, so the blocked loops of [`super::threads`] can run them on
//! several threads and combine the results in block order.

use crate::law::ContactLaw;
use crate::neighbour::Pair;
use hardsoft_core::{SimdPath, Vector};

/// One open contact of the step: pair `(i, j)` (`i < j`), the force on `i`
/// (`−force` acts on `j`), the overlap `δ`, and whether it opened this step.
#[derive(Clone, Copy, Debug)]
pub(super) struct Contact<const D: usize> {
    /// Index in the pair list.
    pub(super) pair: u32,
    pub(super) i: u32,
    pub(super) j: u32,
    pub(super) force: Vector<D>,
    pub(super) overlap: f64,
    pub(super) opened: bool,
}

/// Results of the contact search over a block of pairs. Only quantities
/// whose combination does not depend on how the pairs are split: counts,
/// the first maximum, the first bad pair.
#[derive(Clone, Copy, Debug)]
pub(super) struct Tally {
    /// Contacts that opened this step.
    pub(super) opened: u64,
    /// Largest overlap `δ` and its pair (the first in pair order on ties).
    pub(super) worst: f64,
    pub(super) worst_pair: (u32, u32),
    /// First pair whose force is not finite.
    pub(super) bad_force: Option<(u32, u32)>,
}

impl Default for Tally {
    fn default() -> Self {
        Tally::EMPTY
    }
}

impl Tally {
    pub(super) const EMPTY: Tally = Tally { opened: 0, worst: f64::NEG_INFINITY, worst_pair: (0, 0), bad_force: None };

    /// Combines with the tally of the next block.
    pub(super) fn absorb(&mut self, o: &Tally) {
        self.opened += o.opened;
        if o.worst > self.worst {
            self.worst = o.worst;
            self.worst_pair = o.worst_pair;
        }
        self.bad_force = self.bad_force.or(o.bad_force);
    }
}

/// Constants of the pair force, in LAMMPS' form.
#[derive(Clone, Copy, Debug)]
pub(super) struct PairForce {
    /// `kn`.
    stiffness: f64,
    /// `meff·gamman` (`gamman = γ/m_red`), the product LAMMPS forms first.
    meff_gamman: f64,
    /// `radsum = σ`.
    sigma: f64,
    sigma_sq: f64,
    clamp: bool,
}

impl PairForce {
    /// The constants of `law` for particles of diameter `sigma`.
    pub(super) fn new(law: &ContactLaw, sigma: f64) -> Self {
        Self {
            stiffness: law.stiffness(),
            meff_gamman: law.reduced_mass() * law.damping_per_reduced_mass(),
            sigma,
            sigma_sq: sigma * sigma,
            clamp: law.clamp(),
        }
    }

    /// `ccel` of `pair_gran_hooke.cpp` for `del = x_i − x_j` (`rsq = |del|²`
    /// < σ²) and `vr = v_i − v_j`; the force on `i` is `del·ccel`. Also
    /// returns the overlap `δ = σ − r`.
    #[inline(always)]
    fn ccel<const D: usize>(&self, del: &Vector<D>, rsq: f64, vr: &Vector<D>) -> (f64, f64) {
        let r = rsq.sqrt();
        let rinv = 1.0 / r;
        let rsqinv = 1.0 / rsq;
        let vnnr = dot(vr, del);
        let damp = self.meff_gamman * vnnr * rsqinv;
        let overlap = self.sigma - r;
        let mut ccel = self.stiffness * overlap * rinv - damp;
        if self.clamp && ccel < 0.0 {
            ccel = 0.0;
        }
        (ccel, overlap)
    }
}

/// `Σ a_k b_k` left to right, as LAMMPS writes it out.
#[inline(always)]
pub(super) fn dot<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        s += a[k] * b[k];
    }
    s
}

/// All components finite; no short circuit, so loops stay branch-free.
#[inline(always)]
pub(super) fn finite<const D: usize>(a: &Vector<D>) -> bool {
    a.iter().fold(true, |ok, c| ok & c.is_finite())
}

/// What the contact search of a step reads: the pair force, the shifts of
/// the images, positions and velocities, and `prev`, the contacts of the
/// last good step, sorted by pair index (a contact not among them has just
/// opened); and the SIMD path it runs on. Only shared data, so blocks of
/// pairs can run in parallel and their outputs be concatenated in block
/// order.
pub(super) struct Search<'a, const D: usize> {
    pub(super) simd: SimdPath,
    pub(super) pf: &'a PairForce,
    pub(super) shifts: &'a [Vector<D>],
    pub(super) x: &'a [Vector<D>],
    pub(super) v: &'a [Vector<D>],
    pub(super) prev: &'a [Contact<D>],
}

impl<const D: usize> Search<'_, D> {
    /// Appends the open contacts among `pairs` (global indices from
    /// `first`) to `out`, in pair order.
    pub(super) fn block(&self, pairs: &[Pair], first: usize, out: &mut Vec<Contact<D>>) -> Tally {
        self.simd.run(|| self.block_in(pairs, first, out))
    }

    /// The search over all `pairs`, block by block (serially here; see
    /// [`super::threads::PAIR_BLOCK`]), into `out`.
    pub(super) fn serial(&self, pairs: &[Pair], out: &mut Vec<Contact<D>>, block: usize) -> Tally {
        out.clear();
        let mut tally = Tally::EMPTY;
        for (b, chunk) in pairs.chunks(block).enumerate() {
            tally.absorb(&self.block(chunk, b * block, out));
        }
        tally
    }

    /// [`Self::block`], inlined into the code of a path.
    #[inline(always)]
    fn block_in(&self, pairs: &[Pair], first: usize, out: &mut Vec<Contact<D>>) -> Tally {
        let Search { pf, shifts, x, v, prev, .. } = *self;
        let mut t = Tally::EMPTY;
        let mut k = prev.partition_point(|c| (c.pair as usize) < first);
        for (p, pair) in pairs.iter().enumerate() {
            let (i, j) = (pair.i as usize, pair.j() as usize);
            let del = x[i] - (x[j] + shifts[pair.shift()]);
            let rsq = dot(&del, &del);
            if rsq < pf.sigma_sq {
                let (ccel, overlap) = pf.ccel(&del, rsq, &(v[i] - v[j]));
                let force = del * ccel;
                let index = (first + p) as u32;
                while k < prev.len() && prev[k].pair < index {
                    k += 1;
                }
                let opened = !(k < prev.len() && prev[k].pair == index);
                let (i, j) = (i as u32, j as u32);
                out.push(Contact { pair: index, i, j, force, overlap, opened });
                t.opened += u64::from(opened);
                if overlap > t.worst {
                    t.worst = overlap;
                    t.worst_pair = (i, j);
                }
                if t.bad_force.is_none() && !finite(&force) {
                    t.bad_force = Some((i, j));
                }
            }
        }
        t
    }
}

/// What step 1 found: a particle beyond half the skin, a non-finite
/// coordinate. Boolean flags combine the same in any grouping.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Flags {
    pub(super) far: bool,
    pub(super) bad: bool,
}

impl Flags {
    pub(super) fn or(self, o: Flags) -> Flags {
        Flags { far: self.far | o.far, bad: self.bad | o.bad }
    }
}

/// The drift of `initial_integrate`, `x ← x + dt v` (v already kicked),
/// into new positions, with the flags of step 1 against the build
/// positions `xb`. A non-finite velocity makes the position non-finite too
/// (dt > 0), and that makes the squared displacement non-finite: one test
/// per particle. Flags instead of a running maximum or sum keep the loop
/// free of a floating-point dependency chain.
pub(super) struct Drift<'a, const D: usize> {
    pub(super) simd: SimdPath,
    pub(super) x: &'a [Vector<D>],
    pub(super) v: &'a [Vector<D>],
    pub(super) xb: &'a [Vector<D>],
    pub(super) dt: f64,
    pub(super) far_sq: f64,
}

impl<const D: usize> Drift<'_, D> {
    /// The new positions `xn` of the particles from `first` on.
    pub(super) fn block(&self, first: usize, xn: &mut [Vector<D>]) -> Flags {
        self.simd.run(|| self.block_in(first, xn))
    }

    /// [`Self::block`], inlined into the code of a path.
    #[inline(always)]
    fn block_in(&self, first: usize, xn: &mut [Vector<D>]) -> Flags {
        let r = first..first + xn.len();
        let (x, v, xb) = (&self.x[r.clone()], &self.v[r.clone()], &self.xb[r]);
        let (mut far, mut bad) = (false, false);
        for i in 0..xn.len() {
            let xh = x[i] + v[i] * self.dt;
            xn[i] = xh;
            let d = xh - xb[i];
            let d2 = dot(&d, &d);
            far |= d2 > self.far_sq;
            bad |= !d2.is_finite();
        }
        Flags { far, bad }
    }
}

/// The half kick `v ← v + dtfm·f` of `fix nve` for the particles of
/// `contacts` (each once), logging the old velocities in `undo`. Returns
/// whether a new velocity is not finite. `touching` is zero on entry and
/// on return. Inlined: the caller runs it on its SIMD path
/// (`SimdPath::run`).
#[inline(always)]
pub(super) fn kick<const D: usize>(
    contacts: &[Contact<D>],
    touching: &mut [u32],
    v: &mut [Vector<D>],
    f: &[Vector<D>],
    dtfm: f64,
    undo: &mut Vec<(u32, Vector<D>)>,
) -> bool {
    let mut bad = false;
    for c in contacts {
        for p in [c.i, c.j] {
            let k = p as usize;
            if touching[k] == 0 {
                touching[k] = 1;
                undo.push((p, v[k]));
                let vk = v[k] + f[k] * dtfm;
                bad |= !finite(&vk);
                v[k] = vk;
            }
        }
    }
    for c in contacts {
        touching[c.i as usize] = 0;
        touching[c.j as usize] = 0;
    }
    bad
}
