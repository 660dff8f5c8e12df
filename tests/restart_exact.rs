//! Exact restart (README, "Commands"): a run of 2N strikes and a run of N strikes extended by N give
//! bit-identical particle datasets and identical `impacts.csv` / `collisions.csv` rows, with
//! breakage on (N = 3); and a run interrupted by SIGINT mid-strike, extended to the same end,
//! is bit-identical to the uninterrupted one.
//!
//! Why it holds: a checkpoint holds every word the next step reads (particle fields including
//! forces, touching contacts' springs and sibling offsets, RNG words, ball, cycle phase, the
//! cycle's records so far). Strike boundaries are canonical points (reorder + rebuild) in both
//! paths. Mid-cycle, the restart keeps the stored order; its fresh pair list differs from the
//! straight run's only in non-touching pairs, which contribute exact zeros.

use dembreak::io::checkpoint;
use dembreak::run::{extend, run_scene, RunOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const N: u64 = 3;

fn scene() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike-slow.toml"))
}

fn quiet(impacts: u64) -> RunOptions {
    RunOptions { impacts: Some(impacts), threads: 2, quiet: true, ..Default::default() }
}

/// The straight run of 2N strikes, computed once per test binary.
fn straight() -> &'static PathBuf {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("straight");
        run_scene(scene(), &out, &quiet(2 * N)).unwrap();
        (dir, out)
    })
    .1
}

fn assert_same_particles(a: &Path, b: &Path) {
    let (ca, cb) = (checkpoint::read(a).unwrap(), checkpoint::read(b).unwrap());
    let (pa, pb) = (&ca.state.particles, &cb.state.particles);
    assert!(pa.len() > 8, "breakage happened");
    // Debug formatting of f64 is the shortest round-trip form: equal strings = equal bits.
    assert_eq!(format!("{pa:?}"), format!("{pb:?}"), "particle datasets differ");
    assert_eq!(ca.history(), cb.history());
    assert_eq!(ca.state.rng, cb.state.rng);
    assert_eq!((ca.state.step, ca.state.impact, ca.state.next_id), (cb.state.step, cb.state.impact, cb.state.next_id));
    assert_eq!(ca.state.fines_mass.to_bits(), cb.state.fines_mass.to_bits());
}

fn rows(path: &Path, skip_impacts_below: u64) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| l.split(',').next().unwrap().parse::<u64>().unwrap() > skip_impacts_below)
        .map(String::from)
        .collect()
}

#[test]
fn n_strikes_extended_by_n_equal_2n_strikes() {
    let full = straight();
    let tmp = tempfile::tempdir().unwrap();
    let first = tmp.path().join("first");
    run_scene(scene(), &first, &quiet(N)).unwrap();
    let second = tmp.path().join("second");
    let ck = first.join(format!("checkpoints/impact-{N:06}.h5"));
    extend(&ck, &second, &quiet(N)).unwrap();
    assert_same_particles(&full.join("final.h5"), &second.join("final.h5"));
    assert_eq!(rows(&full.join("impacts.csv"), N), rows(&second.join("impacts.csv"), 0));
    assert_eq!(rows(&full.join("collisions.csv"), N), rows(&second.join("collisions.csv"), 0));
    assert_eq!(rows(&full.join("impacts.csv"), 0)[..N as usize], rows(&first.join("impacts.csv"), 0)[..]);
    // The intermediate snapshot agrees too.
    assert_same_particles(&full.join(format!("checkpoints/impact-{N:06}.h5")), &ck);
}

#[test]
fn interrupted_run_extended_to_the_end_equals_the_straight_run() {
    let full = straight();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("interrupted");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dembreak"))
        .args(["run", scene().to_str().unwrap(), "--impacts", &(2 * N).to_string(), "--threads", "2", "--quiet"])
        .arg("--out")
        .arg(&out)
        .spawn()
        .unwrap();
    // Wait until strike 2 is under way (strike 1's row is written), then interrupt mid-strike.
    let start = Instant::now();
    loop {
        let done = std::fs::read_to_string(out.join("impacts.csv")).map(|t| t.lines().count()).unwrap_or(0);
        if done >= 2 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "the run did not reach strike 2");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(130), "exit status after SIGINT");
    let ck_path = out.join("interrupted.h5");
    let ck = checkpoint::read(&ck_path).unwrap();
    assert!(ck.state.in_cycle, "interrupted mid-strike");
    let remaining = 2 * N - ck.state.impact;
    extend(&ck_path, &out, &quiet(remaining)).unwrap();
    assert_same_particles(&full.join("final.h5"), &out.join("final.h5"));
    assert_eq!(rows(&full.join("impacts.csv"), 0), rows(&out.join("impacts.csv"), 0));
    assert_eq!(rows(&full.join("collisions.csv"), 0), rows(&out.join("collisions.csv"), 0));
}
