//! The energy ledger's drift against the time step (long: `#[ignore]`; run by
//! `scripts/ledger-drift.sh CHECKPOINT`): from one checkpoint at a strike boundary, one strike at
//! the scene's step factor and at half of it, with the change of every ledger term over the
//! strike. An integrator error shrinks about 4× per halving (velocity Verlet is second order);
//! a missing booking does not.

use dembreak::io::checkpoint;
use dembreak::progress::Reporter;
use dembreak::run::run_strikes;
use dembreak::sim::Simulation;

/// One strike from `ck` with the step factor scaled by `scale`; returns the impacts.csv row.
fn strike(ck: &checkpoint::Checkpoint, scale: f64, out: &std::path::Path) -> String {
    let mut ck = ck.clone();
    let factor = ck
        .scene_toml
        .parse::<toml::Table>()
        .ok()
        .and_then(|t| t.get("time")?.get("step_factor")?.as_float())
        .unwrap_or(0.1);
    let mut table: toml::Table = ck.scene_toml.parse().unwrap();
    let time = table.entry("time").or_insert_with(|| toml::Value::Table(Default::default()));
    time.as_table_mut().unwrap().insert("step_factor".into(), toml::Value::Float(factor * scale));
    ck.scene_toml = toml::to_string(&table).unwrap();
    let mut sim = Simulation::from_checkpoint(ck, std::path::Path::new("drift"), 1).unwrap();
    let p = &sim.state.particles;
    sim.state.dt = sim.setup.dt_for(&p.radius, &p.material);
    println!("residual at the start: {:e} J (dt {:e} s)", sim.energy_residual(), sim.state.dt);
    let target = sim.state.impact + 1;
    std::fs::create_dir_all(out).unwrap();
    sim.in_pool(|sim| run_strikes(sim, target, out, false, &mut Reporter::new(true))).unwrap();
    let text = std::fs::read_to_string(out.join("impacts.csv")).unwrap();
    text.lines().nth(1).unwrap().to_string()
}

#[test]
#[ignore]
fn ledger_drift_against_the_step() {
    let path = std::env::var("DEMBREAK_DRIFT_CHECKPOINT").expect("DEMBREAK_DRIFT_CHECKPOINT=FILE.h5");
    let ck = checkpoint::read(std::path::Path::new(&path)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let header = {
        let classes = dembreak::io::csv::SizeClasses::of_scene(
            &dembreak::scene::Scene::from_toml(&ck.scene_toml, std::path::Path::new("s")).unwrap(),
        );
        format!(
            "impact,time,particles,collisions,breakages,total_mass,fines_mass,top_mass,max_overlap_ratio,kinetic_energy,{},{},{}",
            classes.columns().join(","),
            dembreak::io::csv::IMPACT_EXTRA,
            dembreak::io::csv::LEDGER_COLUMNS
        )
    };
    let cols: Vec<&str> = header.split(',').collect();
    let before = ck.state.ledger;
    let e0 = format!("{before:?}");
    println!("from {path} (strike {}), ledger before: {e0}", ck.state.impact);
    for scale in [1.0, 0.5] {
        let out = dir.path().join(format!("s{scale}"));
        let row = strike(&ck, scale, &out);
        let vals: Vec<&str> = row.split(',').collect();
        let get = |k: &str| vals[cols.iter().position(|c| *c == k).unwrap()];
        println!(
            "step factor × {scale}: residual {} J, e_fines {} e_sink {} e_crush {} e_injected {} e_ball_added {} e_ball_removed {} crushed {} fines_placements {} particles {}",
            get("energy_residual"),
            get("e_fines"),
            get("e_sink"),
            get("e_crush"),
            get("e_injected"),
            get("e_ball_added"),
            get("e_ball_removed"),
            get("crushed"),
            get("fines_placements"),
            get("particles")
        );
    }
}

/// Where in a strike the residual jumps: step by step from the checkpoint, the steps whose
/// residual changes by more than 1e-3 J, with what happened in them.
#[test]
#[ignore]
fn ledger_jumps_within_a_strike() {
    let path = std::env::var("DEMBREAK_DRIFT_CHECKPOINT").expect("DEMBREAK_DRIFT_CHECKPOINT=FILE.h5");
    let ck = checkpoint::read(std::path::Path::new(&path)).unwrap();
    let mut sim = Simulation::from_checkpoint(ck, std::path::Path::new("drift"), 1).unwrap();
    let period = sim.setup.scene.ball.as_ref().unwrap().period;
    sim.in_pool(|sim| {
        sim.start_cycle().unwrap();
        let end = sim.state.cycle_start + period;
        let mut last = sim.energy_residual();
        let mut sum_jumps = 0.0;
        let start = last;
        while sim.state.time < end - 0.5 * sim.state.dt {
            let (c0, f0, n0, commits0) =
                (sim.state.stats.crushed, sim.state.stats.fines_placements, sim.state.particles.len(), sim.commits);
            let ball0 = sim.state.ball.unwrap().active;
            sim.step().unwrap();
            let r = sim.energy_residual();
            if (r - last).abs() > 1e-3 {
                sum_jumps += r - last;
                println!(
                    "t = {:.5} s: Δresidual {:+.4e} J; crushed +{}, fines placements +{}, particles {} → {}, commits +{}, ball active {} → {}",
                    sim.state.time - sim.state.cycle_start,
                    r - last,
                    sim.state.stats.crushed - c0,
                    sim.state.stats.fines_placements - f0,
                    n0,
                    sim.state.particles.len(),
                    sim.commits - commits0,
                    ball0,
                    sim.state.ball.unwrap().active
                );
            }
            last = r;
        }
        sim.end_cycle().unwrap();
        println!("strike: residual {start:e} → {:e} J; jumps above 1e-3 J sum to {sum_jumps:e} J", sim.energy_residual());
    });
}
