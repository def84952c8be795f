//! PI^BB hyper-parameters (Busch et al. Appendix 1: K = 8, Σ₀ = 5 I, λ = 0.9).

use serde::{Deserialize, Serialize};

use crate::covariance_decay::CovarianceDecay;
use crate::error::{Error, Result};

/// Configuration of a [`PiBB`](crate::PiBB) optimiser.
///
/// `Default` gives the paper's values: K = 8 samples per update, Σ₀ = 5 I, λ = 0.9
/// with Σ ← λΣ, eliteness h = 10 (dmpbbo's default; the paper does not state h).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PiBBConfig {
    /// K: number of samples θ_k per update (≥ 2).
    pub n_samples: usize,
    /// Initial covariance Σ₀ = `sigma0` · I. This is a *variance*, not a standard deviation
    /// (the paper's "Σ = 5 I"). Ignored by [`PiBB::with_covariance`](crate::PiBB::with_covariance).
    pub sigma0: f64,
    /// λ ∈ (0, 1]: exploration decay factor used by [`CovarianceDecay::Lambda`] and
    /// [`CovarianceDecay::LambdaSquared`].
    pub lambda: f64,
    /// h > 0: eliteness in Eq. 6, P_k = exp(−h (J_k − min J)/(max J − min J)).
    pub eliteness: f64,
    /// How Σ changes after each update.
    pub decay: CovarianceDecay,
    /// Seed of the ChaCha8 random number generator that draws the samples.
    pub seed: u64,
}

impl Default for PiBBConfig {
    fn default() -> Self {
        Self {
            n_samples: 8,
            sigma0: 5.0,
            lambda: 0.9,
            eliteness: 10.0,
            decay: CovarianceDecay::Lambda,
            seed: 0,
        }
    }
}

/// The most numbers one [`PiBB::ask`](crate::PiBB::ask) may hand out: K · dim θ ≤ 2^24
/// (128 MiB of f64). A configuration or a saved state asking for more is refused by `validate` /
/// the constructors / deserialisation instead of exhausting memory at the first `ask`.
pub const MAX_SAMPLE_VALUES: usize = 1 << 24;

fn invalid(field: &'static str, value: impl std::fmt::Display, reason: &'static str) -> Error {
    Error::InvalidConfig {
        field,
        value: value.to_string(),
        reason,
    }
}

impl PiBBConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if self.n_samples < 2 {
            return Err(invalid(
                "n_samples",
                self.n_samples,
                "PI^BB needs at least 2 samples per update",
            ));
        }
        if self.n_samples > MAX_SAMPLE_VALUES {
            return Err(invalid(
                "n_samples",
                self.n_samples,
                "must be ≤ 2^24 (pibb::config::MAX_SAMPLE_VALUES, with dim θ = 1)",
            ));
        }
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0) {
            return Err(invalid(
                "sigma0",
                self.sigma0,
                "must be finite and > 0 (it is the initial variance)",
            ));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0 && self.lambda <= 1.0) {
            return Err(invalid("lambda", self.lambda, "must be in (0, 1]"));
        }
        if !(self.eliteness.is_finite() && self.eliteness > 0.0) {
            return Err(invalid(
                "eliteness",
                self.eliteness,
                "must be finite and > 0",
            ));
        }
        self.decay.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_papers_values() {
        let c = PiBBConfig::default();
        assert_eq!(c.n_samples, 8);
        assert_eq!(c.sigma0, 5.0);
        assert_eq!(c.lambda, 0.9);
        assert_eq!(c.eliteness, 10.0);
        assert_eq!(c.decay, CovarianceDecay::Lambda);
        c.validate().unwrap();
    }

    fn field_of(c: PiBBConfig) -> &'static str {
        match c.validate() {
            Err(Error::InvalidConfig { field, .. }) => field,
            other => panic!("expected InvalidConfig, got {other:?}"),
        }
    }

    #[test]
    fn validate_names_the_bad_field() {
        let d = PiBBConfig::default;
        assert_eq!(
            field_of(PiBBConfig {
                n_samples: 1,
                ..d()
            }),
            "n_samples"
        );
        assert_eq!(
            field_of(PiBBConfig {
                n_samples: 0,
                ..d()
            }),
            "n_samples"
        );
        assert_eq!(
            field_of(PiBBConfig {
                n_samples: 1_000_000_000_000,
                ..d()
            }),
            "n_samples"
        );
        assert_eq!(field_of(PiBBConfig { sigma0: 0.0, ..d() }), "sigma0");
        assert_eq!(
            field_of(PiBBConfig {
                sigma0: f64::NAN,
                ..d()
            }),
            "sigma0"
        );
        assert_eq!(field_of(PiBBConfig { lambda: 1.5, ..d() }), "lambda");
        assert_eq!(field_of(PiBBConfig { lambda: 0.0, ..d() }), "lambda");
        assert_eq!(
            field_of(PiBBConfig {
                eliteness: -1.0,
                ..d()
            }),
            "eliteness"
        );
        assert_eq!(
            field_of(PiBBConfig {
                eliteness: f64::INFINITY,
                ..d()
            }),
            "eliteness"
        );
        let bad_decay = CovarianceDecay::RewardWeighted {
            floor: 1.0,
            ceiling: 0.5,
        };
        assert_eq!(
            field_of(PiBBConfig {
                decay: bad_decay,
                ..d()
            }),
            "decay.ceiling"
        );
    }

    #[test]
    fn serde_defaults_and_unknown_fields() {
        let c: PiBBConfig = serde_json::from_str(r#"{"n_samples": 10}"#).unwrap();
        assert_eq!(
            c,
            PiBBConfig {
                n_samples: 10,
                ..Default::default()
            }
        );
        assert!(serde_json::from_str::<PiBBConfig>(r#"{"n_sample": 10}"#).is_err());
        let c: PiBBConfig = serde_json::from_str(
            r#"{"decay": {"RewardWeighted": {"floor": 0.01, "ceiling": 5.0}}}"#,
        )
        .unwrap();
        assert_eq!(
            c.decay,
            CovarianceDecay::RewardWeighted {
                floor: 0.01,
                ceiling: 5.0
            }
        );
    }
}
