//! Do the study's metrics rank the rollouts as people do? Spearman's ρ of the per-rollout human
//! score with the normalised Eq. 8 score and with Dragan's posterior legibility, each with a
//! percentile bootstrap interval over rollouts.

use legible_stats::{BootstrapCi, bootstrap_ci, spearman};
use serde::{Deserialize, Serialize};

use crate::error::Result;

use super::comparisons::{Stream, rng};
use super::config::AnalysisConfig;
use super::scores::RolloutScore;

/// A legibility metric of the study.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Metric {
    /// The normalised Eq. 8 score ([`crate::Stimulus::eq8`]).
    Eq8,
    /// Dragan's posterior legibility ([`crate::Stimulus::posterior`]).
    Posterior,
}

impl Metric {
    /// Both metrics, in the summary's order.
    pub const ALL: [Metric; 2] = [Metric::Eq8, Metric::Posterior];

    /// The metric's name in the tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            Metric::Eq8 => "Eq. 8 (normalised)",
            Metric::Posterior => "Dragan posterior",
        }
    }

    /// The metric's value of rollout `r`.
    pub fn of(self, r: &RolloutScore) -> f64 {
        match self {
            Metric::Eq8 => r.eq8,
            Metric::Posterior => r.posterior,
        }
    }
}

/// Spearman's ρ of the human score with one metric over the shown rollouts.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct MetricAgreement {
    /// The metric.
    pub metric: Metric,
    /// Rollouts the correlation is over (every shown rollout, all algorithms pooled).
    pub rollouts: usize,
    /// ρ with its percentile bootstrap interval over rollouts (resamples on which ρ is undefined,
    /// a constant vector, are skipped and counted in `n_degenerate`); `None` when ρ is undefined
    /// on the rollouts themselves (see `undefined`).
    pub spearman: Option<BootstrapCi>,
    /// Why ρ is undefined (fewer than three rollouts, or a constant human score or metric).
    pub undefined: Option<String>,
}

/// ρ of the human score with each metric, bootstrap over rollouts.
pub(crate) fn agreement(
    rollouts: &[RolloutScore],
    cfg: &AnalysisConfig,
) -> Result<Vec<MetricAgreement>> {
    let human: Vec<f64> = rollouts.iter().map(|r| r.human_score).collect();
    let mut out = Vec::new();
    for (k, metric) in Metric::ALL.into_iter().enumerate() {
        let m: Vec<f64> = rollouts.iter().map(|r| metric.of(r)).collect();
        let (spearman_ci, undefined) = match spearman(&human, &m) {
            Err(e) => (None, Some(e.to_string())),
            Ok(_) => {
                let mut hs = Vec::with_capacity(human.len());
                let mut ms = Vec::with_capacity(human.len());
                let ci = bootstrap_ci(
                    rollouts.len(),
                    |units| {
                        hs.clear();
                        ms.clear();
                        hs.extend(units.iter().map(|&u| human[u]));
                        ms.extend(units.iter().map(|&u| m[u]));
                        spearman(&hs, &ms).ok()
                    },
                    cfg.n_bootstrap,
                    cfg.level,
                    &mut rng(cfg.seed, Stream::Bootstrap, k as u64, 0),
                )?;
                (Some(ci), None)
            }
        };
        out.push(MetricAgreement {
            metric,
            rollouts: rollouts.len(),
            spearman: spearman_ci,
            undefined,
        });
    }
    Ok(out)
}
