//! Rolling resistance at rest (docs/physics.md, "The physics"): the constant rolling torque `μ_r R F_n` is limited so
//! that within one step it can bring a spin to rest but never reverse it, so at rest it acts as
//! static rolling resistance. A settled bed must then stay put: run the settled 50-sphere study
//! bed for 1 s more and check that no sphere creeps (moves more than 1e-6 m) and that no
//! sphere's spin jitters (the component of ω along its initial spin axis changes sign at most
//! once: a spin may be brought to rest and stay there, never flip back and forth).
//!
//! A spin below `SPIN_FLOOR` = 1e-12 rad/s counts as rest: the limiter stops a spin to rounding
//! (it leaves |ω| ~ 1e-18 rad/s of either sign, 1e-20 of the v/R ~ 100 rad/s of a strike), and
//! 1e-12 rad/s turns a feed sphere's surface by 1e-14 m in the whole second.

use dembreak::run::{build_simulation, settle};
use dembreak::sim::Simulation;
use glam::DVec3;
use std::path::Path;

fn settled_bed() -> Simulation {
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/bed-settle.toml"));
    let mut sim = build_simulation(scene, 2).unwrap();
    settle(&mut sim, &mut dembreak::progress::Reporter::new(true)).unwrap();
    sim.canonicalize().unwrap();
    sim
}

#[test]
fn settled_bed_neither_creeps_nor_jitters() {
    let mut sim = settled_bed();
    let p0 = sim.state.particles.clone();
    let axis: Vec<DVec3> = p0.angular_velocity.iter().map(|w| w.normalize_or(DVec3::X)).collect();
    const SPIN_FLOOR: f64 = 1e-12;
    let sign = |w: DVec3, a: DVec3| {
        let c = w.dot(a);
        if c.abs() < SPIN_FLOOR {
            0.0
        } else {
            c.signum()
        }
    };
    let mut last: Vec<f64> = p0.angular_velocity.iter().zip(&axis).map(|(w, a)| sign(*w, *a)).collect();
    let mut flips = vec![0u32; p0.len()];
    let steps = (1.0 / sim.state.dt).round() as usize;
    for _ in 0..steps {
        sim.step().unwrap();
        let p = &sim.state.particles;
        for k in 0..p.len() {
            // The order of particles is fixed between canonical points (no breakage here).
            assert_eq!(p.id[k], p0.id[k]);
            let s = sign(p.angular_velocity[k], axis[k]);
            if s != 0.0 && s != last[k] && last[k] != 0.0 {
                flips[k] += 1;
            }
            if s != 0.0 {
                last[k] = s;
            }
        }
    }
    let p = &sim.state.particles;
    let domain = sim.setup.domain;
    let moved = (0..p.len()).map(|k| domain.separation(p0.position[k], p.position[k]).length()).fold(0.0, f64::max);
    let worst_flips = flips.iter().copied().max().unwrap_or(0);
    let fastest_spin = p.angular_velocity.iter().map(|w| w.length()).fold(0.0, f64::max);
    eprintln!("largest displacement {moved:.3e} m, most spin sign changes {worst_flips}, fastest spin {fastest_spin:.3e} rad/s");
    assert!(moved <= 1e-6, "a sphere crept {moved:e} m");
    assert!(worst_flips <= 1, "a spin changed sign {worst_flips} times");
}
