//! The study's bed (`data/scenes/bed-settle.toml`, 50 limestone spheres of 25.4 mm in the
//! 101.6 mm periodic square) settles at rest under gravity.
//!
//! At rest the bed is in static equilibrium: the floor's Hertz forces `(4/3)E*√R δ^{3/2}`
//! carry exactly the bed's weight. The test checks that every sphere is slower than 1e-3 m/s
//! and that the floor forces add up to the weight within 0.5 % (what is left is the slow creep
//! of the bed and its damping forces). It also reports the deepest overlap: the static Hertz
//! overlap of one sphere weight on the floor is 0.31 % of a radius for these soft (Y = 10 MPa)
//! spheres, and force chains put up to about 6 weights on a floor contact, about 1.0–1.25 %
//! of a radius depending on the bed's seed. The test asserts the bound of docs/physics.md, "Materials and pairs": the deepest
//! overlap is at most 1.5 % of a radius (6 weights on one floor contact: 0.31 % × 6^{2/3} =
//! 1.03 %, with margin for the polydisperse force chains of a random bed).

use dembreak::contact::PairParams;
use dembreak::domain::Domain;
use dembreak::io::checkpoint;
use dembreak::run::{run_scene, RunOptions};
use glam::DVec3;
use std::path::Path;

#[test]
fn study_bed_settles_at_rest_in_static_equilibrium() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/bed-settle.toml"));
    run_scene(scene, dir.path(), &RunOptions { quiet: true, ..Default::default() }).unwrap();
    let ck = checkpoint::read(&dir.path().join("final.h5")).unwrap();
    let p = &ck.state.particles;
    assert_eq!(p.len(), 50);
    let domain = Domain { size: Some([0.1016, 0.1016]), floor: Some(0), gravity: DVec3::ZERO };
    let e_star = PairParams::mix([1e7, 1e7], [0.4, 0.4], 0.0, 0.0, 0.0).e_star;
    let (mut deepest, mut floor_force) = (0.0f64, 0.0);
    for k in 0..p.len() {
        assert!(p.velocity[k].length() < 1e-3, "sphere {} moves at {} m/s", p.id[k], p.velocity[k].length());
        let delta = (p.radius[k] - p.position[k].z).max(0.0);
        floor_force += 4.0 / 3.0 * e_star * p.radius[k].sqrt() * delta.powf(1.5);
        deepest = deepest.max(delta / p.radius[k]);
        for j in k + 1..p.len() {
            let d = domain.separation(p.position[k], p.position[j]).length();
            deepest = deepest.max((p.radius[k] + p.radius[j] - d) / p.radius[k].min(p.radius[j]));
        }
    }
    let weight = p.total_mass() * 9.81;
    eprintln!(
        "deepest overlap {:.3} % of a radius; floor carries {floor_force:.5} N of {weight:.5} N",
        100.0 * deepest
    );
    assert!((floor_force - weight).abs() < 5e-3 * weight, "floor {floor_force} N vs weight {weight} N");
    assert!(deepest <= 0.015, "deepest overlap {:.3} % of a radius exceeds the 1.5 % bound", 100.0 * deepest);
}
