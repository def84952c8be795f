//! The out-of-distribution filter of the GLMM proposals (beyond the paper, its §7).

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config};

/// Out-of-distribution filter applied to the N proposals before ranking.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum OodFilter {
    /// Keep every proposal (the paper).
    #[default]
    None,
    /// Keep proposals whose latent has prior log-density log p(z | s) at or above the given
    /// empirical quantile (in [0, 1)) of the batch (e.g. 0.25 drops the least likely quarter).
    LatentDensityQuantile {
        /// Quantile in [0, 1).
        quantile: f64,
    },
    /// Keep proposals with log p(z | s) ≥ `min_log_density`.
    LatentDensityMin {
        /// Absolute threshold (nats).
        min_log_density: f64,
    },
    /// Re-encode each decoded proposal with the VAE encoder, q(z | τ, s), and keep those whose
    /// posterior mean μ(τ) has prior log-density at or above the given batch quantile: a
    /// reconstruction-based "does the VAE recognise this window" score.
    ReencodedDensityQuantile {
        /// Quantile in [0, 1).
        quantile: f64,
    },
}

impl OodFilter {
    pub(crate) fn validate(&self) -> Result<()> {
        match *self {
            OodFilter::LatentDensityQuantile { quantile }
            | OodFilter::ReencodedDensityQuantile { quantile } => {
                if !(0.0..1.0).contains(&quantile) {
                    return Err(invalid_config(
                        "glmm.ood_filter.quantile",
                        format!("must be in [0, 1), got {quantile}"),
                    ));
                }
            }
            OodFilter::LatentDensityMin { min_log_density } => {
                if min_log_density.is_nan() {
                    return Err(invalid_config("glmm.ood_filter.min_log_density", "NaN"));
                }
            }
            OodFilter::None => {}
        }
        Ok(())
    }
}

/// Which proposals survive `filter` given their OOD scores. Always keeps at least one (the
/// highest-scoring) proposal.
pub(crate) fn filter(filter: &OodFilter, ood: &[f64], n: usize) -> Vec<bool> {
    let threshold = match *filter {
        OodFilter::None => return vec![true; n],
        OodFilter::LatentDensityQuantile { quantile }
        | OodFilter::ReencodedDensityQuantile { quantile } => {
            let mut sorted = ood.to_vec();
            sorted.sort_by(f64::total_cmp);
            let idx = ((quantile * n as f64).floor() as usize).min(n - 1);
            sorted[idx]
        }
        OodFilter::LatentDensityMin { min_log_density } => min_log_density,
    };
    let mut kept: Vec<bool> = ood.iter().map(|&d| d >= threshold).collect();
    if !kept.iter().any(|&k| k) {
        let best = (0..n)
            .max_by(|&a, &b| ood[a].total_cmp(&ood[b]))
            .unwrap_or(0);
        kept[best] = true;
    }
    kept
}
