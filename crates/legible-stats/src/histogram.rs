//! Equal-width histograms, over the data's own range or a fixed one.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_finite};

/// One bin of a histogram: the values in `[lo, hi)` (the last bin also holds its `hi`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct HistogramBin {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Number of values in the bin.
    pub count: usize,
}

fn check(values: &[f64], bins: usize) -> Result<()> {
    if bins == 0 {
        return Err(Error::InvalidValue {
            field: "bins",
            value: "0".into(),
            reason: "must be >= 1",
        });
    }
    check_finite("values", values)
}

/// A histogram of `values` with `bins` equal-width bins spanning their range [min, max]
/// (width (max − min) / bins; 1 when all values are equal). Value v goes to bin
/// ⌊(v − min) / width⌋, the maximum to the last bin. The counts sum to `values.len()`.
///
/// Empty `values` give no bins (there is no range).
///
/// # Errors
/// `bins == 0`; a non-finite value.
///
/// ```
/// use legible_stats::histogram;
/// let h = histogram(&[0.0, 1.0, 2.0, 3.0, 10.0], 5)?;
/// assert_eq!(h.iter().map(|b| b.count).collect::<Vec<_>>(), [2, 2, 0, 0, 1]);
/// assert_eq!((h[1].lo, h[1].hi), (2.0, 4.0));
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn histogram(values: &[f64], bins: usize) -> Result<Vec<HistogramBin>> {
    check(values, bins)?;
    if values.is_empty() {
        return Ok(Vec::new());
    }
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0
    };
    let mut counts = vec![0usize; bins];
    for &v in values {
        counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
    }
    Ok(with_edges(counts, lo, width))
}

/// Bin `b` spans `[lo + b·width, lo + (b + 1)·width)`.
fn with_edges(counts: Vec<usize>, lo: f64, width: f64) -> Vec<HistogramBin> {
    counts
        .into_iter()
        .enumerate()
        .map(|(b, count)| HistogramBin {
            lo: lo + b as f64 * width,
            hi: lo + (b + 1) as f64 * width,
            count,
        })
        .collect()
}

/// A histogram of `values` with `bins` equal-width bins over the fixed range `[lo, hi]`: value v
/// goes to bin ⌊(v − lo) / (hi − lo) · bins⌋, clamped to the first and last bin (so values outside
/// the range are counted at its ends and the counts sum to `values.len()`).
///
/// The GLMM study bins normalised Eq. 8 legibility this way, 10 bins over [0, 1].
///
/// # Errors
/// `bins == 0`; a non-finite value; a range that is not finite with `lo < hi`.
///
/// ```
/// use legible_stats::histogram_in;
/// let h = histogram_in(&[0.0, 0.05, 0.5, 1.0, 1.2, -0.1], 10, [0.0, 1.0])?;
/// assert_eq!(h.iter().map(|b| b.count).collect::<Vec<_>>(), [3, 0, 0, 0, 0, 1, 0, 0, 0, 2]);
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn histogram_in(values: &[f64], bins: usize, [lo, hi]: [f64; 2]) -> Result<Vec<HistogramBin>> {
    check(values, bins)?;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(Error::InvalidValue {
            field: "range",
            value: format!("[{lo}, {hi}]"),
            reason: "must be finite with lo < hi",
        });
    }
    let span = hi - lo;
    let mut counts = vec![0usize; bins];
    for &v in values {
        let b = ((v - lo) / span * bins as f64).floor().max(0.0) as usize;
        counts[b.min(bins - 1)] += 1;
    }
    Ok(with_edges(counts, lo, span / bins as f64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The copy in the demonstrator this replaced, literally.
    fn demonstrator_original(values: &[f64], bins: usize) -> Vec<(f64, f64, usize)> {
        if values.is_empty() || bins == 0 {
            return Vec::new();
        }
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let width = if hi > lo {
            (hi - lo) / bins as f64
        } else {
            1.0
        };
        let mut counts = vec![0usize; bins];
        for &v in values {
            let b = (((v - lo) / width) as usize).min(bins - 1);
            counts[b] += 1;
        }
        counts
            .into_iter()
            .enumerate()
            .map(|(b, c)| (lo + b as f64 * width, lo + (b + 1) as f64 * width, c))
            .collect()
    }

    /// The inline 10-bin histogram of `glmm_study::demos` this replaced, literally.
    fn study_original(legibility: &[f64]) -> Vec<usize> {
        let mut hist = vec![0usize; 10];
        for &l in legibility {
            hist[((l * 10.0).floor().max(0.0) as usize).min(9)] += 1;
        }
        hist
    }

    #[test]
    fn edges_and_errors() {
        let h = histogram(&[0.0, 1.0, 2.0, 3.0, 10.0], 5).unwrap();
        assert_eq!(
            h.iter().map(|b| b.count).collect::<Vec<_>>(),
            [2, 2, 0, 0, 1]
        );
        assert_eq!((h[0].lo, h[4].hi), (0.0, 10.0));
        let flat = histogram(&[2.0, 2.0], 3).unwrap();
        assert_eq!(flat.iter().map(|b| b.count).collect::<Vec<_>>(), [2, 0, 0]);
        assert!(histogram(&[], 4).unwrap().is_empty());
        assert_eq!(histogram_in(&[], 4, [0.0, 1.0]).unwrap().len(), 4);
        assert!(matches!(
            histogram(&[1.0], 0),
            Err(Error::InvalidValue { field: "bins", .. })
        ));
        assert!(matches!(
            histogram(&[1.0, f64::NAN], 2),
            Err(Error::NonFinite {
                what: "values",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            histogram_in(&[1.0], 2, [1.0, 1.0]),
            Err(Error::InvalidValue { field: "range", .. })
        ));
    }

    proptest! {
        #[test]
        fn counts_sum_to_n(
            values in prop::collection::vec(-1e3f64..1e3, 0..200),
            bins in 1usize..40,
            lo in -2e3f64..0.0,
            span in 1e-3f64..4e3,
        ) {
            let n: usize = histogram(&values, bins).unwrap().iter().map(|b| b.count).sum();
            prop_assert_eq!(n, values.len());
            let h = histogram_in(&values, bins, [lo, lo + span]).unwrap();
            prop_assert_eq!(h.len(), bins);
            prop_assert_eq!(h.iter().map(|b| b.count).sum::<usize>(), values.len());
        }

        #[test]
        fn bit_identical_to_the_copies_it_replaced(
            values in prop::collection::vec(-0.3f64..1.3, 0..200),
            bins in 1usize..30,
        ) {
            let new: Vec<(u64, u64, usize)> = histogram(&values, bins)
                .unwrap()
                .iter()
                .map(|b| (b.lo.to_bits(), b.hi.to_bits(), b.count))
                .collect();
            let old: Vec<(u64, u64, usize)> = demonstrator_original(&values, bins)
                .into_iter()
                .map(|(lo, hi, c)| (lo.to_bits(), hi.to_bits(), c))
                .collect();
            prop_assert_eq!(new, old);
            let counts: Vec<usize> = histogram_in(&values, 10, [0.0, 1.0])
                .unwrap()
                .iter()
                .map(|b| b.count)
                .collect();
            prop_assert_eq!(counts, study_original(&values));
        }
    }

    #[test]
    fn unit_range_bins_like_the_study_at_the_edges() {
        // 0.3 / 0.1 = 2.999…96 but 0.3 · 10 = 3.000…04: the fixed range multiplies, as the study did
        let v = [0.3, 0.6, 0.7, 1.0, 0.0];
        let counts: Vec<usize> = histogram_in(&v, 10, [0.0, 1.0])
            .unwrap()
            .iter()
            .map(|b| b.count)
            .collect();
        assert_eq!(counts, study_original(&v));
    }
}
