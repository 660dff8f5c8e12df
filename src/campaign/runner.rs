//! `dembreak campaign run FILE [--jobs N]`: every unfinished member, N at a time, each a child
//! process `dembreak campaign member DIR NAME` (its output in `DIR/NAME/member.log`).
//! Ctrl-C / SIGTERM interrupts every member as a lone run would (each writes its
//! `interrupted.h5`), and the campaign exits 130; the next `campaign run` continues them.

use super::{finished, strikes_done, Manifest, MemberRecord};
use crate::error::{CampaignInterrupted, SimError};
use crate::progress::Reporter;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Options of `campaign run`.
#[derive(Debug, Clone, Default)]
pub struct CampaignRunOptions {
    /// Members at once (0: cores / threads per member).
    pub jobs: usize,
    /// Pass `--allow-engine-change` to the members.
    pub allow_engine_change: bool,
    /// No progress output.
    pub quiet: bool,
    /// The engine binary to run members with (default: this executable).
    pub engine: Option<PathBuf>,
}

struct Running {
    name: String,
    child: Child,
}

/// Run the campaign of `file`; returns its folder.
pub fn run_campaign(file: &Path, opts: &CampaignRunOptions, stop: &dyn Fn() -> bool) -> anyhow::Result<PathBuf> {
    let (manifest, dir) = Manifest::from_file(file)?;
    manifest.write(&dir)?;
    let engine = match &opts.engine {
        Some(e) => e.clone(),
        None => std::env::current_exe()?,
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = if opts.jobs > 0 { opts.jobs } else { (cores / manifest.threads.max(1)).max(1) };
    // Members already under way first (their progress sits in snapshots that a stop on another
    // machine would lose), then the longest expected: the most strikes left, then file order.
    let mut queue: Vec<(bool, u64, usize)> = manifest
        .members
        .iter()
        .enumerate()
        .filter(|(_, m)| !finished(&dir.join(&m.name), m))
        .map(|(k, m)| {
            let done = strikes_done(&dir.join(&m.name)).0.min(m.strikes);
            (done > 0, m.strikes - done, k)
        })
        .collect();
    queue.sort_by(|a, b| b.0.cmp(&a.0).then(b.1.cmp(&a.1)).then(a.2.cmp(&b.2)));
    let mut queue: std::collections::VecDeque<usize> = queue.into_iter().map(|(_, _, k)| k).collect();
    let asked: u64 = manifest.members.iter().map(|m| m.strikes).sum();
    let mut reporter = Reporter::new(opts.quiet);
    let start = super::tally(&dir, &manifest);
    let first = start.done;
    reporter.line(&format!(
        "campaign {}: {} members, {} to run, {jobs} at a time; {first} of {asked} strikes done before",
        manifest.name,
        manifest.members.len(),
        queue.len()
    ));
    // The bar counts a finished member as all its strikes (one whose top size went early
    // leaves nothing to do): its position is the asked strikes less the work left.
    reporter.start("campaign", Some(asked));
    reporter.set(asked - start.left);
    let t0 = Instant::now();
    let mut running: Vec<Running> = Vec::new();
    let (mut failed, mut interrupted) = (Vec::new(), false);
    let mut last_poll = Instant::now() - Duration::from_secs(10);
    loop {
        if stop() && !interrupted {
            interrupted = true;
            queue.clear();
            for r in &running {
                // SAFETY: kill(2) on the pid of a child this process started and has not reaped.
                unsafe {
                    libc::kill(r.child.id() as i32, libc::SIGTERM);
                }
            }
        }
        while running.len() < jobs && !interrupted {
            let Some(k) = queue.pop_front() else { break };
            let m = &manifest.members[k];
            let mdir = dir.join(&m.name);
            std::fs::create_dir_all(&mdir)?;
            if let Some(h) = super::lock::holder(&mdir) {
                reporter.line(&format!("member {}: skipped: already being run by {h}", m.name));
                continue;
            }
            let log = std::fs::OpenOptions::new().create(true).append(true).open(mdir.join("member.log"))?;
            let mut cmd = Command::new(&engine);
            cmd.args(["campaign", "member"]).arg(&dir).arg(&m.name).arg("--quiet");
            if opts.allow_engine_change {
                cmd.arg("--allow-engine-change");
            }
            cmd.stdin(Stdio::null()).stdout(log.try_clone()?).stderr(log);
            // Members get their own process group: a terminal's Ctrl-C reaches the campaign,
            // which passes it on as SIGTERM (every member then stops the same way).
            std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
            let child = {
                let _g = crate::h5::spawn_guard();
                cmd.spawn()?
            };
            running.push(Running { name: m.name.clone(), child });
        }
        if running.is_empty() {
            break;
        }
        reap(&mut running, &dir, &manifest, &reporter, &mut failed)?;
        if last_poll.elapsed() > Duration::from_secs(2) {
            last_poll = Instant::now();
            let t = super::tally(&dir, &manifest);
            let members = manifest.members.len();
            if t.done > first {
                // Time per strike run so far, over the strikes still possible (an upper bound:
                // a member may lose its top size sooner), shared by the members running.
                let per = t0.elapsed().as_secs_f64() / (t.done - first) as f64;
                let eta = t.left as f64 * per / jobs.min(running.len().max(1)) as f64;
                reporter.set_eta(asked - t.left, eta);
                reporter.message(&format!(
                    "{}/{members} members done, {} strikes run, at most {} left, ETA ≤ {:.0} min",
                    t.members_done,
                    t.done,
                    t.left,
                    eta / 60.0
                ));
            } else {
                reporter.set(asked - t.left);
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let t = super::tally(&dir, &manifest);
    reporter.finish(&format!(
        "campaign {}: {} of {} members done, {} strikes run",
        manifest.name,
        t.members_done,
        manifest.members.len(),
        t.done
    ));
    if interrupted {
        return Err(CampaignInterrupted { file: file.display().to_string() }.into());
    }
    if !failed.is_empty() {
        return Err(SimError(format!("{} member(s) failed: {}", failed.len(), failed.join(", "))).into());
    }
    Ok(dir)
}

/// Report and remove the members whose processes have ended; failures go to `failed`.
fn reap(
    running: &mut Vec<Running>,
    dir: &Path,
    manifest: &Manifest,
    reporter: &Reporter,
    failed: &mut Vec<String>,
) -> anyhow::Result<()> {
    let mut k = 0;
    while k < running.len() {
        if let Some(status) = running[k].child.try_wait()? {
            let r = running.swap_remove(k);
            let mdir = dir.join(&r.name);
            let m = manifest.member(dir, &r.name)?;
            let rec = MemberRecord::load(&mdir);
            let (n, _) = strikes_done(&mdir);
            match status.code() {
                Some(0) if finished(&mdir, m) => reporter.line(&format!(
                    "member {}: done, {n} strikes ({:.1} min over {} invocations)",
                    r.name,
                    rec.wall_time_s / 60.0,
                    rec.invocations
                )),
                Some(0) if last_line(&mdir.join("member.log")).contains("skipped: already being run by") => {
                    reporter.line(&format!("member {}: {}", r.name, last_line(&mdir.join("member.log"))))
                }
                Some(0) => reporter.line(&format!("member {}: stopped at strike {n} (partial)", r.name)),
                Some(130) => reporter.line(&format!("member {}: interrupted at strike {n}", r.name)),
                code => {
                    let reason = last_line(&mdir.join("member.log"));
                    reporter.line(&format!("member {}: failed (exit {code:?}): {reason}", r.name));
                    failed.push(r.name.clone());
                }
            }
            continue;
        }
        k += 1;
    }
    Ok(())
}

/// The last non-empty line of a log file.
fn last_line(path: &Path) -> String {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| t.lines().rev().find(|l| !l.trim().is_empty()).map(str::to_string))
        .unwrap_or_default()
}
