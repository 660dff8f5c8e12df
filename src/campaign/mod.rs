//! Campaigns: ensembles of strike runs (scenes × seeds × strikes) that resume after any stop,
//! on a workstation (`campaign run`) or through a batch scheduler (`campaign slurm`).
//!
//! A campaign file names groups of members; `campaign run` and `campaign slurm` resolve it
//! into the campaign folder's `campaign.json` (every member's name, full scene text, strikes
//! and stop rule), which `campaign member` and `campaign status` read. Each member is an
//! ordinary run folder `DIR/NAME` (`analyze` reads it), plus `member.json`: the engine
//! version that ran it, invocations, wall time summed over them, and its last state.
//!
//! A member resumes from its newest snapshot that reads (`interrupted.h5`, then the newest
//! `checkpoints/impact-*.h5`) through `extend`'s path, its CSVs cut back to that snapshot's
//! strike. It is finished when `impacts.csv` holds all its strikes (or, with
//! `stop = "top-gone"`, ends with the top size empty); a finished member is never run again.

pub mod lock;
mod member;
mod runner;
mod slurm;

pub use member::{run_member, MemberOptions, MemberOutcome};
pub use runner::{run_campaign, CampaignRunOptions};
pub use slurm::{write_sbatch, SlurmOptions};

use crate::error::InputError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// When a member stops before its strikes are done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// Never: run every strike.
    #[default]
    Strikes,
    /// Once the top size class is empty.
    TopGone,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileGroup {
    scene: String,
    variant: Option<String>,
    #[serde(default)]
    set: toml::Table,
    seeds: Vec<u64>,
    strikes: i64,
    #[serde(default)]
    stop: Stop,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    out: String,
    threads: Option<usize>,
    checkpoint_every: Option<u64>,
    keep_checkpoints: Option<usize>,
    group: Vec<FileGroup>,
}

/// One member of a campaign, resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Member {
    /// `<scene name>[-<variant>]-seed<k>`: also its folder's name.
    pub name: String,
    /// The scene as the member runs it (seeds and `set` applied).
    pub scene_toml: String,
    /// Strikes asked.
    pub strikes: u64,
    /// Stop rule.
    pub stop: Stop,
}

/// A campaign, resolved (the folder's `campaign.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Campaign name.
    pub name: String,
    /// The campaign file it was resolved from.
    pub source: PathBuf,
    /// Worker threads per member.
    pub threads: usize,
    /// Checkpoints beyond the newest this many of a member are removed.
    pub keep_checkpoints: usize,
    /// The members, in file order.
    pub members: Vec<Member>,
}

/// The manifest's file name in a campaign folder.
pub const MANIFEST: &str = "campaign.json";

/// Set `key` (dotted, e.g. `breakage.crush`) to `value` in `table`, creating tables on the way.
/// A part that is a number indexes an array of tables: `pairs.1.normal_damping` is the second
/// `[[pairs]]` entry's damping.
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    set_parts(table, &parts, value)
}

fn set_parts(t: &mut toml::Table, parts: &[&str], value: toml::Value) -> Result<(), String> {
    let (&p, rest) = parts.split_first().ok_or("empty key")?;
    if rest.is_empty() {
        t.insert(p.to_string(), value);
        return Ok(());
    }
    match t.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new())) {
        toml::Value::Table(inner) => set_parts(inner, rest, value),
        toml::Value::Array(a) => {
            let (&index, rest) = rest.split_first().expect("rest is not empty");
            let k: usize =
                index.parse().map_err(|_| format!("{p} is an array: `{index}` is not an index ({p}.0.KEY)"))?;
            let n = a.len();
            match a.get_mut(k) {
                Some(toml::Value::Table(inner)) if !rest.is_empty() => set_parts(inner, rest, value),
                Some(_) if rest.is_empty() => {
                    a[k] = value;
                    Ok(())
                }
                Some(_) => Err(format!("{p}.{k} is not a table in the scene")),
                None => Err(format!("{p} has {n} entries: no index {k}")),
            }
        }
        _ => Err(format!("{p} is not a table in the scene")),
    }
}

impl Manifest {
    /// Read and resolve a campaign file; returns the manifest and the campaign folder. Every
    /// problem is an [`InputError`] naming the file and key.
    pub fn from_file(path: &Path) -> Result<(Manifest, PathBuf), InputError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| InputError::new(path, "", format!("cannot read campaign file: {e}")))?;
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| 1 + text[..s.start.min(text.len())].matches('\n').count());
            InputError::new(path, line.map(|l| format!("line {l}")).unwrap_or_default(), e.message().to_string())
        })?;
        let file: File = serde_path_to_error::deserialize(table).map_err(|e| {
            let p = e.path().to_string();
            InputError::new(path, if p == "." { String::new() } else { p }, e.inner().message().to_string())
        })?;
        let base = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let bad = |key: String, reason: String| InputError::new(path, key, reason);
        if file.group.is_empty() {
            return Err(bad("group".into(), "no [[group]]: a campaign needs at least one".into()));
        }
        let threads = file.threads.unwrap_or(1);
        let every = file.checkpoint_every.unwrap_or(1);
        if every == 0 {
            return Err(bad("checkpoint_every".into(), "must be at least 1".into()));
        }
        let keep = file.keep_checkpoints.unwrap_or(2);
        if keep == 0 {
            return Err(bad("keep_checkpoints".into(), "must be at least 1".into()));
        }
        let mut members: Vec<Member> = Vec::new();
        for (g, group) in file.group.iter().enumerate() {
            let key = |k: &str| format!("group[{g}].{k}");
            if group.seeds.is_empty() {
                return Err(bad(key("seeds"), "no seeds".into()));
            }
            if group.strikes <= 0 {
                return Err(bad(key("strikes"), format!("must be positive, found {}", group.strikes)));
            }
            let scene_path = base.join(&group.scene);
            let scene_text = std::fs::read_to_string(&scene_path)
                .map_err(|e| bad(key("scene"), format!("cannot read {}: {e}", scene_path.display())))?;
            let mut scene: toml::Table = scene_text.parse().map_err(|e: toml::de::Error| {
                bad(key("scene"), format!("{}: {}", scene_path.display(), e.message()))
            })?;
            crate::scene::Scene::from_toml(&scene_text, &scene_path)
                .map_err(|e| bad(key("scene"), format!("{}: {}", scene_path.display(), e)))?;
            if scene.get("ball").is_none() {
                return Err(bad(key("scene"), format!("{}: a campaign member needs a [ball]", scene_path.display())));
            }
            for (k, v) in &group.set {
                // Each key alone must give a valid scene: a key outside the scene's schema (or
                // of the wrong type) is named here, not as a failure of the changed scene.
                let set_bad = |reason: String| bad(key(&format!("set.\"{k}\"")), reason);
                let mut alone = scene.clone();
                set_key(&mut alone, k, v.clone()).map_err(set_bad)?;
                let text = toml::to_string(&alone).map_err(|e| set_bad(e.to_string()))?;
                crate::scene::Scene::from_toml(&text, &scene_path)
                    .map_err(|e| set_bad(format!("the scene does not take it ({}: {})", e.key, e.reason)))?;
                set_key(&mut scene, k, v.clone()).map_err(set_bad)?;
            }
            let scene_name = scene.get("name").and_then(|v| v.as_str()).unwrap_or("scene").to_string();
            let run = scene.entry("run").or_insert_with(|| toml::Value::Table(toml::Table::new()));
            let run = run.as_table_mut().ok_or_else(|| bad(key("scene"), "run is not a table".into()))?;
            run.insert("checkpoint_every".into(), toml::Value::Integer(every as i64));
            run.insert("impacts".into(), toml::Value::Integer(group.strikes));
            for &seed in &group.seeds {
                let mut s = scene.clone();
                let seed_value = toml::Value::Integer(seed as i64);
                if let Some(bed) = s.get_mut("bed").and_then(|b| b.as_table_mut()) {
                    bed.insert("seed".into(), seed_value.clone());
                }
                s.get_mut("run").and_then(|r| r.as_table_mut()).expect("run table").insert("seed".into(), seed_value);
                let name = match &group.variant {
                    Some(v) => format!("{scene_name}-{v}-seed{seed}"),
                    None => format!("{scene_name}-seed{seed}"),
                };
                if members.iter().any(|m| m.name == name) {
                    return Err(bad(key("seeds"), format!("member {name} appears twice")));
                }
                let scene_toml = toml::to_string(&s).map_err(|e| bad(key("scene"), e.to_string()))?;
                crate::scene::Scene::from_toml(&scene_toml, &scene_path)
                    .map_err(|e| bad(key("set"), format!("the scene with this group's changes is invalid: {e}")))?;
                members.push(Member { name, scene_toml, strikes: group.strikes as u64, stop: group.stop });
            }
        }
        let out = base.join(&file.out);
        let manifest =
            Manifest { name: file.name, source: path.to_path_buf(), threads, keep_checkpoints: keep, members };
        Ok((manifest, out))
    }

    /// Write `DIR/campaign.json`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::create_dir_all(dir)?;
        let tmp = dir.join(format!(".{MANIFEST}.tmp-{}", std::process::id()));
        crate::run::write_json(&tmp, self)?;
        std::fs::rename(&tmp, dir.join(MANIFEST))?;
        Ok(())
    }

    /// Read `DIR/campaign.json`.
    pub fn read(dir: &Path) -> Result<Manifest, InputError> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            InputError::new(&path, "", format!("not a campaign folder (run `dembreak campaign run FILE` first): {e}"))
        })?;
        serde_json::from_str(&text).map_err(|e| InputError::new(&path, "", e.to_string()))
    }

    /// The member named `name`.
    pub fn member(&self, dir: &Path, name: &str) -> Result<&Member, InputError> {
        self.members
            .iter()
            .find(|m| m.name == name)
            .ok_or_else(|| InputError::new(dir.join(MANIFEST), "members", format!("the campaign has no member {name}")))
    }
}

/// A member's record (`DIR/NAME/member.json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MemberRecord {
    /// Engine version that ran it (the last one, after `--allow-engine-change`).
    pub engine: String,
    /// Earlier engine versions, if a resume was allowed to change it.
    #[serde(default)]
    pub engine_changes: Vec<String>,
    /// Invocations of `campaign member` that ran it.
    pub invocations: u64,
    /// Wall time summed over the invocations (s).
    pub wall_time_s: f64,
    /// `running`, `done`, `partial`, `interrupted` or `failed`.
    pub state: String,
    /// Why it failed, for `failed`.
    #[serde(default)]
    pub reason: String,
    /// Process id of the invocation that set `running`.
    #[serde(default)]
    pub pid: u32,
}

impl MemberRecord {
    /// The record in `mdir`, or an empty one.
    pub fn load(mdir: &Path) -> MemberRecord {
        std::fs::read_to_string(mdir.join("member.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default()
    }

    /// Write it atomically.
    pub fn save(&self, mdir: &Path) -> anyhow::Result<()> {
        crate::run::write_json(&mdir.join("member.json"), self)
    }
}

/// Strikes in a member folder's `impacts.csv`, and whether its last row has an empty top size.
pub fn strikes_done(mdir: &Path) -> (u64, bool) {
    let Ok(text) = std::fs::read_to_string(mdir.join("impacts.csv")) else { return (0, false) };
    // Complete rows only: a row cut short by a kill is not a strike.
    let Some((header, rows)) = crate::io::csv::complete_rows(&text) else { return (0, false) };
    let top = header.split(',').position(|c| c == "top_mass");
    let rows: Vec<&str> = rows.collect();
    let gone = rows
        .last()
        .and_then(|l| top.and_then(|t| l.split(',').nth(t)))
        .and_then(|v| v.parse::<f64>().ok())
        .is_some_and(|m| m == 0.0);
    (rows.len() as u64, gone)
}

/// Is the member finished (all strikes, or the top size gone under `stop = "top-gone"`)?
pub fn finished(mdir: &Path, m: &Member) -> bool {
    let (n, gone) = strikes_done(mdir);
    done_by(m, n, gone)
}

/// The stop rule on `n` strikes run, the last with the top size `gone` or not.
fn done_by(m: &Member, n: u64, gone: bool) -> bool {
    n >= m.strikes || (m.stop == Stop::TopGone && gone && n > 0)
}

/// Where a campaign stands, for its progress line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tally {
    /// Strikes run (complete rows), each member's counted up to its limit.
    pub done: u64,
    /// Strikes still possible: every unfinished member's up to its limit. An upper bound on
    /// the work left, since a member under `stop = "top-gone"` may end sooner; a finished
    /// member leaves none, however early its top size went.
    pub left: u64,
    /// Members finished.
    pub members_done: usize,
}

/// The campaign in `dir` by its members' outputs.
pub fn tally(dir: &Path, manifest: &Manifest) -> Tally {
    let mut t = Tally { done: 0, left: 0, members_done: 0 };
    for m in &manifest.members {
        let (n, gone) = strikes_done(&dir.join(&m.name));
        let n = n.min(m.strikes);
        t.done += n;
        if done_by(m, n, gone) {
            t.members_done += 1;
        } else {
            t.left += m.strikes - n;
        }
    }
    t
}

/// One line of `campaign status`.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusLine {
    /// Member name.
    pub name: String,
    /// Strikes done.
    pub done: u64,
    /// Strikes asked.
    pub asked: u64,
    /// Wall time over every invocation (s).
    pub wall_s: f64,
    /// done, partial, interrupted, failed: reason, or not started.
    pub state: String,
}

/// The status of every member of the campaign in `dir`.
pub fn status(dir: &Path) -> Result<Vec<StatusLine>, InputError> {
    let manifest = Manifest::read(dir)?;
    Ok(manifest
        .members
        .iter()
        .map(|m| {
            let mdir = dir.join(&m.name);
            let rec = MemberRecord::load(&mdir);
            let (done, _) = strikes_done(&mdir);
            let state = if finished(&mdir, m) {
                "done".to_string()
            } else if rec.state == "failed" {
                format!("failed: {}", rec.reason)
            } else if rec.invocations == 0 && done == 0 {
                "not started".to_string()
            } else if let Some(h) = lock::holder(&mdir) {
                format!("running ({h})")
            } else if rec.state == "interrupted" || rec.state == "running" {
                "interrupted".to_string()
            } else {
                "partial".to_string()
            };
            StatusLine { name: m.name.clone(), done, asked: m.strikes, wall_s: rec.wall_time_s, state }
        })
        .collect())
}

/// The status table, as `campaign status` prints it.
pub fn status_table(lines: &[StatusLine]) -> String {
    let width = lines.iter().map(|l| l.name.len()).max().unwrap_or(6).max(6);
    let mut s = format!("{:width$}  {:>9}  {:>10}  state\n", "member", "strikes", "wall");
    for l in lines {
        let wall = format!("{:.1} min", l.wall_s / 60.0);
        s += &format!("{:width$}  {:>4} / {:<3} {:>10}  {}\n", l.name, l.done, l.asked, wall, l.state);
    }
    let (done, asked): (u64, u64) = lines.iter().fold((0, 0), |a, l| (a.0 + l.done.min(l.asked), a.1 + l.asked));
    let finished = lines.iter().filter(|l| l.state == "done").count();
    s += &format!("{finished} of {} members done, {done} of {asked} strikes\n", lines.len());
    s
}

#[cfg(test)]
mod tests {
    use super::{set_key, tally, Manifest, Member, Stop, Tally};

    /// A member whose top size went after 3 of 40 strikes leaves nothing to do; one stopped
    /// after 2 leaves 38, whatever its stop rule; one not started leaves all 40.
    #[test]
    fn the_tally_counts_work_left_only_for_unfinished_members() {
        let dir = tempfile::tempdir().unwrap();
        let member = |name: &str, stop| Member { name: name.into(), scene_toml: String::new(), strikes: 40, stop };
        let manifest = Manifest {
            name: "t".into(),
            source: "t.toml".into(),
            threads: 1,
            keep_checkpoints: 1,
            members: vec![
                member("gone", Stop::TopGone),
                member("partial", Stop::TopGone),
                member("new", Stop::Strikes),
            ],
        };
        let rows = |tops: &[f64]| {
            let mut s = String::from("impact,top_mass\n");
            for (k, m) in tops.iter().enumerate() {
                s += &format!("{},{m}\n", k + 1);
            }
            s
        };
        for (name, tops) in [("gone", &[0.5, 0.2, 0.0][..]), ("partial", &[0.5, 0.3][..])] {
            std::fs::create_dir_all(dir.path().join(name)).unwrap();
            std::fs::write(dir.path().join(name).join("impacts.csv"), rows(tops)).unwrap();
        }
        assert_eq!(tally(dir.path(), &manifest), Tally { done: 5, left: 38 + 40, members_done: 1 });
    }

    #[test]
    fn set_reaches_into_arrays_of_tables() {
        let mut t: toml::Table = "[a]\nb = 1\n[[pairs]]\nx = 1\n[[pairs]]\nx = 2\n".parse().unwrap();
        set_key(&mut t, "pairs.1.x", toml::Value::Integer(5)).unwrap();
        set_key(&mut t, "a.c.d", toml::Value::Integer(7)).unwrap();
        let want: toml::Table = "[a]\nb = 1\n[a.c]\nd = 7\n[[pairs]]\nx = 1\n[[pairs]]\nx = 5\n".parse().unwrap();
        assert_eq!(t, want);
        let e = |k: &str| set_key(&mut t.clone(), k, toml::Value::Integer(0)).unwrap_err();
        assert_eq!(e("pairs.2.x"), "pairs has 2 entries: no index 2");
        assert_eq!(e("pairs.one.x"), "pairs is an array: `one` is not an index (pairs.0.KEY)");
        assert_eq!(e("a.b.c"), "b is not a table in the scene");
    }
}
