//! The error type of the scripted demonstrator.

/// Errors of the scripted demonstrator.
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

    /// The scripted demonstrator failed every attempt at one demo (each with a new start state).
    #[error(
        "demonstrator: demo {demo_index} ({target}, {mode}) failed all {attempts} attempts; last: {last_failure}"
    )]
    GaveUp {
        /// Index of the demo in the requested set.
        demo_index: usize,
        /// Commanded target cube.
        target: String,
        /// Approach mode.
        mode: String,
        /// Attempts made.
        attempts: usize,
        /// Why the last attempt failed.
        last_failure: String,
    },

    /// A dataset error (a demo without the keys the demonstrator writes).
    #[error(transparent)]
    Dataset(#[from] robomimic::Error),

    /// A simulator error.
    #[error(transparent)]
    Sim(#[from] glmm_sim::Error),

    /// A metrics error (Eq. 8 scoring).
    #[error(transparent)]
    Metrics(#[from] glmm_metrics::Error),
    /// A statistics error (the demos' histogram).
    #[error(transparent)]
    Stats(#[from] legible_stats::Error),

    /// A figure could not be drawn or written.
    #[error(transparent)]
    Figure(#[from] legible_figures::Error),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
