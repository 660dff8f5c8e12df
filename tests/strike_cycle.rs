//! The strike cycle (docs/physics.md, "The bed and the strike speed"): the ball arrives at the bed top with the requested speed,
//! strikes only while descending, and never strikes twice in a cycle; outputs are
//! byte-identical for one and two threads, with breakage on.
//!
//! The ball is placed a gap above the bed top with `v₀ = √(V² − 2 g·gap)` downward, so it
//! reaches the bed top with speed V: the test checks the ball's speed at the step its lowest
//! point first passes the bed-top height, within 1e-3 (one step of free fall changes it by
//! g·dt ≈ 1e-3 m/s), in every cycle where no sphere in free flight met the ball first (the
//! first cycle, on a bed at rest, always qualifies). The contact's normal
//! speed is V·cos θ for a glancing touch on a sphere at rest, and anything for one still in
//! flight from the last strike, so only W_m = ½ V_n² is checked for it. Once the
//! ball's vertical velocity turns upward no event may be recorded, and once it
//! has left every particle it stays out of play until the cycle ends. A ball can also sink
//! into the soft pile of fragments and still be descending when the cycle ends (then there is
//! no rebound to check); at least one of the three cycles must show the full rebound.

use dembreak::run::{build_simulation, run_scene, settle, RunOptions};
use std::path::Path;

fn scene() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike-slow.toml"))
}

/// The study's 10.8 m/s strike on the 8-sphere bed: breakage cascades in the first strike.
fn breaking_scene() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml"))
}

#[test]
fn ball_strikes_once_per_cycle_and_only_while_descending() {
    let mut sim = build_simulation(scene(), 0).unwrap();
    let mut rep = dembreak::progress::Reporter::new(true);
    settle(&mut sim, &mut rep).unwrap();
    let period = sim.setup.scene.ball.as_ref().unwrap().period;
    let v = sim.setup.scene.ball.as_ref().unwrap().impact_speed;
    let (mut checked, mut left_cycles) = (0, 0);
    for _ in 0..3 {
        sim.start_cycle().unwrap();
        let end = sim.state.cycle_start + period;
        let (mut rose, mut left) = (false, false);
        let mut first = None;
        while sim.state.time < end - 0.5 * sim.state.dt {
            let before = sim.state.events.len();
            sim.step().unwrap();
            let ball = sim.state.ball.unwrap();
            if sim.state.events.len() > before {
                assert!(!rose, "a strike event after the ball turned upward");
                first.get_or_insert(sim.state.events[before]);
            }
            if !ball.descending {
                rose = true;
            }
            if left {
                assert!(!ball.active, "the ball came back into play");
            }
            if rose && !ball.active {
                left = true;
            }
        }
        eprintln!("cycle {}: rose {rose}, left {left}", sim.state.impact + 1);
        left_cycles += (rose && left) as usize;
        let first = first.expect("the ball struck the bed");
        // With no flier met on the way, the ball reaches the first bed sphere at the speed asked
        // (after a strike of this 0.2 s cycle every sphere may still be in flight: no bed).
        let st = sim.state.stats;
        if st.flier_strikes == 0 && !sim.state.bed.is_empty() {
            let at_bed = st.ball_speed_at_bed;
            assert!((at_bed - v).abs() < 1e-3 * v, "ball reaches the bed at {at_bed} m/s, asked {v}");
            checked += 1;
        }
        assert!((first.specific_energy - 0.5 * first.normal_speed.powi(2)).abs() < 1e-12 * first.specific_energy);
        sim.end_cycle().unwrap();
    }
    assert!(checked >= 1, "no cycle reached the bed without meeting a flier");
    assert!(left_cycles >= 1, "in no cycle did the ball rebound and leave the bed");
}

#[test]
fn strike_outputs_are_identical_for_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for threads in [1, 2] {
        let out = dir.path().join(format!("t{threads}"));
        let info = run_scene(
            breaking_scene(),
            &out,
            &RunOptions { impacts: Some(1), threads, quiet: true, ..Default::default() },
        )
        .unwrap();
        // The stage timers account for the steps' time without counting any twice: each
        // stage took some time, builds are part of the neighbour stage, and together they
        // fit in the invocation's wall time (which also holds loading and output).
        let st = info.stage_seconds;
        let stages = [st.kick_drift, st.neighbours, st.pair_pass, st.ball, st.particle_pass, st.end_step];
        assert!(stages.iter().all(|&t| t > 0.0), "every stage ran: {st:?}");
        assert!(st.full_builds > 0.0 && st.full_builds <= st.neighbours, "{st:?}");
        assert!(info.breakage_commits > 0 && st.commits > 0.0 && st.commits <= st.end_step, "{st:?}");
        assert!(stages.iter().sum::<f64>() <= info.wall_time_s, "{st:?} within {} s", info.wall_time_s);
        let json = std::fs::read_to_string(out.join("run.json")).unwrap();
        assert!(json.contains("\"stage_seconds\"") && json.contains("\"particle_pass\""), "{json}");
        let read = |n: &str| std::fs::read(out.join(n)).unwrap();
        files.push((
            read("impacts.csv"),
            read("collisions.csv"),
            dembreak::io::checkpoint::read(&out.join("final.h5")).unwrap(),
        ));
    }
    assert_eq!(files[0].0, files[1].0, "impacts.csv differs");
    assert_eq!(files[0].1, files[1].1, "collisions.csv differs");
    let (a, b) = (&files[0].2.state.particles, &files[1].2.state.particles);
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_eq!(files[0].2.state.ball, files[1].2.state.ball);
    let rows = String::from_utf8(files[0].0.clone()).unwrap();
    assert_eq!(rows.lines().count(), 2, "header + one row per strike");
    let breakages: usize = rows.lines().nth(1).unwrap().split(',').nth(4).unwrap().parse().unwrap();
    assert!(breakages > 0, "breakage was on and happened");
}
