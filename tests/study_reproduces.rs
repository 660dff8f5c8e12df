//! The committed λ-experiment analysis reproduces: `dembreak analyze` on the members listed in
//! `docs/study/members.txt` (the finished, committed members of `data/study`, written by
//! `scripts/study-results.sh`) gives `docs/study/kinetics.csv` and `lambda_sensitivity.csv` byte
//! for byte.

mod common;

use std::path::Path;

#[test]
fn analyze_reproduces_the_committed_kinetics() {
    common::assert_analysis_reproduces(&Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/study"));
}

/// The write-up's other tables reproduce too: `scripts/exposure.py` and `scripts/lambda-trend.py`
/// (run by `scripts/study-results.sh`) give the committed `docs/study/exposure.md` and
/// `lambda-trend.md` byte for byte.
#[test]
fn the_write_up_scripts_reproduce_their_tables() {
    for (script, arg, table) in [
        ("scripts/exposure.py", "data/study", "docs/study/exposure.md"),
        ("scripts/lambda-trend.py", "docs/study/kinetics.csv", "docs/study/lambda-trend.md"),
    ] {
        common::assert_script_reproduces(script, &[arg], table);
    }
}
