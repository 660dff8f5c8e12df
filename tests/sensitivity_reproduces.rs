//! The committed sensitivity analyses reproduce (issue 31): for every folder of
//! `docs/study/sensitivity/` (written by `scripts/sensitivity-results.sh`), `dembreak analyze` on
//! the members its `members.txt` lists gives its `kinetics.csv` and `lambda_sensitivity.csv`
//! byte for byte; and `scripts/sensitivity.py` gives the committed `docs/study/sensitivity.md`.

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
        let list = std::fs::read_to_string(dir.join("members.txt")).unwrap();
        let members: Vec<_> = list.lines().filter(|l| !l.trim().is_empty()).map(|l| root.join(l)).collect();
        assert!(!members.is_empty(), "{}: no member listed", dir.display());
        let out = tempfile::tempdir().unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_dembreak"))
            .arg("analyze")
            .args(&members)
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}: {}", dir.display(), String::from_utf8_lossy(&o.stderr));
        for name in ["kinetics.csv", "lambda_sensitivity.csv"] {
            let fresh = std::fs::read(out.path().join(name)).unwrap();
            let committed = std::fs::read(dir.join(name)).unwrap();
            assert!(fresh == committed, "analyze no longer reproduces {}/{name}", dir.display());
        }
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
