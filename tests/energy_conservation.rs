//! A gravity-free, frictionless, undamped gas of 1,000 spheres in a periodic box conserves its
//! total energy (kinetic + Hertz elastic) within 1e-4 relative over 10⁵ steps at the default
//! step, and its linear momentum to rounding.
//!
//! Velocity Verlet is symplectic: for a smooth conservative force its energy error stays
//! bounded at O(dt²) rather than drifting. The Hertz force is C¹ at first touch (dF/dδ ∝ √δ
//! → 0), so each collision leaves only a small residual; the test bounds the accumulated
//! error. The gas has 10 % solid fraction, speeds of order 1 m/s, and radii spread ±20 %.

use dembreak::run::simulation_from_toml;
use dembreak::state::RunRng;
use std::fmt::Write;
use std::path::Path;

#[test]
fn gas_conserves_energy_and_momentum() {
    let n = 1000;
    let d_mean = 0.005;
    let mut rng = RunRng::seeded(2024);
    let diameters: Vec<f64> = (0..n).map(|_| d_mean * (0.8 + 0.4 * rng.uniform())).collect();
    let volume: f64 = diameters.iter().map(|d| std::f64::consts::PI / 6.0 * d * d * d).sum();
    let side = (volume / 0.10).cbrt();
    // Place on a jittered lattice so nothing starts deeply overlapped.
    let per_side = (n as f64).cbrt().ceil() as usize;
    let cell = side / per_side as f64;
    let mut text = String::from("name = \"gas\"\n[domain]\n");
    writeln!(text, "size = [{side:e}, {side:e}]\ngravity = [0.0, 0.0, 0.0]").unwrap();
    text.push_str("[materials.rock]\ndensity = 2580.0\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.4\n");
    text.push_str("[[pairs]]\nmaterials = [\"rock\", \"rock\"]\nfriction = 0.0\n");
    for (k, d) in diameters.iter().enumerate() {
        let (a, b, c) = (k % per_side, (k / per_side) % per_side, k / (per_side * per_side));
        let jit = |rng: &mut RunRng| (rng.uniform() - 0.5) * 0.1 * cell;
        let x = [
            (a as f64 + 0.5) * cell + jit(&mut rng),
            (b as f64 + 0.5) * cell + jit(&mut rng),
            (c as f64 + 0.5) * cell + jit(&mut rng),
        ];
        let v = [rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5].map(|c| 2.0 * c);
        writeln!(
            text,
            "[[particles]]\nmaterial = \"rock\"\ndiameter = {d:e}\nposition = [{:e}, {:e}, {:e}]\nvelocity = [{:e}, {:e}, {:e}]",
            x[0], x[1], x[2], v[0], v[1], v[2]
        )
        .unwrap();
    }
    let mut s = simulation_from_toml(&text, Path::new("gas.toml"), 0).unwrap();
    let e0 = s.total_energy();
    let p0 = s.state.particles.momentum();
    let scale: f64 = (0..n).map(|k| s.state.particles.mass[k] * s.state.particles.velocity[k].length()).sum();
    let mut worst = 0.0f64;
    for block in 1..=100 {
        for _ in 0..1000 {
            s.step().unwrap();
        }
        let e = s.total_energy();
        worst = worst.max(((e - e0) / e0).abs());
        let dp = (s.state.particles.momentum() - p0).length();
        let steps = (block * 1000) as f64;
        assert!(dp < 10.0 * f64::EPSILON * scale * steps.sqrt(), "momentum drift {dp:e} after {steps} steps");
    }
    eprintln!(
        "dt {:.3e} s, worst relative energy error {worst:.3e}, {} pair-list builds",
        s.state.dt,
        s.pairs().builds()
    );
    assert!(worst < 1e-4, "energy error {worst:e}");
}
