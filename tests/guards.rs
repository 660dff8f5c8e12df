//! Guards that fail loudly (exit 1, a message naming the particle, the step and the quantity,
//! and the whole state in `DIR/diagnostic.h5`): a non-finite value, a sphere entirely below
//! the floor, a speed above the stability limit (100 × the impact speed, or 1 km/s without a
//! ball), and an energy residual above 1e-2 of the energy in play.

use dembreak::io::checkpoint;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dembreak")
}

const ELASTIC: &str = "[materials.limestone]\ndensity = 2580.0\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.4\n\
[materials.steel]\ndensity = 7800.0\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.4\nbreakable = false\n\
[[pairs]]\nmaterials = [\"limestone\", \"limestone\"]\nfriction = 0.0\n\
[[pairs]]\nmaterials = [\"steel\", \"limestone\"]\nfriction = 0.0\n\
[[pairs]]\nmaterials = [\"steel\", \"steel\"]\nfriction = 0.0\n";

fn sphere(mat: &str, d: f64, x: [f64; 3], v: [f64; 3]) -> String {
    format!(
        "[[particles]]\nmaterial = \"{mat}\"\ndiameter = {d}\nposition = [{}, {}, {}]\nvelocity = [{}, {}, {}]\n",
        x[0], x[1], x[2], v[0], v[1], v[2]
    )
}

/// Run a scene text with `dembreak run`; returns the output and the folder.
fn run(dir: &Path, name: &str, text: &str) -> (Output, PathBuf) {
    let scene = dir.join(format!("{name}.toml"));
    std::fs::write(&scene, text).unwrap();
    let out = dir.join(name);
    let o = Command::new(bin()).args(["run", scene.to_str().unwrap(), "--quiet", "--out"]).arg(&out).output().unwrap();
    (o, out)
}

/// Exit 1, one line naming the particle or quantity and the step, and a readable diagnostic.h5.
fn assert_stopped(o: &Output, out: &Path, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(needle) && err.contains("at step") && err.contains("diagnostic.h5"), "{err}");
    let ck = checkpoint::read(&out.join("diagnostic.h5")).expect("diagnostic.h5 is a checkpoint");
    assert!(ck.state.step > 0);
}

#[test]
fn a_speed_above_the_limit_stops_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "name = \"fast\"\n[domain]\ngravity = [0.0, 0.0, 0.0]\n{ELASTIC}{}[run]\nduration = 0.01\n",
        sphere("limestone", 0.0254, [0.0, 0.0, 0.0], [1500.0, 0.0, 0.0])
    );
    let (o, out) = run(dir.path(), "fast", &text);
    assert_stopped(&o, &out, "particle 1 moves at 1.5000e3 m/s");
    assert!(String::from_utf8_lossy(&o.stderr).contains("stability limit 1.0000e3 m/s"));
}

/// A 2.54 mm limestone sphere on the steel floor under a 76.2 mm steel sphere falling at
/// 10.8 m/s, no gravity, frictionless; `run` holds extra `[run]` keys.
fn pinch(run: &str) -> String {
    format!(
        "name = \"pinch\"\n[domain]\nfloor = \"steel\"\ngravity = [0.0, 0.0, 0.0]\n{ELASTIC}{}{}[run]\nduration = 0.02\n{run}",
        sphere("limestone", 0.00254, [0.0003, 0.0, 0.00127], [0.0; 3]),
        sphere("steel", 0.0762, [0.0, 0.0, 0.0408], [0.0, 0.0, -10.8])
    )
}

#[test]
fn a_sphere_below_the_floor_stops_the_run() {
    // A fragment pinched between the ball (a 1.8 kg sphere at 10.8 m/s) and the floor, no
    // breakage: squeezed entirely into the floor (tests/pinch_stability.rs).
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = run(dir.path(), "pinch", &pinch(""));
    assert_stopped(&o, &out, "particle 1 lies entirely below the floor");
}

#[test]
fn with_run_lost_drop_a_sphere_below_the_floor_joins_the_fines() {
    // The same pinch with `run.lost = "drop"` (for timing against LAMMPS, which drops such
    // spheres): the run goes on, the sphere leaves, and its mass is in the fines exactly.
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = run(dir.path(), "pinch", &pinch("lost = \"drop\"\n"));
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let ck = checkpoint::read(&out.join("final.h5")).expect("final.h5");
    let s = &ck.state;
    assert_eq!(s.stats.lost, 1);
    assert_eq!(s.particles.len(), 1, "only the steel sphere is left");
    assert!(s.particles.material.iter().all(|&m| m == 1), "the one left is steel");
    let m_small = 2580.0 * std::f64::consts::PI / 6.0 * 0.00254f64.powi(3);
    assert!((s.fines_mass - m_small).abs() <= 1e-15 * m_small, "{} vs {m_small}", s.fines_mass);
    let total = s.particles.total_mass() + s.fines_mass;
    assert!((total - s.feed_mass).abs() <= 1e-12 * s.feed_mass);
}

#[test]
fn an_energy_residual_above_the_limit_stops_the_run() {
    // Two elastic spheres colliding at 4 m/s with a fixed step of 0.9 of their Rayleigh time:
    // the collision gains energy (the speed stays far below the limit).
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "name = \"coarse\"\n[domain]\ngravity = [0.0, 0.0, 0.0]\n{ELASTIC}{}{}[time]\nstep = 1.0e-3\n[run]\nduration = 0.2\n",
        sphere("limestone", 0.0254, [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]),
        sphere("limestone", 0.0254, [0.03, 0.0, 0.0], [-2.0, 0.0, 0.0])
    );
    let (o, out) = run(dir.path(), "coarse", &text);
    assert_stopped(&o, &out, "energy residual");
    assert!(String::from_utf8_lossy(&o.stderr).contains("of the 8.8548e-2 J in play"));
}

#[test]
fn a_non_finite_value_stops_the_run() {
    // A checkpoint with a NaN velocity (as a corrupted state would be), extended.
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike-slow.toml"));
    let first = dir.path().join("first");
    let st = Command::new(bin())
        .args(["run", scene.to_str().unwrap(), "--impacts", "1", "--quiet", "--out"])
        .arg(&first)
        .status()
        .unwrap();
    assert!(st.success());
    let mut ck = checkpoint::read(&first.join("final.h5")).unwrap();
    ck.state.particles.velocity[3].y = f64::NAN;
    let bad = dir.path().join("nan.h5");
    checkpoint::write(&bad, &ck).unwrap();
    let out = dir.path().join("extended");
    let o = Command::new(bin())
        .arg("extend")
        .arg(&bad)
        .args(["--impacts", "1", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    // The NaN reaches the sphere's neighbours through their contacts within the first step; the
    // message names the first non-finite particle in storage order.
    assert_stopped(&o, &out, "has a non-finite value");
    assert!(String::from_utf8_lossy(&o.stderr).contains("dembreak: unstable step"));
}
