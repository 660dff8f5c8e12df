//! Crushing (docs/physics.md, "Breakage"): at Y = 10 MPa a 2.54 mm fragment carries at most ~13 N at an overlap
//! equal to its radius, less than the 1.8 kg ball's weight (17.7 N), so alone under the resting
//! ball on the floor it is engulfed. With `breakage.crush = true` it is crushed the step its
//! force-bearing overlap exceeds its radius: a sphere of the smallest class becomes fines (mass,
//! momentum and energy to the ledger). With `crush = false` it is engulfed and the engulfed
//! count says so. A 6.35 mm sphere statically carries the ball (~77 N at an overlap of its
//! radius), so it is pressed that deep only by a blow: struck by the ball at 1 m/s (too slow to
//! break it by the draw, W_m = 0.5 J/kg < W_min = 3.4 J/kg) it is crushed and breaks into
//! fragments by the breakage function (S = 1, W_m = its contacts' elastic energy per kg),
//! checked at the step of the crush (the ball goes on to crush some of the fragments too).

mod common;

use common::particle;
use dembreak::sim::Simulation;

fn scene(d: f64, speed: f64, crush: bool) -> String {
    let mut s = String::from("name = \"press\"\n[domain]\nsize = [0.1016, 0.1016]\nfloor = \"steel\"\n");
    s += &common::study_materials();
    s += &particle("limestone", d, [0.0508, 0.0508, 0.5 * d], [0.0; 3], [0.0; 3]);
    s += &format!(
        "[ball]\nmaterial = \"steel\"\ndiameter = 0.0762\nimpact_speed = {speed}\nperiod = 0.3\nposition = \"centre\"\n"
    );
    s += &format!(
        "[breakage]\nf_mat = 9.24\nd_w_min = 0.0214\nalpha = [-0.353, 1.93]\nfeed_diameter = 0.0254\ncrush = {crush}\n"
    );
    s += "[run]\nimpacts = 1\nseed = 3\n";
    s
}

/// One cycle, step by step, or up to the end of the step with the first crush (`until_crush`).
fn press(d: f64, speed: f64, crush: bool, until_crush: bool) -> Simulation {
    let mut sim = common::sim(&scene(d, speed, crush), 1);
    sim.start_ledger();
    sim.start_cycle().unwrap();
    let end = sim.state.cycle_start + 0.3;
    while sim.state.time < end - 0.5 * sim.state.dt {
        sim.step().unwrap();
        if until_crush && sim.state.stats.crushed > 0 {
            return sim;
        }
    }
    sim.end_cycle().unwrap();
    sim
}

#[test]
fn a_fine_fragment_under_the_resting_ball_becomes_fines() {
    let d = 0.00254;
    let mass = 2580.0 * std::f64::consts::PI / 6.0 * d * d * d;
    let sim = press(d, 0.05, true, false);
    let s = sim.state.stats;
    eprintln!(
        "crushed {}, crush energy {:.3e} J, fines {:.4e} kg, residual {:.3e} J of {:.3e} J in",
        s.crushed,
        s.crush_energy,
        sim.state.fines_mass,
        sim.energy_residual(),
        sim.energy_in_play()
    );
    assert_eq!(s.crushed, 1);
    assert!(sim.state.particles.is_empty(), "the fragment is gone");
    assert!((sim.state.fines_mass - mass).abs() < 1e-15, "its mass went to the fines");
    assert!(s.crush_energy > 0.0 && sim.state.ledger.crush == s.crush_energy);
    assert_eq!(s.engulfed, 1, "it was engulfed for the one step before it was crushed");
    // The ledger closes: the crush energy and the fines' energy are accounted.
    assert!(sim.energy_residual().abs() < 1e-3 * sim.energy_in_play(), "{}", sim.energy_residual());
    // Momentum: the fines hold what the fragment carried.
    assert!(sim.state.fines_momentum.length() > 0.0);
}

#[test]
fn without_crushing_the_fragment_is_engulfed() {
    let sim = press(0.00254, 0.05, false, false);
    eprintln!("engulfed {}, deepest overlap {:.2} radii", sim.state.stats.engulfed, sim.state.stats.max_overlap_ratio);
    assert_eq!(sim.state.stats.crushed, 0);
    assert_eq!(sim.state.particles.len(), 1);
    assert!(sim.state.stats.engulfed >= 1, "the engulfed count says so");
    assert!(sim.state.stats.max_overlap_ratio > 1.0);
}

#[test]
fn a_larger_sphere_pressed_deep_breaks_by_the_breakage_function() {
    let d = 0.00635;
    let sim = press(d, 1.0, true, true);
    let s = sim.state.stats;
    let p = &sim.state.particles;
    eprintln!(
        "crushed {}, {} fragments, diameters {:?}, fines {:.3e} kg, residual {:.3e} J",
        s.crushed,
        p.len(),
        p.radius.iter().map(|r| format!("{:.2} mm", 2e3 * r)).collect::<std::collections::BTreeSet<_>>(),
        sim.state.fines_mass,
        sim.energy_residual()
    );
    assert_eq!(s.crushed, 1);
    assert_eq!(sim.state.events.iter().filter(|e| e.broke).count(), 0, "not broken by the draw");
    // Fragments of the sieves below 6.35 mm: 0.16 and 0.1 d_feed (4.064 and 2.54 mm).
    assert!(p.len() >= 2);
    for &r in &p.radius {
        let x = 2.0 * r / 0.0254;
        assert!((x - 0.16).abs() < 1e-9 || (x - 0.1).abs() < 1e-9, "fragment of {x} d_feed");
    }
    let total = p.total_mass() + sim.state.fines_mass;
    assert!((total - sim.state.feed_mass).abs() < 1e-12 * sim.state.feed_mass);
    assert!(sim.energy_residual().abs() < 1e-3 * sim.energy_in_play(), "{}", sim.energy_residual());
}
