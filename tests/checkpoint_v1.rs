//! Checkpoints written before a change of the engine's internals still read and continue
//! exactly. `data/checkpoints/v1-small-strike-1.h5` is strike 1 of `data/scenes/small-strike.toml`
//! as engine 0.2.2 wrote it before the contact state moved out of the pair list (format
//! version 1, 573 particles, touching contacts with history). Extending it by one strike must
//! give the straight run's strike-2 rows of `impacts.csv`, `collisions.csv` and `losses.csv`,
//! and its final particles, bit for bit.

use dembreak::io::checkpoint;
use dembreak::run::{extend, run_scene, RunOptions};
use std::path::Path;

fn data(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn rows_of(path: &Path, impact: u64) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| l.split(',').next().unwrap().parse::<u64>().unwrap() == impact)
        .map(String::from)
        .collect()
}

#[test]
fn an_old_checkpoint_continues_like_the_straight_run() {
    let fixture = data("data/checkpoints/v1-small-strike-1.h5");
    let ck = checkpoint::read(&fixture).unwrap();
    assert_eq!(ck.state.impact, 1);
    assert!(ck.state.particles.len() > 500, "the fixture holds the broken bed");
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight");
    let opts = |n| RunOptions { impacts: Some(n), threads: 2, quiet: true, ..Default::default() };
    run_scene(&data("data/scenes/small-strike.toml"), &straight, &opts(2)).unwrap();
    let extended = dir.path().join("extended");
    extend(&fixture, &extended, &opts(1)).unwrap();
    for csv in ["impacts.csv", "collisions.csv", "losses.csv"] {
        let (a, b) = (rows_of(&straight.join(csv), 2), rows_of(&extended.join(csv), 2));
        assert!(!a.is_empty(), "{csv}: the straight run has strike-2 rows");
        assert_eq!(a, b, "{csv}: strike 2 differs after extending the old checkpoint");
    }
    let (sa, sb) =
        (checkpoint::read(&straight.join("final.h5")).unwrap(), checkpoint::read(&extended.join("final.h5")).unwrap());
    // Debug formatting of f64 is the shortest round-trip form: equal strings = equal bits.
    assert_eq!(format!("{:?}", sa.state.particles), format!("{:?}", sb.state.particles));
    assert_eq!(sa.state.rng, sb.state.rng);
}
