//! The crate's error type.

/// Everything that can go wrong in this crate. Every variant names the offending field or value.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A scalar parameter is out of range or not finite.
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// Name of the field or argument.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What was expected.
        reason: &'static str,
    },
    /// A slice argument has the wrong length.
    #[error("`{field}` has length {got}, expected {expected}")]
    WrongLength {
        /// Name of the argument.
        field: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A slice or vector argument contains NaN or ±∞.
    #[error("`{field}[{index}]` is not finite ({value})")]
    NonFinite {
        /// Name of the argument.
        field: String,
        /// Index of the first non-finite entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The policy's geometry is degenerate (S = G, or S–G parallel to the `up` reference).
    #[error("degenerate viapoint geometry: {reason}")]
    DegenerateGeometry {
        /// Why.
        reason: &'static str,
    },
    /// The jerk cost's Δt is not an integer multiple of the trajectory's sample spacing.
    #[error("jerk delta_t = {delta_t} is not an integer multiple of the sample dt = {sample_dt}")]
    DeltaTNotMultiple {
        /// The configured Δt.
        delta_t: f64,
        /// The trajectory's sample spacing.
        sample_dt: f64,
    },
    /// The trajectory is too short for a third difference at Δt.
    #[error(
        "trajectory has {n_samples} samples; a third difference at stride {stride} needs >= {needed}"
    )]
    TooShort {
        /// Samples in the trajectory.
        n_samples: usize,
        /// Samples per Δt.
        stride: usize,
        /// Samples needed (3·stride + 1).
        needed: usize,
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
