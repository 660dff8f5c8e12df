//! Damped head-on impacts (sphere–sphere and sphere–floor) against an accurate integration.
//!
//! With viscoelastic damping `F_n = (4/3)E*√R* δ^{3/2} + γ_n 2E*√(R*δ) δ̇` (clamped ≥ 0) there
//! is no closed form for the restitution coefficient, so the test integrates the same law,
//! `m* δ̈ = −F_n(δ, δ̇)`, with RK4 at 10⁵ steps per contact and compares the engine's
//! restitution and contact time (step t_c/1000) within 0.5 %. The engine evaluates damping
//! with the half-step velocity of velocity Verlet: an O(dt/t_c) error in the damping force,
//! about 10⁻³ of a term that is itself a fraction of the force.
//! The floor is a wall of infinite mass and radius: the same law with R* = R_i, m* = m_i.

mod common;
use common::*;
use dembreak::contact::{hertz, PairParams};

const RHO: f64 = 2580.0;
const Y: f64 = 1.0e7;
const NU: f64 = 0.4;
const GAMMA: f64 = 1.0e-4;

fn mass(d: f64) -> f64 {
    RHO * std::f64::consts::PI / 6.0 * d * d * d
}

#[test]
fn damped_sphere_sphere_restitution_and_contact_time() {
    let (d_a, d_b, v) = (0.0254, 0.0254, 1.0);
    let (r_a, r_b) = (0.5 * d_a, 0.5 * d_b);
    let m_eff = mass(d_a) * mass(d_b) / (mass(d_a) + mass(d_b));
    let r_eff = r_a * r_b / (r_a + r_b);
    let e_star = PairParams::mix([Y, Y], [NU, NU], 0.0, 0.0, 0.0).e_star;
    let t_c = hertz::contact_time(m_eff, r_eff, e_star, v);
    let dt = t_c / 1000.0;
    let text = format!(
        "name = \"damped\"\n[domain]\ngravity = [0.0, 0.0, 0.0]\n{}{}{}{}[time]\nstep = {dt:e}\n",
        material("rock", RHO, Y, NU),
        pair("rock", "rock", 0.0, 0.0, GAMMA),
        particle("rock", d_a, [0.0, 0.0, 0.0], [0.5 * v, 0.0, 0.0], [0.0; 3]),
        particle("rock", d_b, [r_a + r_b + 1e-5, 0.0, 0.0], [-0.5 * v, 0.0, 0.0], [0.0; 3]),
    );
    let mut s = sim(&text, 1);
    let mut clock = ContactClock::default();
    for _ in 0..(3.0 * t_c / dt) as usize {
        s.step().unwrap();
        let p = &s.state.particles;
        clock.feed(s.state.time, p.radius[0] + p.radius[1] - (p.position[1] - p.position[0]).length());
    }
    let p = &s.state.particles;
    let (a, b) = if p.id[0] == 1 { (0, 1) } else { (1, 0) };
    let e = (p.velocity[b].x - p.velocity[a].x) / v;
    let (t_ref, v_out) = reference_head_on(m_eff, e_star, r_eff, GAMMA, v, 3.0 * t_c, 100_000 * 3);
    let e_ref = v_out / v;
    eprintln!("restitution {e:.6} vs {e_ref:.6}; contact {:.6e} vs {t_ref:.6e}", clock.duration());
    assert!(e_ref < 0.95, "the damping must matter for the test to mean something (e = {e_ref})");
    assert!(rel(e, e_ref) < 5e-3, "restitution {e} vs reference {e_ref}");
    assert!(rel(clock.duration(), t_ref) < 5e-3, "contact time {} vs reference {t_ref}", clock.duration());
}

#[test]
fn sphere_floor_elastic_and_damped() {
    let d = 0.0254;
    let r = 0.5 * d;
    let v = 2.0;
    for gamma in [0.0, GAMMA] {
        let e_star = PairParams::mix([Y, Y], [NU, NU], 0.0, 0.0, 0.0).e_star;
        let m = mass(d);
        let t_c = hertz::contact_time(m, r, e_star, v);
        let dt = t_c / 1000.0;
        let text = format!(
            "name = \"floor\"\n[domain]\nfloor = \"rock\"\ngravity = [0.0, 0.0, 0.0]\n{}{}{}[time]\nstep = {dt:e}\n",
            material("rock", RHO, Y, NU),
            pair("rock", "rock", 0.0, 0.0, gamma),
            particle("rock", d, [0.0, 0.0, r + 1e-5], [0.0, 0.0, -v], [0.0; 3]),
        );
        let mut s = sim(&text, 1);
        let mut clock = ContactClock::default();
        for _ in 0..(3.0 * t_c / dt) as usize {
            s.step().unwrap();
            clock.feed(s.state.time, r - s.state.particles.position[0].z);
        }
        let e = s.state.particles.velocity[0].z / v;
        let (t_ref, v_out) = reference_head_on(m, e_star, r, gamma, v, 3.0 * t_c, 300_000);
        eprintln!("gamma {gamma:e}: e {e:.6} vs {:.6}; t_c {:.6e} vs {t_ref:.6e}", v_out / v, clock.duration());
        assert!(rel(e, v_out / v) < 5e-3);
        assert!(rel(clock.duration(), t_ref) < 5e-3);
        if gamma == 0.0 {
            // Elastic: the closed forms hold for the wall too.
            assert!(rel(clock.duration(), t_c) < 5e-3, "{} vs {t_c}", clock.duration());
            assert!(rel(clock.deepest, hertz::max_overlap(m, r, e_star, v)) < 5e-3);
            assert!(rel(e, 1.0) < 1e-4, "elastic rebound {e}");
        }
    }
}
