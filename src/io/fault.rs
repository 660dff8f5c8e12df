//! A test hook for the worst moments of a write: with `DEMBREAK_KILL_AT=KIND:NAME[:N]` in the
//! environment, the process kills itself (SIGKILL, as a node failure or the OOM killer would)
//! the N-th time (default 1) it reaches the point `KIND` of the file named `NAME`: `write`,
//! inside an atomic file write with half the bytes in the temporary file; `csv`, inside a CSV
//! append with half the strike's rows written. Costs one environment lookup per write when
//! unset.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

static HITS: AtomicU64 = AtomicU64::new(0);

/// Kill this process if `DEMBREAK_KILL_AT` names this point and file, for the N-th time.
pub fn hit(kind: &str, path: &Path) {
    let Ok(spec) = std::env::var("DEMBREAK_KILL_AT") else { return };
    let mut parts = spec.splitn(3, ':');
    let (Some(k), Some(name)) = (parts.next(), parts.next()) else { return };
    let n: u64 = parts.next().and_then(|v| v.parse().ok()).unwrap_or(1);
    let here = k == kind && path.file_name().is_some_and(|f| f.to_string_lossy() == name);
    if here && HITS.fetch_add(1, Ordering::Relaxed) + 1 == n {
        // SAFETY: raise only sends a signal to this process.
        unsafe {
            libc::raise(libc::SIGKILL);
        }
    }
}
