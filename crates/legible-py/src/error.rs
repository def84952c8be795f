//! The crate's single error type, and how it reaches Python: every [`Error`] becomes a
//! `legible.LegibleError` (a `ValueError` subclass) carrying the Rust message unchanged, except
//! a file that cannot be read or written (glmm-sim's, pibb's and robomimic's `Error::Io`, pibb's
//! `Error::Write`), which becomes an `OSError` (`FileNotFoundError` when the file does not
//! exist) with the same message.

use std::io::ErrorKind;

use pyo3::PyErr;
use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};

create_exception!(
    _native,
    LegibleError,
    PyValueError,
    "Bad input to a legible function (wrong shape, NaN, index out of range, invalid option); \
     a ValueError, so `except ValueError` catches it. The message is the Rust crate's."
);

/// Everything that can go wrong in the bindings: bad arguments, each naming the argument.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An error of glmm-metrics (its message unchanged).
    #[error(transparent)]
    Metrics(#[from] glmm_metrics::Error),
    /// An error of glmm-sim (its message unchanged): a bad action, config or robot description.
    #[error(transparent)]
    Sim(#[from] glmm_sim::Error),
    /// An error of pibb (its message unchanged): a bad config, theta or covariance, costs that
    /// do not fit, a state file.
    #[error(transparent)]
    Pibb(#[from] pibb::Error),
    /// An error of dmp (its message unchanged): a bad config, start, goal, tau, weights,
    /// demonstration or integration step.
    #[error(transparent)]
    Dmp(#[from] dmp::Error),
    /// An error of the demonstrator (its message unchanged): a bad config, a demo that kept
    /// failing.
    #[error(transparent)]
    Demonstrator(#[from] demonstrator::Error),
    /// An error of robomimic (its message unchanged: it names the file, demo and key).
    #[error(transparent)]
    Robomimic(#[from] robomimic::Error),
    /// A demo dict handed to `write_dataset` with a missing or ill-typed entry.
    #[error("`{field}`: {reason}")]
    DemoField {
        /// The entry (`demos[2].actions`).
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// An error of viapoint (its message unchanged): a bad policy, theta, dt or trajectory.
    #[error(transparent)]
    Viapoint(#[from] viapoint::Error),
    /// A scene config (built from the keyword arguments and the overlay) that does not
    /// deserialise: serde's message, e.g. an unknown field and the fields allowed.
    #[error("invalid {what}: {message}")]
    Config {
        /// Which config (`TwoBlockConfig`, or `config overlay` for JSON that does not parse).
        what: &'static str,
        /// serde_json's message.
        message: String,
    },
    /// A seed that is not an integer in 0 ..= 2^64 − 1.
    #[error("`{what}` must be an integer in 0 ..= 2**64 - 1, got {value}")]
    Seed {
        /// The argument (`seed`, `seeds[3]`).
        what: String,
        /// Its `repr()`.
        value: String,
    },
    /// The vector environment's thread pool could not be started: `num_threads` out of range
    /// (a `ValueError`) or a thread the operating system refused (an `OSError`).
    #[error("the vector environment's thread pool (`num_threads`): {0}")]
    Pool(#[from] lockstep::Error),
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
        let message = e.to_string();
        match e {
            Error::Sim(glmm_sim::Error::Io { source, .. })
                if source.kind() == ErrorKind::NotFound =>
            {
                PyFileNotFoundError::new_err(message)
            }
            Error::Sim(glmm_sim::Error::Io { .. }) => PyOSError::new_err(message),
            Error::Pibb(pibb::Error::Io { source, .. }) if source.kind() == ErrorKind::NotFound => {
                PyFileNotFoundError::new_err(message)
            }
            Error::Pibb(pibb::Error::Io { .. } | pibb::Error::Write(_)) => {
                PyOSError::new_err(message)
            }
            Error::Robomimic(robomimic::Error::Io { source, .. })
                if source.kind() == ErrorKind::NotFound =>
            {
                PyFileNotFoundError::new_err(message)
            }
            Error::Robomimic(robomimic::Error::Io { .. })
            | Error::Demonstrator(demonstrator::Error::Dataset(robomimic::Error::Io { .. })) => {
                PyOSError::new_err(message)
            }
            Error::Pool(lockstep::Error::Spawn { .. }) => PyOSError::new_err(message),
            _ => LegibleError::new_err(message),
        }
    }
}
