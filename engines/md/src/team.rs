//! The threads of the MD's blocked loops. A step has two to four short
//! parallel loops (drift, contact search, and at a rebuild the wrap and
//! the list build), a few hundred microseconds apart at N ≈ 10^4–10^5. A
//! rayon worker that has gone to sleep between them takes tens of
//! microseconds to wake (measured on a 2-core VM: a region after 100 µs
//! of serial work took 74 µs for 20 µs of work), which ate the second
//! thread's gain. So while an engine advances with more than one thread,
//! a [`Team`] of threads spins between the loops, as OpenMP's do, and picks
//! up a loop's blocks within a fraction of a microsecond.
//!
//! Blocks are claimed from a counter by whichever thread is free; each
//! block writes only its own slot and the caller combines the slots in
//! block order, so results do not depend on which thread ran a block, nor
//! on the number of threads.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicUsize, Ordering};

/// The body of a parallel loop: block `k` of the current job.
type Job<'a> = &'a (dyn Fn(usize) + Sync);

/// Threads that wait, spinning, for the blocks of the next loop.
pub(crate) struct Team {
    /// Threads besides the caller's.
    helpers: u32,
    /// Incremented to publish a job.
    epoch: AtomicU32,
    /// The next block to claim.
    next: AtomicUsize,
    /// Helpers done with the current job.
    arrived: AtomicU32,
    /// The current job and its block count, valid from the publishing
    /// `epoch` increment until every helper has arrived.
    job: std::cell::UnsafeCell<Option<(Job<'static>, usize)>>,
    stop: AtomicBool,
    panicked: AtomicBool,
}

// SAFETY: `job` is written only by the owning thread, while no helper
// reads it (before an epoch is published and after all have arrived);
// everything else is atomic.
unsafe impl Sync for Team {}

thread_local! {
    /// The team of the engine advancing on this thread, if any.
    static CURRENT: Cell<*const Team> = const { Cell::new(std::ptr::null()) };
}

/// Runs `f` with a team of `threads` threads (the caller and `threads −
/// 1` helpers) serving the blocked loops it runs on this thread
/// ([`for_each_mut`]); with one thread, just `f`.
pub(crate) fn with_team<R>(threads: usize, f: impl FnOnce() -> R) -> R {
    if threads <= 1 || !CURRENT.with(|c| c.get().is_null()) {
        return f();
    }
    let team = Team {
        helpers: (threads - 1) as u32,
        epoch: AtomicU32::new(0),
        next: AtomicUsize::new(0),
        arrived: AtomicU32::new(0),
        job: std::cell::UnsafeCell::new(None),
        stop: AtomicBool::new(false),
        panicked: AtomicBool::new(false),
    };
    std::thread::scope(|s| {
        for _ in 0..team.helpers {
            s.spawn(|| team.serve());
        }
        // Stops the helpers however `f` ends (a panic included), so that
        // the scope can join them.
        struct Stop<'a>(&'a Team);
        impl Drop for Stop<'_> {
            fn drop(&mut self) {
                CURRENT.with(|c| c.set(std::ptr::null()));
                self.0.stop.store(true, Ordering::Release);
            }
        }
        let _stop = Stop(&team);
        CURRENT.with(|c| c.set(&team));
        f()
    })
}

impl Team {
    /// A helper's loop: wait for a new epoch, claim blocks, arrive.
    fn serve(&self) {
        let mut seen = 0u32;
        let mut spins = 0u32;
        loop {
            let e = self.epoch.load(Ordering::Acquire);
            if e == seen {
                if self.stop.load(Ordering::Acquire) {
                    return;
                }
                pause(&mut spins);
                continue;
            }
            seen = e;
            spins = 0;
            // SAFETY: the Acquire load saw the epoch the owner published
            // after writing `job`, and the owner does not touch `job` again
            // before this helper arrives.
            if let Some((job, blocks)) = unsafe { *self.job.get() } {
                self.claim(job, blocks);
            }
            self.arrived.fetch_add(1, Ordering::Release);
        }
    }

    /// Runs blocks of `job` until none is left.
    fn claim(&self, job: Job<'_>, blocks: usize) {
        loop {
            let k = self.next.fetch_add(1, Ordering::Relaxed);
            if k >= blocks {
                return;
            }
            if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(k))).is_err() {
                self.panicked.store(true, Ordering::Relaxed);
            }
        }
    }

    /// Runs `job(k)` for every `k < blocks` on the team and returns when all
    /// are done.
    fn run(&self, blocks: usize, job: Job<'_>) {
        // SAFETY: the lifetime is erased only for the time the helpers can
        // see the job: `run` does not return before every helper has
        // arrived, and clears it before returning.
        let erased: Job<'static> = unsafe { std::mem::transmute::<Job<'_>, Job<'static>>(job) };
        // SAFETY: every helper has arrived for the previous epoch (or none
        // was published), so none reads `job` now.
        unsafe { *self.job.get() = Some((erased, blocks)) };
        self.next.store(0, Ordering::Relaxed);
        self.arrived.store(0, Ordering::Relaxed);
        self.epoch.fetch_add(1, Ordering::Release);
        self.claim(job, blocks);
        let mut spins = 0u32;
        while self.arrived.load(Ordering::Acquire) < self.helpers {
            pause(&mut spins);
        }
        // SAFETY: all helpers have arrived.
        unsafe { *self.job.get() = None };
        if self.panicked.swap(false, Ordering::Relaxed) {
            panic!("a block of a parallel MD loop panicked on a helper thread");
        }
    }
}

/// One turn of a wait: spin, and now and then let another runnable thread
/// in (on an oversubscribed machine the thread waited for may need the
/// core).
fn pause(spins: &mut u32) {
    *spins = spins.wrapping_add(1);
    if spins.is_multiple_of(4096) {
        std::thread::yield_now();
    } else {
        std::hint::spin_loop();
    }
}

/// A pointer to the slots that blocks may share across threads: each
/// block touches only its own slot, claimed exactly once.
struct Slots<T>(*mut T);
// SAFETY: see `for_each_mut`: disjoint slots, each used by one thread.
unsafe impl<T: Send> Sync for Slots<T> {}

/// `work(k, &mut slots[k])` for every slot: on this thread's team when an
/// engine advances with one, else on the current rayon pool when it has
/// several threads, else in order here. Each block writes only its own
/// slot, so the results are the same every way.
pub(crate) fn for_each_mut<T: Send>(slots: &mut [T], work: impl Fn(usize, &mut T) + Sync) {
    use rayon::prelude::*;
    let n = slots.len();
    let team = CURRENT.with(|c| c.get());
    if n > 1 && !team.is_null() {
        let base = Slots(slots.as_mut_ptr());
        let job = |k: usize| {
            let base = &base;
            // SAFETY: `k < n` and each `k` is claimed once, so this is the
            // only reference to slot `k` while the loop runs; `slots` is
            // borrowed mutably for all of it.
            work(k, unsafe { &mut *base.0.add(k) });
        };
        // SAFETY: set by `with_team` on this thread, and cleared before the
        // team is dropped.
        unsafe { &*team }.run(n, &job);
    } else if n > 1 && rayon::current_num_threads() > 1 {
        slots.par_iter_mut().enumerate().for_each(|(k, s)| work(k, s));
    } else {
        slots.iter_mut().enumerate().for_each(|(k, s)| work(k, s));
    }
}

/// Whether a loop of `blocks` blocks would run on more than one thread.
pub(crate) fn parallel(blocks: usize) -> bool {
    blocks > 1 && (!CURRENT.with(|c| c.get()).is_null() || rayon::current_num_threads() > 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_block_runs_once_and_results_do_not_depend_on_the_team() {
        for threads in [1, 2, 3] {
            with_team(threads, || {
                for round in 0..2000usize {
                    let n = round % 37;
                    let mut slots = vec![0usize; n];
                    for_each_mut(&mut slots, |k, s| *s += k * k + round);
                    assert!(slots.iter().enumerate().all(|(k, &s)| s == k * k + round), "{threads}: {slots:?}");
                }
            });
        }
    }

    #[test]
    fn a_panicking_block_panics_the_caller_and_the_team_stops() {
        let r = std::panic::catch_unwind(|| {
            with_team(2, || {
                let mut slots = vec![0u8; 64];
                for_each_mut(&mut slots, |k, _| assert!(k != 40, "block 40"));
            })
        });
        assert!(r.is_err());
        // The thread's team was cleared: loops run without it again.
        assert!(CURRENT.with(|c| c.get()).is_null());
    }
}
