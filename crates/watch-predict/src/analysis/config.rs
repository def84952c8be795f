//! The analysis configuration: every number of the pre-registered analysis (its rules are in
//! [`analyse`](crate::analyse)'s docs), fixed before any data are seen.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The fewest resamples the bootstrap accepts (`legible_stats::bootstrap_ci`'s minimum).
const MIN_BOOTSTRAP: usize = 100;
/// The fewest random permutations (and sign patterns) of a Monte Carlo permutation test
/// (`legible_stats::sign_flip_test`'s minimum: p is then at least 1/101).
const MIN_PERMUTATIONS: usize = 100;
/// The most resamples of either kind (a guard against a typo costing hours).
const MAX_RESAMPLES: usize = 10_000_000;
/// The most points of the time grid.
const MAX_GRID: usize = 10_001;

/// How the answers are analysed. [`Default`] is the pre-registered analysis.
///
/// ```
/// use watch_predict::AnalysisConfig;
/// let cfg = AnalysisConfig { n_bootstrap: 500, ..Default::default() };
/// cfg.validate()?;
/// # Ok::<(), watch_predict::Error>(())
/// ```
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct AnalysisConfig {
    /// Master seed of every resampling (sign flips, label permutations, bootstrap).
    pub seed: u64,
    /// Random label permutations of the by-rollout test (and random sign flips of the
    /// by-participant test, where they are not enumerated exactly).
    pub n_permutations: usize,
    /// Bootstrap resamples of the Spearman intervals.
    pub n_bootstrap: usize,
    /// Confidence level of every interval.
    pub level: f64,
    /// Points of the normalised-time grid τ = t_press / T of the fraction-correct curves,
    /// evenly spaced over [0, 1] (ends included).
    pub time_grid_points: usize,
    /// The comparisons `a − b`, as pairs of algorithm names. A pair with an algorithm nobody
    /// analysed saw is skipped (and listed as skipped).
    pub comparisons: Vec<[String; 2]>,
    /// A participant with at least this many wrong catch trials is excluded (and listed).
    pub exclude_after_failed_catches: usize,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            n_permutations: 10_000,
            n_bootstrap: 2_000,
            level: 0.95,
            time_grid_points: 21,
            comparisons: vec![
                ["GLMM".into(), "VAE".into()],
                ["GLMM".into(), "G-VAE".into()],
            ],
            exclude_after_failed_catches: 2,
        }
    }
}

fn bad(field: &'static str, value: impl std::fmt::Display, reason: &str) -> Error {
    Error::AnalysisConfig {
        field,
        reason: format!("{value}: {reason}"),
    }
}

impl AnalysisConfig {
    /// Checks every field, naming the first bad one.
    ///
    /// # Errors
    /// [`Error::AnalysisConfig`] naming the field: fewer than 100 or more than 10⁷
    /// `n_permutations`, fewer than 100 or more than 10⁷ `n_bootstrap`, a `level` outside
    /// (0, 1), fewer than 2 or more than 10001 `time_grid_points`, a comparison of an algorithm
    /// with itself, with an empty name or listed twice (in either order), an
    /// `exclude_after_failed_catches` of 0 (everyone would be excluded).
    pub fn validate(&self) -> Result<()> {
        if !(MIN_PERMUTATIONS..=MAX_RESAMPLES).contains(&self.n_permutations) {
            return Err(bad(
                "n_permutations",
                self.n_permutations,
                "must lie in [100, 10000000]",
            ));
        }
        if !(MIN_BOOTSTRAP..=MAX_RESAMPLES).contains(&self.n_bootstrap) {
            return Err(bad(
                "n_bootstrap",
                self.n_bootstrap,
                "must lie in [100, 10000000]",
            ));
        }
        if !(self.level > 0.0 && self.level < 1.0) {
            return Err(bad(
                "level",
                self.level,
                "must lie strictly between 0 and 1",
            ));
        }
        if !(2..=MAX_GRID).contains(&self.time_grid_points) {
            return Err(bad(
                "time_grid_points",
                self.time_grid_points,
                "must lie in [2, 10001]",
            ));
        }
        for (i, [a, b]) in self.comparisons.iter().enumerate() {
            if a.trim().is_empty() || b.trim().is_empty() {
                return Err(bad(
                    "comparisons",
                    format!("{a:?} vs {b:?}"),
                    "an algorithm name is empty",
                ));
            }
            if a == b {
                return Err(bad(
                    "comparisons",
                    format!("{a:?} vs {b:?}"),
                    "compares an algorithm with itself",
                ));
            }
            let twice = self.comparisons[..i]
                .iter()
                .any(|[c, d]| (c == a && d == b) || (c == b && d == a));
            if twice {
                return Err(bad(
                    "comparisons",
                    format!("{a:?} vs {b:?}"),
                    "listed twice (it would count twice in the Holm family)",
                ));
            }
        }
        if self.exclude_after_failed_catches == 0 {
            return Err(bad(
                "exclude_after_failed_catches",
                0,
                "must be at least 1 (0 would exclude every participant)",
            ));
        }
        Ok(())
    }

    /// The normalised-time grid: `time_grid_points` values `i / (n − 1)`, from 0 to exactly 1.
    pub fn time_grid(&self) -> Vec<f64> {
        let last = self.time_grid_points.saturating_sub(1).max(1);
        (0..self.time_grid_points)
            .map(|i| i as f64 / last as f64)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_valid_and_bad_fields_are_named() {
        AnalysisConfig::default().validate().unwrap();
        let pair = |a: &str, b: &str| [a.to_string(), b.to_string()];
        let cases: Vec<(AnalysisConfig, &str)> = vec![
            (
                AnalysisConfig {
                    n_permutations: 10,
                    ..Default::default()
                },
                "n_permutations",
            ),
            (
                AnalysisConfig {
                    n_bootstrap: 99,
                    ..Default::default()
                },
                "n_bootstrap",
            ),
            (
                AnalysisConfig {
                    level: 1.0,
                    ..Default::default()
                },
                "level",
            ),
            (
                AnalysisConfig {
                    level: f64::NAN,
                    ..Default::default()
                },
                "level",
            ),
            (
                AnalysisConfig {
                    time_grid_points: 1,
                    ..Default::default()
                },
                "time_grid_points",
            ),
            (
                AnalysisConfig {
                    comparisons: vec![pair("GLMM", "GLMM")],
                    ..Default::default()
                },
                "comparisons",
            ),
            (
                AnalysisConfig {
                    comparisons: vec![pair("GLMM", "VAE"), pair("VAE", "GLMM")],
                    ..Default::default()
                },
                "comparisons",
            ),
            (
                AnalysisConfig {
                    comparisons: vec![pair("", "VAE")],
                    ..Default::default()
                },
                "comparisons",
            ),
            (
                AnalysisConfig {
                    exclude_after_failed_catches: 0,
                    ..Default::default()
                },
                "exclude_after_failed_catches",
            ),
        ];
        for (cfg, want) in cases {
            match cfg.validate() {
                Err(Error::AnalysisConfig { field, .. }) => assert_eq!(field, want),
                other => panic!("{want}: {other:?}"),
            }
        }
    }

    #[test]
    fn the_grid_runs_from_zero_to_exactly_one() {
        let g = AnalysisConfig::default().time_grid();
        assert_eq!(g.len(), 21);
        assert_eq!(g[0], 0.0);
        assert_eq!(g[20], 1.0);
        assert!((g[2] - 0.1).abs() < 1e-15);
        assert!(g.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn unknown_fields_are_refused_and_missing_ones_default() {
        let cfg: AnalysisConfig = serde_json::from_str(r#"{"seed": 3}"#).unwrap();
        assert_eq!(
            cfg,
            AnalysisConfig {
                seed: 3,
                ..Default::default()
            }
        );
        assert!(serde_json::from_str::<AnalysisConfig>(r#"{"n_perms": 3}"#).is_err());
    }
}
