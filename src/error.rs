//! Error kinds and their exit statuses.
//!
//! The public contract (README, "Commands"): exit status 2 for bad input (scene, checkpoint, arguments)
//! with a one-line reason naming the file and key; 1 for any other failure; 130 when
//! interrupted after writing a checkpoint.

use std::fmt;
use std::path::Path;

/// Bad input: a scene, a checkpoint or an argument. Exit status 2.
///
/// `file` and `key` make the one-line message `FILE: KEY: reason`.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The file.
    pub file: String,
    /// The key (TOML key or HDF5 path) at fault.
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

impl InputError {
    /// An error in `file` at `key`.
    pub fn new(file: impl AsRef<Path>, key: impl Into<String>, reason: impl Into<String>) -> Self {
        InputError { file: file.as_ref().display().to_string(), key: key.into(), reason: reason.into() }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // One line, always: newlines in a reason (from a parser) are folded.
        let reason = self.reason.split_whitespace().collect::<Vec<_>>().join(" ");
        if self.key.is_empty() {
            write!(f, "{}: {}", self.file, reason)
        } else {
            write!(f, "{}: {}: {}", self.file, self.key, reason)
        }
    }
}

impl std::error::Error for InputError {}

/// A failure of the simulation itself (NaN, a particle escaping the search grid, I/O). Exit 1.
#[derive(Debug, Clone, PartialEq)]
pub struct SimError(pub String);

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SimError {}

/// The run was interrupted (SIGINT or SIGTERM) and a checkpoint was written. Exit 130.
#[derive(Debug, Clone, PartialEq)]
pub struct Interrupted {
    /// The checkpoint written.
    pub checkpoint: String,
}

impl fmt::Display for Interrupted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "interrupted; wrote checkpoint {} (continue with `dembreak extend`)", self.checkpoint)
    }
}

impl std::error::Error for Interrupted {}

/// A campaign was interrupted (SIGINT or SIGTERM): every member wrote its `interrupted.h5`.
/// Exit 130.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignInterrupted {
    /// The campaign file, to run again.
    pub file: String,
}

impl fmt::Display for CampaignInterrupted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "interrupted; every member wrote its checkpoint (continue with `dembreak campaign run {}`)",
            self.file
        )
    }
}

impl std::error::Error for CampaignInterrupted {}

/// Exit status for an error chain: 130 when interrupted, 2 when any cause is an
/// [`InputError`], else 1.
pub fn exit_status(err: &anyhow::Error) -> i32 {
    if err
        .chain()
        .any(|e| e.downcast_ref::<Interrupted>().is_some() || e.downcast_ref::<CampaignInterrupted>().is_some())
    {
        130
    } else if err.chain().any(|e| e.downcast_ref::<InputError>().is_some()) {
        2
    } else {
        1
    }
}
