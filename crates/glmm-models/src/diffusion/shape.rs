//! What a denoiser and the noise-aware classifier that guides it must share: the window they
//! model (observation width, action width, T_p, number of goals) and the space it lives in (the
//! noise schedule whose steps the guidance gradient is taken at, the action scaling it is taken
//! in). [`DenoiserConfig::shape`](super::DenoiserConfig::shape) and
//! [`NoiseAwareClassifierConfig::shape`](super::NoiseAwareClassifierConfig::shape) return it;
//! [`DiffusionShape::validate_as`] checks it for both configs and [`DiffusionShape::check_agrees`]
//! is the one check that a guide fits its denoiser, field by field, when a
//! [`DiffusionPolicy`](super::DiffusionPolicy) is built.
//!
//! The fields stay flat in both configs (their JSON, stored in checkpoints and in the GLMM
//! study's `config.json` and `fingerprint.json`, is unchanged); the network's own fields (hidden
//! widths, step-embedding width, `p_uncond`) are not part of the shape and may differ.

use serde::Serialize;

use super::action_scaling::ActionScaling;
use super::noise_schedule::NoiseScheduleConfig;
use crate::error::{Error, Result, invalid_config};

/// The fields a denoiser and its guide must agree on (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct DiffusionShape {
    /// Observation width (one time step).
    pub obs_dim: usize,
    /// Observations the model is conditioned on, `s_{t−To+1} … s_t` (1 for the MLP models,
    /// 2 for the U-Net's defaults).
    pub obs_horizon: usize,
    /// Action width.
    pub action_dim: usize,
    /// Window length T_p.
    pub horizon: usize,
    /// Number of goals.
    pub n_goals: usize,
    /// The noise schedule.
    pub schedule: NoiseScheduleConfig,
    /// Min–max action scaling (none: raw actions).
    pub action_scaling: Option<ActionScaling>,
}

impl DiffusionShape {
    /// Flattened window width (horizon × action_dim).
    pub fn window_dim(&self) -> usize {
        self.horizon * self.action_dim
    }

    /// Checks every field; errors name `{model}.{field}`.
    pub fn validate_as(&self, model: &str) -> Result<()> {
        for (f, v) in [
            ("obs_dim", self.obs_dim),
            ("obs_horizon", self.obs_horizon),
            ("action_dim", self.action_dim),
            ("horizon", self.horizon),
        ] {
            if v == 0 {
                return Err(invalid_config(format!("{model}.{f}"), "must be ≥ 1"));
            }
        }
        if self.n_goals < 2 {
            return Err(invalid_config(format!("{model}.n_goals"), "must be ≥ 2"));
        }
        if let Some(a) = &self.action_scaling {
            a.validate_as(&format!("{model}.action_scaling"), self.action_dim)?;
        }
        self.schedule.validate_as(&format!("{model}.schedule."))
    }

    /// `Ok` if `other`, the shape of the model `model` (e.g. `noise_aware_classifier`), equals
    /// this one (the denoiser's); else [`Error::ShapeMismatch`] naming the first differing field
    /// (`{model}.{field}`, in declaration order) with both values.
    pub fn check_agrees(&self, model: &str, other: &DiffusionShape) -> Result<()> {
        let mismatch = |field: &str, expected: String, found: String| {
            Err(Error::ShapeMismatch {
                field: format!("{model}.{field}"),
                expected,
                found,
            })
        };
        for (f, mine, theirs) in [
            ("obs_dim", self.obs_dim, other.obs_dim),
            ("obs_horizon", self.obs_horizon, other.obs_horizon),
            ("action_dim", self.action_dim, other.action_dim),
            ("horizon", self.horizon, other.horizon),
            ("n_goals", self.n_goals, other.n_goals),
        ] {
            if mine != theirs {
                return mismatch(f, mine.to_string(), theirs.to_string());
            }
        }
        if self.schedule != other.schedule {
            return mismatch("schedule", json(&self.schedule), json(&other.schedule));
        }
        if self.action_scaling != other.action_scaling {
            return mismatch(
                "action_scaling",
                json(&self.action_scaling),
                json(&other.action_scaling),
            );
        }
        Ok(())
    }
}

/// A config value as the JSON it is written as.
fn json(v: &impl Serialize) -> String {
    serde_json::to_string(v).unwrap_or_else(|e| format!("<unserialisable: {e}>"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DenoiserConfig, NoiseAwareClassifierConfig};

    #[test]
    fn default_configs_share_a_shape_and_a_difference_is_named_with_both_values() {
        let d = DenoiserConfig::default().shape();
        assert_eq!(d, NoiseAwareClassifierConfig::default().shape());
        d.check_agrees("noise_aware_classifier", &d).unwrap();
        let other = DiffusionShape {
            horizon: 8,
            schedule: NoiseScheduleConfig {
                steps: 20,
                ..Default::default()
            },
            ..d.clone()
        };
        match d.check_agrees("noise_aware_classifier", &other) {
            Err(Error::ShapeMismatch {
                field,
                expected,
                found,
            }) => assert_eq!(
                (field.as_str(), expected.as_str(), found.as_str()),
                ("noise_aware_classifier.horizon", "10", "8")
            ),
            e => panic!("expected ShapeMismatch, got {e:?}"),
        }
        let schedule_only = DiffusionShape {
            horizon: 10,
            ..other
        };
        match d.check_agrees("g", &schedule_only) {
            Err(Error::ShapeMismatch {
                field,
                expected,
                found,
            }) => {
                assert_eq!(field, "g.schedule");
                assert!(expected.contains("\"steps\":100"), "{expected}");
                assert!(found.contains("\"steps\":20"), "{found}");
            }
            e => panic!("expected ShapeMismatch, got {e:?}"),
        }
    }
}
