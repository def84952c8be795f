//! The error type of `study-kit`.

use std::path::PathBuf;

/// Errors of the study plumbing: every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An operating-system I/O error on `file`.
    #[error("{}: {action}: {source}", file.display())]
    Io {
        /// The file involved.
        file: PathBuf,
        /// What was being done ("create temporary file", "rename temporary file", ...).
        action: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A golden file ([`crate::golden::check`]) is missing, unreadable or not the expected text.
    #[error(
        "{} is missing or stale ({producer}'s numbers or the test that writes it changed): run \
         with LEGIBLE_BLESS=1 to regenerate, and check the diff",
        file.display()
    )]
    GoldenStale {
        /// The golden file.
        file: PathBuf,
        /// What computes its text (a crate).
        producer: String,
    },
    /// A value could not be serialised as JSON.
    #[error("{}: JSON: {source}", file.display())]
    Json {
        /// The file being written.
        file: PathBuf,
        /// The serde_json error.
        #[source]
        source: serde_json::Error,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
