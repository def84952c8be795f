//! The root package's error type: one `#[non_exhaustive]` enum for every study module.
//!
//! Variants carry what is needed to find the problem: the file, the demo (`demo_<i>`) and the
//! HDF5 key (`data/demo_3/obs/robot0_eef_pos`), the expected and found lengths.

use std::path::PathBuf;

/// Errors of the `legible` studies (datasets, demonstrator, ...).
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

    /// The HDF5 library refused to open the file or an object in it: a truncated, corrupt or
    /// non-HDF5 file, or an object of an unsupported kind.
    #[error("{}: HDF5 object `{key}`{}: {source}", file.display(), demo_suffix(demo))]
    Hdf5 {
        /// The file involved.
        file: PathBuf,
        /// The demo group (`demo_<i>`) the object belongs to, if any.
        demo: Option<String>,
        /// The HDF5 path of the object (`/` for the file itself).
        key: String,
        /// The library's error.
        #[source]
        source: Box<rust_hdf5::Hdf5Error>,
    },

    /// A required group, dataset or attribute is absent.
    #[error("{}: missing `{key}`{}", file.display(), demo_suffix(demo))]
    MissingKey {
        /// The file involved.
        file: PathBuf,
        /// The demo group, if the key belongs to one.
        demo: Option<String>,
        /// The HDF5 path of the missing object or attribute (`data/demo_0.num_samples`
        /// style for attributes).
        key: String,
    },

    /// A per-step array does not have the demo's number of steps, or `total` is not the sum of
    /// `num_samples`, or a row has the wrong width.
    #[error(
        "{}: `{key}`{}: expected {expected} {what}, found {found}",
        file.display(), demo_suffix(demo)
    )]
    LengthMismatch {
        /// The file involved (empty when validating an in-memory dataset).
        file: PathBuf,
        /// The demo group, if the key belongs to one.
        demo: Option<String>,
        /// The HDF5 path (or field name) with the wrong length.
        key: String,
        /// What is counted ("rows", "columns", "samples").
        what: &'static str,
        /// The expected count.
        expected: usize,
        /// The count found.
        found: usize,
    },

    /// A value is present but unusable: wrong rank, wrong type, NaN/∞, a negative count,
    /// invalid JSON, a mask naming a demo that does not exist, an out-of-range target.
    #[error("{}: `{key}`{}: {reason}", file.display(), demo_suffix(demo))]
    BadValue {
        /// The file involved (empty when validating an in-memory dataset).
        file: PathBuf,
        /// The demo group, if the key belongs to one.
        demo: Option<String>,
        /// The HDF5 path (or field name) of the bad value.
        key: String,
        /// What is wrong with it.
        reason: String,
    },

    /// The scripted demonstrator failed every attempt at one demo (each with a new start state).
    #[error(
        "demonstrator: demo {demo_index} ({target}, {mode}) failed all {attempts} attempts; last: {last_failure}"
    )]
    DemonstratorGaveUp {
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

    /// An error of the `dmp` crate (policy training or rollout).
    #[error(transparent)]
    Dmp(#[from] dmp::Error),

    /// An error of the `viapoint` crate.
    #[error(transparent)]
    Viapoint(#[from] viapoint::Error),

    /// An error of the `pibb` crate.
    #[error(transparent)]
    Pibb(#[from] pibb::PiBBError),

    /// An error of the `glmm-metrics` crate.
    #[error(transparent)]
    Metrics(#[from] glmm_metrics::MetricsError),

    /// An error of the `glmm-sim` crate.
    #[error(transparent)]
    Sim(#[from] glmm_sim::SimError),

    /// A figure could not be drawn or written.
    #[error("{}: cannot draw figure: {reason}", file.display())]
    Plot {
        /// The figure file.
        file: PathBuf,
        /// The plotting backend's message.
        reason: String,
    },

    /// An error of the `glmm-models` crate (training, checkpoints, policies).
    #[error(transparent)]
    Models(#[from] glmm_models::ModelsError),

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
    /// `vae.epochs`).
    #[error("invalid study config: field `{field}`: {reason}")]
    InvalidStudyConfig {
        /// The offending field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

fn demo_suffix(demo: &Option<String>) -> String {
    match demo {
        Some(d) => format!(" (demo `{d}`)"),
        None => String::new(),
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
