//! Criterion benchmarks of the MD hot kernels on the throughput scene
//! (3D, ν = 0.25, τ_c(0) = 0.01, dt = t_c/50, r = 0.9, lattice start melted
//! for about two collisions per particle), on rayon pools of 1 and 2
//! threads: one whole step, the contact search + force sum, a neighbour
//! list rebuild. `cargo bench -p hardsoft-md --bench kernels [-- FILTER]`;
//! `HARDSOFT_BENCH_N` sets N (default 32768).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hardsoft_core::{lattice, theory, Engine, Target};
use hardsoft_md::{MdConfig, MdEngine};

fn engine(n: usize) -> MdEngine<3> {
    let nu = 0.25;
    let state = lattice::lattice_start::<3>(n, nu, 1);
    let tc = 0.01 * theory::enskog_time(3, nu, 1.0, 1.0, 1.0);
    let config = MdConfig {
        contact_time: tc,
        restitution: 0.9,
        dt: tc / 50.0,
        clamp: false,
        max_overlap: 0.5,
        contact_stats: false,
    };
    let mut md = MdEngine::new(&state, config).expect("engine");
    md.advance(Target::Collisions(n as u64)).expect("warm-up");
    md
}

fn kernels(c: &mut Criterion) {
    let n: usize = std::env::var("HARDSOFT_BENCH_N").ok().and_then(|s| s.parse().ok()).unwrap_or(32768);
    let base = engine(n);
    let mut group = c.benchmark_group(format!("md_3d_n{n}"));
    group.sample_size(20);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(format!("step/{threads}t"), |b| {
            // One engine that keeps stepping: list rebuilds come at their
            // own rate (a copy per batch would replay the same rebuild).
            let mut md = base.clone();
            b.iter(|| pool.install(|| md.step().expect("step")))
        });
        group.bench_function(format!("forces/{threads}t"), |b| {
            let mut md = base.clone();
            b.iter(|| pool.install(|| md.kernel_forces()))
        });
        group.bench_function(format!("rebuild/{threads}t"), |b| {
            let mut md = base.clone();
            b.iter(|| pool.install(|| md.kernel_rebuild()))
        });
    }
    group.finish();
}

criterion_group!(benches, kernels);
criterion_main!(benches);
