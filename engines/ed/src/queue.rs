//! Event queues over particles, each particle holding one pending event
//! time (its key); both give the smallest key with ties to the lower index,
//! so they process events in the same order.
//!
//! - [`Calendar`] (after Paul 2007): buckets of a fixed width in time,
//!   O(1) per update; only the current bucket is ordered (a sorted array,
//!   sorted once when it comes up: a binary heap's sift on every pop
//!   mispredicted a branch per level).
//!   The width follows the event rate, so a cooling gas whose time scales
//!   slow by decades keeps a few events per bucket.
//! - [`Tournament`]: a tournament tree, O(log N) per update; kept as the
//!   reference the calendar is tested (and benchmarked) against.

use crate::permute::permute;
use hardsoft_core::{CheckpointError, Dec, Enc};
use std::cmp::Ordering;

/// Not in any bucket (key infinite).
const NOWHERE: u32 = u32::MAX;
/// In the ordered current bucket.
const IN_CURRENT: u32 = u32::MAX - 1;
/// Events per bucket the width aims at.
const EVENTS_PER_BUCKET: f64 = 8.0;

/// An entry of the current bucket: ordered so that the smallest time, ties
/// to the lower particle, is the greatest (the last of the sorted bucket).
#[derive(Clone, Copy, Debug)]
struct Entry(f64, u32);

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// One particle's key and links in its bucket's list: one cache line
/// access for the three (the place stays apart: 16 bytes, not 24).
#[derive(Clone, Copy, Debug)]
struct Node {
    key: f64,
    next: u32,
    prev: u32,
}

pub struct Calendar {
    node: Vec<Node>,
    /// Where each particle's event is: a bucket of the ring, the overflow
    /// list (`nb`), the current bucket, or nowhere; with links in its
    /// bucket's list.
    place: Vec<u32>,
    /// List heads: `nb` ring buckets, then the overflow list.
    heads: Vec<u32>,
    nb: usize,
    /// Bucket `a` covers `[origin + a·width, origin + (a+1)·width)`; the
    /// origin moves to the present at every rebuild.
    origin: f64,
    width: f64,
    inv_width: f64,
    /// Current bucket (absolute), and the first bucket of this ring turn.
    cur: u64,
    turn_start: u64,
    /// Events taken from the queue during this turn (for the width).
    popped: u64,
    /// The current bucket's events, ascending (the next event last); each
    /// particle with place `IN_CURRENT` exactly once.
    current: Vec<Entry>,
    live: usize,
}

impl Calendar {
    pub fn new(n: usize) -> Self {
        let nb = (n / 2).next_power_of_two().max(16);
        Self {
            node: vec![Node { key: f64::INFINITY, next: NOWHERE, prev: NOWHERE }; n],
            place: vec![NOWHERE; n],
            heads: vec![NOWHERE; nb + 1],
            nb,
            origin: 0.0,
            width: 1.0,
            inv_width: 1.0,
            cur: 0,
            turn_start: 0,
            popped: 0,
            current: Vec::new(),
            live: 0,
        }
    }

    pub fn key(&self, i: usize) -> f64 {
        self.node[i].key
    }

    /// Sets every key from `key` and chooses the width from them, with the
    /// origin at `now`: O(N).
    pub fn rebuild(&mut self, now: f64, mut key: impl FnMut(usize) -> f64) {
        for i in 0..self.node.len() {
            self.node[i].key = key(i);
        }
        self.rebucket(now);
    }

    /// [`Self::rebuild`] from the keys as they are (see [`Self::set_key`]).
    pub fn rebucket(&mut self, now: f64) {
        // Each particle's next event lies on average `mean(key − now)`
        // ahead, so the gas has about `live / mean(key − now)` events per
        // unit time (fewer than happen: predictions get superseded; the
        // first turn of the ring corrects it).
        let (mut sum, mut live) = (0.0, 0usize);
        for k in self.node.iter().map(|n| n.key) {
            if k.is_finite() {
                sum += (k - now).max(0.0);
                live += 1;
            }
        }
        let live = live.max(1) as f64;
        self.reorigin(now, EVENTS_PER_BUCKET * sum / (live * live));
    }

    /// Sets `i`'s key without bucketing it: for setting every key before
    /// [`Self::rebucket`] (the buckets are inconsistent until then).
    pub fn set_key(&mut self, i: usize, t: f64) {
        self.node[i].key = t;
    }

    /// Moves each particle's key to its new index (old `p` to `new_of[p]`,
    /// as `permute` does) and re-buckets with the origin at `now`.
    pub fn renumber(&mut self, now: f64, new_of: &[u32], done: &mut [u64]) {
        permute(&mut self.node, new_of, done);
        self.rebucket(now);
    }

    /// Bytes held on the heap.
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of::<Node>() * self.node.capacity()
            + 4 * (self.place.capacity() + self.heads.capacity())
            + std::mem::size_of::<Entry>() * self.current.capacity()
    }

    /// Re-buckets every event with the origin at `now` and bucket `width`.
    fn reorigin(&mut self, now: f64, width: f64) {
        self.width = if width > 0.0 && width.is_finite() { width } else { 1.0 };
        self.inv_width = 1.0 / self.width;
        self.origin = now;
        self.cur = 0;
        self.turn_start = 0;
        self.popped = 0;
        self.live = 0;
        self.current.clear();
        self.heads.fill(NOWHERE);
        self.place.fill(NOWHERE);
        for i in 0..self.node.len() {
            let k = self.node[i].key;
            if k.is_finite() {
                self.node[i].key = f64::INFINITY;
                self.update(i, k);
            }
        }
    }

    #[inline(always)]
    fn bucket(&self, t: f64) -> u64 {
        // Monotone in t, so buckets never reorder two events; an event a
        // hair before the current bucket's start (round-off) belongs to it.
        (((t - self.origin) * self.inv_width).max(0.0) as u64).max(self.cur)
    }

    #[inline(always)]
    fn link(&mut self, i: usize, list: usize) {
        let h = self.heads[list];
        self.node[i].next = h;
        self.node[i].prev = NOWHERE;
        if h != NOWHERE {
            self.node[h as usize].prev = i as u32;
        }
        self.heads[list] = i as u32;
        self.place[i] = list as u32;
    }

    #[inline(always)]
    fn unlink(&mut self, i: usize) {
        let Node { prev: p, next: n, .. } = self.node[i];
        if p != NOWHERE {
            self.node[p as usize].next = n;
        } else {
            self.heads[self.place[i] as usize] = n;
        }
        if n != NOWHERE {
            self.node[n as usize].prev = p;
        }
    }

    /// Sets the key of particle `i` (∞: no event).
    #[inline]
    pub fn update(&mut self, i: usize, t: f64) {
        let old = self.node[i].key;
        if t == old {
            return;
        }
        match self.place[i] {
            NOWHERE => {}
            IN_CURRENT => self.leave_current(i, old),
            _ => self.unlink(i),
        }
        if old.is_finite() {
            self.live -= 1;
        }
        self.node[i].key = t;
        if !t.is_finite() {
            self.place[i] = NOWHERE;
            return;
        }
        self.live += 1;
        let a = self.bucket(t);
        if a == self.cur {
            // Rare: an event due within the current bucket.
            let e = Entry(t, i as u32);
            let at = self.current.partition_point(|x| *x < e);
            self.current.insert(at, e);
            self.place[i] = IN_CURRENT;
        } else if a < self.turn_start + self.nb as u64 {
            self.link(i, (a % self.nb as u64) as usize);
        } else {
            self.link(i, self.nb);
        }
    }

    /// Takes `i` (key `key`) out of the current bucket: mostly the last
    /// entry, the event just taken.
    #[inline(always)]
    fn leave_current(&mut self, i: usize, key: f64) {
        let e = Entry(key, i as u32);
        match self.current.last() {
            Some(&Entry(_, j)) if j as usize == i => {
                self.current.pop();
            }
            _ => {
                let at = self.current.partition_point(|x| *x < e);
                debug_assert_eq!(self.current[at].1 as usize, i);
                self.current.remove(at);
            }
        }
    }

    /// The particle with the smallest key and that key (∞ when none).
    #[inline]
    pub fn min(&mut self) -> (usize, f64) {
        loop {
            if let Some(&Entry(t, i)) = self.current.last() {
                return (i as usize, t);
            }
            if self.live == 0 {
                return (0, f64::INFINITY);
            }
            self.advance();
        }
    }

    /// Moves to the next bucket and orders its events.
    fn advance(&mut self) {
        self.cur += 1;
        if self.cur == self.turn_start + self.nb as u64 {
            // A turn of the ring: adapt the width to the event rate seen,
            // or bring the overflow in reach.
            let expected = EVENTS_PER_BUCKET * self.nb as f64;
            let seen = self.popped as f64;
            if seen > 2.0 * expected || seen < 0.5 * expected {
                // The width that would have held EVENTS_PER_BUCKET (at most
                // 64 times wider at once when the turn was empty).
                let now = self.origin + self.cur as f64 * self.width;
                let width = self.width * (expected / seen.max(expected / 64.0));
                return self.reorigin(now, width);
            }
            self.turn_start = self.cur;
            self.popped = 0;
            let mut j = std::mem::replace(&mut self.heads[self.nb], NOWHERE);
            while j != NOWHERE {
                let ju = j as usize;
                j = self.node[ju].next;
                let t = self.node[ju].key;
                self.node[ju].key = f64::INFINITY;
                self.live -= 1;
                self.update(ju, t);
            }
        }
        let list = (self.cur % self.nb as u64) as usize;
        let mut j = std::mem::replace(&mut self.heads[list], NOWHERE);
        while j != NOWHERE {
            let ju = j as usize;
            j = self.node[ju].next;
            self.current.push(Entry(self.node[ju].key, ju as u32));
            self.place[ju] = IN_CURRENT;
        }
        // A total order (particles differ), so the same sort every time.
        self.current.sort_unstable();
    }

    /// The particle of the `k`-th event after the smallest (`k ≥ 1`) when
    /// the current bucket holds it: a hint of what comes next, for
    /// prefetching (later updates may still reorder the bucket).
    #[inline(always)]
    pub fn upcoming(&self, k: usize) -> Option<usize> {
        let n = self.current.len();
        (n > k).then(|| self.current[n - 1 - k].1 as usize)
    }

    /// Counts one event taken (for the width adaptation).
    #[inline(always)]
    pub fn taken(&mut self) {
        self.popped += 1;
    }

    /// Every field as it is (a checkpoint), the current bucket in its order.
    pub fn save(&self, e: &mut Enc) {
        e.f64s(&self.node.iter().map(|n| n.key).collect::<Vec<_>>());
        e.u32s(&self.place);
        e.u32s(&self.node.iter().map(|n| n.next).collect::<Vec<_>>());
        e.u32s(&self.node.iter().map(|n| n.prev).collect::<Vec<_>>());
        e.u32s(&self.heads);
        for x in [self.origin, self.width, self.inv_width] {
            e.f64(x);
        }
        for x in [self.cur, self.turn_start, self.popped] {
            e.u64(x);
        }
        e.usize(self.live);
        e.seq(&self.current, |e, &Entry(t, i)| {
            e.f64(t);
            e.u32(i);
        });
    }

    /// Reads what [`Calendar::save`] wrote for `n` particles.
    pub fn load(d: &mut Dec, n: usize) -> Result<Self, CheckpointError> {
        let (key, place, next, prev, heads) = (d.f64s()?, d.u32s()?, d.u32s()?, d.u32s()?, d.u32s()?);
        let (origin, width, inv_width) = (d.f64()?, d.f64()?, d.f64()?);
        let (cur, turn_start, popped, live) = (d.u64()?, d.u64()?, d.u64()?, d.usize()?);
        let current = d.seq(12, |d| Ok(Entry(d.f64()?, d.u32()?)))?;
        let nb = heads.len().wrapping_sub(1);
        let invalid = |what: String| Err(CheckpointError::Invalid(format!("event calendar: {what}")));
        if [key.len(), place.len(), next.len(), prev.len()].iter().any(|&l| l != n) {
            return invalid(format!(
                "arrays of {}, {}, {}, {} entries for {n} particles",
                key.len(),
                place.len(),
                next.len(),
                prev.len()
            ));
        }
        if !nb.is_power_of_two() || nb < 16 {
            return invalid(format!("{} list heads", heads.len()));
        }
        let link_ok = |l: &u32| *l == NOWHERE || (*l as usize) < n;
        let place_ok = |p: &u32| *p == NOWHERE || *p == IN_CURRENT || (*p as usize) <= nb;
        if !(next.iter().chain(&prev).chain(&heads).all(link_ok) && place.iter().all(place_ok)) {
            return invalid("a link or place out of range".into());
        }
        // The current bucket: every particle placed there once, at its key,
        // in order.
        let in_current = place.iter().filter(|&&p| p == IN_CURRENT).count();
        let fits = current.len() == in_current
            && current
                .iter()
                .all(|e| (e.1 as usize) < n && place[e.1 as usize] == IN_CURRENT && key[e.1 as usize] == e.0)
            && current.windows(2).all(|w| w[0] < w[1]);
        if !fits || live != key.iter().filter(|k| k.is_finite()).count() {
            return invalid("the current bucket or the live count do not fit the keys".into());
        }
        let node = key.iter().zip(&next).zip(&prev).map(|((&key, &next), &prev)| Node { key, next, prev }).collect();
        Ok(Self { node, place, heads, nb, origin, width, inv_width, cur, turn_start, popped, current, live })
    }
}

pub struct Tournament {
    len: usize,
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
        Self { len: n, leaves, nodes }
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

    /// Sets every leaf's key from `key` and replays all matches: O(N).
    pub fn rebuild(&mut self, key: impl Fn(usize) -> f64) {
        let n = self.leaves;
        for i in 0..n {
            let k = if i < self.len { key(i) } else { f64::INFINITY };
            self.nodes[n + i] = (k, i as u32);
        }
        for node in (1..n).rev() {
            self.nodes[node] = Self::winner(self.nodes[2 * node], self.nodes[2 * node + 1]);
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
    fn calendar_matches_the_tournament_under_event_like_updates() {
        // Keys only move forward from the current minimum, spread over
        // decades of time scale (the slowing of a cooling gas), with ties.
        for n in [1usize, 2, 37, 1000] {
            let mut q = Tournament::new(n);
            let mut c = Calendar::new(n);
            let mut x: u64 = 99;
            let mut rnd = || {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (x >> 11) as f64 / (1u64 << 53) as f64
            };
            c.rebuild(0.0, |_| f64::INFINITY);
            for i in 0..n {
                let k = rnd();
                q.update(i, k);
                c.update(i, k);
            }
            for step in 0..50_000 {
                let (i, t) = q.min();
                assert_eq!(c.min(), (i, t), "n={n} step={step}");
                c.taken();
                let scale = 10f64.powf((step / 5000) as f64 * 0.5);
                let dt = if rnd() < 0.05 { 0.0 } else { (rnd() * scale * 100.0).round() / 100.0 };
                let k = if rnd() < 0.01 { f64::INFINITY } else { t + dt };
                q.update(i, k);
                c.update(i, k);
                let j = (rnd() * n as f64) as usize % n;
                let kj = if q.key(j).is_finite() { t + rnd() * scale } else { q.key(j) };
                q.update(j, kj);
                c.update(j, kj);
                if q.min().1 == f64::INFINITY {
                    for i in 0..n {
                        q.update(i, t + rnd());
                        c.update(i, q.key(i));
                    }
                }
            }
        }
    }

    #[test]
    fn a_loaded_calendar_continues_as_the_saved_one() {
        // Saved at every step of a run that crosses ring turns and
        // re-origins, with ties and events due within the current bucket.
        let n = 300;
        let mut a = Calendar::new(n);
        let mut x: u64 = 5;
        let mut rnd = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        a.rebuild(0.0, |i| i as f64 * 0.01);
        for step in 0..20_000 {
            let mut e = Enc::new();
            a.save(&mut e);
            let bytes = e.into_bytes();
            let mut b = Calendar::load(&mut Dec::new(&bytes), n).unwrap();
            let mut again = Enc::new();
            b.save(&mut again);
            assert_eq!(again.into_bytes(), bytes, "step {step}");
            let (i, t) = a.min();
            assert_eq!(b.min(), (i, t), "step {step}");
            let dt = if rnd() < 0.1 { 0.0 } else { rnd() * (1.0 + (step / 2000) as f64 * 10.0) };
            let j = (rnd() * n as f64) as usize % n;
            let kj = t + rnd();
            for q in [&mut a, &mut b] {
                q.taken();
                q.update(i, t + dt);
                q.update(j, kj);
            }
        }
        let mut e = Enc::new();
        a.save(&mut e);
        let bytes = e.into_bytes();
        assert!(Calendar::load(&mut Dec::new(&bytes), n + 1).is_err(), "another particle count");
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
