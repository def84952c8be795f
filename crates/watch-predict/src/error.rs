//! The error type of the watch-and-predict experiment.

use std::path::PathBuf;

/// Errors of the watch-and-predict experiment: its stimuli, design, sessions and analysis.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file of the study's output folder is missing or does not hold what the study writes.
    #[error("{}: {reason}", path.display())]
    Stimuli {
        /// The file (or folder).
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// A design field is out of range or does not fit the stimuli.
    #[error("design: field `{field}`: {reason}")]
    Design {
        /// The field.
        field: &'static str,
        /// The value and what is wrong with it.
        reason: String,
    },

    /// An answer that does not fit the session (another trial, a cube that is not shown, a time
    /// that is not a time).
    #[error("answer: field `{field}`: {reason}")]
    Answer {
        /// The field.
        field: &'static str,
        /// The value and what is wrong with it.
        reason: String,
    },

    /// An analysis configuration field is out of range
    /// ([`AnalysisConfig::validate`](crate::AnalysisConfig::validate)).
    #[error("analysis config: field `{field}`: {reason}")]
    AnalysisConfig {
        /// The field.
        field: &'static str,
        /// The value and what is wrong with it.
        reason: String,
    },

    /// The analysis cannot be computed from the records given.
    #[error("analysis: {0}")]
    Analysis(String),

    /// The replay file.
    #[error(transparent)]
    Replay(#[from] legible_replay::Error),

    /// A simulated observer (busch-study).
    #[error(transparent)]
    Observer(#[from] busch_study::Error),

    /// A statistic (legible-stats).
    #[error(transparent)]
    Stats(#[from] legible_stats::Error),

    /// Writing an output.
    #[error(transparent)]
    Write(#[from] study_kit::Error),

    /// A figure.
    #[error(transparent)]
    Figure(#[from] legible_figures::Error),
}

impl Error {
    pub(crate) fn design(field: &'static str, value: impl std::fmt::Display, reason: &str) -> Self {
        Self::Design {
            field,
            reason: format!("{value}: {reason}"),
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
