//! The crate's single error type, and how it reaches Python: every [`Error`] becomes a
//! `legible.LegibleError` (a `ValueError` subclass) carrying the Rust message unchanged.

use pyo3::PyErr;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;

create_exception!(
    _native,
    LegibleError,
    PyValueError,
    "Bad input to a legible function (wrong shape, NaN, index out of range, invalid option); \
     a ValueError, so `except ValueError` catches it. The message is the Rust crate's."
);

/// Everything that can go wrong in the bindings: bad arguments, each naming the argument.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An error of glmm-metrics (its message unchanged).
    #[error(transparent)]
    Metrics(#[from] glmm_metrics::Error),
    /// An array argument of the wrong shape.
    #[error("`{what}` must have shape {expected}, got {found:?}")]
    Shape {
        /// The argument.
        what: &'static str,
        /// The expected shape, e.g. `(T, 3)`.
        expected: &'static str,
        /// The shape given.
        found: Vec<usize>,
    },
    /// An argument that must be a non-negative integer (an index or a count) was not one.
    #[error("`{what}` must be a non-negative integer, got {value}")]
    NotAnIndex {
        /// The argument.
        what: &'static str,
        /// Its `repr()`.
        value: String,
    },
    /// A bad entry of a sequence of rollouts (which one, and what is wrong with it).
    #[error("`rollouts[{index}]`: {reason}")]
    Rollout {
        /// The rollout's index in the sequence.
        index: usize,
        /// What is wrong: a missing key or the argument error, formatted.
        reason: String,
    },
    /// A string option outside its allowed values, or two options that exclude each other.
    #[error("invalid `{what}` = {value}: {reason}")]
    InvalidOption {
        /// The argument.
        what: &'static str,
        /// The value given, formatted.
        value: String,
        /// What is allowed.
        reason: &'static str,
    },
}

/// The bindings' result type.
pub type Result<T> = std::result::Result<T, Error>;

impl From<Error> for PyErr {
    fn from(e: Error) -> Self {
        LegibleError::new_err(e.to_string())
    }
}
