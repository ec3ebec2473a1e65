//! The re-sort of the particles in space.

use crate::grid::z_order;
use crate::permute::permute;
use crate::state::{EdEngine, Strategy};
use crate::types::NONE;

/// Re-sort the particles in space after this many collisions per particle,
/// so that neighbours stay close in memory as the gas diffuses.
pub(crate) const RESORT_COLLISIONS_PER_PARTICLE: u64 = 8;

impl<const D: usize> EdEngine<D> {
    /// Renumbers the particles in the Morton order of their cells (and by
    /// old index within a cell: deterministic), relinks the cells and
    /// rebuilds the queue. Predictions move with their particles. Needs 4
    /// bytes per particle beyond the engine (the new index of each).
    pub(crate) fn resort(&mut self) {
        let n = self.body.len();
        let mut new_of = vec![0u32; n];
        let (mut next, mut members) = (0u32, Vec::new());
        let (head, body) = (&self.head, &self.body);
        z_order::<D>(self.ncell, &mut |c| {
            members.clear();
            let mut j = head[c];
            while j != NONE {
                members.push(j);
                j = body[j as usize].next;
            }
            members.sort_unstable();
            for &old in &members {
                new_of[old as usize] = next;
                next += 1;
            }
        });
        // Every particle is in one cell's list (else `permute` would not end).
        assert_eq!(next as usize, n, "cell lists out of step with the particles");
        for p in self.events.iter_mut().flat_map(|e| e.0.iter_mut()) {
            if p.partner != NONE {
                p.partner = new_of[p.partner as usize];
            }
        }
        for list in &mut self.lists {
            // The owner in the free slots too.
            for j in &mut list.members {
                *j = new_of[*j as usize];
            }
        }
        let mut done = vec![0u64; n.div_ceil(64)];
        permute(&mut self.body, &new_of, &mut done);
        permute(&mut self.stamp, &new_of, &mut done);
        permute(&mut self.events, &new_of, &mut done);
        permute(&mut self.id, &new_of, &mut done);
        if !self.last_collision.is_empty() {
            permute(&mut self.last_collision, &new_of, &mut done);
        }
        if self.history {
            permute(&mut self.rapid, &new_of, &mut done);
        }
        if self.strategy == Strategy::NeighbourLists {
            permute(&mut self.lists, &new_of, &mut done);
        }
        self.queue.renumber(self.time, &new_of, &mut done);
        drop(new_of);
        self.head.fill(NONE);
        // Backwards, so that each cell's list runs in increasing index.
        for i in (0..n).rev() {
            let c = self.body[i].cell as usize;
            self.insert(i, c);
        }
        self.next_resort = self.counters.collisions + RESORT_COLLISIONS_PER_PARTICLE * n as u64 / 2;
    }
}
