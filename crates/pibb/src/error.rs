//! The crate's single error type.

use std::path::PathBuf;

/// Everything that can go wrong in `pibb`.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration field is out of range.
    #[error("invalid PI^BB config: field `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// Name of the offending field (e.g. `n_samples`).
        field: &'static str,
        /// The offending value, formatted.
        value: String,
        /// What the field must satisfy.
        reason: &'static str,
    },
    /// A vector or matrix has the wrong size.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being checked (e.g. `theta0`, `covariance rows`).
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Actual size.
        found: usize,
    },
    /// A parameter (mean or covariance entry) is NaN or infinite.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFiniteParameter {
        /// Which parameter (`theta0`, `covariance`, `mean`).
        what: &'static str,
        /// Flat index of the entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// `tell` received a different number of costs than `ask` handed out samples.
    #[error("tell: expected {expected} costs (one per sample from ask), found {found}")]
    WrongCostCount {
        /// Number of pending samples (K).
        expected: usize,
        /// Number of costs given.
        found: usize,
    },
    /// A cost is NaN or infinite.
    #[error("cost of sample {index} is {value}, which is not finite")]
    NonFiniteCost {
        /// Index of the sample (in `ask` order).
        index: usize,
        /// The cost.
        value: f64,
    },
    /// The cost of the mean evaluated by `minimize` is NaN or infinite.
    #[error("cost of the mean at update {update} is {value}, which is not finite")]
    NonFiniteMeanCost {
        /// Index of the update whose mean was evaluated.
        update: usize,
        /// The cost.
        value: f64,
    },
    /// `tell` was called without a preceding `ask`.
    #[error("tell called without pending samples: call ask first")]
    TellWithoutAsk,
    /// The covariance matrix is not symmetric positive definite (Cholesky failed).
    #[error(
        "covariance matrix ({context}) is not positive definite: Cholesky factorisation failed"
    )]
    NotPositiveDefinite {
        /// Where the covariance came from (e.g. `initial`, `after update 3`).
        context: String,
    },
    /// The covariance matrix is not symmetric.
    #[error(
        "covariance matrix is not symmetric: entry ({row}, {col}) = {a} but ({col}, {row}) = {b}"
    )]
    NotSymmetric {
        /// Row index.
        row: usize,
        /// Column index.
        col: usize,
        /// Value at (row, col).
        a: f64,
        /// Value at (col, row).
        b: f64,
    },
    /// A saved state is internally inconsistent.
    #[error("invalid PI^BB state: {0}")]
    InvalidState(String),
    /// Reading a state file failed.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A state file could not be written atomically ([`PiBB::save_json`](crate::PiBB::save_json)).
    #[error(transparent)]
    Write(#[from] study_kit::Error),
    /// A state file is not valid JSON for a PI^BB state.
    #[error("JSON error in {path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: serde_json::Error,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
