//! Rolling resistance brings a rolling sphere to rest, and the spin never changes sign.
//!
//! A sphere rolling without slip on the floor under gravity feels the constant torque
//! `T_r = −μ_r R F_n ω̂` with F_n = m g at rest. Pure rolling with I = 2/5 mR² gives the
//! deceleration `a = 5/7 μ_r g`, so the sphere stops after `t_s = v₀ / (5/7 μ_r g)`. The
//! limiter caps the torque at I|ω*|/dt (ω* the spin the other torques would give within the
//! step), so the last step brings ω to rest instead of reversing it, and afterwards the
//! loaded tangential spring (|R F_t| = 5/7 M < M) cannot set it rocking. The test checks the stopping time within 1 % (the Mindlin spring lets the contact
//! point creep a little, and the normal contact breathes at the start) and that ω_y never
//! becomes negative. At rest the spin is zero up to rounding of the two half-kicks (residues
//! of order 1e-21 rad/s against an initial 7.9 rad/s): |ω| below 1e-12 of the initial spin
//! counts as rest, anything more negative as a reversal.

mod common;
use common::*;
use dembreak::contact::PairParams;

#[test]
fn rolling_sphere_stops_at_the_closed_form_time_without_reversing() {
    let (rho, y, nu, d, g) = (2580.0, 1.0e7, 0.4, 0.0254, 9.81);
    let (mu, mu_r, gamma, v0) = (0.5, 0.05, 1.0e-4, 0.1);
    let r = 0.5 * d;
    let m = rho * std::f64::consts::PI / 6.0 * d * d * d;
    let e_star = PairParams::mix([y, y], [nu, nu], 0.0, 0.0, 0.0).e_star;
    // Start at the static overlap: m g = (4/3) E* √R δ^{3/2}.
    let delta0 = (m * g / (4.0 / 3.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    let text = format!(
        "name = \"rolling\"\n[domain]\nfloor = \"rock\"\ngravity = [0.0, 0.0, -9.81]\n{}{}{}",
        material("rock", rho, y, nu),
        pair("rock", "rock", mu, mu_r, gamma),
        particle("rock", d, [0.0, 0.0, r - delta0], [v0, 0.0, 0.0], [0.0, v0 / r, 0.0]),
    );
    let mut s = sim(&text, 1);
    let t_stop = v0 / (5.0 / 7.0 * mu_r * g);
    let mut stopped_at = None;
    let rest = 1e-12 * v0 / r;
    while s.state.time < 2.0 * t_stop {
        s.step().unwrap();
        let w = s.state.particles.angular_velocity[0].y;
        assert!(w >= -rest, "spin reversed at t = {}: ω_y = {w:e}", s.state.time);
        if w.abs() <= rest && stopped_at.is_none() {
            stopped_at = Some(s.state.time);
        }
    }
    let t = stopped_at.expect("the sphere came to rest");
    eprintln!("stopped at {t:.5} s, closed form {t_stop:.5} s ({:.2e})", rel(t, t_stop));
    assert!(rel(t, t_stop) < 1e-2, "stopping time {t} vs {t_stop}");
    assert!(s.state.particles.velocity[0].x.abs() < 1e-3 * v0, "v_x {}", s.state.particles.velocity[0].x);
}
