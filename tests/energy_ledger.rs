//! The energy ledger (`impacts.csv` columns, `dembreak::state::Ledger`) closes: the residual
//! `E + dissipated + fines + sink + crush − injected − ball added + ball removed − E₀` is the
//! integrator's error only.
//!
//! * Frictionless, undamped spheres (apart at the start) bouncing on the floor and on each other
//!   under gravity (a 6.35 mm sphere falls on a 12.7 mm one at 2 m/s): the residual is velocity
//!   Verlet's energy error, second order in dt (each halving of the step divides the worst
//!   residual by about 4: measured 1.71e-4, 4.52e-5, 1.12e-5 of the total at step factors 0.1,
//!   0.05, 0.025). Most of it is the mid-collision error, which returns as contacts close:
//!   between collisions it is 1.6e-5, 5.5e-6, 2.5e-7. So the residual stays below 1e-5 of the
//!   total between collisions from step factor 0.05 on, not at the default 0.1 (there it is
//!   1.6e-5): with ~20 steps per Hertz contact Verlet's error is a few 1e-3 of the contact's
//!   energy, as in the 1,000-sphere gas test (1e-4 bound).
//! * A damped, frictional strike without breakage (the 8-sphere fixture at 10.8 m/s with W_min
//!   out of reach): below 1e-3 of the ball's kinetic energy at the strike's start, with tens of
//!   joules dissipated by damping, friction and rolling.
//! * The same strike with breakage and crushing: below 1e-3 as well, once the fracture sink,
//!   the crush energy, the fines and the commits' injected energy are counted.

mod common;

use dembreak::run::{run_scene, RunOptions};
use std::path::Path;

/// The worst |residual| over 0.1 s relative to the total energy, at a step factor: over all
/// steps, and over the steps where no contact is open (between collisions).
fn bouncing(step_factor: f64) -> (f64, f64) {
    let mut text = String::from("name = \"bounce\"\n[domain]\nfloor = \"steel\"\n");
    text += &common::elastic_limestone_and_steel();
    for (k, (d, x, z, vz)) in
        [(0.0254, 0.0, 0.02, -0.5), (0.0127, 0.0, 0.045, -1.0), (0.0254, 0.03, 0.02, 0.0), (0.00635, 0.016, 0.06, -2.0)]
            .iter()
            .enumerate()
    {
        text += &common::particle("limestone", *d, [*x, 0.001 * k as f64, *z], [0.1, 0.0, *vz], [0.0, 3.0, 0.0]);
    }
    text += &format!("[time]\nstep_factor = {step_factor}\n[run]\nduration = 0.1\n");
    let mut sim = common::sim(&text, 1);
    sim.start_ledger();
    let e0 = sim.total_energy();
    let steps = (0.1 / sim.state.dt) as usize;
    let (mut worst, mut worst_free) = (0.0f64, 0.0f64);
    let mut contacts = 0usize;
    for _ in 0..steps {
        sim.step().unwrap();
        let r = sim.energy_residual().abs();
        worst = worst.max(r);
        let open = sim.state.contacts.touch.iter().filter(|&&t| t != 0).count()
            + sim.state.particles.floor_touch.iter().filter(|&&t| t != 0).count();
        contacts += open;
        if open == 0 {
            worst_free = worst_free.max(r);
        }
    }
    assert!(contacts > 0, "the spheres collide");
    (worst / e0, worst_free / e0)
}

#[test]
fn conservative_residual_falls_as_dt_squared() {
    let both: Vec<(f64, f64)> = [0.1, 0.05, 0.025].iter().map(|&f| bouncing(f)).collect();
    let r: Vec<f64> = both.iter().map(|b| b.0).collect();
    let free: Vec<f64> = both.iter().map(|b| b.1).collect();
    eprintln!("residual / E: {:.3e} (default step), {:.3e} (1/2), {:.3e} (1/4)", r[0], r[1], r[2]);
    eprintln!("between collisions: {:.3e}, {:.3e}, {:.3e}", free[0], free[1], free[2]);
    // Bounds with a factor 2 of margin over the measured values above.
    assert!(r[0] < 3.5e-4 && free[0] < 3.5e-5, "{} {}", r[0], free[0]);
    assert!(free[1] < 1e-5, "between collisions at step factor 0.05: {}", free[1]);
    for k in 0..2 {
        let ratio = r[k] / r[k + 1];
        assert!((2.5..6.5).contains(&ratio), "halving dt divides the residual by {ratio}, not ~4");
    }
}

/// Runs one strike of the 8-sphere fixture (with `edit` applied to the scene) and returns
/// the impacts.csv row as (header, values).
fn strike(edit: impl Fn(String) -> String) -> std::collections::HashMap<String, f64> {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml")).unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, edit(base)).unwrap();
    let out = dir.path().join("out");
    run_scene(&scene, &out, &RunOptions { impacts: Some(1), threads: 2, quiet: true, ..Default::default() }).unwrap();
    let text = std::fs::read_to_string(out.join("impacts.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<f64> = lines.next().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    header.iter().map(|h| h.to_string()).zip(row).collect()
}

#[test]
fn damped_strike_without_breakage_closes_to_1e_3() {
    let row = strike(|s| s.replace("d_w_min = 0.0214", "d_w_min = 1.0e6"));
    let (res, ball) = (row["energy_residual"], row["ball_energy_in"]);
    let dissipated = row["e_damping"] + row["e_friction"] + row["e_rolling"];
    eprintln!("residual {res:.3e} J of {ball:.2} J in; dissipated {dissipated:.2} J");
    assert_eq!(row["breakages"], 0.0);
    assert!(dissipated > 5.0, "the strike dissipates ({dissipated} J)");
    assert!(res.abs() < 1e-3 * ball, "{res}");
}

#[test]
fn strike_with_breakage_and_crushing_closes_to_1e_3() {
    let row = strike(|s| s);
    let (res, ball) = (row["energy_residual"], row["ball_energy_in"]);
    eprintln!(
        "residual {res:.3e} J of {ball:.2} J in; {} breakages, {} crushed; sink {:.3} J, crush {:.3} J, fines {:.3e} J, injected {:.3e} J",
        row["breakages"], row["crushed"], row["e_sink"], row["e_crush"], row["e_fines"], row["e_injected"]
    );
    assert!(row["breakages"] > 0.0 && row["crushed"] > 0.0, "the strike breaks and crushes");
    assert!(row["e_sink"] > 0.0 && row["e_crush"] > 0.0);
    assert!(res.abs() < 1e-3 * ball, "{res}");
}

#[test]
fn the_ledger_survives_a_restart() {
    // The ledger's state is in the checkpoint: a run of 2 strikes and 1 + 1 agree on it exactly.
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike-slow.toml"));
    let dir = tempfile::tempdir().unwrap();
    let opts = |n| RunOptions { impacts: Some(n), threads: 1, quiet: true, ..Default::default() };
    run_scene(scene, &dir.path().join("a"), &opts(2)).unwrap();
    run_scene(scene, &dir.path().join("b"), &opts(1)).unwrap();
    dembreak::run::extend(&dir.path().join("b/checkpoints/impact-000001.h5"), &dir.path().join("b"), &opts(1)).unwrap();
    let read = |p: &str| dembreak::io::checkpoint::read(&dir.path().join(p)).unwrap().state.ledger;
    assert_eq!(read("a/final.h5"), read("b/final.h5"));
    assert!(read("a/final.h5").started);
}
