//! The committed sensitivity analyses reproduce (issue 31): for every folder of
//! `docs/study/sensitivity/` (written by `scripts/sensitivity-results.sh`), `dembreak analyze` on
//! the members its `members.txt` lists gives its `kinetics.csv` and `lambda_sensitivity.csv`
//! byte for byte; and `scripts/sensitivity.py` gives the committed `docs/study/sensitivity.md`.

mod common;

use std::path::Path;
use std::process::Command;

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

#[test]
fn the_comparison_script_reproduces_sensitivity_md() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = Command::new("python3")
        .arg("scripts/sensitivity.py")
        .current_dir(root)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 scripts/sensitivity.py: {e}"));
    assert!(o.status.success(), "scripts/sensitivity.py: {}", String::from_utf8_lossy(&o.stderr));
    let committed = std::fs::read(root.join("docs/study/sensitivity.md")).unwrap();
    assert!(o.stdout == committed, "scripts/sensitivity.py no longer reproduces docs/study/sensitivity.md");
}
