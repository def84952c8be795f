//! Pearson's product-moment correlation (scipy's `stats.pearsonr` statistic).

use crate::error::{Error, Result, check_finite};

/// Pearson's correlation coefficient r of the pairs `(x[i], y[i])`:
/// Σ (x − x̄)(y − ȳ) / √(Σ (x − x̄)² Σ (y − ȳ)²), two-pass.
///
/// The GLMM study uses it for r(episode length, Eq. 8 legibility) over successful rollouts.
///
/// # Errors
/// Lengths differ ([`Error::LengthMismatch`]); fewer than 3 pairs ([`Error::TooFew`]: with 2 the
/// coefficient is ±1 whatever the data); non-finite values; a sample with zero variance
/// ([`Error::Degenerate`]: r is undefined; scipy returns NaN).
///
/// ```
/// let r = legible_stats::pearson(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.0, 5.0, 9.0])?;
/// assert!((r - 0.9647638212377322).abs() < 1e-15); // scipy.stats.pearsonr
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn pearson(x: &[f64], y: &[f64]) -> Result<f64> {
    if y.len() != x.len() {
        return Err(Error::LengthMismatch {
            what: "y",
            expected: x.len(),
            found: y.len(),
        });
    }
    let n = x.len();
    if n < 3 {
        return Err(Error::TooFew {
            what: "x",
            needed: 3,
            found: n,
        });
    }
    check_finite("x", x)?;
    check_finite("y", y)?;
    let (mx, my) = (
        x.iter().sum::<f64>() / n as f64,
        y.iter().sum::<f64>() / n as f64,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (a, b) = (a - mx, b - my);
        sxy += a * b;
        sxx += a * a;
        syy += b * b;
    }
    if sxx > 0.0 && syy > 0.0 {
        Ok(sxy / (sxx * syy).sqrt())
    } else {
        Err(Error::Degenerate {
            what: "Pearson's r",
            reason: format!("{} has zero variance", if sxx > 0.0 { "y" } else { "x" }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// The reference values were printed by scipy 1.17.1 (numpy 2.4.6):
    ///
    /// ```python
    /// from scipy import stats
    /// x = [412.0, 388.0, 395.0, 430.0, 401.0, 377.0, 420.0, 399.0]
    /// y = [0.61, 0.52, 0.58, 0.71, 0.55, 0.49, 0.66, 0.60]
    /// print(repr(stats.pearsonr(x, y).statistic))                                  # np.float64(0.962269175957894)
    /// print(repr(stats.pearsonr([1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 5.0, 9.0]).statistic))  # np.float64(0.9647638212377322)
    /// ```
    #[test]
    fn matches_scipy() {
        let x = [412.0, 388.0, 395.0, 430.0, 401.0, 377.0, 420.0, 399.0];
        let y = [0.61, 0.52, 0.58, 0.71, 0.55, 0.49, 0.66, 0.60];
        assert_relative_eq!(
            pearson(&x, &y).unwrap(),
            0.962269175957894,
            max_relative = 1e-13
        );
        let r = pearson(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.0, 5.0, 9.0]).unwrap();
        assert_relative_eq!(r, 0.9647638212377322, max_relative = 1e-13);
        assert_relative_eq!(pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap(), -1.0);
    }

    /// The copy this replaced (`glmm_study::diagnostics::pearson`), literally.
    fn original(x: &[f64], y: &[f64]) -> Option<f64> {
        let n = x.len().min(y.len());
        if n < 3 {
            return None;
        }
        let (mx, my) = (
            x[..n].iter().sum::<f64>() / n as f64,
            y[..n].iter().sum::<f64>() / n as f64,
        );
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (a, b) = (x[i] - mx, y[i] - my);
            sxy += a * b;
            sxx += a * a;
            syy += b * b;
        }
        (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
    }

    proptest::proptest! {
        #[test]
        fn bit_identical_to_the_study_copy_it_replaced(
            xy in proptest::collection::vec((-1e3f64..1e3, -1.0f64..1.0), 0..40),
        ) {
            let (x, y): (Vec<f64>, Vec<f64>) = xy.into_iter().unzip();
            let new = pearson(&x, &y).ok().map(f64::to_bits);
            proptest::prop_assert_eq!(new, original(&x, &y).map(f64::to_bits));
        }
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert!(matches!(
            pearson(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]),
            Err(Error::Degenerate { .. })
        ));
        assert_eq!(
            pearson(&[1.0, 2.0], &[1.0, 2.0]),
            Err(Error::TooFew {
                what: "x",
                needed: 3,
                found: 2
            })
        );
        assert_eq!(
            pearson(&[1.0, 2.0, 3.0], &[1.0, 2.0]),
            Err(Error::LengthMismatch {
                what: "y",
                expected: 3,
                found: 2
            })
        );
        assert!(matches!(
            pearson(&[1.0, 2.0, 3.0], &[1.0, f64::NAN, 2.0]),
            Err(Error::NonFinite {
                what: "y",
                index: 1,
                ..
            })
        ));
    }
}
