//! Elastic head-on impact of two spheres against the closed forms of Hertz theory.
//!
//! Without damping or friction the normal force is `F = (4/3) E* √R* δ^{3/2}`, and the
//! relative motion `m* δ̈ = −F` has a first integral giving the maximum overlap
//! `δ_max = (15 m* v² / (16 E* √R*))^{2/5}` and the contact time
//! `t_c = 2.8689 (m*² / (R* E*² v))^{1/5}` (Johnson, Contact Mechanics, §11.4), where v is the
//! approach speed. Energy is conserved, so the spheres part at the approach speed. Momentum is
//! conserved to rounding because each pair force is applied with exactly opposite signs.
//! The step is t_c/1000; overlap crossings are located by linear interpolation, so the
//! discretisation error in t_c is O(dt²), far below the 0.5 % tolerance.

mod common;
use common::*;
use dembreak::contact::{hertz, PairParams};
use glam::DVec3;

#[test]
fn two_sphere_elastic_impact_matches_hertz() {
    let (rho, y, nu) = (2580.0, 1.0e7, 0.4);
    let (d_a, d_b) = (0.0254, 0.0127);
    let (v_a, v_b) = (1.5, -0.5);
    let (r_a, r_b) = (0.5 * d_a, 0.5 * d_b);
    let m = |d: f64| rho * std::f64::consts::PI / 6.0 * d * d * d;
    let m_eff = m(d_a) * m(d_b) / (m(d_a) + m(d_b));
    let r_eff = r_a * r_b / (r_a + r_b);
    let e_star = PairParams::mix([y, y], [nu, nu], 0.0, 0.0, 0.0).e_star;
    let v = v_a - v_b;
    let t_c = hertz::contact_time(m_eff, r_eff, e_star, v);
    let delta_max = hertz::max_overlap(m_eff, r_eff, e_star, v);
    let dt = t_c / 1000.0;
    let gap = 0.2 * delta_max;
    let text = format!(
        "name = \"elastic\"\n[domain]\ngravity = [0.0, 0.0, 0.0]\n{}{}{}{}[time]\nstep = {dt:e}\n",
        material("rock", rho, y, nu),
        pair("rock", "rock", 0.0, 0.0, 0.0),
        particle("rock", d_a, [0.0, 0.0, 0.0], [v_a, 0.0, 0.0], [0.0; 3]),
        particle("rock", d_b, [r_a + r_b + gap, 0.0, 0.0], [v_b, 0.0, 0.0], [0.0; 3]),
    );
    let mut s = sim(&text, 1);
    let idx = |s: &dembreak::sim::Simulation, id: u64| s.state.particles.id.iter().position(|&x| x == id).unwrap();
    let overlap = |s: &dembreak::sim::Simulation| {
        let p = &s.state.particles;
        let (a, b) = (idx(s, 1), idx(s, 2));
        p.radius[a] + p.radius[b] - (p.position[b] - p.position[a]).length()
    };
    let p0 = s.state.particles.momentum();
    // Momentum scale Σ m|v|: each velocity update rounds at ε relative, so the total drifts as
    // a random walk of about ε Σ m|v| per step. A broken third law would show as F·dt.
    let scale: f64 = (0..2).map(|k| s.state.particles.mass[k] * s.state.particles.velocity[k].length()).sum();
    let mut steps = 0.0f64;
    let (mut t_in, mut t_out, mut deepest) = (None, None, 0.0f64);
    let mut prev = overlap(&s);
    for _ in 0..(3.0 * t_c / dt) as usize {
        s.step().unwrap();
        let now = overlap(&s);
        let t = s.state.time;
        if prev <= 0.0 && now > 0.0 && t_in.is_none() {
            t_in = Some(t - dt * now / (now - prev));
        }
        if prev > 0.0 && now <= 0.0 && t_out.is_none() {
            t_out = Some(t - dt * now / (now - prev));
        }
        deepest = deepest.max(now);
        prev = now;
        steps += 1.0;
        let dp = (s.state.particles.momentum() - p0).length();
        assert!(dp <= 10.0 * f64::EPSILON * scale * steps.sqrt(), "momentum drift {dp:e} after {steps} steps");
    }
    let measured_tc = t_out.expect("spheres parted") - t_in.expect("spheres met");
    assert!(rel(measured_tc, t_c) < 5e-3, "contact time {measured_tc:e} vs {t_c:e} ({:.3e})", rel(measured_tc, t_c));
    assert!(rel(deepest, delta_max) < 5e-3, "max overlap {deepest:e} vs {delta_max:e}");
    let p = &s.state.particles;
    let rebound = (p.velocity[idx(&s, 2)] - p.velocity[idx(&s, 1)]).dot(DVec3::X);
    assert!(rel(rebound, v) < 1e-4, "rebound {rebound} vs approach {v} ({:.2e})", rel(rebound, v));
    eprintln!(
        "t_c rel err {:.2e}, delta_max rel err {:.2e}, rebound rel err {:.2e}",
        rel(measured_tc, t_c),
        rel(deepest, delta_max),
        rel(rebound, v)
    );
}
