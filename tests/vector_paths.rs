//! The hot loops' AVX2 and baseline versions (`src/simd.rs`) give the same bits: the same
//! source compiled twice, so the same IEEE operations in the same order; and on the AVX2 path
//! the pair pass evaluates force-bearing pairs four at a time (`src/contact/lanes.rs`), where
//! the baseline calls the scalar contact law per pair. Both are run in one
//! process (the baseline forced with `simd::force_baseline`) on a strike that breaks spheres
//! (ball, floor, commits, every contact slot) and on 8,000 polydisperse spheres through a
//! breakage commit at 2 threads (many chunks of every parallel loop). One test function, so
//! that the process-wide switch is never flipped under another test.

mod common;

use dembreak::io::checkpoint;
use dembreak::run::{run_scene, RunOptions};
use dembreak::simd;

fn strike(out: &std::path::Path) -> (Vec<u8>, Vec<u8>, String, String) {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml");
    let info = run_scene(
        std::path::Path::new(scene),
        out,
        &RunOptions { impacts: Some(1), threads: 2, quiet: true, ..Default::default() },
    )
    .unwrap();
    assert!(info.breakage_commits > 0, "the strike breaks something");
    let ck = checkpoint::read(&out.join("final.h5")).unwrap();
    let read = |n: &str| std::fs::read(out.join(n)).unwrap();
    (read("impacts.csv"), read("collisions.csv"), format!("{:?}", ck.state.particles), info.vector_path.to_string())
}

fn bed() -> (String, String) {
    let mut sim = common::breaking_bed(8000, 7, 2, 30);
    common::break_large(&mut sim, 10);
    for _ in 0..40 {
        sim.step().unwrap();
    }
    assert!(sim.state.contacts.len() > 1536, "several pair chunks");
    (format!("{:?} {:?}", sim.state.particles, sim.state.ledger), format!("{:?}", sim.contact_history()))
}

#[test]
fn avx2_and_baseline_loops_give_the_same_bits() {
    simd::force_baseline(false);
    if !simd::avx2() {
        eprintln!("this CPU has no AVX2: only the baseline version exists here");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let vector = (strike(&dir.path().join("avx2")), bed());
    simd::force_baseline(true);
    assert!(!simd::avx2());
    let baseline = (strike(&dir.path().join("baseline")), bed());
    simd::force_baseline(false);
    assert_eq!((vector.0 .3.as_str(), baseline.0 .3.as_str()), ("avx2", "baseline"), "run.json names the path");
    assert_eq!(vector.0 .0, baseline.0 .0, "impacts.csv differs");
    assert_eq!(vector.0 .1, baseline.0 .1, "collisions.csv differs");
    assert_eq!(vector.0 .2, baseline.0 .2, "the strike's final particles differ");
    assert_eq!(vector.1 .0, baseline.1 .0, "the bed's particles or ledger differ");
    assert_eq!(vector.1 .1, baseline.1 .1, "the bed's contact histories differ");
}
