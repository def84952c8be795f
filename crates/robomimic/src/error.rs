//! The error type of the robomimic format: variants name the file, the demo (`demo_<i>`) and the
//! HDF5 key (`data/demo_3/obs/robot0_eef_pos`), the expected and found lengths.

use std::path::PathBuf;

/// Errors of reading, writing and validating robomimic datasets.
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

    /// A file's demo has another number of cubes (`cubeA_pos`, `cubeB_pos`, … obs keys) than the
    /// reader was asked for ([`crate::Dataset::read_n_cubes`]).
    #[error(
        "{}: demo `{demo}` has {found} cubes (obs keys cubeA_pos ...), expected {expected}",
        file.display()
    )]
    CubeCount {
        /// The file involved.
        file: PathBuf,
        /// The first demo whose count differs.
        demo: String,
        /// The count asked for.
        expected: usize,
        /// The demo's count.
        found: usize,
    },

    /// Two demos of one file (or dataset) have different numbers of cubes.
    #[error(
        "{}: demo `{demo}` has {found} cubes (obs keys cubeA_pos ...), but demo `{first_demo}` has {first}",
        file.display()
    )]
    InconsistentCubeCount {
        /// The file involved (empty when validating an in-memory dataset).
        file: PathBuf,
        /// The first demo whose count differs from the first demo's.
        demo: String,
        /// Its count.
        found: usize,
        /// The first demo (in robomimic's order).
        first_demo: String,
        /// The first demo's count.
        first: usize,
    },

    /// A demo's `target` attribute is not the index of one of its cubes.
    #[error(
        "{}: `data/{demo}/target` (demo `{demo}`): target {target} is not below the number of cubes ({n_cubes})",
        file.display()
    )]
    TargetOutOfRange {
        /// The file involved (empty for an in-memory demo).
        file: PathBuf,
        /// The demo.
        demo: String,
        /// Its target.
        target: usize,
        /// Its number of cubes.
        n_cubes: usize,
    },

    /// A configuration field is out of range.
    #[error("invalid config: field `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },

    /// An atomic write failed (create, sync or rename of the temporary file).
    #[error(transparent)]
    Write(#[from] study_kit::Error),
}

fn demo_suffix(demo: &Option<String>) -> String {
    match demo {
        Some(d) => format!(" (demo `{d}`)"),
        None => String::new(),
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn bad_value(
    file: &std::path::Path,
    demo: Option<String>,
    key: &str,
    reason: String,
) -> Error {
    Error::BadValue {
        file: file.to_path_buf(),
        demo,
        key: key.to_string(),
        reason,
    }
}

pub(crate) fn check_finite(
    file: &std::path::Path,
    demo: &str,
    key: &str,
    dim: usize,
    values: &[f64],
) -> Result<()> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        let (row, col) = (i / dim.max(1), i % dim.max(1));
        return Err(bad_value(
            file,
            Some(demo.to_string()),
            key,
            format!("non-finite value {} at row {row}, column {col}", values[i]),
        ));
    }
    Ok(())
}
