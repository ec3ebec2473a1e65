//! Prefetching the records of the events that come next. A step reads a
//! particle's body, events and list, its partner's, and the bodies of
//! both lists' members: at N ≈ 10^4 these no longer fit in L2, at
//! N ≈ 10^5–10^6 not in L3, so most reads wait on memory. The calendar's
//! current bucket tells which particles come next, and their records are
//! asked for while the present event is processed. Hints only: what is
//! computed does not depend on them.

use crate::state::{EdEngine, Strategy};
use crate::types::NONE;

/// Asks the CPU to bring the cache line of `p` into L1. Never faults, so
/// any address will do.
#[inline(always)]
fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint without architectural effect (SSE,
    // part of every x86-64 CPU).
    unsafe {
        use core::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Every cache line of the record at `p`.
#[inline(always)]
fn prefetch_all<T>(p: *const T) {
    for line in (0..core::mem::size_of::<T>()).step_by(64) {
        prefetch(p.cast::<u8>().wrapping_add(line));
    }
}

impl<const D: usize> EdEngine<D> {
    /// Prefetches for the two events after the present one: the
    /// particle's own records two events ahead, and one event ahead (whose
    /// events are then in cache) its partner's.
    #[inline(always)]
    pub(crate) fn prefetch_upcoming(&self) {
        let lists = self.strategy == Strategy::NeighbourLists;
        if let Some(k) = self.queue.upcoming(2) {
            prefetch(self.events.as_ptr().wrapping_add(k));
            prefetch(self.body.as_ptr().wrapping_add(k));
            if lists {
                prefetch_all(self.lists.as_ptr().wrapping_add(k));
            }
        }
        if let Some(k) = self.queue.upcoming(1) {
            let j = self.events[k].0[0].partner;
            if j != NONE {
                let j = j as usize;
                prefetch(self.body.as_ptr().wrapping_add(j));
                prefetch(self.stamp.as_ptr().wrapping_add(j));
                prefetch(self.events.as_ptr().wrapping_add(j));
                if lists {
                    prefetch_all(self.lists.as_ptr().wrapping_add(j));
                }
            }
        }
    }
}
