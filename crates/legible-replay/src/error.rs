//! The error type of the replay file.

use std::path::PathBuf;

/// Errors of reading or writing a replay file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A `replays.safetensors` file that cannot be read or written as the layout says.
    #[error("replays {}: {reason}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Writing the file failed.
    #[error(transparent)]
    Write(#[from] study_kit::Error),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
