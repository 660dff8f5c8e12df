//! One engine step, and one pair-list rebuild alone, on fixed-seed polydisperse beds (2,500 and
//! 50,000 spheres, diameters 2.54–25.4 mm), on 1 and 2 threads. Each bench warms up 200 steps
//! first so the bed has contacts with history and the pair list has been rebuilt. The ratio
//! rebuild/step says how much a rebuild costs in steps (the run's `neighbour_builds` in
//! `run.json` says how often it happens). Run:
//! `cargo bench --bench step` (add `-- --save-baseline NAME` to keep a baseline).
//!
//! `strike/N` times one step while the study's 76.2 mm steel ball presses into the same beds at
//! 10.8 m/s (from its first contact on): the ball's contacts, on top of the step. Each timed
//! run of 200 steps restarts from the same state (the restore is not timed).
//!
//! `dense/N` times one step of the study's dense state (run 1 after 6 strikes, from the
//! committed checkpoint), 200 steps into strike 7.

use criterion::{criterion_group, Criterion, Throughput};
use dembreak::fixtures::{polydisperse_bed, polydisperse_bed_with};
use dembreak::sim::Simulation;
use std::time::{Duration, Instant};

/// The study's ball, dropped at the centre, and its contact with the steel floor.
const BALL: &str = "[ball]\nmaterial = \"steel\"\ndiameter = 0.0762\nimpact_speed = 10.8\nperiod = 0.5\n\
position = \"centre\"\n[[pairs]]\nmaterials = [\"steel\", \"steel\"]\nfriction = 0.45\nrolling_friction = 0.02\n\
normal_damping = 1.8e-5\n";

/// Steps timed per restart of a strike bench.
const STRIKE_STEPS: u64 = 200;

/// Time single steps from `sim`'s state, restarting from it every [`STRIKE_STEPS`] steps (the
/// restore is not timed).
fn steps_from(b: &mut criterion::Bencher, sim: &Simulation, threads: usize) {
    let ck = sim.checkpoint(Vec::new());
    let fresh = || Simulation::restore(sim.setup.clone(), ck.state.clone(), threads).expect("restore");
    b.iter_custom(|iters| {
        let mut total = Duration::ZERO;
        let mut s = fresh();
        for i in 0..iters {
            if i > 0 && i % STRIKE_STEPS == 0 {
                s = fresh();
            }
            let t = Instant::now();
            s.step().expect("step");
            total += t.elapsed();
        }
        total
    });
}

fn step(c: &mut Criterion) {
    for (n, samples) in [(2_500usize, 50usize), (50_000, 10)] {
        let mut group = c.benchmark_group(format!("step/{n}"));
        group.sample_size(samples).measurement_time(Duration::from_secs(if n > 10_000 { 20 } else { 8 }));
        group.throughput(Throughput::Elements(n as u64));
        for threads in [1usize, 2] {
            let mut sim = polydisperse_bed(n, 42, threads);
            for _ in 0..200 {
                sim.step().expect("step");
            }
            group.bench_function(format!("threads={threads}"), |b| b.iter(|| sim.step().expect("step")));
            group.bench_function(format!("rebuild/threads={threads}"), |b| b.iter(|| sim.rebuild().expect("rebuild")));
        }
        group.finish();
    }
}

fn strike(c: &mut Criterion) {
    for (n, samples) in [(2_500usize, 20usize), (50_000, 10)] {
        let mut group = c.benchmark_group(format!("strike/{n}"));
        group.sample_size(samples).measurement_time(Duration::from_secs(if n > 10_000 { 20 } else { 8 }));
        group.throughput(Throughput::Elements(n as u64));
        for threads in [1usize, 2] {
            let mut sim = polydisperse_bed_with(n, 42, threads, BALL);
            for _ in 0..200 {
                sim.step().expect("step");
            }
            sim.start_cycle().expect("start a cycle");
            while sim.state.particles.ball_touch.iter().all(|&t| t == 0) {
                sim.step().expect("step");
            }
            eprintln!(
                "strike/{n}: the ball's contacts visit {} of {} particles",
                sim.ball_visits(),
                sim.state.particles.len()
            );
            group.bench_function(format!("threads={threads}"), |b| steps_from(b, &sim, threads));
        }
        group.finish();
    }
}

/// `dense/threads=N` (and `dense/threads=1/baseline`, the hot loops without AVX2): one step of
/// the study's own dense state, run 1 after 6 strikes
/// (`data/checkpoints/paper-run1-strike6.h5`, 6,857 particles, most of them fragments, a third
/// of the mass in flight), from the start of strike 7 on: the workload of the λ ensemble's
/// later strikes. Each timed run of 200 steps restarts from the same state, 200 steps into the
/// strike (the restore is not timed).
fn dense(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/checkpoints/paper-run1-strike6.h5");
    let mut group = c.benchmark_group("dense");
    group.sample_size(10).measurement_time(Duration::from_secs(20));
    for threads in [1usize, 2] {
        let ck = dembreak::io::checkpoint::read(&path).expect("the committed dense checkpoint");
        let mut sim = Simulation::from_checkpoint(ck, &path, threads).expect("restore");
        group.throughput(Throughput::Elements(sim.state.particles.len() as u64));
        sim.in_pool(|sim| {
            sim.start_cycle().expect("start a cycle");
            for _ in 0..200 {
                sim.step().expect("step");
            }
        });
        group.bench_function(format!("threads={threads}"), |b| steps_from(b, &sim, threads));
        if threads == 1 && dembreak::simd::avx2() {
            // The hot loops' baseline (SSE2) version beside their AVX2 one: the same bits.
            dembreak::simd::force_baseline(true);
            group.bench_function("threads=1/baseline", |b| steps_from(b, &sim, threads));
            dembreak::simd::force_baseline(false);
        }
    }
    group.finish();
}

criterion_group!(benches, step, strike, dense);
/// criterion's plots go through plotters' ab_glyph text (enabled by the analysis plots), which
/// needs the bundled font registered first.
fn main() {
    dembreak::analysis::plot::register_fonts();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
