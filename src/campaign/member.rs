//! `dembreak campaign member DIR NAME`: run or continue one member of a campaign.

use super::{finished, Manifest, Member, MemberRecord, Stop};
use crate::error::{InputError, Interrupted};
use crate::io::checkpoint;
use crate::run::{AfterStrike, RunOptions};
use crate::sim::Simulation;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The engine version a member records.
pub const ENGINE: &str = env!("CARGO_PKG_VERSION");

/// Options of `campaign member`.
#[derive(Debug, Clone, Default)]
pub struct MemberOptions {
    /// Stop at the first strike boundary after this many seconds (checkpointed).
    pub stop_after: Option<f64>,
    /// Resume a member that another engine version ran.
    pub allow_engine_change: bool,
    /// No progress output.
    pub quiet: bool,
}

/// How an invocation left the member.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MemberOutcome {
    /// Finished before: nothing run.
    AlreadyDone,
    /// Finished now.
    Done,
    /// Stopped by the wall budget, checkpointed.
    Partial,
    /// Skipped: another process holds the member's lock (its pid and host, in words).
    Busy(String),
}

/// Checkpoints of a member folder, newest first.
fn checkpoints(mdir: &Path) -> Vec<(u64, PathBuf)> {
    let mut v: Vec<(u64, PathBuf)> = std::fs::read_dir(mdir.join("checkpoints"))
        .map(|rd| {
            rd.filter_map(|e| {
                let p = e.ok()?.path();
                let n = p.file_name()?.to_str()?.strip_prefix("impact-")?.strip_suffix(".h5")?.parse().ok()?;
                Some((n, p))
            })
            .collect()
        })
        .unwrap_or_default();
    v.sort_by_key(|e| std::cmp::Reverse(e.0));
    v
}

/// Keep the newest `keep` checkpoints of a member folder.
fn prune(mdir: &Path, keep: usize) {
    for (_, p) in checkpoints(mdir).into_iter().skip(keep) {
        let _ = std::fs::remove_file(p);
    }
}

/// The newest snapshot of the member that reads: `interrupted.h5`, then the checkpoints from
/// the newest. Snapshots that do not read are reported on stderr and skipped.
fn newest_snapshot(mdir: &Path, name: &str) -> Option<(checkpoint::Checkpoint, PathBuf)> {
    let mut candidates: Vec<PathBuf> = Vec::new();
    let interrupted = mdir.join("interrupted.h5");
    if interrupted.exists() {
        candidates.push(interrupted);
    }
    candidates.extend(checkpoints(mdir).into_iter().map(|(_, p)| p));
    let mut best: Option<(checkpoint::Checkpoint, PathBuf)> = None;
    for p in candidates {
        match checkpoint::read(&p) {
            Ok(ck) if ck.state.settled => {
                let newer = best.as_ref().is_none_or(|(b, _)| ck.state.time > b.state.time);
                if newer {
                    best = Some((ck, p));
                }
                // Checkpoints come newest first: the first one that reads is the newest.
                if best.as_ref().is_some_and(|(_, bp)| !bp.ends_with("interrupted.h5")) {
                    break;
                }
            }
            Ok(_) => eprintln!("dembreak: member {name}: {} was written while settling; not used", p.display()),
            Err(e) => eprintln!("dembreak: member {name}: snapshot does not read, using the one before: {e}"),
        }
    }
    best
}

/// Remove the temporary files (`.NAME.tmp-PID`) that a runner killed inside an atomic write
/// left in the member's folders. Called with the member's lock held: nobody else writes there.
fn remove_stale_temporaries(mdir: &Path) {
    for d in [mdir.to_path_buf(), mdir.join("checkpoints"), mdir.join("frames")] {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with('.') && name.contains(".tmp") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Run or continue member `name` of the campaign in `dir`.
pub fn run_member(dir: &Path, name: &str, opts: &MemberOptions) -> anyhow::Result<MemberOutcome> {
    let manifest = Manifest::read(dir)?;
    let m = manifest.member(dir, name)?.clone();
    let mdir = dir.join(&m.name);
    // One owner at a time, held until this function returns.
    let _lock = match super::lock::try_lock(&mdir)? {
        super::lock::Lock::Held(l) => l,
        super::lock::Lock::Busy(holder) => return Ok(MemberOutcome::Busy(holder)),
    };
    remove_stale_temporaries(&mdir);
    let mut rec = MemberRecord::load(&mdir);
    if finished(&mdir, &m) {
        if rec.state != "done" {
            rec.state = "done".into();
            rec.save(&mdir)?;
        }
        return Ok(MemberOutcome::AlreadyDone);
    }
    if !rec.engine.is_empty() && rec.engine != ENGINE {
        if !opts.allow_engine_change {
            return Err(InputError::new(
                mdir.join("member.json"),
                "engine",
                format!(
                    "member {name} was run by engine {} and this is {ENGINE}: resuming would mix two models \
                     (pass --allow-engine-change to do it anyway)",
                    rec.engine
                ),
            )
            .into());
        }
        rec.engine_changes.push(rec.engine.clone());
    }
    rec.engine = ENGINE.to_string();
    rec.invocations += 1;
    rec.state = "running".into();
    rec.pid = std::process::id();
    rec.reason.clear();
    rec.save(&mdir)?;
    let started = Instant::now();
    let result = continue_member(&mdir, &m, &manifest, opts, started);
    let mut rec = MemberRecord { wall_time_s: rec.wall_time_s + started.elapsed().as_secs_f64(), ..rec };
    let outcome = match &result {
        Ok(_) if finished(&mdir, &m) => {
            rec.state = "done".into();
            Ok(MemberOutcome::Done)
        }
        Ok(_) => {
            rec.state = "partial".into();
            Ok(MemberOutcome::Partial)
        }
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {
            rec.state = "interrupted".into();
            Err(())
        }
        Err(e) => {
            rec.state = "failed".into();
            rec.reason = format!("{e:#}").lines().next().unwrap_or("").to_string();
            Err(())
        }
    };
    rec.save(&mdir)?;
    match outcome {
        Ok(o) => Ok(o),
        Err(()) => Err(result.expect_err("an error")),
    }
}

fn continue_member(
    mdir: &Path,
    m: &Member,
    manifest: &Manifest,
    opts: &MemberOptions,
    started: Instant,
) -> anyhow::Result<()> {
    let keep = manifest.keep_checkpoints;
    let (stop, budget) = (m.stop, opts.stop_after);
    let snapshot = newest_snapshot(mdir, &m.name);
    let mut resumed_from_interrupt = snapshot.as_ref().is_some_and(|(_, p)| p.ends_with("interrupted.h5"));
    let interrupted = mdir.join("interrupted.h5");
    let mut after = move |sim: &Simulation, out: &Path| {
        prune(out, keep);
        if resumed_from_interrupt {
            // Past the interrupted strike: its snapshot is older than what follows.
            let _ = std::fs::remove_file(&interrupted);
            resumed_from_interrupt = false;
        }
        let top_gone = stop == Stop::TopGone && (sim.state.particles.is_empty() || top_mass(sim) == 0.0);
        if top_gone || budget.is_some_and(|s| started.elapsed().as_secs_f64() >= s) {
            AfterStrike::Stop
        } else {
            AfterStrike::Continue
        }
    };
    let run_opts = |impacts: u64| RunOptions {
        impacts: Some(impacts),
        threads: manifest.threads,
        quiet: opts.quiet,
        allow_long: false,
    };
    match snapshot {
        Some((ck, path)) => {
            let done = ck.state.impact;
            for csv in crate::io::csv::FILES {
                crate::io::csv::cut(&mdir.join(csv), done)?;
            }
            let n = m.strikes.saturating_sub(done);
            crate::run::extend_from(ck, &path, mdir, &run_opts(n), &mut after)?;
        }
        None => {
            // Nothing to resume from: start over.
            for f in ["impacts.csv", "collisions.csv", "losses.csv", "final.h5", "interrupted.h5"] {
                let _ = std::fs::remove_file(mdir.join(f));
            }
            let _ = std::fs::remove_dir_all(mdir.join("checkpoints"));
            let label = mdir.join("scene.toml");
            let sim = crate::run::simulation_from_toml(&m.scene_toml, &label, manifest.threads)?;
            crate::run::run_built(sim, &label, mdir, &run_opts(m.strikes), &mut after)?;
        }
    }
    prune(mdir, keep);
    Ok(())
}

/// Mass of the top size class (kg).
fn top_mass(sim: &Simulation) -> f64 {
    let p = &sim.state.particles;
    sim.setup.classes.masses(p.radius.iter().map(|r| 2.0 * r), &p.mass)[0]
}
