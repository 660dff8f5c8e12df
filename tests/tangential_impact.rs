//! Oblique sphere–floor impacts: gross sliding against the Coulomb impulse, and stick at small
//! angles against an accurate integration of the Mindlin law.
//!
//! **Sliding.** When the contact slides throughout, the tangential force is μF_n at every
//! instant, so the tangential impulse is μ times the normal impulse, m(1+e)v_n. For a solid
//! sphere (I = 2/5 mR²) this gives `Δv_t = μ(1+e)v_n` and `ωR = 5/2 μ(1+e)v_n`. The Mindlin
//! spring needs a short loading phase before it reaches the cap; with v_t/v_n = 3 and μ = 0.1
//! that phase is a tiny part of the contact (the test bounds the impulse deficit at 0.5 %).
//!
//! **Stick.** At small angles (v_t/v_n = 0.05, μ = 0.5) the spring stays below the cap for
//! most of the contact (Maw, Barber & Fawcett 1976), slipping only as F_n vanishes at the
//! end, so the tangential impulse is well below the Coulomb value. No closed form exists; the test integrates the same law in 2-D (normal + tangential +
//! spin, cap applied as a projection) with RK4 at 2·10⁵ steps per contact and compares
//! the final tangential velocity and spin within 0.5 % of the incoming tangential speed.

mod common;
use common::*;
use dembreak::contact::{hertz, PairParams};

const RHO: f64 = 2580.0;
const Y: f64 = 1.0e7;
const NU: f64 = 0.4;
const D: f64 = 0.0254;

fn scene(mu: f64, gamma: f64, v_t: f64, v_n: f64, dt: f64) -> String {
    let r = 0.5 * D;
    format!(
        "name = \"oblique\"\n[domain]\nfloor = \"rock\"\ngravity = [0.0, 0.0, 0.0]\n{}{}{}[time]\nstep = {dt:e}\n",
        material("rock", RHO, Y, NU),
        pair("rock", "rock", mu, 0.0, gamma),
        particle("rock", D, [0.0, 0.0, r + 1e-6], [v_t, 0.0, -v_n], [0.0; 3]),
    )
}

fn setup(v_n: f64) -> (f64, f64, f64, f64) {
    let m = RHO * std::f64::consts::PI / 6.0 * D * D * D;
    let pp = PairParams::mix([Y, Y], [NU, NU], 0.0, 0.0, 0.0);
    let t_c = hertz::contact_time(m, 0.5 * D, pp.e_star, v_n);
    (m, pp.e_star, pp.g_star, t_c)
}

/// Run the engine through one impact; returns (v_x, v_z, ω_y) after it.
fn engine(mu: f64, gamma: f64, v_t: f64, v_n: f64) -> (f64, f64, f64) {
    let (_, _, _, t_c) = setup(v_n);
    let dt = t_c / 2000.0;
    let mut s = sim(&scene(mu, gamma, v_t, v_n, dt), 1);
    for _ in 0..(2.0 * t_c / dt) as usize {
        s.step().unwrap();
    }
    let p = &s.state.particles;
    assert!(p.position[0].z > p.radius[0], "the sphere has left the floor");
    (p.velocity[0].x, p.velocity[0].z, p.angular_velocity[0].y)
}

#[test]
fn gross_sliding_matches_coulomb_impulse() {
    let (v_t, v_n, mu) = (3.0, 1.0, 0.1);
    for gamma in [0.0, 1.0e-4] {
        let (vx, vz, wy) = engine(mu, gamma, v_t, v_n);
        let e = vz / v_n;
        let expect = mu * (1.0 + e) * v_n;
        let r = 0.5 * D;
        eprintln!(
            "gamma {gamma:e}: e {e:.5}, dv_t {:.6} vs {expect:.6}, wR {:.6} vs {:.6}",
            v_t - vx,
            wy * r,
            2.5 * expect
        );
        assert!(rel(v_t - vx, expect) < 5e-3, "Δv_t {} vs {expect}", v_t - vx);
        assert!(rel(wy * r, 2.5 * expect) < 5e-3, "ωR {} vs {}", wy * r, 2.5 * expect);
        // Still sliding at the end: the contact point has not reached rest.
        assert!(vx - wy * r > 0.0);
    }
}

/// RK4 of the 2-D sphere–floor impact with the Mindlin spring and Coulomb cap.
/// State: [z, v_z, v_x, ω_y, ξ]. Returns (v_x, ω_y) after contact.
fn reference_stick(mu: f64, gamma: f64, v_t: f64, v_n: f64, steps_per_contact: usize) -> (f64, f64) {
    let (m, e_star, g_star, t_c) = setup(v_n);
    let r = 0.5 * D;
    let inertia = 0.4 * m * r * r;
    let h = t_c / steps_per_contact as f64;
    let forces = |y: &[f64; 5]| -> (f64, f64) {
        let delta = r - y[0];
        if delta <= 0.0 {
            return (0.0, 0.0);
        }
        let f_n = normal_force(e_star, r, gamma, delta, -y[1]);
        let k_t = 8.0 * g_star * (r * delta).sqrt();
        let v_c = y[2] - r * y[3];
        let trial = -k_t * y[4] - gamma * k_t * v_c;
        (f_n, trial.clamp(-mu * f_n, mu * f_n))
    };
    let deriv = |y: &[f64; 5]| -> [f64; 5] {
        let (f_n, f_t) = forces(y);
        let in_contact = r - y[0] > 0.0;
        [y[1], f_n / m, f_t / m, -r * f_t / inertia, if in_contact { y[2] - r * y[3] } else { 0.0 }]
    };
    let mut y = [r, -v_n, v_t, 0.0, 0.0];
    for _ in 0..2 * steps_per_contact {
        let k1 = deriv(&y);
        let add = |y: &[f64; 5], k: &[f64; 5], s: f64| {
            let mut o = *y;
            for i in 0..5 {
                o[i] += s * k[i];
            }
            o
        };
        let k2 = deriv(&add(&y, &k1, 0.5 * h));
        let k3 = deriv(&add(&y, &k2, 0.5 * h));
        let k4 = deriv(&add(&y, &k3, h));
        for i in 0..5 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        // Cap as a projection: a sliding spring holds only the elastic part of μF_n.
        let delta = r - y[0];
        if delta > 0.0 {
            let f_n = normal_force(e_star, r, gamma, delta, -y[1]);
            let k_t = 8.0 * g_star * (r * delta).sqrt();
            let v_c = y[2] - r * y[3];
            let trial = -k_t * y[4] - gamma * k_t * v_c;
            if trial.abs() > mu * f_n {
                y[4] = -(trial.signum() * mu * f_n + gamma * k_t * v_c) / k_t;
            }
        } else {
            y[4] = 0.0;
        }
    }
    (y[2], y[3])
}

#[test]
fn stick_at_small_angles_matches_reference() {
    let (v_t, v_n, mu) = (0.05, 1.0, 0.5);
    for gamma in [0.0, 1.0e-4] {
        let (vx, _, wy) = engine(mu, gamma, v_t, v_n);
        let (vx_ref, wy_ref) = reference_stick(mu, gamma, v_t, v_n, 200_000);
        let r = 0.5 * D;
        eprintln!("gamma {gamma:e}: v_x {vx:.6} vs {vx_ref:.6}, wR {:.6} vs {:.6}", wy * r, wy_ref * r);
        assert!((vx - vx_ref).abs() < 5e-3 * v_t, "v_x {vx} vs {vx_ref}");
        assert!((wy - wy_ref).abs() * r < 5e-3 * v_t, "ωR {} vs {}", wy * r, wy_ref * r);
    }
}
