//! Criterion benches of the ED hot kernels: pair prediction (Eq. 2 with the
//! early rejection) and the event queue.
//!
//! ```sh
//! cargo bench -p hardsoft-ed --bench kernels
//! ```

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hardsoft_core::Vector;
use hardsoft_ed::collision::{pair_time, pair_time_within};
use hardsoft_ed::queue::{Calendar, Tournament};

/// A reproducible stream of pairs at neighbour-cell distances (LCG).
fn pairs(n: usize) -> Vec<(Vector<3>, Vector<3>)> {
    let mut x: u64 = 0x9E3779B97F4A7C15;
    let mut u = || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..n)
        .map(|_| {
            let mut r = Vector::<3>::new(2.0 * u(), 2.0 * u(), 2.0 * u());
            while r.norm() < 1.0 {
                r *= 1.5;
            }
            (r, Vector::<3>::new(2.0 * u(), 2.0 * u(), 2.0 * u()))
        })
        .collect()
}

fn prediction(c: &mut Criterion) {
    let p = pairs(1024);
    c.bench_function("pair_time (1024 pairs)", |b| {
        b.iter(|| {
            let mut best = f64::INFINITY;
            for (r, v) in &p {
                if let Some(t) = pair_time(black_box(r), black_box(v), 1.0, 0.0) {
                    best = best.min(t);
                }
            }
            best
        })
    });
    c.bench_function("pair_time_within horizon 0.2 (1024 pairs)", |b| {
        b.iter(|| {
            let mut best = f64::INFINITY;
            for (r, v) in &p {
                if let Some(t) = pair_time_within(black_box(r), black_box(v), 1.0, 0.0, 0.2) {
                    best = best.min(t);
                }
            }
            best
        })
    });
}

/// The queue operations of one collision: take the earliest event, give
/// the particle a later time, and move a partner's time too.
fn queue(c: &mut Criterion) {
    fn rnd(x: &mut u64) -> f64 {
        *x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*x >> 11) as f64 / (1u64 << 53) as f64
    }
    for n in [8788usize, 256_000] {
        let mut x: u64 = 7;
        let mut q = Tournament::new(n);
        for i in 0..n {
            q.update(i, rnd(&mut x));
        }
        c.bench_function(&format!("tournament collision update (N = {n})"), |b| {
            b.iter(|| {
                let (i, t) = q.min();
                q.update(i, t + rnd(&mut x));
                let j = (rnd(&mut x) * n as f64) as usize % n;
                q.update(j, q.key(j).max(t) + 0.5 * rnd(&mut x));
            })
        });
        let mut x: u64 = 7;
        let mut cal = Calendar::new(n);
        cal.rebuild(0.0, |_| rnd(&mut x));
        c.bench_function(&format!("calendar collision update (N = {n})"), |b| {
            b.iter(|| {
                let (i, t) = cal.min();
                cal.taken();
                cal.update(i, t + rnd(&mut x));
                let j = (rnd(&mut x) * n as f64) as usize % n;
                cal.update(j, cal.key(j).max(t) + 0.5 * rnd(&mut x));
            })
        });
    }
}

criterion_group!(benches, prediction, queue);
criterion_main!(benches);
