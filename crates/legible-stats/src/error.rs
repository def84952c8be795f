//! The crate's single error type.

/// Everything that can go wrong in `legible-stats`: always bad input or an undefined result, each
/// variant names the offending argument (`what`/`field`) and the value.
///
/// The messages are the ones glmm-metrics gave before the statistics moved here (sweep records
/// keep a failed test's message as its note).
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
        /// Index of the first bad element.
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
    /// An argument value outside its allowed range (a confidence level, a number of bins, a
    /// probability).
    #[error("invalid `{field}` = {value}: {reason}")]
    InvalidValue {
        /// The argument name.
        field: &'static str,
        /// The value, formatted.
        value: String,
        /// What is allowed.
        reason: &'static str,
    },
    /// The requested quantity is undefined for this data (e.g. a t-test on two constant samples,
    /// a signed-rank test whose differences are all zero).
    #[error("{what} is undefined: {reason}")]
    Degenerate {
        /// The quantity.
        what: &'static str,
        /// Why it is undefined.
        reason: String,
    },
    /// No sample size up to the search's cap reaches the requested power: the effect is too small
    /// for the power and level asked (`paired_t_sample_size`).
    #[error(
        "no n ≤ {max_n} reaches power {power} at effect_size {effect_size}, alpha {alpha} \
         (power at n = {max_n}: {power_at_max_n})"
    )]
    SampleSizeTooLarge {
        /// The `effect_size` argument.
        effect_size: f64,
        /// The `alpha` argument.
        alpha: f64,
        /// The `power` argument (the target).
        power: f64,
        /// The largest n searched.
        max_n: usize,
        /// The power reached with `max_n`.
        power_at_max_n: f64,
    },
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
