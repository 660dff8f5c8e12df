//! Breakage by replacement inside a run (docs/physics.md, "Breakage"), on a small bed struck at 10.8 m/s.
//!
//! Every commit checks its own invariants and fails the run if one breaks (mass of particles
//! and fines equals the feed within 1e-12, momentum with the fines' share unchanged to rounding,
//! no fresh fragment overlapping the ball or a non-sibling by more than 1 % of its radius).
//! This test checks what the outputs must show: particles broke, fragments carry fresh unique
//! ids and their parent's id, their sizes are sieve sizes, `total_mass` stays the feed mass,
//! and the per-event records agree with the particle list.

mod common;

use dembreak::io::checkpoint;
use dembreak::run::{run_scene, RunOptions};
use std::collections::HashSet;
use std::path::Path;

#[test]
fn a_strike_breaks_particles_into_sieve_sized_fragments() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml"));
    run_scene(scene, dir.path(), &RunOptions { impacts: Some(1), quiet: true, ..Default::default() }).unwrap();
    let ck = checkpoint::read(&dir.path().join("final.h5")).unwrap();
    let p = &ck.state.particles;
    let d_feed = 0.0254;
    // Mass ledger.
    let total = p.total_mass() + ck.state.fines_mass;
    assert!((total - ck.state.feed_mass).abs() < 1e-12 * ck.state.feed_mass);
    assert!(ck.state.fines_mass > 0.0);
    // Ids: unique, fragments newer than the feed, parents are feed or earlier fragments.
    let ids: HashSet<u64> = p.id.iter().copied().collect();
    assert_eq!(ids.len(), p.len());
    let fragments: Vec<usize> = (0..p.len()).filter(|&k| p.parent[k] != 0).collect();
    assert!(!fragments.is_empty(), "the strike broke something");
    for &k in &fragments {
        assert!(p.id[k] > 8 && p.parent[k] < p.id[k]);
        assert!(!ids.contains(&p.parent[k]), "a broken parent is removed");
        let s: f64 = 2.0 * p.radius[k] / d_feed;
        assert!([0.5, 0.25, 0.16, 0.1].iter().any(|x| (s - x).abs() < 1e-12), "fragment size {s} d_feed");
    }
    // CSV records.
    let impacts = std::fs::read_to_string(dir.path().join("impacts.csv")).unwrap();
    let row: Vec<&str> = impacts.lines().nth(1).unwrap().split(',').collect();
    let total_mass: f64 = row[5].parse().unwrap();
    assert!((total_mass - ck.state.feed_mass).abs() < 1e-12 * ck.state.feed_mass);
    assert_eq!(row[2].parse::<usize>().unwrap(), p.len());
    let collisions = std::fs::read_to_string(dir.path().join("collisions.csv")).unwrap();
    let broke: Vec<Vec<&str>> =
        collisions.lines().skip(1).map(|l| l.split(',').collect::<Vec<_>>()).filter(|c| c[7] == "1").collect();
    assert_eq!(broke.len().to_string(), row[4], "breakages column");
    for c in &broke {
        let id: u64 = c[2].parse().unwrap();
        assert!(!ids.contains(&id), "particle {id} is recorded as broken but still present");
        assert!(c[8].parse::<u32>().unwrap() > 0);
    }
}

/// `breakage.events = "all"`: particle–particle contact openings are tested too. Two feed
/// spheres meeting head-on at 10 m/s relative speed see W_m = ½·10² = 50 J/kg, so
/// S = 1 − exp(−9.24·0.0254·(50 − 0.84)) ≈ 1 − 1e-5: both break (the draw would have to
/// exceed S), and the fragments and fines hold the feed mass.
#[test]
fn particle_particle_openings_break_with_events_all() {
    let text = format!(
        "name = \"pp-breakage\"\n[domain]\ngravity = [0.0, 0.0, 0.0]\n{}{}{}{}{}",
        common::material("limestone", 2580.0, 1e7, 0.4),
        common::pair("limestone", "limestone", 0.75, 0.02, 3.0e-5),
        common::particle("limestone", 0.0254, [0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0; 3]),
        common::particle("limestone", 0.0254, [0.0256, 0.0, 0.0], [-5.0, 0.0, 0.0], [0.0; 3]),
        common::study_breakage("all")
    );
    let mut sim = common::sim(&text, 1);
    // Step until the first commit (the contact opens within a few steps).
    for _ in 0..20 {
        sim.step().unwrap();
        if sim.state.particles.len() != 2 {
            break;
        }
    }
    let p = &sim.state.particles;
    assert!(p.id.iter().all(|&id| id > 2), "both feed spheres broke");
    assert!(p.parent.iter().all(|&q| q == 1 || q == 2));
    assert!(p.parent.contains(&1) && p.parent.contains(&2));
    let total = p.total_mass() + sim.state.fines_mass;
    assert!((total - sim.state.feed_mass).abs() < 1e-12 * sim.state.feed_mass);
    // Momentum: the pair had zero total momentum; fragments plus fines still do.
    let pm = p.momentum() + sim.state.fines_momentum;
    assert!(pm.length() < 1e-12 * sim.state.feed_mass * 5.0, "momentum {pm}");
    // Fragments follow the fragment size distribution: 60 per parent at this energy is the
    // hand-worked count at 58 J/kg; at 50 J/kg α is slightly larger and counts similar.
    assert!(p.len() > 80, "{} fragments", p.len());
}
