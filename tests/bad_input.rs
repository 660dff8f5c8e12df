//! Bad input never panics: every scene in `data/bad/` makes `dembreak run` exit with status 2
//! and a one-line message that names the file and the key. Each file's first line,
//! `# expect: …`, is the text the message must contain.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dembreak")).args(args).output().expect("binary runs");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).to_string())
}

#[test]
fn every_bad_scene_is_rejected_with_its_message() {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/bad"));
    let tmp = tempfile::tempdir().unwrap();
    let mut count = 0;
    let mut files: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    for path in files.iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
        let text = std::fs::read_to_string(path).unwrap();
        let expect = text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).expect("first line: # expect: …");
        let (code, err) = run(&["run", path.to_str().unwrap(), "--out", tmp.path().to_str().unwrap(), "--quiet"]);
        let name = path.file_name().unwrap().to_str().unwrap();
        assert_eq!(code, 2, "{name}: exit {code}, stderr: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: message is not one line: {err}");
        assert!(err.contains(name), "{name}: message does not name the file: {err}");
        assert!(err.contains(expect), "{name}: expected «{expect}» in: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        count += 1;
    }
    assert!(count >= 15, "only {count} bad scenes");
}

#[test]
fn missing_scene_and_bad_arguments_exit_2() {
    let (code, err) = run(&["run", "/nonexistent/scene.toml", "--out", "/tmp/x"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/nonexistent/scene.toml"));
    let (code, _) = run(&["run"]);
    assert_eq!(code, 2);
    let (code, _) = run(&["frobnicate"]);
    assert_eq!(code, 2);
}

/// Bad checkpoints (`data/bad/checkpoints/`, made by `scripts/make-bad-checkpoints.py`): a
/// text file, a truncated checkpoint, a foreign HDF5 file, a newer format version, a missing
/// dataset, datasets of different lengths and a negative contact offset. `inspect` and `extend` must both exit 2 with a
/// one-line message naming the file and the expected reason, never panic.
#[test]
fn every_bad_checkpoint_is_refused_by_inspect_and_extend() {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/bad/checkpoints"));
    let expect = std::fs::read_to_string(dir.join("EXPECT")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let mut count = 0;
    for line in expect.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let (name, want) = line.split_once(": ").unwrap();
        let file = dir.join(name);
        let f = file.to_str().unwrap();
        for args in [vec!["inspect", f], vec!["extend", f, "--impacts", "1", "--out", tmp.path().to_str().unwrap()]] {
            let (code, err) = run(&args);
            assert_eq!(code, 2, "{name} ({}): exit {code}: {err}", args[0]);
            assert_eq!(err.trim_end().lines().count(), 1, "{name}: not one line: {err}");
            assert!(err.contains(name) && err.contains(want), "{name}: expected «{want}» in: {err}");
        }
        count += 1;
    }
    assert_eq!(count, 7);
    assert!(!tmp.path().join("final.h5").exists(), "nothing was written");
}
