//! `--threads 1` and `--threads 2` give bit-identical `final.h5` particle datasets; and a bed
//! of 8,000 polydisperse spheres (many parallel chunks of 256 particles, `PARTICLE_CHUNK`, each
//! also the pair chunk of its spheres' slots) through a breakage commit is bit-identical on 1, 2
//! and 3 threads.
//!
//! Every floating-point sum in the engine has a fixed order (per-contact results, then
//! per-particle sums over the CSR index in slot order; maxima only as reductions), so the
//! thread count cannot change a single bit. The scene is a bed of 300 spheres settled under
//! gravity with friction, rolling resistance and damping, which exercises every contact slot,
//! the floor, and many pair-list rebuilds.

mod common;

use dembreak::io::checkpoint;
use dembreak::run::{run_scene, RunOptions};

fn scene() -> String {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/bed-settle.toml")).unwrap();
    base.replace("size = [0.1016, 0.1016]", "size = [0.3048, 0.3048]")
        .replace("count = 50", "count = 300")
        .replace("name = \"bed-settle\"", "name = \"bed-300\"")
}

#[test]
fn one_and_two_threads_give_identical_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bed-300.toml");
    std::fs::write(&path, scene()).unwrap();
    let mut snaps = Vec::new();
    for threads in [1, 2] {
        let out = dir.path().join(format!("t{threads}"));
        let info = run_scene(&path, &out, &RunOptions { threads, quiet: true, ..Default::default() }).unwrap();
        assert_eq!(info.threads, threads);
        snaps.push(checkpoint::read(&out.join("final.h5")).unwrap());
    }
    let (a, b) = (&snaps[0].state.particles, &snaps[1].state.particles);
    assert_eq!(a.len(), 300);
    // Debug formatting of f64 is the shortest round-trip form: equal strings = equal bits.
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_eq!(snaps[0].history(), snaps[1].history());
    assert_eq!(snaps[0].state.step, snaps[1].state.step);
}

/// 8,000 polydisperse spheres on the floor (diameters 2.54–25.4 mm; 32 particle chunks of 256
/// and dozens of pair chunks of 512): 40 steps, a breakage commit of twenty spheres (decided, as at peak
/// compression: placement draws, offsets, a dt change and a rebuild), 60 steps more.
#[test]
fn eight_thousand_spheres_through_a_commit_on_one_two_and_three_threads() {
    let mut results = Vec::new();
    for threads in [1, 2, 3] {
        let mut sim = common::breaking_bed(8000, 7, threads, 40);
        assert_eq!(sim.threads(), threads);
        let n_before = sim.state.particles.len();
        common::break_large(&mut sim, 20);
        assert!(sim.state.particles.len() > n_before);
        for _ in 0..60 {
            sim.step().unwrap();
        }
        assert!(sim.state.contacts.len() > 1536, "many pairs");
        assert!(sim.state.particles.len() > 8 * dembreak::integrate::PARTICLE_CHUNK, "several chunks per worker");
        results.push((
            format!("{:?}", sim.state.particles),
            sim.contact_history(),
            sim.state.ledger,
            sim.state.rng.clone(),
        ));
    }
    for r in &results[1..] {
        assert_eq!(r.0, results[0].0, "particle datasets differ between thread counts");
        assert_eq!(r.1, results[0].1);
        assert_eq!(r.2, results[0].2, "the energy ledger differs");
        assert_eq!(r.3, results[0].3);
    }
}
