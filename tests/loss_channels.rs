//! Loss channels: every change of a size class's mass in a strike is booked in `losses.csv`
//! as gained − struck − crushed − to_fines − lost, and a crushed feed sphere shows in
//! `impacts.csv`'s `top_crushed`.

mod common;
use common::{particle, study_materials};
use dembreak::run::{run_scene, RunOptions};
use std::collections::HashMap;

const R: f64 = 0.0127;

#[test]
fn class_mass_changes_are_the_booked_channels() {
    // Three feed spheres on the floor, one under the ball, struck at 30 m/s. The breakage law
    // makes strike events almost never break (f_Mat = 1e-6: S ≈ 1e-5), so the sphere under the
    // ball is pressed deeper than its radius and crushed; its fragments are crushed in turn.
    let dir = tempfile::tempdir().unwrap();
    let mut parts = String::new();
    for (x, y) in [(0.0508, 0.0508), (0.0254, 0.0254), (0.08, 0.03)] {
        parts += &particle("limestone", 2.0 * R, [x, y, R - 1e-4], [0.0; 3], [0.0; 3]);
    }
    let text = format!(
        "name = \"crush-test\"\n[domain]\nsize = [0.1016, 0.1016]\nfloor = \"steel\"\ngravity = [0.0, 0.0, -9.81]\n{}{parts}\
         [ball]\nmaterial = \"steel\"\ndiameter = 0.0762\nimpact_speed = 30.0\nperiod = 0.1\nposition = \"centre\"\n\
         [breakage]\nf_mat = 1.0e-6\nd_w_min = 0.0214\nalpha = [-0.353, 1.93]\nfeed_diameter = 0.0254\n\
         [run]\nimpacts = 2\ncheckpoint_every = 1\nseed = 5\n",
        study_materials()
    );
    let scene = dir.path().join("crush.toml");
    std::fs::write(&scene, text).unwrap();
    let out = dir.path().join("out");
    run_scene(&scene, &out, &RunOptions { impacts: None, threads: 1, quiet: true, ..Default::default() }).unwrap();

    let impacts = table(&out.join("impacts.csv"));
    let losses = table(&out.join("losses.csv"));
    let classes = ["0.5", "0.25", "0.16", "0.1", "0"];
    let feed = 3.0 * 2580.0 * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let mut before: Vec<f64> = classes.iter().map(|c| if *c == "0.5" { feed } else { 0.0 }).collect();
    let mut channels_seen = HashMap::<String, f64>::new();
    for row in &impacts {
        let impact = row["impact"].clone();
        for (k, class) in classes.iter().enumerate() {
            let now: f64 = row[&format!("mass_{class}")].parse().unwrap();
            let mut booked = |channel: &str| -> f64 {
                let r = losses
                    .iter()
                    .find(|r| r["impact"] == impact && r["class"] == *class && r["channel"] == channel)
                    .unwrap_or_else(|| panic!("losses.csv has no row {impact},{class},{channel}"));
                *channels_seen.entry(channel.to_string()).or_default() += r["count"].parse::<f64>().unwrap();
                r["mass"].parse().unwrap()
            };
            let change = booked("gained") - booked("struck") - booked("crushed") - booked("to_fines") - booked("lost");
            let err = (now - before[k] - change).abs();
            assert!(
                err <= 1e-12 * feed,
                "strike {impact}, class {class}: change {} vs booked {change}",
                now - before[k]
            );
            before[k] = now;
        }
    }
    assert!(impacts[0]["top_crushed"].parse::<u64>().unwrap() >= 1, "the feed sphere under the ball is crushed");
    assert!(channels_seen["crushed"] >= 2.0 && channels_seen["gained"] >= 2.0, "{channels_seen:?}");
    // The top size's channels in impacts.csv are losses.csv's class-1 counts.
    for row in &impacts {
        for ch in ["struck", "crushed", "to_fines", "lost"] {
            let r = losses.iter().find(|r| r["impact"] == row["impact"] && r["class"] == "0.5" && r["channel"] == ch);
            assert_eq!(row[&format!("top_{ch}")], r.unwrap()["count"]);
        }
    }
}

fn table(path: &std::path::Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines.map(|l| header.iter().zip(l.split(',')).map(|(k, v)| (k.to_string(), v.to_string())).collect()).collect()
}
