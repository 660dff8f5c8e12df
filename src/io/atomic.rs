//! Atomic file writes: a temporary file beside the target, `write_all`, fsync, rename, fsync
//! of the folder. Any failure (a full disk, a quota, a read-only folder) is an ordinary
//! `io::Error`, the temporary file is removed and the previous file stays as it was.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary file [`write_atomic`] uses for `path`: `.NAME.tmp-PID` beside it.
pub fn temporary(path: &Path) -> PathBuf {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    dir.join(format!(".{name}.tmp-{}", std::process::id()))
}

/// Replace `path` by `bytes` atomically (creating its folder if needed).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = temporary(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        let (head, tail) = bytes.split_at(bytes.len() / 2);
        f.write_all(head)?;
        crate::io::fault::hit("write", path);
        f.write_all(tail)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
