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
