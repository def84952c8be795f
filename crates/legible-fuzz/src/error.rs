//! The harness's error type (the targets' own errors are outcomes, not this).

use std::path::PathBuf;

/// Errors of the fuzz harness itself.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Reading the corpus or writing a finding failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A target's corpus folder holds no seed file.
    #[error("{}: no seed files (run `cargo run --release -p legible-fuzz -- --make-corpus`)", path.display())]
    EmptyCorpus {
        /// The folder.
        path: PathBuf,
    },
    /// No target has this name.
    #[error("unknown target `{found}`; expected one of {expected}")]
    UnknownTarget {
        /// The known names.
        expected: String,
        /// The name given.
        found: String,
    },
    /// Writing a corpus file failed in the library that writes it.
    #[error("making the corpus file {}: {reason}", path.display())]
    Corpus {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
