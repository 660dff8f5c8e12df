//! `ball.start = "at-bed"` (docs/physics.md, "The bed and the strike speed"): the ball starts
//! the gap above the first bed sphere on its path whatever flies there, and the spheres it
//! overlaps start with force-free offsets. Checked: the placement itself (a flier in the way
//! is neither cleared nor pushed: it gets an offset equal to its overlap); and on the 8-sphere
//! fixture, whose strikes throw fragments up, that with the default the ball is raised clear of
//! them on some strike, while at the bed it is never raised or held, and meets the bed within
//! 1 % of V on every strike with no flier struck before the bed (the energy guard, 1e-2 of the
//! energy in play, would stop a run whose placement injected energy). Fliers beneath the ball's
//! equator that it overlaps at its start are pushed ahead of it into the bed; on this fixture's
//! short cycle (0.2 s) they slowed one strike by 9 % (printed below); how often that happens
//! in the study's runs is measured by the `at-bed` campaign.

mod common;
use dembreak::domain::Domain;
use dembreak::run::{run_scene, RunOptions};
use dembreak::setup::build::sphere;
use dembreak::state::{Ball, Particles};
use dembreak::strike::{overlapped_at_start, place, GAP};
use glam::DVec3;
use std::path::{Path, PathBuf};

#[test]
fn the_ball_starts_at_the_bed_and_fliers_in_its_way_get_offsets() {
    let domain = Domain { size: Some([0.2, 0.2]), floor: Some(0), gravity: DVec3::new(0.0, 0.0, -9.81) };
    let mut p = Particles::default();
    // A bed sphere on the floor under the ball, and a flier just above it, in the ball's way.
    p.push(sphere(1, 1, 0.0254, 2580.0, DVec3::new(0.1, 0.1, 0.0127)));
    p.push(sphere(2, 1, 0.0127, 2580.0, DVec3::new(0.105, 0.1, 0.0254 + 0.02)));
    let bed = [true, false];
    let r = 0.0381;
    for (at_bed, raised) in [(false, true), (true, false)] {
        let mut ball = Ball { radius: r, mass: 1.8, ..Default::default() };
        let placed = place(&mut ball, 0.1, 0.1, &bed, 10.8, 9.81, &p, &domain, at_bed);
        assert_eq!(placed.raised > 0.0, raised, "at_bed {at_bed}");
        let over = overlapped_at_start(&ball, &p, &domain);
        if at_bed {
            // The gap above the bed sphere's top, and the speed that meets it at V.
            assert!((ball.position.z - r - (0.0254 + GAP)).abs() < 1e-12);
            let v2 = ball.velocity.z * ball.velocity.z + 2.0 * 9.81 * GAP;
            assert!((v2.sqrt() - 10.8).abs() < 1e-12);
            assert_eq!(over.len(), 1);
            let (k, overlap) = over[0];
            let want = r + 0.5 * 0.0127 - (ball.position - p.position[1]).length();
            assert_eq!(k, 1);
            assert!(overlap > 0.0 && (overlap - want).abs() < 1e-15);
        } else {
            assert!(over.is_empty(), "raised clear of the flier");
        }
    }
}

fn scene_with(dir: &Path, start: &str) -> PathBuf {
    common::small_strike_with(dir, "ball", &format!("start = \"{start}\""), start)
}

/// Column `name` of every row of impacts.csv (None for an empty cell).
fn column(out: &Path, name: &str) -> Vec<Option<f64>> {
    let text = std::fs::read_to_string(out.join("impacts.csv")).unwrap();
    let mut lines = text.lines();
    let at = lines.next().unwrap().split(',').position(|c| c == name).unwrap();
    lines.map(|l| l.split(',').nth(at).unwrap().parse().ok()).collect()
}

#[test]
fn strikes_without_fliers_in_the_way_meet_the_bed_at_the_impact_speed() {
    let tmp = tempfile::tempdir().unwrap();
    let strikes = 5;
    let opts = RunOptions { impacts: Some(strikes), threads: 2, quiet: true, ..Default::default() };
    let (clear, at_bed) = (tmp.path().join("clear"), tmp.path().join("at-bed"));
    run_scene(&scene_with(tmp.path(), "clear"), &clear, &opts).unwrap();
    run_scene(&scene_with(tmp.path(), "at-bed"), &at_bed, &opts).unwrap();
    let v = 10.8;
    let raised = column(&clear, "ball_raised");
    eprintln!("clear: raised {raised:?}, speeds {:?}", column(&clear, "ball_speed_at_bed"));
    assert!(raised.iter().any(|r| r.unwrap() > 0.0), "the default meets fliers on some strike");
    let speeds = column(&at_bed, "ball_speed_at_bed");
    eprintln!(
        "at-bed: speeds {speeds:?}, flier strikes {:?}, bed top {:?}",
        column(&at_bed, "flier_strikes"),
        column(&at_bed, "bed_top")
    );
    assert_eq!(speeds.len(), strikes as usize);
    let fliers = column(&at_bed, "flier_strikes");
    let clean: Vec<f64> =
        speeds.iter().zip(&fliers).filter(|(_, f)| f.unwrap() == 0.0).filter_map(|(s, _)| *s).collect();
    assert!(!clean.is_empty());
    for s in &clean {
        assert!((s - v).abs() < 0.01 * v, "speed at the bed {s} against {v}");
    }
    for c in ["ball_raised", "ball_held"] {
        assert!(column(&at_bed, c).iter().all(|x| x.unwrap() == 0.0), "{c}");
    }
}
