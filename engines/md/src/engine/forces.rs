//! The force evaluation of a step: the contact search (blocked, see
//! [`super::threads`]) and the serial sum of `±F` in contact order.

use super::data::MdEngine;
use super::kernels::{Search, Tally};
use super::threads::search_blocks;
use hardsoft_core::Vector;

impl<const D: usize> MdEngine<D> {
    /// Contacts and forces (`f_next`, all zero on entry) from `x_next`,
    /// `v_next` (or from `x`, `v` at the start).
    pub(super) fn evaluate_forces(&mut self, stepping: bool) -> (Tally, f64) {
        let (x, v) = (if stepping { &self.x_next } else { &self.x }, &self.v);
        let simd = self.simd;
        let search = Search { simd, pf: &self.pair, shifts: &self.builder.shifts, x, v, prev: &self.contacts };
        let tally = search_blocks(&search, &self.pairs, &mut self.block_contacts, &mut self.contacts_next);
        // Newton's third law and Σ δ², in contact order: the same sums for
        // any split of the contact search.
        let (contacts, f) = (&self.contacts_next, &mut self.f_next);
        let overlap_sq = simd.run(|| {
            let mut overlap_sq = 0.0;
            for c in contacts {
                f[c.i as usize] += c.force;
                f[c.j as usize] -= c.force;
                overlap_sq += c.overlap * c.overlap;
            }
            overlap_sq
        });
        (tally, overlap_sq)
    }

    /// The contact search and force sum of a step at the current state,
    /// discarded; returns the open contacts found. For the kernel
    /// benchmarks (`benches/kernels.rs`); changes nothing the engine shows.
    #[doc(hidden)]
    pub fn kernel_forces(&mut self) -> usize {
        self.evaluate_forces(false);
        for c in &self.contacts_next {
            self.f_next[c.i as usize] = Vector::<D>::zeros();
            self.f_next[c.j as usize] = Vector::<D>::zeros();
        }
        self.contacts_next.len()
    }
}
