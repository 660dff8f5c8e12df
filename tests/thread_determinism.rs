//! `--threads 1` and `--threads 2` give bit-identical `final.h5` particle datasets.
//!
//! Every floating-point sum in the engine has a fixed order (per-contact results, then
//! per-particle sums over the CSR index in slot order; maxima only as reductions), so the
//! thread count cannot change a single bit. The scene is a bed of 300 spheres settled under
//! gravity with friction, rolling resistance and damping, which exercises every contact slot,
//! the floor, and many pair-list rebuilds.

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
    assert_eq!(snaps[0].history, snaps[1].history);
    assert_eq!(snaps[0].state.step, snaps[1].state.step);
}
