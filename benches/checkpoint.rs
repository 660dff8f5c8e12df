//! Checkpoint write (atomic: temporary file, strong close, fsync, rename) and read at 100,000
//! particles, on a fixed-seed polydisperse bed with its contact histories.
//! Run: `cargo bench --bench checkpoint`.

use criterion::{criterion_group, Criterion, Throughput};
use dembreak::fixtures::polydisperse_bed;
use dembreak::io::checkpoint;
use std::time::Duration;

fn checkpoint_io(c: &mut Criterion) {
    let n = 100_000;
    let mut sim = polydisperse_bed(n, 7, 0);
    sim.step().expect("step");
    let ck = sim.checkpoint(vec![0; n]);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bench.h5");
    let mut group = c.benchmark_group(format!("checkpoint/{n}"));
    group.sample_size(10).measurement_time(Duration::from_secs(10));
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function("write", |b| b.iter(|| checkpoint::write(&path, &ck).expect("write")));
    checkpoint::write(&path, &ck).expect("write");
    eprintln!(
        "file size: {:.1} MB, {} touching contacts",
        std::fs::metadata(&path).unwrap().len() as f64 / 1e6,
        ck.history().len()
    );
    group.bench_function("read", |b| b.iter(|| checkpoint::read(&path).expect("read")));
    group.finish();
}

criterion_group!(benches, checkpoint_io);
/// criterion's plots go through plotters' ab_glyph text (enabled by the analysis plots), which
/// needs the bundled font registered first.
fn main() {
    dembreak::analysis::plot::register_fonts();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
