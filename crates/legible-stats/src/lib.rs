#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod bootstrap;
mod confidence;
mod correlation;
mod descriptive;
mod error;
mod histogram;
mod holm;
mod mann_whitney;
mod power;
mod rank;
mod regression;
mod sign_flip;
mod spearman;
pub mod special;
mod welch;
mod wilcoxon;

use serde::{Deserialize, Serialize};

pub use bootstrap::{BootstrapCi, bootstrap_ci};
pub use confidence::{MeanCi, mean_ci, student_t_ppf};
pub use correlation::pearson;
pub use descriptive::{BoxStats, MeanStd, box_stats, mean_std};
pub use error::{Error, Result};
pub use histogram::{HistogramBin, histogram, histogram_in};
pub use holm::holm_adjust;
pub use mann_whitney::mann_whitney_u;
pub use power::{paired_t_power, paired_t_sample_size};
pub use regression::{LinearFit, linear_fit};
pub use sign_flip::{SignFlipResult, sign_flip_test};
pub use spearman::{ranks, spearman};
pub use welch::welch_t_test;
pub use wilcoxon::wilcoxon_signed_rank;

/// How a p-value was computed.
#[non_exhaustive]
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PMethod {
    /// The exact null distribution of the statistic.
    Exact,
    /// Exact enumeration of all 2ⁿ sign flips (scipy's `PermutationMethod` for small n with ties/zeros).
    Permutation,
    /// Normal approximation.
    Normal,
    /// Student's t distribution.
    StudentT,
}

/// Result of a two-sided test.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TestResult {
    /// The statistic as scipy reports it (see each test).
    pub statistic: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// How `p_value` was computed.
    pub method: PMethod,
    /// Degrees of freedom (Welch only).
    pub df: Option<f64>,
    /// The standardised statistic of a normal approximation (`None` for other methods).
    pub z: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;
    use proptest::prelude::*;

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert_eq!(
            wilcoxon_signed_rank(&[], &[]),
            Err(Error::Empty { what: "x" })
        );
        assert_eq!(
            wilcoxon_signed_rank(&[1.0, 2.0], &[1.0]),
            Err(Error::LengthMismatch {
                what: "y",
                expected: 2,
                found: 1
            })
        );
        assert!(matches!(
            wilcoxon_signed_rank(&[1.0, f64::NAN], &[0.0, 0.0]),
            Err(Error::NonFinite {
                what: "x",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            wilcoxon_signed_rank(&[1.0, 2.0], &[0.0, f64::INFINITY]),
            Err(Error::NonFinite {
                what: "y",
                index: 1,
                ..
            })
        ));
        // n > 13 and every difference zero: scipy returns NaN, we say why
        let z = vec![1.0; 14];
        assert!(matches!(
            wilcoxon_signed_rank(&z, &z),
            Err(Error::Degenerate { .. })
        ));
        assert_eq!(mann_whitney_u(&[], &[1.0]), Err(Error::Empty { what: "x" }));
        assert_eq!(mann_whitney_u(&[1.0], &[]), Err(Error::Empty { what: "y" }));
        assert!(matches!(
            mann_whitney_u(&[1.0], &[f64::NAN]),
            Err(Error::NonFinite { what: "y", .. })
        ));
        assert!(matches!(
            welch_t_test(&[1.0], &[1.0, 2.0]),
            Err(Error::TooFew {
                what: "x",
                needed: 2,
                found: 1
            })
        ));
        assert!(matches!(
            welch_t_test(&[1.0, 2.0], &[f64::NAN, 2.0]),
            Err(Error::NonFinite { what: "y", .. })
        ));
        assert!(matches!(
            welch_t_test(&[1.0, 1.0], &[2.0, 2.0, 2.0]),
            Err(Error::Degenerate { .. })
        ));
        assert_eq!(mean_std(&[], 1), Err(Error::Empty { what: "x" }));
        assert_eq!(
            mean_std(&[1.0], 1),
            Err(Error::TooFew {
                what: "x",
                needed: 2,
                found: 1
            })
        );
        assert!(matches!(
            mean_std(&[1.0, f64::NAN], 0),
            Err(Error::NonFinite { index: 1, .. })
        ));
        assert_eq!(box_stats(&[]), Err(Error::Empty { what: "x" }));
        assert!(matches!(
            box_stats(&[f64::NEG_INFINITY]),
            Err(Error::NonFinite { .. })
        ));
    }

    proptest! {
        #[test]
        fn p_values_are_probabilities_and_symmetric(
            x in prop::collection::vec(-5.0f64..5.0, 2..30),
            shift in -2.0f64..2.0,
            noise in prop::collection::vec(-1.0f64..1.0, 30),
        ) {
            let y: Vec<f64> = x.iter().zip(&noise).map(|(a, e)| a + shift + e).collect();
            for (a, b) in [(wilcoxon_signed_rank(&x, &y).unwrap(), wilcoxon_signed_rank(&y, &x).unwrap()),
                           (mann_whitney_u(&x, &y).unwrap(), mann_whitney_u(&y, &x).unwrap()),
                           (welch_t_test(&x, &y).unwrap(), welch_t_test(&y, &x).unwrap())] {
                prop_assert!(a.p_value > 0.0 && a.p_value <= 1.0, "p = {}", a.p_value);
                prop_assert!((a.p_value - b.p_value).abs() <= 1e-12 * a.p_value.max(1e-300), "{} vs {}", a.p_value, b.p_value);
            }
        }
    }
}
