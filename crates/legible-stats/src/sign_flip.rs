//! The paired (one-sample) permutation test by sign flips, two-sided, on the mean difference
//! (Fisher 1935; Good, *Permutation, Parametric and Bootstrap Tests of Hypotheses*, 2005, §3.6).
//!
//! Under the null hypothesis every difference is as likely to be positive as negative (the
//! differences are symmetric about 0), so flipping the signs of any subset gives an equally
//! likely sample. The p-value is the share of sign patterns whose mean is at least as far from 0
//! as the observed one. Callers pass one difference per independent unit, e.g. one per
//! participant (the participant's mean over trials), so that the test is clustered by participant.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_finite};

/// Up to this many differences all 2ⁿ sign patterns are enumerated (2¹⁶ = 65 536 patterns).
const MAX_EXACT: usize = 16;

/// The fewest random patterns [`sign_flip_test`] accepts (p is then at least 1/101).
const MIN_RESAMPLES: usize = 100;

/// Relative tolerance of "at least as extreme", in units of Σ |dᵢ|.
const TIE_TOLERANCE: f64 = 1e-12;

/// Result of [`sign_flip_test`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SignFlipResult {
    /// The observed mean difference.
    pub mean: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// Number of differences.
    pub n: usize,
    /// `true` when all 2ⁿ sign patterns were enumerated (n ≤ 16), `false` for random patterns.
    pub exact: bool,
    /// Sign patterns the p-value is over: 2ⁿ when `exact`, else the random patterns drawn.
    pub n_resamples: usize,
}

/// Two-sided sign-flip permutation test of the mean of `diffs` against 0.
///
/// * n ≤ 16: all 2ⁿ sign patterns are enumerated (the observed one included) and
///   p = #{|mean*| ≥ |mean|} / 2ⁿ, exactly; `rng` is not used.
/// * n > 16: `n_resamples` random patterns, and p = (1 + #{|mean*| ≥ |mean|}) / (1 + n_resamples)
///   (Phipson & Smyth 2010: the observed pattern counts once, so p is never 0). Pattern `r` flips
///   difference `i` when bit `i % 64` of the `i / 64`-th of its ⌈n/64⌉ `rng.next_u64()` words is
///   set; patterns are drawn in order, so the same seed gives the same bits.
///
/// Ties: flipped sums are compared with the observed sum S = Σ dᵢ, and a pattern counts as at
/// least as extreme when |S*| ≥ |S| − 1e-12 · Σ |dᵢ|. Sums equal in exact arithmetic but rounded
/// differently (0.1 + 0.2 against 0.3) are then ties, as they should be for data recorded to a
/// few decimals; the rounding error of a sum of n terms, ≈ n · 2.2e-16 · Σ |dᵢ|, stays below the
/// tolerance for n up to a few thousand. (scipy's `permutation_test` uses 1e-14 · |observed|.)
///
/// `n_resamples` must be at least 100 even where the enumeration ignores it, so that a call that
/// works for 12 participants also works for 20.
///
/// # Errors
/// Empty `diffs` ([`Error::Empty`]); a NaN or infinite difference ([`Error::NonFinite`]);
/// `n_resamples` < 100 ([`Error::InvalidValue`]).
///
/// ```
/// use rand::SeedableRng;
///
/// // one mean difference (GLMM − VAE legibility) per participant
/// let d = [0.12, 0.08, -0.02, 0.15, 0.09, 0.11, 0.04, 0.10];
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// let t = legible_stats::sign_flip_test(&d, 10_000, &mut rng)?;
/// assert!(t.exact && t.n_resamples == 256);
/// // as extreme: the observed signs, −0.02 flipped to +0.02, and the mirror images of both
/// assert_eq!(t.p_value, 4.0 / 256.0);
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn sign_flip_test<R: Rng + ?Sized>(
    diffs: &[f64],
    n_resamples: usize,
    rng: &mut R,
) -> Result<SignFlipResult> {
    if diffs.is_empty() {
        return Err(Error::Empty { what: "diffs" });
    }
    check_finite("diffs", diffs)?;
    if n_resamples < MIN_RESAMPLES {
        return Err(Error::InvalidValue {
            field: "n_resamples",
            value: n_resamples.to_string(),
            reason: "at least 100 random sign patterns are needed",
        });
    }
    let n = diffs.len();
    let sum = signed_sum(diffs, |_| false);
    let scale: f64 = diffs.iter().map(|d| d.abs()).sum();
    let threshold = sum.abs() - TIE_TOLERANCE * scale;
    let mean = sum / n as f64;
    if n <= MAX_EXACT {
        let patterns = 1u32 << n;
        let count = (0..patterns)
            .filter(|&mask| signed_sum(diffs, |i| mask >> i & 1 == 1).abs() >= threshold)
            .count();
        return Ok(SignFlipResult {
            mean,
            p_value: count as f64 / f64::from(patterns),
            n,
            exact: true,
            n_resamples: patterns as usize,
        });
    }
    let mut words = vec![0u64; n.div_ceil(64)];
    let mut count = 0usize;
    for _ in 0..n_resamples {
        for w in words.iter_mut() {
            *w = rng.next_u64();
        }
        let s = signed_sum(diffs, |i| words[i / 64] >> (i % 64) & 1 == 1);
        count += usize::from(s.abs() >= threshold);
    }
    Ok(SignFlipResult {
        mean,
        p_value: (1 + count) as f64 / (1 + n_resamples) as f64,
        n,
        exact: false,
        n_resamples,
    })
}

/// Σ ±dᵢ in index order, dᵢ negated where `flip(i)`.
fn signed_sum(d: &[f64], flip: impl Fn(usize) -> bool) -> f64 {
    d.iter()
        .enumerate()
        .fold(0.0, |s, (i, &v)| if flip(i) { s - v } else { s + v })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::{RngCore, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }

    /// reference: a brute-force enumeration in exact rational arithmetic (Python 3.12),
    /// `count` of 2ⁿ patterns; `naive` is the same count in floats with a plain `>=`:
    ///
    /// ```python
    /// from fractions import Fraction
    /// from itertools import product
    /// def brute(ds):
    ///     d = [Fraction(s) for s in ds]
    ///     obs = abs(sum(d))
    ///     count = sum(1 for sg in product([1, -1], repeat=len(d))
    ///                 if abs(sum(s * x for s, x in zip(sg, d))) >= obs)
    ///     return count, 2 ** len(d)
    /// # ['0.1', '0.2', '-0.3', '0.4', '0.5', '-0.1', '0.3', '0.2', '0.6', '-0.2', '0.1', '0.4'] -> 240 4096 (naive 228)
    /// # ['0.7', '-0.1', '0.2', '0.3', '0.1', '-0.4', '0.6', '0.2'] -> 48 256 (naive 36)
    /// # ['1.5', '-0.5', '2.0', '0.25', '1.0', '-1.25', '0.75', '3.0', '0.5', '-0.25', '1.75', '2.5',
    /// #  '-1.0', '0.5', '1.25', '0.75'] -> 1394 65536 (naive 1394)
    /// # ['0.3', '-0.3'] -> 4 4;  ['2.0'] -> 2 2
    /// ```
    #[test]
    fn exact_matches_brute_force_enumeration() {
        let cases: [(&[f64], u32, u32); 5] = [
            (
                &[
                    0.1, 0.2, -0.3, 0.4, 0.5, -0.1, 0.3, 0.2, 0.6, -0.2, 0.1, 0.4,
                ],
                240,
                4096,
            ),
            (&[0.7, -0.1, 0.2, 0.3, 0.1, -0.4, 0.6, 0.2], 48, 256),
            (
                &[
                    1.5, -0.5, 2.0, 0.25, 1.0, -1.25, 0.75, 3.0, 0.5, -0.25, 1.75, 2.5, -1.0, 0.5,
                    1.25, 0.75,
                ],
                1394,
                65536,
            ),
            (&[0.3, -0.3], 4, 4),
            (&[2.0], 2, 2),
        ];
        for (d, count, total) in cases {
            let t = sign_flip_test(d, 1000, &mut rng(0)).unwrap();
            assert!(t.exact);
            assert_eq!(t.n, d.len());
            assert_eq!(t.n_resamples, total as usize);
            assert_eq!(t.p_value, f64::from(count) / f64::from(total), "{d:?}");
            assert_eq!(t.mean, d.iter().sum::<f64>() / d.len() as f64);
        }
    }

    /// Regression for the tolerance: a plain float `>=` finds 228 of the 240 patterns that tie
    /// with the observed sum in exact arithmetic (data recorded to one decimal).
    #[test]
    fn decimal_ties_count_as_ties() {
        let d = [
            0.1, 0.2, -0.3, 0.4, 0.5, -0.1, 0.3, 0.2, 0.6, -0.2, 0.1, 0.4,
        ];
        let obs = signed_sum(&d, |_| false).abs();
        let naive = (0u32..1 << d.len())
            .filter(|&m| signed_sum(&d, |i| m >> i & 1 == 1).abs() >= obs)
            .count();
        assert_eq!(naive, 228);
        let t = sign_flip_test(&d, 1000, &mut rng(0)).unwrap();
        assert_eq!(t.p_value, 240.0 / 4096.0);
        // all differences zero: every pattern ties, p = 1
        let t = sign_flip_test(&[0.0; 5], 1000, &mut rng(0)).unwrap();
        assert_eq!((t.mean, t.p_value), (0.0, 1.0));
        let t = sign_flip_test(&[0.0; 20], 1000, &mut rng(0)).unwrap();
        assert_eq!((t.exact, t.p_value), (false, 1.0));
    }

    /// reference: scipy 1.17.1 (numpy 2.4.6); `n_resamples=np.inf` enumerates all 2ⁿ patterns:
    ///
    /// ```python
    /// import numpy as np
    /// from scipy import stats
    /// d16 = [float(v) for v in np.round(np.random.default_rng(3).normal(0.3, 1.0, 16), 3)]
    /// d20 = [float(v) for v in np.round(np.random.default_rng(9).normal(0.4, 1.0, 20), 3)]
    /// d40 = [float(v) for v in np.round(np.random.default_rng(3).normal(0.25, 1.0, 40), 3)]
    /// mean = lambda x, axis: np.mean(x, axis=axis)
    /// for d in (d16, d20):
    ///     r = stats.permutation_test((d,), mean, permutation_type='samples', n_resamples=np.inf, vectorized=True)
    ///     print(repr(r.pvalue), len(r.null_distribution), repr(stats.ttest_1samp(d, 0.0).pvalue))
    /// # d16: np.float64(0.8448486328125) 65536, t test 0.8376057288337081
    /// # d20: np.float64(0.03769874572753906) 1048576, t test 0.037613860078550526
    /// r = stats.permutation_test((d40,), mean, permutation_type='samples', n_resamples=1_000_000,
    ///                            vectorized=True, rng=np.random.default_rng(0))
    /// print(repr(r.pvalue), repr(stats.ttest_1samp(d40, 0.0).pvalue))
    /// # np.float64(0.27010372989627013) np.float64(0.2679409872540854)
    /// ```
    #[test]
    #[allow(clippy::approx_constant)] // -0.318 is a drawn difference, not −1/π
    fn exact_and_random_patterns_match_scipy_permutation_test() {
        let d16 = [
            2.341, -2.256, 0.718, -0.268, -0.153, 0.084, -1.72, 0.068, -0.565, 3.623, 0.526,
            -0.053, 0.019, -0.368, -0.755, -0.091,
        ];
        let t = sign_flip_test(&d16, 1000, &mut rng(0)).unwrap();
        assert!(t.exact);
        assert_eq!(t.p_value, 0.8448486328125);
        assert_abs_diff_eq!(t.mean, 0.07187500000000002, epsilon = 1e-15);

        // n = 20: random patterns against scipy's full enumeration. 50 000 patterns: the
        // standard error of p near 0.038 is √(p(1 − p)/50 000) ≈ 8.5e-4; allow 4 of them.
        let d20 = [
            -0.403, 0.643, -1.256, 1.056, 1.543, -0.053, 0.83, 0.651, 0.006, -0.462, -1.633, 1.81,
            0.352, 2.922, 1.226, 0.678, -0.257, 1.792, -0.106, 1.97,
        ];
        let t = sign_flip_test(&d20, 50_000, &mut rng(1)).unwrap();
        assert!(!t.exact);
        assert_eq!((t.n, t.n_resamples), (20, 50_000));
        assert_abs_diff_eq!(t.p_value, 0.03769874572753906, epsilon = 3.4e-3);
        assert_abs_diff_eq!(t.mean, 0.5654500000000001, epsilon = 1e-15);

        // n = 40: scipy's 10⁶ random patterns (se 4.4e-4) and ours (se 2e-3): within 0.01 of
        // each other, and of the t test's p (close for this near-normal sample: 0.2679).
        let d40 = [
            2.291, -2.306, 0.668, -0.318, -0.203, 0.034, -1.77, 0.018, -0.615, 3.573, 0.476,
            -0.103, -0.031, -0.418, -0.805, -0.141, 0.732, 0.011, 1.208, 0.05, 0.274, 1.796, 0.795,
            -0.255, 0.067, 0.791, 2.185, -0.02, 0.006, 1.252, -0.636, -0.042, 1.133, 0.83, 0.342,
            0.92, -2.578, 1.271, -0.71, -1.419,
        ];
        let t = sign_flip_test(&d40, 50_000, &mut rng(2)).unwrap();
        assert_abs_diff_eq!(t.p_value, 0.27010372989627013, epsilon = 0.01);
        assert_abs_diff_eq!(t.p_value, 0.2679409872540854, epsilon = 0.01);
    }

    #[test]
    fn same_seed_same_bits_and_exact_ignores_rng() {
        let d: Vec<f64> = (0..30).map(|i| (f64::from(i) * 0.37).sin() + 0.2).collect();
        let (a, b) = (
            sign_flip_test(&d, 5000, &mut rng(7)).unwrap(),
            sign_flip_test(&d, 5000, &mut rng(7)).unwrap(),
        );
        assert_eq!(a.p_value.to_bits(), b.p_value.to_bits());
        assert_eq!(a, b);
        let c = sign_flip_test(&d, 5000, &mut rng(8)).unwrap();
        assert_ne!(a.p_value, c.p_value);
        assert_eq!(a.p_value, PINNED_P);
        // n ≤ 16: the rng is left untouched
        let mut r = rng(3);
        sign_flip_test(&d[..16], 5000, &mut r).unwrap();
        assert_eq!(r.next_u64(), rng(3).next_u64());
        // more than 64 differences use several words per pattern
        let long: Vec<f64> = (0..130).map(|i| f64::from(i % 7) - 2.9).collect();
        let t = sign_flip_test(&long, 1000, &mut rng(4)).unwrap();
        assert!(t.p_value > 0.0 && t.p_value <= 1.0);
    }
    const PINNED_P: f64 = 0.028994201159768047; // 145 / 5001

    #[test]
    fn bad_inputs_are_typed_errors() {
        let mut r = rng(0);
        assert_eq!(
            sign_flip_test(&[], 1000, &mut r),
            Err(Error::Empty { what: "diffs" })
        );
        assert!(matches!(
            sign_flip_test(&[0.1, f64::NAN], 1000, &mut r),
            Err(Error::NonFinite {
                what: "diffs",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            sign_flip_test(&[0.1, f64::NEG_INFINITY], 1000, &mut r),
            Err(Error::NonFinite { index: 1, .. })
        ));
        for n in [3, 30] {
            assert!(matches!(
                sign_flip_test(&vec![0.5; n], 99, &mut r),
                Err(Error::InvalidValue {
                    field: "n_resamples",
                    ..
                })
            ));
        }
    }
}
