//! The error type of the GLMM study.

use std::path::PathBuf;

/// Errors of the GLMM two-block study.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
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

    /// A JSON document could not be serialised or parsed.
    #[error("{}: JSON: {source}", file.display())]
    Json {
        /// The file involved.
        file: PathBuf,
        /// The serde_json error.
        #[source]
        source: serde_json::Error,
    },

    /// A field of the GLMM study configuration is out of range (`field` may be nested, e.g.
    /// `vae.train.n_epochs`).
    #[error("invalid study config: field `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },

    /// A name that is not the display name of an algorithm of the study
    /// ([`crate::Algorithm::name`]).
    #[error("unknown algorithm {found:?}")]
    UnknownAlgorithm {
        /// The name found.
        found: String,
    },

    /// A dataset error (reading, writing or validating the demonstrations).
    #[error(transparent)]
    Dataset(#[from] robomimic::Error),

    /// An error of the scripted demonstrator.
    #[error(transparent)]
    Demonstrator(#[from] demonstrator::Error),

    /// An error of the `glmm-metrics` crate.
    #[error(transparent)]
    Metrics(#[from] glmm_metrics::Error),

    /// An error of the `glmm-sim` crate.
    #[error(transparent)]
    Sim(#[from] glmm_sim::Error),

    /// An error of the `glmm-models` crate (training, checkpoints, policies).
    #[error(transparent)]
    Models(#[from] glmm_models::Error),

    /// A figure could not be drawn or written.
    #[error(transparent)]
    Figure(#[from] legible_figures::Error),

    /// An atomic write failed.
    #[error(transparent)]
    Write(#[from] study_kit::Error),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
