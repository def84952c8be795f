//! The error type of the Busch study.

use std::path::PathBuf;

/// Errors of the Busch et al. study.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration field is out of range.
    #[error("invalid config: field `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },

    /// The Busch study handed an observer a malformed trial (`index` = trial in the session).
    #[error("trial {index}: field `{field}`: {reason}")]
    BadTrial {
        /// Trial index in the observer's session.
        index: usize,
        /// The offending field of the trial.
        field: &'static str,
        /// The value and what is wrong with it.
        reason: String,
    },

    /// An operating-system I/O error on `file` (open, create, rename, sync).
    #[error("{}: {action}: {source}", file.display())]
    Io {
        /// The file involved.
        file: PathBuf,
        /// What was being done ("create temporary file", "rename", ...).
        action: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A figure could not be drawn or written.
    #[error("{}: cannot draw figure: {reason}", file.display())]
    Plot {
        /// The figure file.
        file: PathBuf,
        /// The plotting backend's message.
        reason: String,
    },

    /// A JSON document could not be serialised or parsed.
    #[error("{}: JSON: {source}", file.display())]
    Json {
        /// The file involved.
        file: PathBuf,
        /// The serde_json error.
        #[source]
        source: serde_json::Error,
    },

    /// An error of the `dmp` crate (policy training or rollout).
    #[error(transparent)]
    Dmp(#[from] dmp::Error),

    /// An error of the `viapoint` crate.
    #[error(transparent)]
    Viapoint(#[from] viapoint::Error),

    /// An error of the `pibb` crate.
    #[error(transparent)]
    Pibb(#[from] pibb::Error),

    /// An error of the `glmm-metrics` crate.
    #[error(transparent)]
    Metrics(#[from] glmm_metrics::Error),

    /// An error of the `glmm-sim` crate.
    #[error(transparent)]
    Sim(#[from] glmm_sim::Error),

    /// A figure could not be drawn or written.
    #[error(transparent)]
    Figure(#[from] legible_figures::Error),

    /// An atomic write failed.
    #[error(transparent)]
    Write(#[from] study_kit::Error),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
