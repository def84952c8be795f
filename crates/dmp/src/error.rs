//! The crate's error type.

/// Everything that can go wrong in this crate. Every variant names the offending field or value.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A configuration or scalar parameter is out of its valid range (or not finite).
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// Name of the field or argument.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What was expected.
        reason: &'static str,
    },
    /// An integer configuration value is out of range.
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidCount {
        /// Name of the field or argument.
        field: &'static str,
        /// The offending value.
        value: usize,
        /// What was expected.
        reason: &'static str,
    },
    /// A vector/slice argument has the wrong length.
    #[error("`{field}` has length {got}, expected {expected}")]
    WrongLength {
        /// Name of the argument (e.g. `weights`, `goal`, `positions[3]`).
        field: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A vector/slice argument contains NaN or ±∞.
    #[error("`{field}[{index}]` is not finite ({value})")]
    NonFinite {
        /// Name of the argument.
        field: String,
        /// Index of the first non-finite entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The demonstration cannot be used for training.
    #[error("invalid demonstration: {reason}")]
    InvalidDemonstration {
        /// Why.
        reason: String,
    },
    /// The regularised least-squares system of the training step is not positive definite
    /// (happens only with `regularisation = 0` and a rank-deficient design).
    #[error("least-squares system for dimension {dim} is singular; use regularisation > 0")]
    SingularLeastSquares {
        /// The DMP dimension being fitted.
        dim: usize,
    },
    /// A [`crate::RolloutPlan`] was built for a DMP with a different τ, phase or basis.
    #[error("rollout plan does not match this DMP: {what} differs")]
    PlanMismatch {
        /// Which quantity differs.
        what: &'static str,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that every entry of `values` is finite.
pub(crate) fn check_finite(field: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            field: field.to_string(),
            index,
            value: values[index],
        }),
    }
}

/// Checks the length of `values` and that they are finite.
pub(crate) fn check_vector(field: &str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(Error::WrongLength {
            field: field.to_string(),
            expected,
            got: values.len(),
        });
    }
    check_finite(field, values)
}

/// Checks that a scalar is finite and strictly positive.
pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            field,
            value,
            reason: "must be finite and > 0",
        })
    }
}
