//! The crate's single error type.

/// Everything that can go wrong in `glmm-metrics` (and, for one release, in its `stats` re-export of
/// legible-stats): always bad input or an undefined result,
/// each variant names the offending argument (`what`/`field`) and the value.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An input that must not be empty was empty.
    #[error("`{what}` is empty")]
    Empty {
        /// The argument that was empty.
        what: &'static str,
    },
    /// An input had fewer elements than the computation needs.
    #[error("`{what}` has {found} elements but at least {needed} are needed")]
    TooFew {
        /// The argument.
        what: &'static str,
        /// Minimum number of elements.
        needed: usize,
        /// Number given.
        found: usize,
    },
    /// A NaN or infinite number in an input.
    #[error("`{what}` element {index} is not finite ({value})")]
    NonFinite {
        /// The argument.
        what: &'static str,
        /// Index of the first bad element (flat index for 3-D points: 3*row + component).
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// Two inputs that must have the same length do not.
    #[error("`{what}` has length {found}, expected {expected}")]
    LengthMismatch {
        /// The argument whose length is wrong.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// A goal/target index outside `0..n_goals`.
    #[error("`{what}` = {index} is out of range for {n_goals} goals")]
    TargetOutOfRange {
        /// The argument (e.g. `target`, `lifted`, `targets[3]`).
        what: &'static str,
        /// The bad index.
        index: usize,
        /// Number of goals.
        n_goals: usize,
    },
    /// Times of a timed path are not strictly increasing.
    #[error("`times` must be strictly increasing: times[{index}] = {value} <= times[{}] = {previous}", index - 1)]
    NonIncreasingTimes {
        /// Index of the offending sample.
        index: usize,
        /// The previous time.
        previous: f64,
        /// The offending time.
        value: f64,
    },
    /// A configuration or argument value outside its allowed range.
    #[error("invalid `{field}` = {value}: {reason}")]
    InvalidValue {
        /// The field or argument name.
        field: &'static str,
        /// The value, formatted.
        value: String,
        /// What is allowed.
        reason: &'static str,
    },
    /// The requested quantity is undefined for this data (e.g. a normaliser fitted on scores that are all
    /// equal, a t-test on two constant samples, a signed-rank test whose differences are all zero).
    #[error("{what} is undefined: {reason}")]
    Degenerate {
        /// The quantity.
        what: &'static str,
        /// Why it is undefined.
        reason: String,
    },
    /// A statistic's error (a variant legible-stats added after the move; the six it had then map to
    /// the variants above of the same name, see the `From` impl).
    #[error(transparent)]
    Stats(legible_stats::Error),
}

/// A statistic's error as glmm-metrics reported it before the statistics moved to legible-stats:
/// the variant of the same name with the same fields (so the message is the same too); a variant
/// legible-stats adds later becomes [`Error::Stats`].
impl From<legible_stats::Error> for Error {
    fn from(e: legible_stats::Error) -> Self {
        use legible_stats::Error as S;
        match e {
            S::Empty { what } => Self::Empty { what },
            S::TooFew {
                what,
                needed,
                found,
            } => Self::TooFew {
                what,
                needed,
                found,
            },
            S::NonFinite { what, index, value } => Self::NonFinite { what, index, value },
            S::LengthMismatch {
                what,
                expected,
                found,
            } => Self::LengthMismatch {
                what,
                expected,
                found,
            },
            S::InvalidValue {
                field,
                value,
                reason,
            } => Self::InvalidValue {
                field,
                value,
                reason,
            },
            S::Degenerate { what, reason } => Self::Degenerate { what, reason },
            other => Self::Stats(other),
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that every element of `xs` is finite.
pub(crate) fn check_finite(what: &'static str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what,
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}

/// Checks that every coordinate of every point is finite.
pub(crate) fn check_finite_points(what: &'static str, pts: &[[f64; 3]]) -> Result<()> {
    for (i, p) in pts.iter().enumerate() {
        for (c, v) in p.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what,
                    index: 3 * i + c,
                    value: *v,
                });
            }
        }
    }
    Ok(())
}
