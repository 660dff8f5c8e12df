//! The bed and the strike speed at it (the cycle's placement): fliers are not bed, the ball
//! aims at the first bed sphere on its own vertical path, and a ball that must start higher
//! than V²/2g is held and still meets the bed at `impact_speed`.

mod common;
use common::{particle, study_materials};
use dembreak::breakage::commit::{Candidate, Origin};
use dembreak::progress::Reporter;
use dembreak::run::{run_strikes, simulation_from_toml};
use std::collections::HashMap;
use std::path::Path;

const R: f64 = 0.0127;
const C: f64 = 0.0508;

/// A scene: the study's materials and breakage law, a ball at the centre with `speed`, a
/// 0.1 s cycle, and the given particles.
fn scene(speed: f64, particles: &str) -> String {
    scene_in("size = [0.1016, 0.1016]\n", speed, particles)
}

/// [`scene`] in a box given by the `[domain]` line `size` (empty: unbounded, the ball at 0, 0).
fn scene_in(size: &str, speed: f64, particles: &str) -> String {
    format!(
        "name = \"bed-test\"\n[domain]\n{size}floor = \"steel\"\ngravity = [0.0, 0.0, -9.81]\n{}{particles}\
         [ball]\nmaterial = \"steel\"\ndiameter = 0.0762\nimpact_speed = {speed}\nperiod = 0.1\nposition = \"centre\"\n\
         {}[run]\nimpacts = 1\ncheckpoint_every = 1\nseed = 3\n",
        study_materials(),
        common::study_breakage("ball"),
    )
}

/// A limestone feed sphere resting on the floor (pressed in by 0.1 mm) at x, y.
fn resting(x: f64, y: f64) -> String {
    particle("limestone", 2.0 * R, [x, y, R - 1e-4], [0.0; 3], [0.0; 3])
}

fn rows(dir: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(dir.join("impacts.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines.map(|l| header.iter().zip(l.split(',')).map(|(k, v)| (k.to_string(), v.to_string())).collect()).collect()
}

fn num(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key].parse().unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

/// Run one strike of `text`, after `prepare` (on the built simulation), into `dir`.
fn strike(text: &str, dir: &Path, prepare: impl FnOnce(&mut dembreak::sim::Simulation)) -> HashMap<String, String> {
    let mut sim = simulation_from_toml(text, Path::new("bed-test.toml"), 1).unwrap();
    prepare(&mut sim);
    sim.in_pool(|sim| {
        sim.start_ledger();
        run_strikes(sim, 1, dir, false, &mut Reporter::new(true)).unwrap();
    });
    rows(dir).pop().unwrap()
}

#[test]
fn sibling_fragments_flying_above_are_not_bed() {
    // One bed sphere under the ball; a feed sphere high up beside the ball's path, broken in
    // flight: its fragments fly together with force-free offset contacts.
    let dir = tempfile::tempdir().unwrap();
    let flier = particle("limestone", 2.0 * R, [0.0, 0.0, 0.3], [0.0; 3], [0.0; 3]);
    let text = scene(1.0, &(resting(C, C) + &flier));
    let mut fragments = 0;
    let row = strike(&text, dir.path(), |sim| {
        let p = &sim.state.particles;
        let k = (0..p.len()).find(|&k| p.position[k].z > 0.2).unwrap();
        let mut c = vec![Candidate { index: k, id: p.id[k], w_m: 58.32, origin: Origin::Doomed(None) }];
        assert_eq!(sim.commit(&mut c).unwrap(), 1);
        fragments = sim.state.particles.len() - 1;
        // The siblings touch (offset contacts) but bear no force.
        assert!(sim.state.contacts.touch.iter().any(|&t| t != 0), "siblings start in contact");
    });
    assert!(fragments >= 2);
    assert!((num(&row, "bed_top") - (2.0 * R - 1e-4)).abs() < 1e-12, "bed top {}", row["bed_top"]);
    let v = num(&row, "ball_speed_at_bed");
    assert!((v - 1.0).abs() < 1e-3, "ball speed at the bed {v}");
    assert_eq!(num(&row, "flier_strikes"), 0.0);
    assert_eq!(num(&row, "ball_held"), 0.0);
    assert!(num(&row, "airborne") >= fragments as f64, "airborne {} < {fragments}", row["airborne"]);
    assert!(num(&row, "flier_mass_share") > 0.45, "flier share {}", row["flier_mass_share"]);
}

#[test]
fn the_ball_aims_at_the_bed_under_it_not_at_the_highest_sphere() {
    // Under the ball one sphere; away from its path (0.072 m from the axis, beyond R + r =
    // 0.0508 m) a stack of two, whose top is the bed's highest point.
    let dir = tempfile::tempdir().unwrap();
    let stack = resting(0.0, 0.0) + &particle("limestone", 2.0 * R, [0.0, 0.0, 3.0 * R - 3e-4], [0.0; 3], [0.0; 3]);
    let text = scene(3.5, &(resting(C, C) + &stack));
    let row = strike(&text, dir.path(), |_| {});
    assert!(num(&row, "bed_top") > 4.0 * R - 1e-3, "the stack is bed: top {}", row["bed_top"]);
    let v = num(&row, "ball_speed_at_bed");
    assert!((v / 3.5 - 1.0).abs() < 1e-3, "ball speed at the bed {v}");
}

#[test]
fn a_ball_that_must_start_high_is_held_and_meets_the_bed_at_the_speed() {
    // In an unbounded box (the ball at x = y = 0), a flier beside the ball's axis where the
    // ball would start, leaving sideways fast: the ball is raised above it by more than V²/2g
    // (5.1 cm at 1 m/s), so free fall cannot give the speed; held, it comes down at the
    // prescribed speed and, released a gap above the bed sphere, reaches it at V.
    let dir = tempfile::tempdir().unwrap();
    let flier = particle("limestone", 2.0 * R, [0.03, 0.0, 0.1], [20.0, 0.0, 0.0], [0.0; 3]);
    let text = scene_in("", 1.0, &(resting(0.0, 0.0) + &flier));
    let row = strike(&text, dir.path(), |_| {});
    assert_eq!(num(&row, "ball_held"), 1.0);
    assert!(num(&row, "ball_raised") > 0.06, "raised {}", row["ball_raised"]);
    let v = num(&row, "ball_speed_at_bed");
    assert!((v - 1.0).abs() < 1e-3, "ball speed at the bed {v}");
    assert_eq!(num(&row, "flier_strikes"), 0.0);
    // The holder's work is booked (unbooked, the 7.7 cm held descent alone would leave
    // m g h = 1.4 J): the ledger closes to the integrator's error of the impact, measured
    // 5.6e-5 J of the 2.03 J fed, well inside 1e-4 of it (the guard stops at 1e-2).
    let residual = num(&row, "energy_residual").abs();
    assert!(residual < 1e-4 * num(&row, "e_ball_added"), "residual {residual}");
}
