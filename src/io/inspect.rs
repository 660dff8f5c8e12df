//! `dembreak inspect FILE.h5`: what a checkpoint holds, in words.

use super::checkpoint;
use crate::error::InputError;
use crate::scene::Scene;
use std::fmt::Write;
use std::path::Path;

/// Describe a checkpoint; bad files give the same [`InputError`]s as `extend`.
pub fn describe(path: &Path) -> Result<String, InputError> {
    let (ck, integrity) = checkpoint::read_verified(path)?;
    let scene = Scene::from_toml(&ck.scene_toml, path)
        .map_err(|e| InputError::new(path, "/scene toml", format!("the stored scene is invalid: {}", e.reason)))?;
    let s = &ck.state;
    let p = &s.particles;
    let mut o = String::new();
    let _ = writeln!(o, "{}: dembreak checkpoint, format version {}", path.display(), checkpoint::VERSION);
    let _ = writeln!(o, "scene \"{}\"", scene.name);
    let phase = match (s.settled, s.in_cycle) {
        (false, _) => "while the bed was settling".to_string(),
        (true, true) => format!("during strike {} (cycle started at t = {:.6} s)", s.impact + 1, s.cycle_start),
        (true, false) => "at a strike boundary".to_string(),
    };
    let _ = writeln!(o, "written at t = {:.6} s, step {}, after {} strikes, {phase}", s.time, s.step, s.impact);
    let _ = writeln!(o, "time step dt = {:.6e} s", s.dt);
    let _ = writeln!(o, "integrity: {}", checkpoint::describe_integrity(integrity));
    let names = scene.material_names();
    let _ = writeln!(o, "{} particles (ball excluded), ids up to {}:", p.len(), s.next_id.saturating_sub(1));
    for (m, name) in names.iter().enumerate() {
        let count = p.material.iter().filter(|&&x| x as usize == m).count();
        if count > 0 {
            let mass: f64 = (0..p.len()).filter(|&k| p.material[k] as usize == m).map(|k| p.mass[k]).sum();
            let _ = writeln!(o, "  {count} of {name}, {mass:.6e} kg");
        }
    }
    let classes = crate::io::csv::SizeClasses::of_scene(&scene);
    let masses = classes.masses(p.radius.iter().map(|r| 2.0 * r), &p.mass);
    for (c, m) in classes.columns().iter().zip(&masses) {
        let _ = writeln!(o, "  size class {c}: {m:.6e} kg");
    }
    let fragments = p.parent.iter().filter(|&&q| q != 0).count();
    let _ = writeln!(o, "  {fragments} fragments");
    let _ = writeln!(
        o,
        "fines {:.6e} kg; particles + fines {:.6e} kg of a {:.6e} kg feed",
        s.fines_mass,
        p.total_mass() + s.fines_mass,
        s.feed_mass
    );
    let history = ck.history();
    let siblings = history.iter().filter(|h| h.offset > 0.0).count();
    let _ = writeln!(
        o,
        "{} touching contacts with history, {siblings} of them between siblings still overlapping (with an offset)",
        history.len()
    );
    match &s.ball {
        Some(b) if b.active => {
            let _ = writeln!(
                o,
                "ball in play at z = {:.6} m, velocity ({:.4}, {:.4}, {:.4}) m/s, {}",
                b.position.z,
                b.velocity.x,
                b.velocity.y,
                b.velocity.z,
                if b.descending { "descending" } else { "rebounding" }
            );
        }
        Some(_) => {
            let _ = writeln!(o, "ball out of play (placed again at the next cycle's start)");
        }
        None => {
            let _ = writeln!(o, "no ball");
        }
    }
    if !ck.state.events.is_empty() {
        let broke = ck.state.events.iter().filter(|e| e.broke).count();
        let _ = writeln!(o, "{} strike events so far in this cycle, {broke} breakages", ck.state.events.len());
    }
    if !s.doomed.is_empty() {
        let ids: Vec<String> = s.doomed.iter().map(|d| d.id.to_string()).collect();
        let _ = writeln!(
            o,
            "{} doomed particles (broken by the draw, waiting for peak compression): {}",
            s.doomed.len(),
            ids.join(", ")
        );
    }
    let l = &s.ledger;
    if l.started {
        let _ = writeln!(
            o,
            "energy ledger since the bed settled: ball in {:.4e} J, out {:.4e} J; dissipated by damping {:.4e} J, \
             tangential work {:.4e} J, rolling {:.4e} J; fracture sink {:.4e} J, crushing {:.4e} J, fines {:.4e} J, \
             injected {:.4e} J",
            l.ball_added,
            l.ball_removed,
            -l.work_damping,
            -l.work_tangential,
            -l.work_rolling,
            l.sink,
            l.crush,
            l.fines,
            l.injected
        );
    }
    let w = s.rng.words();
    let _ = writeln!(o, "RNG (xoshiro256++) state {:016x} {:016x} {:016x} {:016x}", w[0], w[1], w[2], w[3]);
    Ok(o)
}
