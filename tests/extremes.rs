//! Every numeric key of a scene set in turn to 0, −1, 1e-300, 1e300, inf and nan (and integer
//! keys also to 2^32 and 2^63 − 1): each run ends in exit 2 with one line naming the key, exit 1
//! with a one-line reason, or exit 0 with every CSV value finite; never a signal, a panic or an
//! abort, and none runs past 60 s without having printed its expected step count.
//!
//! The quick test covers the 8-sphere fixture `small-strike.toml` (one strike); the study
//! scenes and the other fixtures are `#[ignore]`d (`cargo test --release --test extremes --
//! --ignored`, about 20 minutes: most of their accepted values settle a 50-sphere bed).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const VALUES: [&str; 6] = ["0", "-1", "1e-300", "1e300", "inf", "nan"];
const INTEGER_VALUES: [&str; 2] = ["4294967296", "9223372036854775807"];
const LIMIT: Duration = Duration::from_secs(60);

/// A numeric leaf: its path of table keys and array indices, the key a message must name,
/// and whether it is an integer.
struct Leaf {
    path: Vec<Step>,
    key: String,
    integer: bool,
}

#[derive(Clone)]
enum Step {
    Key(String),
    Index(usize),
}

fn leaves(v: &toml::Value, path: Vec<Step>, key: String, out: &mut Vec<Leaf>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => {
            out.push(Leaf { path, key, integer: matches!(v, toml::Value::Integer(_)) })
        }
        toml::Value::Table(t) => {
            for (k, x) in t {
                let mut p = path.clone();
                p.push(Step::Key(k.clone()));
                let key = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
                leaves(x, p, key, out);
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                let mut p = path.clone();
                p.push(Step::Index(i));
                // Tables in an array are named `pairs[1].friction`; numbers by the array's key.
                let key = if x.is_table() { format!("{key}[{i}]") } else { key.clone() };
                leaves(x, p, key, out);
            }
        }
        _ => {}
    }
}

fn set(v: &mut toml::Value, path: &[Step], value: toml::Value) {
    match path.split_first() {
        None => *v = value,
        Some((Step::Key(k), rest)) => set(v.get_mut(k.as_str()).unwrap(), rest, value),
        Some((Step::Index(i), rest)) => set(v.get_mut(*i).unwrap(), rest, value),
    }
}

fn parse_value(text: &str) -> toml::Value {
    let t: toml::Table = toml::from_str(&format!("x = {text}")).unwrap();
    t["x"].clone()
}

/// Every value of every CSV in `dir` that should be a number is finite.
fn csv_values_finite(dir: &Path) -> Result<(), String> {
    for f in ["impacts.csv", "collisions.csv", "losses.csv"] {
        let Ok(text) = std::fs::read_to_string(dir.join(f)) else { continue };
        for (n, line) in text.lines().enumerate().skip(1) {
            for cell in line.split(',') {
                // `losses.csv` holds class and channel names.
                if let Ok(x) = cell.parse::<f64>() {
                    if !x.is_finite() {
                        return Err(format!("{f} line {}: {cell}", n + 1));
                    }
                } else if cell.chars().next().is_some_and(|c| c.is_ascii_digit() || c == '-') {
                    return Err(format!("{f} line {}: {cell} is not a number", n + 1));
                }
            }
        }
    }
    Ok(())
}

/// Run one variant; `Err` says how it broke the rule.
fn check(scene: &Path, out: &Path, key: &str, what: &str) -> Result<(), String> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dembreak"))
        .args(["run", scene.to_str().unwrap(), "--threads", "1", "--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if t0.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    let last = err.trim_end().lines().last().unwrap_or("").to_string();
    if err.contains("panicked") || err.contains("memory allocation") {
        return Err(format!("{what}: {err}"));
    }
    let Some(status) = status else {
        return if err.contains("expected steps:") {
            Ok(())
        } else {
            Err(format!("{what}: ran past {LIMIT:?} without printing its expected step count"))
        };
    };
    match status.code() {
        None => Err(format!("{what}: killed by a signal ({status}): {err}")),
        Some(2) => {
            // The key, or (for a value refused for what it does with others) its table.
            let table = key.rsplit_once('.').map_or(key, |(t, _)| t);
            let one_line = err.trim_end().lines().count() == 1;
            if one_line && (err.contains(key) || err.contains(&format!("{table}."))) {
                Ok(())
            } else {
                Err(format!("{what}: exit 2 without one line naming {key}: {err}"))
            }
        }
        Some(1) if last.starts_with("dembreak: ") && last.len() > 20 => Ok(()),
        Some(1) => Err(format!("{what}: exit 1 without a reason: {err}")),
        Some(0) => csv_values_finite(out).map_err(|e| format!("{what}: exit 0 with {e}")),
        Some(c) => Err(format!("{what}: exit {c}: {err}")),
    }
}

/// Every leaf × every value of `scene` (with `run.impacts` set to `impacts`), two at a time.
fn sweep(scene: &str, impacts: i64) {
    let text = std::fs::read_to_string(PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes")).join(scene))
        .unwrap();
    let mut base: toml::Value = toml::from_str(&text).unwrap();
    if let Some(run) = base.get_mut("run").and_then(|r| r.as_table_mut()) {
        run.insert("impacts".into(), toml::Value::Integer(impacts));
    }
    let mut all = Vec::new();
    leaves(&base, Vec::new(), String::new(), &mut all);
    let mut cases: Vec<(String, String, toml::Value)> = Vec::new();
    for leaf in &all {
        let values = VALUES.iter().chain(if leaf.integer { &INTEGER_VALUES[..] } else { &[] });
        for v in values {
            let mut scene = base.clone();
            set(&mut scene, &leaf.path, parse_value(v));
            cases.push((leaf.key.clone(), v.to_string(), scene));
        }
    }
    let work = tempfile::tempdir().unwrap();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some((key, v, value)) = cases.get(k) else { break };
                let path = work.path().join(format!("case-{k}.toml"));
                std::fs::write(&path, toml::to_string(value).unwrap()).unwrap();
                let out = work.path().join(format!("out-{k}"));
                if let Err(e) = check(&path, &out, key, &format!("{scene}: {key} = {v}")) {
                    failures.lock().unwrap().push(e);
                }
                let _ = std::fs::remove_dir_all(&out);
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} cases broke the rule:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    assert!(cases.len() > 100, "only {} cases", cases.len());
}

#[test]
fn every_numeric_key_of_the_small_fixture_at_every_extreme() {
    sweep("small-strike.toml", 1);
}

#[test]
#[ignore = "long: about 20 minutes (scripts/stress.sh runs it)"]
fn every_numeric_key_of_the_study_scenes_at_every_extreme() {
    for scene in ["paper-run1.toml", "paper-run2.toml", "paper-run3.toml", "paper-run4.toml"] {
        sweep(scene, 1);
    }
}

#[test]
#[ignore = "long: the other fixtures (scripts/stress.sh runs it)"]
fn every_numeric_key_of_the_other_fixtures_at_every_extreme() {
    sweep("small-strike-slow.toml", 1);
    sweep("bed-settle.toml", 1);
}
