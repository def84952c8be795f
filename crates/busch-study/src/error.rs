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

    /// The sources a session of an experiment was to start from do not fit it (A and B take
    /// none, C one finished A or B session, D finished A or B sessions; each source with its
    /// two optimised policies).
    #[error("Experiment {experiment}: {reason}")]
    BadSource {
        /// The experiment of the session being set up.
        experiment: crate::experiment::Experiment,
        /// What is wrong with the sources.
        reason: String,
    },

    /// A JSON document could not be serialised or parsed (results written by the study, too:
    /// study-kit's JSON failures are turned into this variant).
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
    /// An error of the `legible-stats` crate (a statistical test).
    #[error(transparent)]
    Stats(#[from] legible_stats::Error),

    /// An error of the `glmm-sim` crate.
    #[error(transparent)]
    Sim(#[from] glmm_sim::Error),

    /// A figure could not be drawn or written.
    #[error(transparent)]
    Figure(#[from] legible_figures::Error),

    /// An atomic write failed (I/O: creating, writing, syncing or renaming the file).
    #[error(transparent)]
    Write(study_kit::Error),
}

impl From<study_kit::Error> for Error {
    fn from(e: study_kit::Error) -> Self {
        match e {
            study_kit::Error::Json { file, source } => Self::Json { file, source },
            other => Self::Write(other),
        }
    }
}

impl Error {
    /// [`Error::InvalidConfig`] for `field`, with the offending value and what is wrong with it.
    pub(crate) fn config(
        field: &'static str,
        value: impl std::fmt::Display,
        reason: &'static str,
    ) -> Self {
        Self::InvalidConfig {
            field,
            reason: format!("{value}: {reason}"),
        }
    }

    /// [`Error::BadTrial`]: trial `index` handed to an observer has a bad `field`.
    pub(crate) fn trial(
        index: usize,
        field: &'static str,
        value: impl std::fmt::Display,
        reason: &'static str,
    ) -> Self {
        Self::BadTrial {
            index,
            field,
            reason: format!("{value}: {reason}"),
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
