//! The step's kernels apart, on the fixed-seed polydisperse beds (the feed and four fragment
//! classes, diameters 2.54–25.4 mm) at 2,551 and 50,000 spheres, on 1 and 2 threads: a full
//! neighbour build (`build`), the force loop (pair pass, ball contacts, particle sums and the
//! closing kick: `forces`; `forces/threads=1/baseline` the same with the baseline loops and the
//! scalar contact kernel instead of the AVX2 ones) and a whole step (`step`); and a breakage commit of 100 events on
//! the 2,551-sphere bed (`commit/100`, each from the same state; the restore is not timed);
//! and the cost of handing a stage's chunks to the threads (`dispatch/…`: the worker team
//! against a rayon region).
//! Each bed is warmed up 200 steps first (contacts with history, a rebuilt pair list).
//!
//! Run: `cargo bench --bench kernels`; compare with a baseline by
//! `cargo bench --bench kernels -- --save-baseline before` on the old commit and
//! `-- --baseline before` on the new one (`RAYON_NUM_THREADS` is not needed: each bench sets
//! its own thread count).

use criterion::{criterion_group, BatchSize, Criterion, Throughput};
use dembreak::breakage::commit::{Candidate, Origin};
use dembreak::fixtures::{polydisperse_bed, polydisperse_bed_with};
use dembreak::sim::Simulation;
use std::time::Duration;

const BREAKAGE: &str = "[breakage]\nf_mat = 9.24\nd_w_min = 0.0214\nalpha = [-0.353, 1.93]\nfeed_diameter = 0.0254\n";

fn kernels(c: &mut Criterion) {
    for (n, samples) in [(2_551usize, 30usize), (50_000, 10)] {
        let mut group = c.benchmark_group(format!("kernels/{n}"));
        group.sample_size(samples).measurement_time(Duration::from_secs(if n > 10_000 { 15 } else { 6 }));
        group.throughput(Throughput::Elements(n as u64));
        for threads in [1usize, 2] {
            let mut sim = polydisperse_bed(n, 42, threads);
            for _ in 0..200 {
                sim.step().expect("step");
            }
            group.bench_function(format!("build/threads={threads}"), |b| b.iter(|| sim.rebuild().expect("build")));
            group.bench_function(format!("forces/threads={threads}"), |b| b.iter(|| sim.force_loop()));
            if threads == 1 && dembreak::simd::avx2() {
                // The same force loop with the baseline loops and the scalar contact kernel
                // (the default above runs force-bearing pairs four at a time in AVX2 lanes).
                dembreak::simd::force_baseline(true);
                group.bench_function("forces/threads=1/baseline", |b| b.iter(|| sim.force_loop()));
                dembreak::simd::force_baseline(false);
            }
            group.bench_function(format!("step/threads={threads}"), |b| b.iter(|| sim.step().expect("step")));
        }
        group.finish();
    }
}

fn commit(c: &mut Criterion) {
    let mut group = c.benchmark_group("commit/2551");
    group.sample_size(20).measurement_time(Duration::from_secs(8));
    for threads in [1usize, 2] {
        let mut sim = polydisperse_bed_with(2_551, 42, threads, BREAKAGE);
        for _ in 0..200 {
            sim.step().expect("step");
        }
        let ck = sim.checkpoint(Vec::new());
        let setup = sim.setup.clone();
        let p = &sim.state.particles;
        // The 100 largest spheres that can break (ties by id), as if struck at 9 m/s (W_m = 40 J/kg).
        let law = sim.setup.breakage.as_ref().expect("a breakage law");
        let mut order: Vec<usize> = (0..p.len()).filter(|&k| law.can_break(2.0 * p.radius[k])).collect();
        assert!(order.len() >= 100, "{} spheres can break", order.len());
        order.sort_by(|&a, &b| p.radius[b].total_cmp(&p.radius[a]).then(p.id[a].cmp(&p.id[b])));
        let cands: Vec<Candidate> = order[..100]
            .iter()
            .map(|&k| Candidate { index: k, id: p.id[k], w_m: 40.0, origin: Origin::Doomed(None) })
            .collect();
        group.bench_function(format!("100/threads={threads}"), |b| {
            b.iter_batched(
                || Simulation::restore(setup.clone(), ck.state.clone(), threads).expect("restore"),
                |mut s| {
                    let mut c = cands.clone();
                    s.commit(&mut c).expect("commit")
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

/// `dispatch/…`: what handing one stage's chunks to the workers costs, 2 threads, 16 chunks of
/// a few hundred nanoseconds each (a small stage): the simulation's worker team
/// (`dembreak::team`) against a rayon region in a pool of the same size, as a step's stages
/// were run before the team, and the same chunks on one thread (`serial`). Over a step of
/// 0.1–0.5 ms there are five such stages.
fn dispatch(c: &mut Criterion) {
    use std::sync::atomic::{AtomicU64, Ordering};
    let mut group = c.benchmark_group("dispatch");
    group.sample_size(30).measurement_time(Duration::from_secs(4));
    let work = |sum: &AtomicU64, c: usize| {
        let mut x = c as u64;
        for _ in 0..200 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407));
        }
        sum.fetch_add(x, Ordering::Relaxed);
    };
    let sum = AtomicU64::new(0);
    group.bench_function("serial", |b| b.iter(|| (0..16usize).for_each(|c| work(&sum, c))));
    let team = dembreak::team::Team::new(2).expect("a team");
    group.bench_function("team/threads=2", |b| {
        b.iter(|| dembreak::team::install(&team, || dembreak::team::for_chunks(16, |c| work(&sum, c))))
    });
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a pool");
    group.bench_function("rayon/threads=2", |b| {
        use rayon::prelude::*;
        // Timed from inside the pool, as the run's driver loop steps (`Simulation::in_pool`).
        pool.install(|| b.iter(|| (0..16usize).into_par_iter().for_each(|c| work(&sum, c))))
    });
    group.finish();
}

criterion_group!(benches, kernels, commit, dispatch);
/// criterion's plots go through plotters' ab_glyph text (enabled by the analysis plots), which
/// needs the bundled font registered first.
fn main() {
    dembreak::analysis::plot::register_fonts();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
