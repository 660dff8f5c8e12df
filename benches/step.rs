//! One engine step, and one pair-list rebuild alone, on fixed-seed polydisperse beds (2,500 and
//! 50,000 spheres, diameters 2.54–25.4 mm), on 1 and 2 threads. Each bench warms up 200 steps
//! first so the bed has contacts with history and the pair list has been rebuilt. The ratio
//! rebuild/step says how much a rebuild costs in steps (the run's `neighbour_builds` in
//! `run.json` says how often it happens). Run:
//! `cargo bench --bench step` (add `-- --save-baseline NAME` to keep a baseline).

use criterion::{criterion_group, Criterion, Throughput};
use dembreak::fixtures::polydisperse_bed;
use std::time::Duration;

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

criterion_group!(benches, step);
/// criterion's plots go through plotters' ab_glyph text (enabled by the analysis plots), which
/// needs the bundled font registered first.
fn main() {
    dembreak::analysis::plot::register_fonts();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
