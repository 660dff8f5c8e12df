//! Stress test of numerical stability: a 2.54 mm limestone fragment pinched between the
//! 76.2 mm steel ball (1.8 kg at 10.8 m/s, 105 J) and the steel floor, the worst squeeze of
//! the study's strikes, with every contact undamped and frictionless.
//!
//! Physics. The ball drives the fragment against the floor; with Y = 10 MPa the fragment's two
//! Hertz contacts reach overlaps of about 3 fragment radii before it is squeezed out sideways
//! (it starts 0.3 mm off the ball's axis) at high speed, the "watermelon seed" of soft-sphere
//! DEM. Nothing dissipates, so kinetic + Hertz energy is conserved exactly in continuous time,
//! and the ejection speed is a property of the model, not of the step.
//!
//! Checks. (1) At the default step (0.1 of the fragment's Rayleigh time) the worst energy
//! error over the squeeze stays below 2e-5 relative (measured 8.3e-6, falling as dt²: 2.1e-6
//! at dt/2, 3.3e-7 at dt/5); a step too coarse for the deep, stiff contact would show as an
//! energy gain; at dt/16 it must be at least 100× smaller (dt² gives 256×). (2) The ejection
//! speed at the default step agrees with dt/16 within 1e-3 relative (measured 1.5e-4), so the
//! high speed is converged physics, not a numerical kick. The speed's convergence is not
//! cleanly second order (successive halvings change it by ratios from 1.1 to 12): contact
//! onsets fall between steps, and the δ^{3/2} force has an unbounded second derivative there.

mod common;

fn pinch(step_factor: f64) -> (f64, f64, f64) {
    let text = format!(
        "name = \"pinch\"\n[domain]\nfloor = \"steel\"\ngravity = [0.0, 0.0, 0.0]\n{}{}{}[time]\nstep_factor = {step_factor}\n",
        common::elastic_limestone_and_steel(),
        common::particle("limestone", 0.00254, [0.0003, 0.0, 0.00127], [0.0; 3], [0.0; 3]),
        common::particle("steel", 0.0762, [0.0, 0.0, 0.0408], [0.0, 0.0, -10.8], [0.0; 3]),
    );
    let mut sim = common::sim(&text, 1);
    let e0 = sim.total_energy();
    let mut worst = 0.0f64;
    let steps = (0.02 / sim.state.dt) as usize;
    for _ in 0..steps {
        sim.step().unwrap();
        worst = worst.max((sim.total_energy() - e0).abs() / e0);
    }
    let p = &sim.state.particles;
    (worst, p.velocity[0].length(), sim.stats.max_overlap_ratio)
}

#[test]
fn a_fragment_pinched_by_the_ball_conserves_energy_and_converges() {
    let (worst, v1, deepest) = pinch(0.1);
    let (worst_fine, v_ref, _) = pinch(0.00625);
    eprintln!(
        "energy error {worst:.3e} (dt/16: {worst_fine:.3e}); ejected at {v1:.4} m/s (dt/16: {v_ref:.4}); \
         deepest {deepest:.2} radii"
    );
    assert!(deepest > 2.0, "the squeeze is deep ({deepest} radii)");
    assert!(v1 > 50.0, "the fragment is squeezed out ({v1} m/s)");
    assert!(worst < 2e-5, "energy error {worst:e}");
    assert!(worst_fine < worst / 100.0, "energy error falls as dt²: {worst_fine:e} at dt/16");
    assert!((v1 - v_ref).abs() < 1e-3 * v_ref, "{v1} vs {v_ref} m/s");
}
