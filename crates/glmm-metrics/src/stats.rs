//! The statistics, which moved to the [`legible_stats`] crate; this module keeps every
//! `glmm_metrics::stats::…` path of before the move working for **one release**. New code uses
//! `legible_stats` directly.
//!
//! The types (`TestResult`, `BoxStats`, `MeanStd`, …) and [`special`] are re-exported as they
//! are, so values cross between the two paths freely. The functions are
//! thin wrappers that return glmm-metrics' [`crate::Result`] as before (the error
//! converted variant for variant, with the same message), so a caller whose error type wraps
//! [`crate::Error`] with `#[from]` keeps compiling; each computes exactly what the
//! `legible_stats` function of the same name does. (A plain `pub use legible_stats as stats;`
//! would change those functions' error type under such callers; once they accept
//! [`legible_stats::Error`] this module can become that one line.)

#[doc(no_inline)]
pub use legible_stats::{
    BoxStats, HistogramBin, LinearFit, MeanCi, MeanStd, PMethod, TestResult, special,
};

use crate::Result;

/// [`legible_stats::mean_std`] with glmm-metrics' error.
pub fn mean_std(x: &[f64], ddof: usize) -> Result<MeanStd> {
    Ok(legible_stats::mean_std(x, ddof)?)
}

/// [`legible_stats::box_stats`] with glmm-metrics' error.
pub fn box_stats(x: &[f64]) -> Result<BoxStats> {
    Ok(legible_stats::box_stats(x)?)
}

/// [`legible_stats::wilcoxon_signed_rank`] with glmm-metrics' error.
pub fn wilcoxon_signed_rank(x: &[f64], y: &[f64]) -> Result<TestResult> {
    Ok(legible_stats::wilcoxon_signed_rank(x, y)?)
}

/// [`legible_stats::mann_whitney_u`] with glmm-metrics' error.
pub fn mann_whitney_u(x: &[f64], y: &[f64]) -> Result<TestResult> {
    Ok(legible_stats::mann_whitney_u(x, y)?)
}

/// [`legible_stats::welch_t_test`] with glmm-metrics' error.
pub fn welch_t_test(x: &[f64], y: &[f64]) -> Result<TestResult> {
    Ok(legible_stats::welch_t_test(x, y)?)
}

/// [`legible_stats::pearson`] with glmm-metrics' error.
pub fn pearson(x: &[f64], y: &[f64]) -> Result<f64> {
    Ok(legible_stats::pearson(x, y)?)
}

/// [`legible_stats::linear_fit`] with glmm-metrics' error.
pub fn linear_fit(x: &[f64], y: &[f64]) -> Result<LinearFit> {
    Ok(legible_stats::linear_fit(x, y)?)
}

/// [`legible_stats::histogram`] with glmm-metrics' error.
pub fn histogram(values: &[f64], bins: usize) -> Result<Vec<HistogramBin>> {
    Ok(legible_stats::histogram(values, bins)?)
}

/// [`legible_stats::histogram_in`] with glmm-metrics' error.
pub fn histogram_in(values: &[f64], bins: usize, range: [f64; 2]) -> Result<Vec<HistogramBin>> {
    Ok(legible_stats::histogram_in(values, bins, range)?)
}

/// [`legible_stats::student_t_ppf`] with glmm-metrics' error.
pub fn student_t_ppf(p: f64, df: f64) -> Result<f64> {
    Ok(legible_stats::student_t_ppf(p, df)?)
}

/// [`legible_stats::mean_ci`] with glmm-metrics' error.
pub fn mean_ci(x: &[f64], level: f64) -> Result<MeanCi> {
    Ok(legible_stats::mean_ci(x, level)?)
}

/// [`legible_stats::holm_adjust`] with glmm-metrics' error.
pub fn holm_adjust(p: &[f64]) -> Result<Vec<f64>> {
    Ok(legible_stats::holm_adjust(p)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;

    /// Each wrapper gives the `legible_stats` value bit for bit, and its error as the
    /// glmm-metrics variant of the same name with the same message.
    #[test]
    fn wrappers_forward_values_and_errors() {
        let x = [4.1, 3.9, 4.4, 5.0, 4.75, 3.3];
        let y = [3.2, 3.6, 3.1, 4.3, 4.0, 3.35];
        assert_eq!(mean_std(&x, 1).ok(), legible_stats::mean_std(&x, 1).ok());
        assert_eq!(box_stats(&x).ok(), legible_stats::box_stats(&x).ok());
        assert_eq!(
            wilcoxon_signed_rank(&x, &y).ok(),
            legible_stats::wilcoxon_signed_rank(&x, &y).ok()
        );
        assert_eq!(
            mann_whitney_u(&x, &y).ok(),
            legible_stats::mann_whitney_u(&x, &y).ok()
        );
        assert_eq!(
            welch_t_test(&x, &y).ok(),
            legible_stats::welch_t_test(&x, &y).ok()
        );
        assert_eq!(pearson(&x, &y).ok(), legible_stats::pearson(&x, &y).ok());
        assert_eq!(
            linear_fit(&x, &y).ok(),
            legible_stats::linear_fit(&x, &y).ok()
        );
        assert_eq!(histogram(&x, 3).ok(), legible_stats::histogram(&x, 3).ok());
        assert_eq!(
            histogram_in(&x, 3, [3.0, 6.0]).ok(),
            legible_stats::histogram_in(&x, 3, [3.0, 6.0]).ok()
        );
        assert_eq!(
            student_t_ppf(0.975, 5.0).ok(),
            legible_stats::student_t_ppf(0.975, 5.0).ok()
        );
        assert_eq!(
            mean_ci(&x, 0.95).ok(),
            legible_stats::mean_ci(&x, 0.95).ok()
        );
        assert_eq!(
            holm_adjust(&[0.01, 0.04]).ok(),
            legible_stats::holm_adjust(&[0.01, 0.04]).ok()
        );

        let errors: [(Result<()>, legible_stats::Result<()>); 6] = [
            (
                mean_std(&[], 0).map(drop),
                legible_stats::mean_std(&[], 0).map(drop),
            ),
            (
                welch_t_test(&[1.0], &y).map(drop),
                legible_stats::welch_t_test(&[1.0], &y).map(drop),
            ),
            (
                pearson(&x, &[f64::NAN; 6]).map(drop),
                legible_stats::pearson(&x, &[f64::NAN; 6]).map(drop),
            ),
            (
                wilcoxon_signed_rank(&x, &y[..2]).map(drop),
                legible_stats::wilcoxon_signed_rank(&x, &y[..2]).map(drop),
            ),
            (
                mean_ci(&x, 1.5).map(drop),
                legible_stats::mean_ci(&x, 1.5).map(drop),
            ),
            (
                welch_t_test(&[1.0, 1.0], &[2.0, 2.0]).map(drop),
                legible_stats::welch_t_test(&[1.0, 1.0], &[2.0, 2.0]).map(drop),
            ),
        ];
        for (ours, theirs) in errors {
            let (ours, theirs) = (ours.unwrap_err(), theirs.unwrap_err());
            assert_eq!(ours.to_string(), theirs.to_string());
            assert!(!matches!(ours, Error::Stats(_)), "{ours:?}");
        }
        assert_eq!(mean_std(&[], 0), Err(Error::Empty { what: "x" }));
    }
}
