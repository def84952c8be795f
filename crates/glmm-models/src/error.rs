//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `glmm-models`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration field is out of range.
    #[error("invalid config field `{field}`: {reason}")]
    InvalidConfig {
        /// Dotted field name, e.g. `prior.n_modes`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Input data (demos, observations, goals) is malformed.
    #[error("invalid input `{what}`: {reason}")]
    InvalidInput {
        /// Which input, e.g. `demos[3].actions`.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A non-finite value (NaN or ±∞) was found in the input.
    #[error("non-finite value in `{what}` at index {index}: {value}")]
    NonFinite {
        /// Which input.
        what: String,
        /// Flat index of the first bad value.
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// The observation layout of a dataset differs from the model's.
    #[error("observation layout mismatch: model expects {expected}, got {found}")]
    LayoutMismatch {
        /// The model's layout, rendered as `key:dim, ...`.
        expected: String,
        /// The offered layout.
        found: String,
    },
    /// A dimension does not match.
    #[error("dimension mismatch in `{what}`: expected {expected}, got {found}")]
    DimensionMismatch {
        /// What was measured.
        what: String,
        /// Expected size.
        expected: usize,
        /// Offered size.
        found: usize,
    },
    /// A model meant to work with a denoiser (the noise-aware classifier guiding it) differs
    /// from it in a field of their shared [`crate::DiffusionShape`].
    #[error("`{field}` is {found}, but the denoiser's is {expected}")]
    ShapeMismatch {
        /// The differing field, e.g. `noise_aware_classifier.schedule`.
        field: String,
        /// The denoiser's value (JSON).
        expected: String,
        /// The other model's value (JSON).
        found: String,
    },
    /// A checkpoint does not fit the requested model (kind, config or tensor shapes).
    #[error("checkpoint {path:?} does not match: {reason}")]
    CheckpointMismatch {
        /// The checkpoint file.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
    /// A checkpoint file is unreadable or malformed.
    #[error("malformed checkpoint {path:?}: {reason}")]
    MalformedCheckpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A checkpoint's metadata or tensors hold a value no run can continue from: an
    /// out-of-range or repeated batch-sampler index, inconsistent step or epoch counts, a NaN
    /// weight or moment, an invalid stored config.
    #[error("checkpoint {path:?}: invalid `{field}`: {reason}")]
    InvalidCheckpointField {
        /// The checkpoint file.
        path: PathBuf,
        /// The field, e.g. `state.sampler.perm[17]`, `adam_v/encoder.l0.weight[3]`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A training loss became NaN or infinite.
    #[error("training diverged at step {step}: loss {loss}")]
    Diverged {
        /// Gradient step at which it happened.
        step: u64,
        /// The non-finite loss value.
        loss: f64,
    },
    /// An I/O error, with the file it concerned.
    #[error("I/O error on {path:?}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An error from candle.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// A JSON (de)serialisation error.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
    /// An error raised by a caller-supplied evaluation hook (kept as the source).
    #[error("evaluation hook failed: {0}")]
    Hook(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// Writing a file atomically failed (names the file).
    #[error(transparent)]
    Write(#[from] study_kit::Error),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn invalid_config(field: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::InvalidConfig {
        field: field.into(),
        reason: reason.into(),
    }
}

pub(crate) fn invalid_input(what: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::InvalidInput {
        what: what.into(),
        reason: reason.into(),
    }
}

/// A bad field of a stored state, before it is tied to a file ([`FieldError::at`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FieldError {
    pub(crate) field: String,
    pub(crate) reason: String,
}

impl FieldError {
    pub(crate) fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The [`Error::InvalidCheckpointField`] of this field in the checkpoint `path`.
    pub(crate) fn at(self, path: &std::path::Path) -> Error {
        Error::InvalidCheckpointField {
            path: path.to_path_buf(),
            field: self.field,
            reason: self.reason,
        }
    }

    /// The field a validation error names, if it names one (config, input and non-finite
    /// errors); `None` for any other error.
    pub(crate) fn from_validation(e: &Error) -> Option<Self> {
        match e {
            Error::InvalidConfig { field, reason } => Some(Self::new(field, reason)),
            Error::InvalidInput { what, reason } => Some(Self::new(what, reason)),
            Error::NonFinite { what, index, value } => Some(Self::new(
                format!("{what}[{index}]"),
                format!("non-finite value {value}"),
            )),
            _ => None,
        }
    }
}

/// Returns an error naming the first non-finite value of `xs`.
pub(crate) fn check_finite(what: &str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what: what.to_string(),
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}
