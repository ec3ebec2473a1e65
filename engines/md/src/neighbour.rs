//! Cell grid + Verlet list with a skin (the same scheme as LAMMPS
//! `neighbor … bin` with `neigh_modify check yes`).
//!
//! The list is a flat *half* list: every pair `(i, j)`, `i < j`, whose
//! distance is below the cutoff `σ + skin`, once, grouped by `i`. The
//! force loop runs over it in order; a parallel version splits it into
//! blocks, and since each block only reads positions and appends to its
//! own contact list, the concatenated contacts (and thus every force sum)
//! are the same whatever the thread count.
//!
//! Each pair stores the periodic image of `j` as a shift code: the image of
//! `j` nearest to `i` is `x_j + shift`, with every component of `shift` in
//! `{−L, 0, L}`. Positions are wrapped only when the list is rebuilt, so a
//! pair's shift stays valid between builds (as LAMMPS ghost atoms do).

use hardsoft_core::{CheckpointError, Dec, Enc, Vector};

/// A candidate partner of one cell's particles: index, position with the
/// image shift added, shift code.
type Candidate<const D: usize> = (u32, Vector<D>, u8);

/// Cells per block of the pair search; fixed, so that the list does not
/// depend on the thread count (and large enough to pay for a task).
const CELL_BLOCK: usize = 4096;

/// Bits of the packed partner word that hold the index of `j`.
const INDEX_BITS: u32 = 27;
const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;
/// Largest particle count the packed list can index (`2^27`, above the
/// scene's `MAX_PARTICLES`).
pub(crate) const MAX_INDEX: usize = 1 << INDEX_BITS;

/// One pair: `i`, and `j` with its shift code (`Σ (n_k + 1) 3^k` for shift
/// `n_k L`) in the top bits; `3^3 = 27` codes fit in 5 bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Pair {
    pub i: u32,
    packed: u32,
}

impl Pair {
    pub(crate) fn save(self, e: &mut Enc) {
        e.u32(self.i);
        e.u32(self.packed);
    }
    pub(crate) fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        Ok(Self { i: d.u32()?, packed: d.u32()? })
    }
    fn new(i: u32, j: u32, code: u8) -> Self {
        Self { i, packed: j | (u32::from(code) << INDEX_BITS) }
    }
    #[inline(always)]
    pub fn j(self) -> u32 {
        self.packed & INDEX_MASK
    }
    #[inline(always)]
    pub fn shift(self) -> usize {
        (self.packed >> INDEX_BITS) as usize
    }
}

/// The grid and the scratch space of a build, kept between builds so that a
/// rebuild allocates nothing once the buffers have grown.
#[derive(Clone, Debug)]
pub(crate) struct Builder<const D: usize> {
    length: f64,
    /// Pair cutoff now; at most the cutoff the grid was made for.
    cutoff: f64,
    grid_cutoff: f64,
    /// Cells per side; 1 when the box holds fewer than 3 cells of side
    /// `cutoff` (then every pair is a candidate: such a box holds few
    /// particles).
    ncell: usize,
    /// The 13 (3D) or 4 (2D) forward neighbour offsets of a half stencil.
    forward: Vec<[isize; D]>,
    /// The same offsets as cell-index distances (for cells off the faces).
    forward_delta: Vec<isize>,
    /// Shift vectors by code.
    pub shifts: Vec<Vector<D>>,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    cell_members: Vec<u32>,
    cursor: Vec<u32>,
    /// Per block of cells: the candidates of one cell (index, position with
    /// the image shift added, shift code) and the block's pairs in build
    /// order, before the sort by `i`.
    blocks: Vec<(Vec<Candidate<D>>, Vec<Pair>)>,
    /// Row starts of the sorted list by `i`.
    pub row_start: Vec<u32>,
}

/// Code of the opposite shift: every digit `n` becomes `2 − n`.
fn opposite<const D: usize>(code: u8) -> u8 {
    (3u8.pow(D as u32) - 1) - code
}

impl<const D: usize> Builder<D> {
    /// `cutoff = σ + skin`; the box must be at least `2·cutoff` wide so that
    /// only the minimum image of a pair can come within the cutoff.
    pub fn new(length: f64, cutoff: f64, particles: usize) -> Self {
        assert!(length >= 2.0 * cutoff, "box narrower than two cutoffs");
        assert!(particles <= MAX_INDEX, "too many particles for the packed list");
        let mut ncell = (length / cutoff).floor() as usize;
        // A very dilute gas would get far more cells than particles; larger
        // cells stay correct (they are only wider than the cutoff).
        let cap = (8 * particles).max(27);
        while ncell > 3 && ncell.pow(D as u32) > cap {
            ncell -= 1;
        }
        if ncell < 3 {
            ncell = 1;
        }
        // Forward half of the 3^D offsets: those whose first non-zero
        // component (from the last axis) is positive.
        let forward: Vec<[isize; D]> = hardsoft_core::state::neighbour_offsets::<D>(3)
            .into_iter()
            .filter(|off| off.iter().rev().find(|&&o| o != 0).is_some_and(|&o| o > 0))
            .collect();
        let shifts = (0..3usize.pow(D as u32))
            .map(|code| {
                let mut c = code;
                Vector::<D>::from_fn(|_, _| {
                    let n = (c % 3) as f64 - 1.0;
                    c /= 3;
                    n * length
                })
            })
            .collect();
        let forward_delta = forward
            .iter()
            .map(|off: &[isize; D]| (0..D).rev().fold(0, |acc, k| acc * ncell as isize + off[k]))
            .collect();
        Self {
            length,
            cutoff,
            grid_cutoff: cutoff,
            ncell,
            forward,
            forward_delta,
            shifts,
            cell_of: Vec::new(),
            cell_start: Vec::new(),
            cell_members: Vec::new(),
            cursor: Vec::new(),
            blocks: Vec::new(),
            row_start: Vec::new(),
        }
    }

    /// Bytes of the grid and the build's scratch space.
    pub fn heap_bytes(&self) -> usize {
        use hardsoft_core::heap_bytes as b;
        let blocks: usize = self.blocks.iter().map(|(c, p)| b(c) + b(p)).sum();
        b(&self.forward)
            + b(&self.forward_delta)
            + b(&self.shifts)
            + b(&self.cell_of)
            + b(&self.cell_start)
            + b(&self.cell_members)
            + b(&self.cursor)
            + b(&self.blocks)
            + blocks
            + b(&self.row_start)
    }

    /// What is not rebuilt by the next [`Builder::build`]: the grid's
    /// parameters, the current cutoff, and the rows of the current list.
    pub fn save(&self, e: &mut Enc, particles: usize) {
        e.f64(self.length);
        e.f64(self.grid_cutoff);
        e.f64(self.cutoff);
        e.usize(particles);
        e.u32s(&self.row_start);
    }

    pub fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        let (length, grid_cutoff, cutoff, particles) = (d.f64()?, d.f64()?, d.f64()?, d.usize()?);
        if !(length >= 2.0 * grid_cutoff && grid_cutoff > 0.0 && particles <= MAX_INDEX) {
            return Err(CheckpointError::Invalid(format!(
                "neighbour grid of cutoff {grid_cutoff} in a box of {length} for {particles} particles"
            )));
        }
        let mut b = Self::new(length, grid_cutoff, particles);
        b.cutoff = cutoff;
        b.row_start = d.u32s()?;
        Ok(b)
    }

    pub fn cells_per_side(&self) -> usize {
        self.ncell
    }

    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// A new cutoff for the next builds (capped at the grid's).
    pub fn set_cutoff(&mut self, cutoff: f64) {
        self.cutoff = cutoff.min(self.grid_cutoff);
    }

    fn cell_coords(&self, x: &Vector<D>) -> [usize; D] {
        let scale = self.ncell as f64 / self.length;
        // `as usize` saturates (NaN → 0), `min` keeps round-off at x ≈ L in
        // the last cell: a bad coordinate cannot index out of bounds.
        std::array::from_fn(|k| ((x[k] * scale) as usize).min(self.ncell - 1))
    }

    fn cell_index(&self, c: &[usize; D]) -> usize {
        (0..D).rev().fold(0, |acc, k| acc * self.ncell + c[k])
    }

    /// Builds the half list for `positions` (wrapped into `[0, L)`), sorted
    /// by `i` (rows in `row_start`), each row in build order. The pair
    /// search runs over fixed blocks of cells (on the current rayon pool
    /// when there are several), each into its own buffer; the sort reads
    /// the buffers in block order, so the list is the same for any thread
    /// count.
    pub fn build(&mut self, positions: &[Vector<D>], pairs: &mut Vec<Pair>) {
        let mut blocks = std::mem::take(&mut self.blocks);
        if self.ncell == 1 {
            blocks.resize_with(1, Default::default);
            blocks[0].1.clear();
            self.all_pairs(positions, &mut blocks[0].1);
        } else {
            self.bin(positions);
            let ncells = self.ncell.pow(D as u32);
            let nblocks = ncells.div_ceil(CELL_BLOCK);
            blocks.resize_with(nblocks, Default::default);
            let this = &*self;
            let work = |k: usize, (cand, out): &mut (Vec<Candidate<D>>, Vec<Pair>)| {
                out.clear();
                this.cell_pairs(k * CELL_BLOCK..((k + 1) * CELL_BLOCK).min(ncells), positions, cand, out);
            };
            crate::team::for_each_mut(&mut blocks[..nblocks], work);
        }
        // Counting sort by i (stable): rows in index order.
        let n = positions.len();
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        let mut total = 0;
        for (_, out) in &blocks {
            total += out.len();
            for p in out {
                self.row_start[p.i as usize + 1] += 1;
            }
        }
        for i in 0..n {
            self.row_start[i + 1] += self.row_start[i];
        }
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.row_start[..n]);
        pairs.clear();
        pairs.resize(total, Pair { i: 0, packed: 0 });
        for (_, out) in &blocks {
            for p in out {
                let slot = &mut self.cursor[p.i as usize];
                pairs[*slot as usize] = *p;
                *slot += 1;
            }
        }
        self.blocks = blocks;
    }

    /// Box narrower than three cells: every pair, minimum image.
    fn all_pairs(&self, positions: &[Vector<D>], out: &mut Vec<Pair>) {
        let rc2 = self.cutoff * self.cutoff;
        let half = 0.5 * self.length;
        for (i, xi) in positions.iter().enumerate() {
            for (j, xj) in positions.iter().enumerate().skip(i + 1) {
                // Image of j nearest to i: shift by +L where x_i − x_j > L/2.
                let mut code = 0u8;
                let mut pow = 1u8;
                for k in 0..D {
                    let d = xi[k] - xj[k];
                    code += pow * if d > half { 2 } else { u8::from(d >= -half) };
                    pow *= 3;
                }
                let d = *xi - (xj + self.shifts[code as usize]);
                if d.norm_squared() < rc2 {
                    out.push(Pair::new(i as u32, j as u32, code));
                }
            }
        }
    }

    /// Counting sort of the particles by cell; stable, so the members of a
    /// cell are in index order and the list depends on positions only.
    fn bin(&mut self, positions: &[Vector<D>]) {
        let ncells = self.ncell.pow(D as u32);
        self.cell_of.clear();
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        for x in positions {
            let c = self.cell_index(&self.cell_coords(x)) as u32;
            self.cell_of.push(c);
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_members.clear();
        self.cell_members.resize(positions.len(), 0);
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.cell_start[..ncells]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cursor[c as usize];
            self.cell_members[*slot as usize] = i as u32;
            *slot += 1;
        }
    }

    /// Half stencil: each cell of `cells` against itself and its forward
    /// neighbours, pairs appended to `out`. With at least 3 cells of side
    /// ≥ cutoff per axis, the image of a neighbour cell follows from the
    /// boundary its offset crosses, and it is the minimum image for every
    /// pair closer than the cutoff.
    fn cell_pairs(
        &self,
        cells: std::ops::Range<usize>,
        positions: &[Vector<D>],
        cand: &mut Vec<Candidate<D>>,
        out: &mut Vec<Pair>,
    ) {
        let rc2 = self.cutoff * self.cutoff;
        let nc = self.ncell as isize;
        for c in cells {
            let own = &self.cell_members[self.cell_start[c] as usize..self.cell_start[c + 1] as usize];
            if own.is_empty() {
                continue;
            }
            let mut rest = c;
            let cc: [isize; D] = std::array::from_fn(|_| {
                let k = (rest % self.ncell) as isize;
                rest /= self.ncell;
                k
            });
            cand.clear();
            // Away from the faces no offset wraps: neighbour cells are at
            // fixed index distances, with the zero shift (the same
            // candidates, in the same order, as the general path).
            if cc.iter().all(|&k| k >= 1 && k + 1 < nc) {
                for &d in &self.forward_delta {
                    let nbc = (c as isize + d) as usize;
                    let members = &self.cell_members[self.cell_start[nbc] as usize..self.cell_start[nbc + 1] as usize];
                    cand.extend(members.iter().map(|&b| (b, positions[b as usize], zero_code::<D>())));
                }
            } else {
                self.wrapped_candidates(&cc, positions, cand);
            }
            for (ka, &a) in own.iter().enumerate() {
                let xa = positions[a as usize];
                // Same cell: no shift, members in index order so a < b.
                for &b in &own[ka + 1..] {
                    let d = xa - positions[b as usize];
                    if d.norm_squared() < rc2 {
                        out.push(Pair::new(a, b, zero_code::<D>()));
                    }
                }
                for &(b, xb, code) in cand.iter() {
                    let d = xa - xb;
                    if d.norm_squared() < rc2 {
                        // Store as (lower index, higher index): the image of
                        // the higher one relative to the lower.
                        let pair = if a < b { Pair::new(a, b, code) } else { Pair::new(b, a, opposite::<D>(code)) };
                        out.push(pair);
                    }
                }
            }
        }
    }

    /// Candidates of cell `cc` on a face of the grid: each forward
    /// neighbour's members with the image shift its offset crosses.
    fn wrapped_candidates(&self, cc: &[isize; D], positions: &[Vector<D>], cand: &mut Vec<Candidate<D>>) {
        let nc = self.ncell as isize;
        for off in &self.forward {
            let mut code = 0u8;
            let mut pow = 1u8;
            let nb: [usize; D] = std::array::from_fn(|k| {
                let q = cc[k] + off[k];
                // Wrapping below 0 means the neighbour's image is at −L.
                let (q, digit) = if q < 0 {
                    (q + nc, 0)
                } else if q >= nc {
                    (q - nc, 2)
                } else {
                    (q, 1)
                };
                code += digit * pow;
                pow *= 3;
                q as usize
            });
            let nbc = self.cell_index(&nb);
            let shift = self.shifts[code as usize];
            let members = &self.cell_members[self.cell_start[nbc] as usize..self.cell_start[nbc + 1] as usize];
            cand.extend(members.iter().map(|&b| (b, positions[b as usize] + shift, code)));
        }
    }
}

/// Code of the zero shift (every digit 1).
fn zero_code<const D: usize>() -> u8 {
    (3u8.pow(D as u32) - 1) / 2
}

/// Index of pair `(i, j)`, `i < j`, in a list sorted by `i`.
pub(crate) fn find_pair(pairs: &[Pair], row_start: &[u32], i: u32, j: u32) -> Option<usize> {
    let row = row_start[i as usize] as usize..row_start[i as usize + 1] as usize;
    pairs[row.clone()].iter().position(|p| p.j() == j).map(|k| row.start + k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hardsoft_core::PeriodicBox;

    /// A small deterministic generator (no dev-dependency needed).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    fn check<const D: usize>(length: f64, cutoff: f64, n: usize, seed: u64) -> usize {
        let pbox = PeriodicBox::new(length);
        let mut s = seed;
        let x: Vec<Vector<D>> = (0..n).map(|_| Vector::<D>::from_fn(|_, _| lcg(&mut s) * length)).collect();
        let mut b = Builder::<D>::new(length, cutoff, n);
        let mut pairs = Vec::new();
        b.build(&x, &mut pairs);
        // Brute force with the core's minimum image.
        let mut want = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                if pbox.minimum_image(x[i] - x[j]).norm() < cutoff {
                    want.push((i as u32, j as u32));
                }
            }
        }
        let mut got: Vec<(u32, u32)> = pairs.iter().map(|p| (p.i, p.j())).collect();
        // Grouped by i, each pair once, i < j, and found by `find_pair`.
        assert!(got.windows(2).all(|w| w[0].0 <= w[1].0));
        for (k, &(i, j)) in got.iter().enumerate() {
            assert!(i < j);
            assert_eq!(find_pair(&pairs, &b.row_start, i, j), Some(k));
        }
        got.sort_unstable();
        assert_eq!(got, want, "{D}D L={length} rc={cutoff}: {} cells per side", b.cells_per_side());
        // The stored image is the minimum image, to the last bit.
        for p in &pairs {
            let (i, j) = (p.i as usize, p.j() as usize);
            let d = x[i] - (x[j] + b.shifts[p.shift()]);
            let m = pbox.minimum_image(x[i] - x[j]);
            assert!((d - m).norm() <= 1e-12 * length, "{d:?} vs {m:?}");
        }
        b.cells_per_side()
    }

    #[test]
    fn list_equals_brute_force_in_large_and_small_boxes() {
        // Exact set equality: a missing or doubled pair would be a wrong force.
        for (k, &(length, n)) in [(2.6, 6), (3.5, 20), (3.95, 30), (5.3, 60), (9.0, 300)].iter().enumerate() {
            let c3 = check::<3>(length, 1.3, n, 11 + k as u64);
            let c2 = check::<2>(length, 1.3, n, 17 + k as u64);
            assert_eq!(c3, c2);
            // 1 cell (brute force path), 3 cells (every cell a neighbour of
            // every other), and larger grids are all covered.
            assert!([1, 3, 4, 6].contains(&c3), "{c3}");
        }
    }
}
