//! `dembreak analyze` end to end: on real run folders (an ensemble of two bed seeds) it writes
//! every table and plot; degenerate runs get a one-line warning and empty fit fields while the
//! others are still analysed; no output holds a NaN; a folder that is not a run, or a call where
//! no run can be fitted, is bad input (exit 2, one line naming the folder).

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dembreak")
}

fn study_scene() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/paper-run1.toml")).unwrap()
}

/// A synthetic run folder of the study's run 1 with the given top-mass fractions per strike
/// (the rest of the mass in the second class), the scene as `scene.toml`.
fn synthetic(dir: &Path, name: &str, top: &[f64], breakages: u32) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("scene.toml"), study_scene()).unwrap();
    let feed = 1.1068518173405757;
    let mut csv = String::from(
        "impact,time,particles,collisions,breakages,total_mass,fines_mass,top_mass,max_overlap_ratio,kinetic_energy,mass_0.5,mass_0.25,mass_0.16,mass_0.1,mass_0\n",
    );
    for (k, f) in top.iter().enumerate() {
        let m1 = f * feed;
        csv += &format!(
            "{},{},50,3,{breakages},{feed},0,{m1},0.1,0.5,{m1},{},0,0,0\n",
            k + 1,
            0.5 * (k + 1) as f64,
            feed - m1
        );
    }
    std::fs::write(d.join("impacts.csv"), csv).unwrap();
    d
}

fn analyze(dirs: &[PathBuf], out: &Path) -> std::process::Output {
    Command::new(bin()).arg("analyze").args(dirs).arg("--out").arg(out).output().unwrap()
}

#[test]
fn real_runs_give_every_file_and_no_nan() {
    let tmp = tempfile::tempdir().unwrap();
    let mut dirs = Vec::new();
    for seed in [3, 4] {
        let scene = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike-slow.toml"))
            .unwrap()
            .replace("seed = 1", &format!("seed = {seed}"));
        let path = tmp.path().join(format!("seed{seed}.toml"));
        std::fs::write(&path, scene).unwrap();
        let out = tmp.path().join(format!("run-seed{seed}"));
        let st = Command::new(bin())
            .args(["run", path.to_str().unwrap(), "--impacts", "4", "--threads", "1", "--quiet", "--out"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(st.success());
        dirs.push(out);
    }
    let out = tmp.path().join("analysis");
    let o = analyze(&dirs, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "kinetics.csv",
        "kinetics.md",
        "runs.csv",
        "study.md",
        "energy_pdf.csv",
        "psd.csv",
        "pbm.csv",
        "lambda_energy.csv",
        "topsize.png",
        "lambda_energy.png",
        "energy_pdf-small-strike-slow.png",
        "psd-small-strike-slow.png",
        "pbm-small-strike-slow.png",
    ] {
        let p = out.join(f);
        assert!(p.exists(), "{f} missing");
        let bytes = std::fs::read(&p).unwrap();
        if f.ends_with(".png") {
            assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000, "{f} is not a drawn PNG");
        } else {
            let text = String::from_utf8(bytes).unwrap();
            assert!(!text.to_lowercase().contains("nan"), "{f} holds a NaN");
        }
    }
    // One ensemble of two seeds; the PSD starts at all-feed and the PBM starts at the feed.
    let kin = std::fs::read_to_string(out.join("kinetics.csv")).unwrap();
    let row = kin.lines().find(|l| l.starts_with("small-strike-slow,")).unwrap();
    assert_eq!(row.split(',').nth(3).unwrap(), "2", "{row}");
    let pbm = std::fs::read_to_string(out.join("pbm.csv")).unwrap();
    assert!(pbm
        .lines()
        .any(|l| l.starts_with("small-strike-slow,0,0,d > 0.5 d_feed,") && l.ends_with(",1.000000e0,1.000000e0")));
}

#[test]
fn degenerate_runs_warn_and_leave_their_fit_empty() {
    let tmp = tempfile::tempdir().unwrap();
    let good = synthetic(tmp.path(), "good", &[0.6, 0.37, 0.23, 0.15, 0.1], 5);
    let none = synthetic(tmp.path(), "no-breakage", &[1.0, 1.0, 1.0, 1.0], 0);
    let gone = synthetic(tmp.path(), "gone", &[0.0, 0.0, 0.0], 50);
    let short = synthetic(tmp.path(), "short", &[0.5, 0.2], 5);
    let out = tmp.path().join("a");
    let o = analyze(&[good, none, gone, short], &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    for (name, why) in
        [("no-breakage", "no breakage"), ("gone", "fully broken after one strike"), ("short", "usable points")]
    {
        let line = err.lines().find(|l| l.contains(name)).unwrap_or_else(|| panic!("no warning for {name}: {err}"));
        assert!(line.starts_with("warning: ") && line.contains(why), "{line}");
    }
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert!(!runs.to_lowercase().contains("nan"));
    // The good run is fitted (s1 filled), the degenerate ones are not (empty s1).
    let s1 = |folder: &str| {
        let line = runs.lines().find(|l| l.starts_with(&format!("{folder},"))).unwrap().to_string();
        line.split(',').nth(9).unwrap().to_string()
    };
    assert!(!s1("good").is_empty());
    for f in ["no-breakage", "gone", "short"] {
        assert!(s1(f).is_empty(), "{f}: {}", s1(f));
    }
}

#[test]
fn not_a_run_or_nothing_usable_is_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = analyze(std::slice::from_ref(&empty), &tmp.path().join("a"));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("empty") && err.contains("not a run folder"), "{err}");

    let gone = synthetic(tmp.path(), "gone", &[0.0, 0.0, 0.0], 50);
    let o = analyze(&[gone], &tmp.path().join("b"));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.lines().last().unwrap().contains("no run can be fitted"), "{err}");
}

/// A campaign member continued after a stop: its `run.json` holds the last invocation's wall
/// time, its `member.json` the total, and `runs.csv` reports the total.
#[test]
fn a_continued_member_reports_its_total_wall_time() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = synthetic(tmp.path(), "plain", &[0.6, 0.37, 0.23, 0.15, 0.1], 5);
    let member = synthetic(tmp.path(), "member", &[0.6, 0.37, 0.23, 0.15, 0.1], 5);
    for d in [&plain, &member] {
        std::fs::write(d.join("run.json"), r#"{"version": "0.2.2", "wall_time_s": 70.5}"#).unwrap();
    }
    std::fs::write(
        member.join("member.json"),
        r#"{"engine": "0.2.2", "invocations": 2, "wall_time_s": 822.25, "state": "done"}"#,
    )
    .unwrap();
    let out = tmp.path().join("a");
    let o = analyze(&[plain, member], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let header = runs.lines().find(|l| l.starts_with("folder,")).unwrap();
    let col = header.split(',').position(|c| c == "wall_s").unwrap();
    let wall = |folder: &str| -> f64 {
        let line = runs.lines().find(|l| l.starts_with(&format!("{folder},"))).unwrap();
        line.split(',').nth(col).unwrap().parse().unwrap()
    };
    assert_eq!(wall("plain"), 70.5);
    assert_eq!(wall("member"), 822.25);
}

/// `lambda_sensitivity.csv`: on all the data it is the primary fit of `kinetics.csv`; from
/// strike 2 on, strike 1's spheres at risk (50 per run) are left out; each half of the seeds
/// holds half the runs.
#[test]
fn lambda_sensitivity_refits_parts_of_the_data() {
    let tmp = tempfile::tempdir().unwrap();
    let tops: [&[f64]; 4] = [
        &[0.62, 0.4, 0.24, 0.16, 0.1, 0.06],
        &[0.6, 0.36, 0.24, 0.14, 0.08, 0.04],
        &[0.64, 0.42, 0.26, 0.18, 0.1, 0.06],
        &[0.58, 0.38, 0.22, 0.12, 0.08, 0.04],
    ];
    let scene = study_scene();
    let dirs: Vec<PathBuf> = tops
        .iter()
        .enumerate()
        .map(|(k, top)| {
            let d = synthetic(tmp.path(), &format!("paper-run1-seed{}", k + 1), top, 5);
            let seeded = scene.replacen("seed = 1\n", &format!("seed = {}\n", k + 1), 2);
            std::fs::write(d.join("scene.toml"), seeded).unwrap();
            d
        })
        .collect();
    let out = tmp.path().join("a");
    let o = analyze(&dirs, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = |name: &str| -> Vec<std::collections::HashMap<String, String>> {
        let text = std::fs::read_to_string(out.join(name)).unwrap();
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        lines.map(|l| header.iter().cloned().zip(l.split(',').map(String::from)).collect()).collect()
    };
    let kinetics = table("kinetics.csv");
    let refits = table("lambda_sensitivity.csv");
    assert_eq!(kinetics.len(), 1, "one ensemble of four seeds");
    let row = |data: &str| refits.iter().find(|r| r["data"] == data).unwrap_or_else(|| panic!("no row {data}"));
    let all = row("all data");
    assert_eq!(all["lambda"], kinetics[0]["mle_lambda"]);
    assert_eq!(all["s1_init"], kinetics[0]["mle_s1_init"]);
    let n = |r: &std::collections::HashMap<String, String>, k: &str| r[k].parse::<f64>().unwrap();
    assert_eq!(n(all, "exposures") - n(row("from strike 2"), "exposures"), 4.0 * 50.0);
    assert_eq!(n(row("seeds 1–2"), "exposures") + n(row("seeds 3–4"), "exposures"), n(all, "exposures"));
}
