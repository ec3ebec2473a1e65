//! A tournament tree over particles: each leaf holds one particle's next
//! event time, each inner node the (time, particle) of the earlier of its
//! two children. Update and minimum are O(log N) and O(1), with no
//! allocation per event; an update stops as soon as a match result is
//! unchanged.

use hardsoft_core::{CheckpointError, Dec, Enc};

pub struct Tournament {
    leaves: usize,
    /// Implicit binary tree: node `n` has children `2n`, `2n+1`; leaf `i` is
    /// node `leaves + i`. Each node holds the winning (time, particle) of its
    /// subtree, so a replay reads only sibling pairs, which share a cache line.
    nodes: Vec<(f64, u32)>,
}

impl Tournament {
    pub fn new(n: usize) -> Self {
        let leaves = n.next_power_of_two().max(2);
        let mut nodes = vec![(f64::INFINITY, 0u32); 2 * leaves];
        for i in 0..leaves {
            nodes[leaves + i].1 = i as u32;
        }
        for node in (1..leaves).rev() {
            nodes[node] = Self::winner(nodes[2 * node], nodes[2 * node + 1]);
        }
        Self { leaves, nodes }
    }

    #[inline(always)]
    fn winner(a: (f64, u32), b: (f64, u32)) -> (f64, u32) {
        // Ties go to the left child, the lower index: deterministic.
        if b.0 < a.0 {
            b
        } else {
            a
        }
    }

    /// Sets the key of leaf `i` and replays the matches above it.
    #[inline]
    pub fn update(&mut self, i: usize, key: f64) {
        let mut node = self.leaves + i;
        self.nodes[node].0 = key;
        while node > 1 {
            let parent = node / 2;
            let w = Self::winner(self.nodes[2 * parent], self.nodes[2 * parent + 1]);
            // The subtree's winner and its time are unchanged: so is the rest.
            if w.1 == self.nodes[parent].1 && w.0 == self.nodes[parent].0 {
                return;
            }
            self.nodes[parent] = w;
            node = parent;
        }
    }

    /// The leaf with the smallest key and that key.
    #[inline(always)]
    pub fn min(&self) -> (usize, f64) {
        let (k, i) = self.nodes[1];
        (i as usize, k)
    }

    pub fn key(&self, i: usize) -> f64 {
        self.nodes[self.leaves + i].0
    }

    /// Every node as it is (a checkpoint).
    pub fn save(&self, e: &mut Enc) {
        e.usize(self.leaves);
        e.seq(&self.nodes, |e, (k, i)| {
            e.f64(*k);
            e.u32(*i);
        });
    }

    pub fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        let leaves = d.usize()?;
        let nodes = d.seq(12, |d| Ok((d.f64()?, d.u32()?)))?;
        if !leaves.is_power_of_two() || nodes.len() != 2 * leaves {
            return Err(CheckpointError::Invalid(format!("tournament of {} nodes for {leaves} leaves", nodes.len())));
        }
        Ok(Self { leaves, nodes })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_minimum_after_updates() {
        let mut q = Tournament::new(5);
        for (i, k) in [3.0, 1.0, 4.0, 1.5, 9.0].iter().enumerate() {
            q.update(i, *k);
        }
        assert_eq!(q.min(), (1, 1.0));
        q.update(1, 10.0);
        assert_eq!(q.min(), (3, 1.5));
        q.update(4, 0.5);
        assert_eq!(q.min(), (4, 0.5));
    }

    #[test]
    fn matches_a_linear_scan_under_random_updates() {
        let n = 37;
        let mut q = Tournament::new(n);
        let mut keys = vec![f64::INFINITY; n];
        let mut x: u64 = 12345;
        for _ in 0..20_000 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let i = (x >> 33) as usize % n;
            let k = ((x >> 11) % 1000) as f64;
            q.update(i, k);
            keys[i] = k;
            let (best, key) = q.min();
            let expect = keys.iter().cloned().fold(f64::INFINITY, f64::min);
            assert_eq!(key, expect);
            assert_eq!(keys[best], expect);
        }
    }
}
