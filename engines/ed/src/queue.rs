//! A tournament tree over particles: each leaf holds one particle's next
//! event time, each inner node the index of the earlier of its two children.
//! Update and minimum are O(log N) and O(1), with no allocation per event.

pub struct Tournament {
    leaves: usize,
    /// Event time per leaf (padding leaves hold +∞).
    keys: Vec<f64>,
    /// `tree[1]` is the root; node `n` has children `2n`, `2n+1`; entries
    /// are leaf indices. Leaves themselves are implicit at `leaves + i`.
    tree: Vec<u32>,
}

impl Tournament {
    pub fn new(n: usize) -> Self {
        let leaves = n.next_power_of_two().max(2);
        let mut t = Self { leaves, keys: vec![f64::INFINITY; leaves], tree: vec![0; leaves] };
        for node in (1..leaves).rev() {
            t.tree[node] = t.winner(t.child(2 * node), t.child(2 * node + 1));
        }
        t
    }

    #[inline(always)]
    fn child(&self, node: usize) -> u32 {
        if node >= self.leaves {
            (node - self.leaves) as u32
        } else {
            self.tree[node]
        }
    }

    #[inline(always)]
    fn winner(&self, a: u32, b: u32) -> u32 {
        // Ties go to the lower index: deterministic.
        if self.keys[b as usize] < self.keys[a as usize] {
            b
        } else {
            a
        }
    }

    /// Sets the key of leaf `i` and replays the matches above it.
    #[inline]
    pub fn update(&mut self, i: usize, key: f64) {
        self.keys[i] = key;
        let mut node = (self.leaves + i) / 2;
        while node >= 1 {
            let w = self.winner(self.child(2 * node), self.child(2 * node + 1));
            // Same winner as before and it is not `i`: nothing above changes.
            if w == self.tree[node] && w as usize != i {
                return;
            }
            self.tree[node] = w;
            node /= 2;
        }
    }

    /// The leaf with the smallest key and that key.
    #[inline(always)]
    pub fn min(&self) -> (usize, f64) {
        let i = self.tree[1] as usize;
        (i, self.keys[i])
    }

    pub fn key(&self, i: usize) -> f64 {
        self.keys[i]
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
