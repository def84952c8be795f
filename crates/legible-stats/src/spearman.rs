//! Spearman's rank correlation (scipy's `stats.spearmanr` statistic) and the average ranks it is
//! built on (scipy's `stats.rankdata(x)`, method `'average'`).

use super::rank::average_ranks;
use crate::correlation::pearson;
use crate::error::{Error, Result, check_finite};

/// Ranks of `x` in input order, 1-based, tied values sharing the average of the ranks they span
/// (scipy's `stats.rankdata(x)`): `[3, 1, 4, 1]` ranks as `[3, 1.5, 4, 1.5]`.
///
/// # Errors
/// Empty input ([`Error::Empty`]); a NaN or infinite value ([`Error::NonFinite`]).
///
/// ```
/// let r = legible_stats::ranks(&[3.0, 1.0, 4.0, 1.0, 5.0])?;
/// assert_eq!(r, [3.0, 1.5, 4.0, 1.5, 5.0]); // scipy.stats.rankdata
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn ranks(x: &[f64]) -> Result<Vec<f64>> {
    if x.is_empty() {
        return Err(Error::Empty { what: "x" });
    }
    check_finite("x", x)?;
    Ok(average_ranks(x).0)
}

/// Spearman's rank correlation ρ of the pairs `(x[i], y[i])`: [`pearson`]'s r of [`ranks`]`(x)`
/// and [`ranks`]`(y)` (ties get average ranks), as `scipy.stats.spearmanr(x, y).statistic`.
///
/// # Errors
/// Lengths differ ([`Error::LengthMismatch`]); fewer than 3 pairs ([`Error::TooFew`], as
/// [`pearson`]); non-finite values ([`Error::NonFinite`]); a sample whose values are all equal
/// ([`Error::Degenerate`]: its ranks have zero variance and ρ is undefined; scipy returns NaN).
///
/// ```
/// let rho = legible_stats::spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[5.0, 6.0, 7.0, 8.0, 7.0])?;
/// assert!((rho - 0.8207826816681233).abs() < 1e-14); // scipy.stats.spearmanr
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn spearman(x: &[f64], y: &[f64]) -> Result<f64> {
    // the checks `pearson` makes, in its order, before ranking (ranks of NaN mean nothing)
    if y.len() != x.len() {
        return Err(Error::LengthMismatch {
            what: "y",
            expected: x.len(),
            found: y.len(),
        });
    }
    if x.len() < 3 {
        return Err(Error::TooFew {
            what: "x",
            needed: 3,
            found: x.len(),
        });
    }
    check_finite("x", x)?;
    check_finite("y", y)?;
    let (rx, ry) = (average_ranks(x).0, average_ranks(y).0);
    pearson(&rx, &ry).map_err(|e| match e {
        Error::Degenerate { reason, .. } => Error::Degenerate {
            what: "Spearman's rho",
            reason: format!("{reason} (all its values are equal)"),
        },
        other => other,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// reference: scipy 1.17.1 (numpy 2.4.6),
    ///
    /// ```python
    /// from scipy import stats
    /// x = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0, 3.0, 5.0]
    /// y = [2.7, 1.8, 2.8, 1.8, 2.8, 4.5, 9.0, 4.5, 2.3, 5.3, 6.0]
    /// print(repr(stats.rankdata(x)), repr(stats.rankdata(y)))
    /// # array([ 4.5,  1.5,  6. ,  1.5,  8. , 11. ,  3. , 10. ,  8. ,  4.5,  8. ])
    /// # array([ 4. ,  1.5,  5.5,  1.5,  5.5,  7.5, 11. ,  7.5,  3. ,  9. , 10. ])
    /// print(repr(stats.spearmanr(x, y).statistic))                    # np.float64(0.35731724068593146)
    /// print(repr(stats.spearmanr([1.0, 2.0, 3.0, 4.0, 5.0], [5.0, 6.0, 7.0, 8.0, 7.0]).statistic))
    /// # np.float64(0.8207826816681233)
    /// print(repr(stats.spearmanr([0.2, 0.2, 0.2, 0.5], [1.0, 2.0, 3.0, 4.0]).statistic))
    /// # np.float64(0.7745966692414834)
    /// print(repr(stats.rankdata([2.0, 2.0, 2.0])))                    # array([2., 2., 2.])
    /// ```
    #[test]
    fn matches_scipy_with_ties() {
        let x = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0, 3.0, 5.0];
        let y = [2.7, 1.8, 2.8, 1.8, 2.8, 4.5, 9.0, 4.5, 2.3, 5.3, 6.0];
        assert_eq!(
            ranks(&x).unwrap(),
            [4.5, 1.5, 6.0, 1.5, 8.0, 11.0, 3.0, 10.0, 8.0, 4.5, 8.0]
        );
        assert_eq!(
            ranks(&y).unwrap(),
            [4.0, 1.5, 5.5, 1.5, 5.5, 7.5, 11.0, 7.5, 3.0, 9.0, 10.0]
        );
        assert_eq!(ranks(&[2.0, 2.0, 2.0]).unwrap(), [2.0, 2.0, 2.0]);
        assert_eq!(ranks(&[7.0]).unwrap(), [1.0]);
        let cases: [(&[f64], &[f64], f64); 3] = [
            (&x, &y, 0.35731724068593146),
            (
                &[1.0, 2.0, 3.0, 4.0, 5.0],
                &[5.0, 6.0, 7.0, 8.0, 7.0],
                0.8207826816681233,
            ),
            (
                &[0.2, 0.2, 0.2, 0.5],
                &[1.0, 2.0, 3.0, 4.0],
                0.7745966692414834,
            ),
        ];
        for (x, y, want) in cases {
            assert_relative_eq!(spearman(x, y).unwrap(), want, max_relative = 1e-13);
        }
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert_eq!(ranks(&[]), Err(Error::Empty { what: "x" }));
        assert!(matches!(
            ranks(&[1.0, f64::NAN]),
            Err(Error::NonFinite {
                what: "x",
                index: 1,
                ..
            })
        ));
        // constant input: scipy returns NaN (with a warning), we say which sample
        assert!(matches!(
            spearman(&[1.0, 2.0, 3.0], &[4.0, 4.0, 4.0]),
            Err(Error::Degenerate { what: "Spearman's rho", reason }) if reason.starts_with("y has zero variance")
        ));
        assert!(matches!(
            spearman(&[5.0, 5.0, 5.0, 5.0], &[1.0, 2.0, 3.0, 4.0]),
            Err(Error::Degenerate { what: "Spearman's rho", reason }) if reason.starts_with("x has zero variance")
        ));
        assert_eq!(
            spearman(&[1.0, 2.0, 3.0], &[1.0, 2.0]),
            Err(Error::LengthMismatch {
                what: "y",
                expected: 3,
                found: 2
            })
        );
        assert_eq!(
            spearman(&[1.0, 2.0], &[1.0, 2.0]),
            Err(Error::TooFew {
                what: "x",
                needed: 3,
                found: 2
            })
        );
        assert!(matches!(
            spearman(&[1.0, 2.0, 3.0], &[1.0, f64::INFINITY, 2.0]),
            Err(Error::NonFinite {
                what: "y",
                index: 1,
                ..
            })
        ));
    }

    proptest! {
        #[test]
        fn rank_invariants(
            xy in prop::collection::vec((-5.0f64..5.0, -5.0f64..5.0), 3..40),
        ) {
            let (x, y): (Vec<f64>, Vec<f64>) = xy.into_iter().unzip();
            let r = ranks(&x).unwrap();
            // ranks always sum to n(n + 1)/2, ties or not
            let n = x.len() as f64;
            prop_assert_eq!(r.iter().sum::<f64>(), n * (n + 1.0) / 2.0);
            let Ok(rho) = spearman(&x, &y) else { return Ok(()) };
            prop_assert!((-1.0..=1.0).contains(&rho));
            prop_assert!((spearman(&y, &x).unwrap() - rho).abs() <= 1e-12);
            let neg: Vec<f64> = y.iter().map(|v| -v).collect();
            prop_assert!((spearman(&x, &neg).unwrap() + rho).abs() <= 1e-12);
            // a strictly increasing transform keeps every rank, so ρ exactly
            let cubed: Vec<f64> = x.iter().map(|v| v.powi(3)).collect();
            prop_assert_eq!(spearman(&cubed, &y).unwrap().to_bits(), rho.to_bits());
        }
    }
}
