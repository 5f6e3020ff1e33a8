//! The one error type of the crate.

use std::io;
use std::path::PathBuf;

/// What can go wrong writing or reading metrics. Every variant names the file, since a run writes
/// several and the message is often all a user sees.
#[derive(Debug, thiserror::Error)]
pub enum DashboardError {
    /// A file system operation failed.
    #[error("cannot {action} {}: {source}", .path.display())]
    Io {
        /// What was being done, as a verb phrase ("create directory", "write").
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// A complete line of a metrics log is not a metrics record (a truncated final line is not an
    /// error: it is what a killed process leaves).
    #[error("{}:{line}: not a metrics record: {source}", .path.display())]
    BadLine {
        /// The metrics log.
        path: PathBuf,
        /// The 1-based line number.
        line: usize,
        /// Why the line did not parse.
        source: serde_json::Error,
    },
    /// A run summary is not the JSON of one.
    #[error("{} is not a run summary: {source}", .path.display())]
    BadSummary {
        /// The file.
        path: PathBuf,
        /// Why it did not parse.
        source: serde_json::Error,
    },
    /// A metric could not be encoded as JSON.
    #[error("cannot encode metric {tag:?} for {}: {source}", .path.display())]
    Encode {
        /// The metric's tag.
        tag: String,
        /// The metrics log it was meant for.
        path: PathBuf,
        /// The encoder's error.
        source: serde_json::Error,
    },
}

impl DashboardError {
    /// Adapter for `map_err`, so each call site names its action and path in one short line.
    pub(crate) fn io(
        action: &'static str,
        path: &std::path::Path,
    ) -> impl FnOnce(io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| Self::Io {
            action,
            path,
            source,
        }
    }
}
