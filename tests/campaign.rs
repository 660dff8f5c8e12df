//! Campaigns: members are bit-identical to lone runs of their scenes, whether run straight,
//! interrupted by SIGTERM mid-strike and run again, or resumed past a truncated checkpoint; a
//! finished member is never rerun; bad campaign files exit 2 naming the file and key.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dembreak")
}

fn scenes() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes"))
}

/// A campaign file in `dir`: small-strike × seeds 1, 2 (variant `slowper`: a 0.25 s cycle)
/// and small-strike-slow × seeds 1, 2, 3 strikes each.
fn campaign_file(dir: &Path) -> PathBuf {
    let text = format!(
        "name = \"test\"\nout = \"camp\"\ncheckpoint_every = 1\n\
         [[group]]\nscene = \"{s}/small-strike.toml\"\nvariant = \"slowper\"\nset = {{ \"ball.period\" = 0.25 }}\nseeds = [1, 2]\nstrikes = 3\n\
         [[group]]\nscene = \"{s}/small-strike-slow.toml\"\nseeds = [1, 2]\nstrikes = 3\n",
        s = scenes().display()
    );
    let path = dir.join("test.toml");
    std::fs::write(&path, text).unwrap();
    path
}

const MEMBERS: [&str; 4] =
    ["small-strike-slowper-seed1", "small-strike-slowper-seed2", "small-strike-slow-seed1", "small-strike-slow-seed2"];

fn run(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A lone `dembreak run` of each member's scene, in `dir/lone/NAME`.
fn lone_runs(camp: &Path, dir: &Path) {
    for m in MEMBERS {
        let out = dir.join("lone").join(m);
        if out.exists() {
            continue;
        }
        let o = run(&["run", s(&camp.join(m).join("scene.toml")), "--threads", "1", "--quiet", "--out", s(&out)]);
        assert!(o.status.success(), "{m}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

/// Every member's CSVs and final.h5 equal the lone run's.
fn assert_identical(camp: &Path, dir: &Path) {
    lone_runs(camp, dir);
    for m in MEMBERS {
        let (a, b) = (camp.join(m), dir.join("lone").join(m));
        for f in ["impacts.csv", "collisions.csv", "losses.csv"] {
            let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
            assert!(x == y, "{m}/{f} differs from the lone run");
        }
        let o = Command::new("h5diff").arg(a.join("final.h5")).arg(b.join("final.h5")).output().unwrap();
        assert!(o.status.success(), "{m}/final.h5 differs: {}", String::from_utf8_lossy(&o.stdout));
    }
}

#[test]
fn members_equal_lone_runs_straight_and_after_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let file = campaign_file(dir.path());
    let camp = dir.path().join("camp");
    // Interrupted with SIGTERM in the middle of a strike.
    let mut child = Command::new(bin())
        .args(["campaign", "run", s(&file), "--jobs", "2", "--quiet"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    // Status reads and checkpoint reads from other processes, interleaved with member starts and
    // their checkpoint writes: no file of one is locked by another.
    let mut inspected = 0;
    let rows = |m: &str| std::fs::read_to_string(camp.join(m).join("impacts.csv")).map_or(0, |t| t.lines().count());
    while !MEMBERS.iter().any(|m| rows(m) >= 3) {
        assert!(t0.elapsed() < Duration::from_secs(120), "no strike finished");
        if camp.join("campaign.json").exists() {
            let st = run(&["campaign", "status", s(&camp)]);
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        }
        for m in MEMBERS {
            if let Ok(rd) = std::fs::read_dir(camp.join(m).join("checkpoints")) {
                for f in rd.flatten().filter(|f| f.file_name().to_string_lossy().ends_with(".h5")) {
                    let o = run(&["inspect", s(&f.path())]);
                    let err = String::from_utf8_lossy(&o.stderr);
                    // A checkpoint may be pruned between the listing and the read; never locked.
                    assert!(o.status.success() || err.contains("no such file"), "{err}");
                    inspected += 1;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("{inspected} checkpoint reads while the members ran");
    std::thread::sleep(Duration::from_millis(150));
    unsafe_kill(child.id(), 15);
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "the campaign exits 130 when interrupted");
    let st = run(&["campaign", "status", s(&camp)]);
    let table = String::from_utf8_lossy(&st.stdout).to_string();
    assert!(table.contains("interrupted"), "{table}");
    assert!(MEMBERS.iter().any(|m| camp.join(m).join("interrupted.h5").exists()), "members wrote interrupted.h5");
    // Run again: every member finishes, bit-identical to lone runs.
    let o = run(&["campaign", "run", s(&file), "--jobs", "2", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&run(&["campaign", "status", s(&camp)]).stdout).to_string();
    assert_eq!(table.lines().filter(|l| l.ends_with("  done")).count(), 4, "{table}");
    assert!(table.contains("4 of 4 members done, 12 of 12 strikes"), "{table}");
    assert_identical(&camp, dir.path());
    // A finished member whose snapshots are gone is not run again.
    let m = camp.join(MEMBERS[0]);
    std::fs::remove_dir_all(m.join("checkpoints")).unwrap();
    std::fs::remove_file(m.join("final.h5")).unwrap();
    let before = std::fs::read_to_string(m.join("member.json")).unwrap();
    let o = run(&["campaign", "run", s(&file), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(m.join("member.json")).unwrap(), before, "the finished member was rerun");
    assert!(!m.join("final.h5").exists());
}

#[test]
fn a_truncated_newest_checkpoint_is_reported_and_the_one_before_used() {
    let dir = tempfile::tempdir().unwrap();
    let file = campaign_file(dir.path());
    let camp = dir.path().join("camp");
    // Resolve the campaign without running it: a Slurm script is written the same way.
    let o = run(&["campaign", "slurm", s(&file)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let name = MEMBERS[2];
    for _ in 0..2 {
        let o = run(&["campaign", "member", s(&camp), name, "--stop-after", "0", "--quiet"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let mdir = camp.join(name);
    let newest = mdir.join("checkpoints/impact-000002.h5");
    let len = std::fs::metadata(&newest).unwrap().len();
    std::fs::OpenOptions::new().write(true).open(&newest).unwrap().set_len(len / 2).unwrap();
    let o = run(&["campaign", "member", s(&camp), name, "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("impact-000002.h5") && err.contains("does not read"), "reported: {err}");
    let rec = std::fs::read_to_string(mdir.join("member.json")).unwrap();
    assert!(rec.contains("\"invocations\": 3") && rec.contains("\"state\": \"done\""), "{rec}");
    // The member alone is compared (the others did not run).
    let lone = dir.path().join("lone").join(name);
    let o = run(&["run", s(&mdir.join("scene.toml")), "--threads", "1", "--quiet", "--out", s(&lone)]);
    assert!(o.status.success());
    for f in ["impacts.csv", "collisions.csv", "losses.csv"] {
        assert!(std::fs::read(mdir.join(f)).unwrap() == std::fs::read(lone.join(f)).unwrap(), "{f} differs");
    }
    let o = Command::new("h5diff").arg(mdir.join("final.h5")).arg(lone.join("final.h5")).output().unwrap();
    assert!(o.status.success(), "final.h5 differs: {}", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn bad_campaign_files_exit_2_naming_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenes().join("small-strike.toml");
    let group = |extra: &str| format!("[[group]]\nscene = \"{}\"\n{extra}", sc.display());
    let cases = [
        (
            "unknown-key",
            format!("name = \"x\"\nout = \"o\"\nthreds = 2\n{}", group("seeds = [1]\nstrikes = 1\n")),
            "threds",
        ),
        (
            "missing-scene",
            "name = \"x\"\nout = \"o\"\n[[group]]\nscene = \"nowhere.toml\"\nseeds = [1]\nstrikes = 1\n".to_string(),
            "group[0].scene",
        ),
        (
            "duplicate",
            format!(
                "name = \"x\"\nout = \"o\"\n{}{}",
                group("seeds = [1]\nstrikes = 1\n"),
                group("seeds = [1]\nstrikes = 2\n")
            ),
            "group[1].seeds",
        ),
        ("no-seeds", format!("name = \"x\"\nout = \"o\"\n{}", group("seeds = []\nstrikes = 1\n")), "group[0].seeds"),
        (
            "zero-strikes",
            format!("name = \"x\"\nout = \"o\"\n{}", group("seeds = [1]\nstrikes = 0\n")),
            "group[0].strikes",
        ),
        (
            "bad-set",
            format!(
                "name = \"x\"\nout = \"o\"\n{}",
                group("set = { \"breakage.crsh\" = false }\nseeds = [1]\nstrikes = 1\n")
            ),
            "group[0].set.\"breakage.crsh\"",
        ),
    ];
    for (name, text, key) in cases {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        for cmd in ["run", "slurm"] {
            let o = run(&["campaign", cmd, s(&path)]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{name} ({cmd}): {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{name}: not one line: {err}");
            assert!(err.contains(&format!("{name}.toml")) && err.contains(key), "{name}: expected {key} in: {err}");
        }
    }
}

fn unsafe_kill(pid: u32, sig: i32) {
    let st = Command::new("kill").arg(format!("-{sig}")).arg(pid.to_string()).status().unwrap();
    assert!(st.success());
}
