//! `breakage.fines = "spheres"` (docs/physics.md, "Fines"): the mass passing the smallest sieve
//! stays in play as spheres of the smallest class. On the 8-sphere fixture, against the default
//! on the same bed: more spheres of the smallest class, less mass in the fines ledger, the mass
//! of particles and fines together the bed's mass; and, from `losses.csv`, what still reaches
//! the ledger in the variant is crushed spheres of the smallest class, unplaced fragments, and
//! remainders of less than one smallest sphere per breakage (the default's remainders are many
//! times that).

mod common;
use dembreak::io::checkpoint;
use dembreak::run::{run_scene, RunOptions};
use std::path::{Path, PathBuf};

fn scene_with(dir: &Path, fines: &str) -> PathBuf {
    common::small_strike_with(dir, "breakage", &format!("fines = \"{fines}\""), fines)
}

/// From losses.csv: (mass of crushed spheres of the smallest class + fragments sent to fines
/// for want of a place, number of breakages of larger spheres).
fn channels(out: &Path) -> (f64, u64) {
    let text = std::fs::read_to_string(out.join("losses.csv")).unwrap();
    let (mut direct, mut breakages) = (0.0, 0);
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let (class, channel, count, mass) = (f[1], f[2], f[3].parse::<u64>().unwrap(), f[4].parse::<f64>().unwrap());
        match (class, channel) {
            ("0", "crushed") | (_, "to_fines") | (_, "lost") => direct += mass,
            ("0", _) => {}
            (_, "struck" | "crushed") => breakages += count,
            _ => {}
        }
    }
    (direct, breakages)
}

#[test]
fn fines_kept_as_spheres_stay_in_play() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = RunOptions { impacts: Some(3), threads: 2, quiet: true, ..Default::default() };
    let mut end = Vec::new();
    for fines in ["ledger", "spheres"] {
        let out = tmp.path().join(fines);
        run_scene(&scene_with(tmp.path(), fines), &out, &opts).unwrap();
        let ck = checkpoint::read(&out.join("final.h5")).unwrap();
        let p = &ck.state.particles;
        let bed = 8.0 * 2580.0 * std::f64::consts::PI / 6.0 * 0.0254f64.powi(3);
        let total = p.mass.iter().sum::<f64>() + ck.state.fines_mass;
        assert!((total - bed).abs() < 1e-12 * bed, "{fines}: mass {total} against {bed}");
        let smallest = p.radius.iter().filter(|&&r| (2.0 * r - 0.00254).abs() < 1e-9).count();
        let (direct, breakages) = channels(&out);
        let remainders = ck.state.fines_mass - direct;
        let unit = 2580.0 * std::f64::consts::PI / 6.0 * 0.00254f64.powi(3);
        eprintln!(
            "{fines}: {} particles ({smallest} of the smallest class); fines {:.3e} kg of {bed:.3e}: crushed smallest, unplaced and lost {direct:.3e}, remainders {remainders:.3e} over {breakages} breakages ({:.2} smallest spheres each)",
            p.len(),
            ck.state.fines_mass,
            remainders / unit / breakages as f64
        );
        assert!(remainders > -1e-12, "{fines}: {remainders}");
        end.push((smallest, ck.state.fines_mass, remainders / unit / breakages as f64));
    }
    let ((s0, f0, per0), (s1, f1, per1)) = (end[0], end[1]);
    assert!(s1 > s0, "more spheres of the smallest class: {s1} against {s0}");
    assert!(f1 < f0, "kept fines: ledger {f1} against {f0}");
    assert!(per1 < 1.0, "a remainder is less than one smallest sphere per breakage: {per1}");
    assert!(per0 > 2.0, "the default's remainders are the fines themselves: {per0}");
}
