//! One owner per member: an advisory `flock(2)` on `NAME/member.lock`, held by the process
//! that runs the member from start to finish. The kernel releases it when that process ends,
//! however it ends (a SIGKILL, a node's OOM killer), so a killed runner leaves no stale lock.
//! The file holds the owner's host and pid, for the one line a second runner prints.
//! Where the lock holds: docs/campaigns.md ("One owner per member").

use std::io::Write;
use std::os::unix::io::AsRawFd;
use std::path::Path;

/// The lock file in a member folder.
pub const LOCK_FILE: &str = "member.lock";

/// A held member lock; dropping it (closing the file) releases it.
#[derive(Debug)]
pub struct MemberLock {
    _file: std::fs::File,
}

/// What [`try_lock`] found.
#[derive(Debug)]
pub enum Lock {
    /// This process owns the member now.
    Held(MemberLock),
    /// Another process owns it: its host and pid, in words.
    Busy(String),
}

fn flock(f: &std::fs::File, op: i32) -> bool {
    // SAFETY: flock on a descriptor this process owns.
    unsafe { libc::flock(f.as_raw_fd(), op | libc::LOCK_NB) == 0 }
}

fn host() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into buf.
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if r != 0 {
        return "unknown host".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

fn holder_text(path: &Path) -> String {
    let t = std::fs::read_to_string(path).unwrap_or_default();
    let t = t.trim();
    if t.is_empty() {
        "another process (starting)".into()
    } else {
        t.to_string()
    }
}

/// Take the member's lock without waiting. A few quick retries keep a `campaign status` that
/// looks at the lock at the same instant from turning a free member into a busy one.
pub fn try_lock(mdir: &Path) -> std::io::Result<Lock> {
    std::fs::create_dir_all(mdir)?;
    let path = mdir.join(LOCK_FILE);
    let file = std::fs::OpenOptions::new().create(true).truncate(false).read(true).write(true).open(&path)?;
    for attempt in 0..4 {
        if flock(&file, libc::LOCK_EX) {
            let mut f = &file;
            file.set_len(0)?;
            writeln!(f, "pid {} on host {}", std::process::id(), host())?;
            return Ok(Lock::Held(MemberLock { _file: file }));
        }
        if attempt < 3 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
    Ok(Lock::Busy(holder_text(&path)))
}

/// Who holds the member's lock now, if anyone (for `campaign status`). Looks with a shared
/// lock taken and dropped at once.
pub fn holder(mdir: &Path) -> Option<String> {
    let path = mdir.join(LOCK_FILE);
    let file = std::fs::File::open(&path).ok()?;
    if flock(&file, libc::LOCK_SH) {
        None
    } else {
        Some(holder_text(&path))
    }
}
