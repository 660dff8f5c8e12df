//! The energy a breakage injects, measured by following the fragments (docs/physics.md, "Breakage").
//!
//! Physics. A broken sphere is replaced by fragments that nearly fill it, so siblings overlap.
//! The engine gives each overlapping sibling pair its start overlap as a contact offset: the
//! force follows δ − offset, and the offset only falls (to δ, where the force is zero). Such a
//! contact is an ordinary conservative Hertz contact about a rest overlap that moves only where
//! the force vanishes, so in an undamped, frictionless system
//!
//!     E = Σ ½ m v² + Σ ½ I ω² + Σ_contacts (8/15) E* √R* (δ − offset)^{5/2} + E_fines
//!
//! is conserved through the commit and afterwards (E_fines = |P_fines|²/(2 m_fines), the kinetic
//! energy the fines carry off). The commit itself gives the fragments a rigid motion with the
//! parent's velocity at their centre of mass and the parent's rotational energy, so E right after
//! the commit equals the parent's kinetic energy to rounding. The injected energy, "the kinetic
//! energy of the fragments relative to the parent's rigid motion once sibling overlaps have
//! relaxed", is then E_final − E_parent with E_final taken when every fragment is free.
//!
//! Tolerances. At the commit: rounding, 1e-12 relative. Over the run: velocity Verlet keeps the
//! energy of Hertz contacts to O(dt²); the gas test (tests/energy_conservation.rs) bounds it at
//! 2e-5 for grazing contacts at the default step. Here fragments are driven into the floor and into
//! their siblings at 2 m/s, so contacts are deeper; 1e-4 relative is the same order and 500× below
//! the 5 % target of docs/physics.md, "Breakage".

mod common;

use dembreak::breakage::commit::{Candidate, Origin};
use dembreak::sim::Simulation;

/// One feed sphere (d = 25.4 mm) at `z` m with velocity `v` and spin `w`, no gravity,
/// frictionless and undamped; a steel floor when `floor`.
fn scene(z: f64, v: [f64; 3], w: [f64; 3], floor: bool) -> String {
    let floor_line = if floor { "floor = \"steel\"\n" } else { "" };
    format!(
        "name = \"breakage-energy\"\n[domain]\n{floor_line}gravity = [0.0, 0.0, 0.0]\n{}{}{}",
        common::elastic_limestone_and_steel(),
        common::particle("limestone", 0.0254, [0.0, 0.0, z], v, w),
        common::study_breakage("ball")
    )
}

/// Energy of the fragments, their contacts and the fines (J).
fn energy(sim: &Simulation) -> f64 {
    let s = &sim.state;
    let fines = if s.fines_mass > 0.0 { 0.5 * s.fines_momentum.length_squared() / s.fines_mass } else { 0.0 };
    sim.total_energy() + fines
}

/// Break particle 0 with W_m = 58 J/kg (a 10.8 m/s strike; S = 1 − 1.6e-6).
fn break_it(sim: &mut Simulation) {
    let id = sim.state.particles.id[0];
    let mut c = [Candidate { index: 0, id, w_m: 58.0, origin: Origin::Contact }];
    assert_eq!(sim.commit(&mut c).unwrap(), 1, "the sphere broke");
}

#[test]
fn a_spinning_sphere_breaks_without_changing_its_energy_or_momentum() {
    let text = scene(0.0, [1.0, 0.5, -0.3], [40.0, -25.0, 60.0], false);
    let mut sim = common::sim(&text, 1);
    let e0 = sim.state.particles.kinetic_energy();
    let p0 = sim.state.particles.momentum();
    break_it(&mut sim);
    let n = sim.state.particles.len();
    assert!(n > 20, "{n} fragments");
    let offsets = sim.state.contacts.offset.iter().filter(|&&o| o > 0.0).count();
    assert!(offsets > 0, "siblings start overlapping");
    let e1 = energy(&sim);
    assert!((e1 - e0).abs() < 1e-12 * e0, "commit: {e1} J vs parent {e0} J");
    let p1 = sim.state.particles.momentum() + sim.state.fines_momentum;
    assert!((p1 - p0).length() < 1e-14 * p0.length(), "momentum {p1} vs {p0}");
    // Free flight: sibling pairs move apart in straight lines, their offsets fall, no force acts.
    for _ in 0..20_000 {
        sim.step().unwrap();
    }
    let open = sim.state.contacts.touch.iter().filter(|&&t| t != 0).count();
    assert_eq!(open, 0, "every sibling contact has ended");
    let e2 = energy(&sim);
    assert!((e2 - e0).abs() < 1e-12 * e0, "after relaxing: {e2} J vs parent {e0} J");
}

#[test]
fn fragments_driven_into_the_floor_conserve_energy() {
    // Broken 0.2 mm above the floor while falling at 2 m/s and spinning: the lowest fragments
    // hit the floor and are driven back into their siblings, loading offset contacts.
    let r = 0.0127;
    let text = scene(r + 2e-4, [0.3, 0.0, -2.0], [0.0, 30.0, 0.0], true);
    let mut sim = common::sim(&text, 2);
    let e0 = sim.state.particles.kinetic_energy();
    break_it(&mut sim);
    let e1 = energy(&sim);
    assert!((e1 - e0).abs() < 1e-12 * e0, "commit: {e1} J vs parent {e0} J");
    let (mut worst, mut loaded) = (0.0f64, false);
    for step in 0..40_000 {
        sim.step().unwrap();
        loaded |= sim
            .pairs()
            .out
            .iter()
            .zip(&sim.state.contacts.offset)
            .any(|(o, &off)| off > 0.0 && o.force != glam::DVec3::ZERO);
        if step % 20 == 0 {
            worst = worst.max((energy(&sim) - e0).abs() / e0);
        }
    }
    assert!(loaded, "some sibling contact carried force");
    let p = &sim.state.particles;
    assert!(p.position.iter().zip(&p.radius).all(|(x, r)| x.z > *r), "every fragment has left the floor");
    let down = p.velocity.iter().filter(|v| v.z < 0.0).count();
    eprintln!("{down} of {} fragments still moving down", p.len());
    let e_end = energy(&sim);
    eprintln!("worst energy error {worst:.3e}, final {:.3e} relative", (e_end - e0) / e0);
    assert!(worst < 1e-4, "energy error {worst:e}");
}

/// The injected energy counts each fragment's start overlap with a neighbour with the pair's
/// own materials (a latent bug once used the fragment's material twice). A limestone sphere
/// (Y = 10 MPa) pressed 0.2 mm into six stiffer steel spheres (Y = 2 GPa, along ±x, ±y, ±z) breaks; the commit's
/// fragments start with force-bearing overlaps (up to 1 % of their radius) against the steel
/// spheres. Independently: the energy after the commit (kinetic + Hertz of every contact with
/// the right E*, + the fines') equals the energy before, minus the parent's contacts' Hertz
/// energy (released, computed here from the geometry), plus the booked injected energy, to
/// rounding. With the wrong E* (limestone–limestone, half the steel pair's) the injected part
/// would be off by a factor ~2 and the balance would fail.
#[test]
fn injected_energy_uses_each_neighbours_material() {
    let (d, overlap, y_steel) = (0.0254, 2.0e-4, 2.0e9);
    let mut text = String::from("name = \"mixed\"\n[domain]\ngravity = [0.0, 0.0, 0.0]\n");
    text += &common::material("limestone", 2580.0, 1e7, 0.4);
    text += &common::material("steel", 7800.0, y_steel, 0.3);
    text += "breakable = false\n";
    for (a, b) in [("limestone", "limestone"), ("steel", "limestone"), ("steel", "steel")] {
        text += &common::pair(a, b, 0.0, 0.0, 0.0);
    }
    text += &common::particle("limestone", d, [0.0; 3], [0.0; 3], [0.0; 3]);
    let reach = d - overlap;
    // Along ±x, ±y, ±z: the steel spheres touch the limestone one only (√2 reach apart).
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let mut x = [0.0; 3];
            x[axis] = sign * reach;
            text += &common::particle("steel", d, x, [0.0; 3], [0.0; 3]);
        }
    }
    text += &common::study_breakage("ball");
    // Most placements leave every fragment clear of the steel (a force-bearing start overlap
    // must fall in the thin band up to 1 % of a fragment's radius); with run seed 13 they do not
    // (6 of the first 200 seeds do; 13 gives the largest overlap energy, 0.8 % of the released).
    let mut sim = common::sim(&format!("{text}[run]\nseed = 13\n"), 1);
    // The parent's contacts' Hertz energy, from the geometry: E* of limestone against steel.
    let e_star = 1.0 / ((1.0 - 0.4 * 0.4) / 1e7 + (1.0 - 0.3 * 0.3) / y_steel);
    let r_eff = 0.25 * d;
    let released = 6.0 * 8.0 / 15.0 * e_star * r_eff.sqrt() * overlap.powf(2.5);
    let e_before = energy(&sim);
    assert!(common::rel(e_before, released) < 1e-12, "{e_before} vs {released}");
    let k = (0..sim.state.particles.len()).find(|&k| sim.state.particles.material[k] == 0).unwrap();
    let id = sim.state.particles.id[k];
    let mut c = [Candidate { index: k, id, w_m: 58.0, origin: Origin::Doomed(None) }];
    assert_eq!(sim.commit(&mut c).unwrap(), 1, "the sphere broke");
    let injected = sim.state.ledger.injected;
    assert!(injected > 1e-3 * released, "fragments start pressed into the steel: injected {injected} J");
    let e_after = energy(&sim);
    let expect = e_before - released + injected;
    assert!((e_after - expect).abs() < 1e-9 * e_before, "after {e_after} J, expected {expect} J");
}
