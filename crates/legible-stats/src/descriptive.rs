//! Mean ± standard deviation and box-plot statistics (matplotlib's `cbook.boxplot_stats` convention).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_finite};

/// Mean and standard deviation of a sample.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct MeanStd {
    /// Number of values.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// sqrt(Σ (x − mean)² / (n − ddof)).
    pub std: f64,
    /// The delta degrees of freedom used (numpy's `ddof`).
    pub ddof: usize,
}

/// Mean and standard deviation with `ddof` delta degrees of freedom: `ddof = 1` is the sample standard
/// deviation (what "μ ± σ" over subjects usually means; pandas' and R's default), `ddof = 0` the population
/// one (numpy's `np.std` default). Two-pass algorithm.
///
/// # Errors
/// Empty or non-finite input; `n <= ddof`.
pub fn mean_std(x: &[f64], ddof: usize) -> Result<MeanStd> {
    if x.is_empty() {
        return Err(Error::Empty { what: "x" });
    }
    check_finite("x", x)?;
    if x.len() <= ddof {
        return Err(Error::TooFew {
            what: "x",
            needed: ddof + 1,
            found: x.len(),
        });
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let ss: f64 = x.iter().map(|v| (v - mean).powi(2)).sum();
    Ok(MeanStd {
        n: x.len(),
        mean,
        std: (ss / (n - ddof as f64)).sqrt(),
        ddof,
    })
}

/// Box-plot statistics exactly as matplotlib's `boxplot` draws them (`whis = 1.5`, no bootstrapping).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct BoxStats {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// First quartile (25th percentile, numpy's default linear interpolation).
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// q3 − q1.
    pub iqr: f64,
    /// Lower whisker: the smallest value ≥ q1 − 1.5·IQR (q1 if that would lie above q1).
    pub whisker_low: f64,
    /// Upper whisker: the largest value ≤ q3 + 1.5·IQR (q3 if that would lie below q3).
    pub whisker_high: f64,
    /// Values beyond the whiskers, ascending.
    pub outliers: Vec<f64>,
}

/// numpy's `percentile(sorted, p)` with the default 'linear' method.
fn percentile_sorted(s: &[f64], p: f64) -> f64 {
    let h = (s.len() - 1) as f64 * p / 100.0;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(s.len() - 1);
    let t = h - lo as f64;
    // numpy's _lerp: a + (b − a) t, evaluated from the nearer end for t ≥ 0.5
    let (a, b) = (s[lo], s[hi]);
    if t >= 0.5 {
        b - (b - a) * (1.0 - t)
    } else {
        a + (b - a) * t
    }
}

/// Box-plot statistics of `x` (matplotlib's convention: quartiles by linear interpolation, whiskers at the
/// most extreme data within 1.5 IQR of the box, everything else an outlier).
///
/// # Errors
/// Empty or non-finite input.
pub fn box_stats(x: &[f64]) -> Result<BoxStats> {
    if x.is_empty() {
        return Err(Error::Empty { what: "x" });
    }
    check_finite("x", x)?;
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let q1 = percentile_sorted(&s, 25.0);
    let median = percentile_sorted(&s, 50.0);
    let q3 = percentile_sorted(&s, 75.0);
    let iqr = q3 - q1;
    let (loval, hival) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
    let whisker_high = match s.iter().rev().find(|&&v| v <= hival) {
        Some(&v) if v >= q3 => v,
        _ => q3,
    };
    let whisker_low = match s.iter().find(|&&v| v >= loval) {
        Some(&v) if v <= q1 => v,
        _ => q1,
    };
    let outliers = s
        .iter()
        .copied()
        .filter(|&v| v < whisker_low || v > whisker_high)
        .collect();
    let mean = s.iter().sum::<f64>() / s.len() as f64;
    Ok(BoxStats {
        n: s.len(),
        mean,
        q1,
        median,
        q3,
        iqr,
        whisker_low,
        whisker_high,
        outliers,
    })
}
