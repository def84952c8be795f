//! The error type of the figures.

use std::path::PathBuf;

/// Errors of drawing and writing figures; every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The figure could not be drawn (bad input such as a non-finite point, or the backend's
    /// message).
    #[error("{}: cannot draw figure: {reason}", file.display())]
    Plot {
        /// The figure file.
        file: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The figure could not be written atomically.
    #[error(transparent)]
    Write(#[from] study_kit::Error),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
