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
//! Checks. (1) At the default step (`DEFAULT_STEP_FACTOR` of the fragment's Rayleigh time) the worst energy
//! error over the squeeze stays below 2e-5 relative (measured 8e-6), and at dt/16 it is at
//! least 100× smaller (dt² gives 256×): a step too coarse for the deep, stiff contact would
//! show as an energy gain. (2) The squeeze goes on until the fragment lies entirely below the
//! floor (its top under z = 0, about 2 radii into the floor), and there the engine's guard
//! stops the run with a message naming the particle and the step (a scene that breaks
//! particles crushes such a fragment before: docs/physics.md, "Breakage"). Before the guards existed, the
//! fragment was squeezed out at 169 m/s, converged in dt; that state is no longer reached.

mod common;

fn pinch(step_factor: f64) -> (f64, f64, String) {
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
        if let Err(e) = sim.step() {
            return (worst, sim.state.stats.max_overlap_ratio, e.0);
        }
        worst = worst.max((sim.total_energy() - e0).abs() / e0);
    }
    (worst, sim.state.stats.max_overlap_ratio, String::new())
}

#[test]
fn a_fragment_pinched_by_the_ball_conserves_energy_until_the_guard_stops_it() {
    let f = dembreak::scene::DEFAULT_STEP_FACTOR;
    let (worst, deepest, stop) = pinch(f);
    let (worst_fine, _, stop_fine) = pinch(f / 16.0);
    eprintln!("energy error {worst:.3e} (dt/16: {worst_fine:.3e}); deepest {deepest:.2} radii; stopped: {stop}");
    assert!(deepest > 1.5, "the squeeze is deep ({deepest} radii)");
    assert!(worst < 2e-5, "energy error {worst:e}");
    assert!(worst_fine < worst / 100.0, "energy error falls as dt²: {worst_fine:e} at dt/16");
    for s in [&stop, &stop_fine] {
        assert!(s.starts_with("particle 1 lies entirely below the floor") && s.contains("at step"), "{s}");
    }
}
