//! The committed sensitivity analyses reproduce (issue 31): for every folder of
//! `docs/study/sensitivity/` (written by `scripts/sensitivity-results.sh`), `dembreak analyze` on
//! the members its `members.txt` lists gives its `kinetics.csv` and `lambda_sensitivity.csv`
//! byte for byte; `scripts/exposure.py` gives a complete campaign's `exposure.md`; and
//! `scripts/sensitivity.py` gives the committed `docs/study/sensitivity.md`.

mod common;

use std::path::Path;

#[test]
fn analyze_reproduces_every_committed_sensitivity_analysis() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut checked = 0;
    let mut dirs: Vec<_> = std::fs::read_dir(root.join("docs/study/sensitivity"))
        .expect("docs/study/sensitivity")
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("members.txt").exists())
        .collect();
    dirs.sort();
    for dir in dirs {
        common::assert_analysis_reproduces(&dir);
        checked += 1;
    }
    // The run-1 extension's analysis is committed from its first finished members on.
    assert!(checked >= 1, "no committed analysis under docs/study/sensitivity");
}

/// A complete campaign's exposure table (`scripts/exposure.py` on its folder, written by
/// `scripts/sensitivity-results.sh`) reproduces byte for byte. Only complete campaigns: the
/// script reads every finished member present, and a campaign still running locally has
/// members finished since the last staging.
#[test]
fn a_complete_campaigns_exposure_table_reproduces() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut checked = 0;
    for e in std::fs::read_dir(root.join("docs/study/sensitivity")).expect("docs/study/sensitivity") {
        let out = e.unwrap().path();
        let members = out.join("members.txt");
        if !out.join("exposure.md").exists() || !members.exists() {
            continue;
        }
        let name = out.file_name().unwrap().to_str().unwrap().to_string();
        let data = root.join("data/sensitivity").join(&name);
        let manifest = dembreak::campaign::Manifest::read(&data).expect("the campaign's manifest");
        let listed = std::fs::read_to_string(&members).unwrap();
        let here = listed.lines().filter(|l| l.starts_with(&format!("data/sensitivity/{name}/"))).count();
        if here < manifest.members.len() {
            continue;
        }
        let table = format!("docs/study/sensitivity/{name}/exposure.md");
        common::assert_script_reproduces("scripts/exposure.py", &[&format!("data/sensitivity/{name}")], &table);
        checked += 1;
    }
    assert!(checked >= 1, "no complete campaign with an exposure table under docs/study/sensitivity");
}

#[test]
fn the_comparison_script_reproduces_sensitivity_md() {
    common::assert_script_reproduces("scripts/sensitivity.py", &[], "docs/study/sensitivity.md");
}
