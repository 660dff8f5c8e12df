//! Strength as a property of the sphere (`breakage.strength = "sphere"`, docs/physics.md,
//! "Strength"): each sphere draws its quantile u once, at birth, and a strike event breaks it
//! when S(W_m) ≥ u, with no draw. Checked here: the decision rule and that it draws nothing;
//! that every feed sphere and fragment carries its own u in [0, 1); that a sphere that survived
//! an event survives any later one at no higher W_m; that a run restarts bit for bit (u is in
//! the checkpoint); and that the default scene draws nothing for strengths (its stream is the
//! one it always was: the zeros of the field, and the same outputs as without the key).

mod common;
use dembreak::breakage::commit::draws_break;
use dembreak::breakage::BreakageLaw;
use dembreak::io::checkpoint;
use dembreak::run::{extend, run_scene, RunOptions};
use dembreak::state::RunRng;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn law(per_sphere: bool) -> BreakageLaw {
    BreakageLaw { per_sphere, ..dembreak::fixtures::study_law() }
}

#[test]
fn a_sphere_breaks_when_s_reaches_its_quantile_and_nothing_is_drawn() {
    let (l, mut rng, mut pick) = (law(true), RunRng::seeded(3), RunRng::seeded(4));
    let (mut broke, mut n) = (0, 0);
    for _ in 0..20_000 {
        let (d, u, w_m) = (0.0254 * (0.2 + pick.uniform()), pick.uniform(), 20.0 * pick.uniform());
        let before = rng.clone();
        let s = l.probability(d, w_m);
        let b = draws_break(&l, &mut rng, d, u, w_m);
        assert_eq!(b, s > 0.0 && s >= u, "d {d} u {u} W_m {w_m}");
        assert_eq!(rng, before, "no draw");
        broke += b as u32;
        n += (s > 0.0) as u32;
    }
    assert!(broke > 1000 && broke < n, "{broke} of {n}");
    // The default draws once per decision with S > 0.
    let (l, before) = (law(false), rng.clone());
    assert!(draws_break(&l, &mut rng, 0.0254, 0.0, 50.0) || rng != before);
    assert_ne!(rng, before);
}

fn scene_with(dir: &Path, extra: &str) -> PathBuf {
    common::small_strike_with(dir, "breakage", extra, "scene")
}

fn opts(impacts: u64) -> RunOptions {
    RunOptions { impacts: Some(impacts), threads: 2, quiet: true, ..Default::default() }
}

#[test]
fn strengths_are_drawn_at_birth_kept_and_restart_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_with(tmp.path(), "strength = \"sphere\"");
    let full = tmp.path().join("full");
    run_scene(&scene, &full, &opts(6)).unwrap();
    let ck = checkpoint::read(&full.join("final.h5")).unwrap();
    let p = &ck.state.particles;
    assert!(p.len() > 8, "something broke: {} particles", p.len());
    assert!(p.strength.iter().all(|u| (0.0..1.0).contains(u)), "u in [0, 1)");
    let mut seen = p.strength.clone();
    seen.sort_by(f64::total_cmp);
    seen.dedup();
    assert_eq!(seen.len(), p.len(), "each sphere its own draw");
    assert!(p.parent.iter().any(|&q| q != 0), "fragments present");
    // A sphere keeps its u for life: every snapshot gives the same u for the same id.
    let mut u_of: HashMap<u64, u64> = HashMap::new();
    for e in std::fs::read_dir(full.join("checkpoints")).unwrap() {
        let c = checkpoint::read(&e.unwrap().path()).unwrap();
        let q = &c.state.particles;
        for k in 0..q.len() {
            let u = *u_of.entry(q.id[k]).or_insert(q.strength[k].to_bits());
            assert_eq!(u, q.strength[k].to_bits(), "sphere {} changed its strength", q.id[k]);
        }
    }
    // Restart: 3 strikes, extended by 3, equal the 6 bit for bit.
    let first = tmp.path().join("first");
    run_scene(&scene, &first, &opts(3)).unwrap();
    let second = tmp.path().join("second");
    extend(&first.join("checkpoints/impact-000003.h5"), &second, &opts(3)).unwrap();
    let again = checkpoint::read(&second.join("final.h5")).unwrap();
    assert_eq!(format!("{:?}", again.state.particles), format!("{p:?}"));
    assert_eq!(again.state.rng, ck.state.rng);
}

#[test]
fn survivors_of_an_event_survive_weaker_ones() {
    // Selection: with strengths, a sphere that stayed whole at W_m stays whole at any W_m' ≤ W_m
    // (same diameter); with a draw per event it may break at the second.
    let (l, mut rng, mut pick) = (law(true), RunRng::seeded(5), RunRng::seeded(6));
    let (mut broke_second_default, d_law) = (0, law(false));
    for _ in 0..5_000 {
        let (d, u, w1) = (0.0254, pick.uniform(), 5.0 + 10.0 * pick.uniform());
        let w2 = w1 * pick.uniform();
        if !draws_break(&l, &mut rng, d, u, w1) {
            assert!(!draws_break(&l, &mut rng, d, u, w2));
        }
        if !draws_break(&d_law, &mut rng, d, u, w1) && draws_break(&d_law, &mut rng, d, u, w2) {
            broke_second_default += 1;
        }
    }
    assert!(broke_second_default > 100, "{broke_second_default}");
}

#[test]
fn the_default_draws_no_strengths() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml");
    let keyed = scene_with(tmp.path(), "strength = \"event\"");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run_scene(Path::new(plain), &a, &opts(2)).unwrap();
    run_scene(&keyed, &b, &opts(2)).unwrap();
    for f in ["impacts.csv", "collisions.csv", "losses.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    let ck = checkpoint::read(&a.join("final.h5")).unwrap();
    assert!(ck.state.particles.strength.iter().all(|&u| u == 0.0));
}
