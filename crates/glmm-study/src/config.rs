//! Study configuration and its two profiles.
//!
//! `StudyConfig::default()` holds the paper's values (§5: 280 demonstrations, 2000 epochs × 100
//! gradient steps per model, 100 rollouts per algorithm, T_p = 10, T_a = 1). The `default`
//! *profile* of the example is [`Profile::Default`]: the same pipeline with a training budget that
//! fits in ten minutes on a 2-core machine. [`Profile::Paper`] is `StudyConfig::default()`.
//!
//! The default profile departs from the paper in three documented ways (docs/GLMM_STUDY.md):
//! * Adam lr 1e-3 instead of 1e-4, and 200 epochs per VAE instead of 2000 (the time budget);
//! * checkpoint selection every 25 epochs on 20 evaluation rollouts;
//! * KL weight 0.001 with the reconstruction error summed over the window's 40 elements, instead
//!   of robomimic's KL weight 1 with the mean. With robomimic's setting the VAE here ignores its
//!   latent (KL ≈ 0.001 nats, proposals 2–3 mm apart), so GLMM has nothing to choose between and
//!   success falls to 6–46 %; the paper's premise is a VAE that proposes diverse sub-trajectories.
//!   `--profile paper` keeps robomimic's setting.

use std::path::PathBuf;

use glmm_models::Reconstruction;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Which budget to run.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// The ten-minute budget (the example's default).
    Default,
    /// The paper's budget: 2000 epochs × 100 steps for each model.
    Paper,
}

impl std::str::FromStr for Profile {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "default" => Ok(Profile::Default),
            "paper" => Ok(Profile::Paper),
            other => Err(Error::InvalidConfig {
                field: "profile".into(),
                reason: format!("unknown profile {other:?} (expected \"default\" or \"paper\")"),
            }),
        }
    }
}

/// Training budget and checkpoint selection of one model.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TrainingBudget {
    /// Number of epochs.
    pub epochs: usize,
    /// Gradient steps per epoch (robomimic: 100).
    pub steps_per_epoch: usize,
    /// Batch size (robomimic: 100).
    pub batch_size: usize,
    /// Evaluate every this many epochs (0 = only at the end); the best evaluated checkpoint is kept.
    pub eval_every_epochs: usize,
    /// Rollouts per evaluation (balanced commanded goals, on evaluation seeds disjoint from the
    /// study's test seeds).
    pub eval_rollouts: usize,
}

impl Default for TrainingBudget {
    fn default() -> Self {
        Self {
            epochs: 2000,
            steps_per_epoch: 100,
            batch_size: 100,
            eval_every_epochs: 50,
            eval_rollouts: 50,
        }
    }
}

impl TrainingBudget {
    /// Total gradient steps.
    pub fn total_steps(&self) -> usize {
        self.epochs * self.steps_per_epoch
    }

    fn validate(&self, name: &str) -> Result<()> {
        let bad = |f: &str, reason: String| {
            Err(Error::InvalidConfig {
                field: format!("{name}.{f}"),
                reason,
            })
        };
        if self.epochs == 0 {
            return bad("epochs", "must be ≥ 1".into());
        }
        if self.steps_per_epoch == 0 {
            return bad("steps_per_epoch", "must be ≥ 1".into());
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be ≥ 1".into());
        }
        if self.eval_every_epochs > 0 && self.eval_rollouts == 0 {
            return bad(
                "eval_rollouts",
                "must be ≥ 1 when eval_every_epochs > 0".into(),
            );
        }
        Ok(())
    }
}

/// Everything the GLMM two-block study needs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    /// Which profile these values came from (informational; recorded in the summary).
    pub profile: Profile,
    /// Master seed: demos, model initialisation, minibatches, rollout resets and policy sampling
    /// all derive from it.
    pub seed: u64,
    /// Number of demonstrations to generate (paper: 280). Ignored when `demos_path` is set.
    pub n_demos: usize,
    /// Load the demonstrations from this robomimic HDF5 file instead of generating them.
    pub demos_path: Option<PathBuf>,
    /// Latent dimension of the VAEs (robomimic: 14).
    pub latent_dim: usize,
    /// GMM prior modes (robomimic: 10).
    pub n_modes: usize,
    /// Prediction horizon T_p (paper: 10).
    pub prediction_horizon: usize,
    /// Action horizon T_a (paper: 1).
    pub action_horizon: usize,
    /// Adam learning rate (robomimic: 1e-4).
    pub learning_rate: f64,
    /// KL weight (robomimic: 1.0).
    pub kl_weight: f64,
    /// Reduction of the VAEs' reconstruction error (robomimic: mean over the window's elements;
    /// its `reconstruction_sum_across_elements = True` is `SumOverElements`).
    pub reconstruction: Reconstruction,
    /// Budget of the VAE (no goal conditioning; also GLMM's actor).
    pub vae: TrainingBudget,
    /// Budget of the goal-conditioned VAE.
    pub gvae: TrainingBudget,
    /// Budget of the legibility classifier.
    pub classifier: TrainingBudget,
    /// Test rollouts per algorithm (paper: 100), balanced over the commanded goals.
    pub n_rollouts: usize,
    /// Episode horizon in control steps (robomimic: 400).
    pub horizon: usize,
    /// GLMM proposals per step N.
    pub n_proposals: usize,
    /// The n-th-best GLMM variant (§7's outlier protection), 1-based (2 = the second best);
    /// 0 or 1 disables the variant.
    pub nth_best: usize,
    /// The OOD-filter GLMM variants: drop this fraction of the proposals the VAE finds least
    /// likely (by the prior density of the latent, and by the prior density of the re-encoded
    /// proposal) before the classifier chooses; 0 disables both variants.
    pub ood_drop_fraction: f64,
    /// Output directory.
    pub out_dir: PathBuf,
    /// No progress bars or printed tables.
    pub quiet: bool,
}

impl Default for StudyConfig {
    /// The paper's values.
    fn default() -> Self {
        Self {
            profile: Profile::Paper,
            seed: 0,
            n_demos: 280,
            demos_path: None,
            latent_dim: 14,
            n_modes: 10,
            prediction_horizon: 10,
            action_horizon: 1,
            learning_rate: 1e-4,
            kl_weight: 1.0,
            reconstruction: Reconstruction::MeanOverElements,
            vae: TrainingBudget::default(),
            gvae: TrainingBudget::default(),
            classifier: TrainingBudget::default(),
            n_rollouts: 100,
            horizon: 400,
            n_proposals: 64,
            nth_best: 2,
            ood_drop_fraction: 0.5,
            out_dir: PathBuf::from("results/glmm_two_blocks"),
            quiet: false,
        }
    }
}

impl StudyConfig {
    /// The configuration of a profile.
    pub fn for_profile(profile: Profile) -> Self {
        match profile {
            Profile::Paper => Self::default(),
            Profile::Default => {
                let quick = TrainingBudget {
                    epochs: 200,
                    steps_per_epoch: 100,
                    batch_size: 100,
                    eval_every_epochs: 25,
                    eval_rollouts: 20,
                };
                Self {
                    profile: Profile::Default,
                    vae: quick.clone(),
                    gvae: quick.clone(),
                    classifier: TrainingBudget {
                        epochs: 40,
                        eval_every_epochs: 0,
                        ..quick
                    },
                    learning_rate: 1e-3,
                    kl_weight: 1e-3,
                    reconstruction: Reconstruction::SumOverElements,
                    ..Self::default()
                }
            }
        }
    }

    /// Check every field; the error names the bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |f: &str, reason: String| {
            Err(Error::InvalidConfig {
                field: f.into(),
                reason,
            })
        };
        if self.demos_path.is_none() && self.n_demos < 2 {
            return bad(
                "n_demos",
                format!("{} < 2 (need both targets)", self.n_demos),
            );
        }
        if self.latent_dim == 0 {
            return bad("latent_dim", "must be ≥ 1".into());
        }
        if self.n_modes == 0 {
            return bad("n_modes", "must be ≥ 1".into());
        }
        if self.prediction_horizon == 0 {
            return bad("prediction_horizon", "must be ≥ 1".into());
        }
        if self.action_horizon == 0 || self.action_horizon > self.prediction_horizon {
            return bad(
                "action_horizon",
                format!(
                    "{} not in 1..={} (prediction_horizon)",
                    self.action_horizon, self.prediction_horizon
                ),
            );
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                format!("{} must be finite and > 0", self.learning_rate),
            );
        }
        if !(self.kl_weight.is_finite() && self.kl_weight >= 0.0) {
            return bad(
                "kl_weight",
                format!("{} must be finite and ≥ 0", self.kl_weight),
            );
        }
        self.vae.validate("vae")?;
        self.gvae.validate("gvae")?;
        self.classifier.validate("classifier")?;
        if self.n_rollouts < 2 {
            return bad(
                "n_rollouts",
                format!("{} < 2 (need both commanded goals)", self.n_rollouts),
            );
        }
        if self.horizon == 0 {
            return bad("horizon", "must be ≥ 1".into());
        }
        if self.n_proposals == 0 {
            return bad("n_proposals", "must be ≥ 1".into());
        }
        if self.nth_best > self.n_proposals {
            return bad(
                "nth_best",
                format!("{} > n_proposals {}", self.nth_best, self.n_proposals),
            );
        }
        if !(self.ood_drop_fraction.is_finite() && (0.0..1.0).contains(&self.ood_drop_fraction)) {
            return bad(
                "ood_drop_fraction",
                format!("{} not in [0, 1)", self.ood_drop_fraction),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_paper_and_both_profiles_validate() {
        let d = StudyConfig::default();
        assert_eq!(d.vae.total_steps(), 200_000);
        assert_eq!(d.n_demos, 280);
        assert_eq!(d.n_rollouts, 100);
        assert_eq!(StudyConfig::for_profile(Profile::Paper), d);
        d.validate().unwrap();
        assert_eq!(d.kl_weight, 1.0);
        assert_eq!(d.reconstruction, Reconstruction::MeanOverElements);
        let q = StudyConfig::for_profile(Profile::Default);
        q.validate().unwrap();
        assert_eq!(q.vae.total_steps(), 20_000);
        assert_eq!(q.kl_weight, 1e-3);
        assert_eq!(q.reconstruction, Reconstruction::SumOverElements);
    }

    #[test]
    fn bad_fields_are_named() {
        let c = StudyConfig {
            n_proposals: 0,
            ..Default::default()
        };
        match c.validate() {
            Err(Error::InvalidConfig { field, .. }) => assert_eq!(field, "n_proposals"),
            other => panic!("{other:?}"),
        }
        let c = StudyConfig {
            gvae: TrainingBudget {
                epochs: 0,
                ..Default::default()
            },
            ..Default::default()
        };
        match c.validate() {
            Err(Error::InvalidConfig { field, .. }) => assert_eq!(field, "gvae.epochs"),
            other => panic!("{other:?}"),
        }
        assert!("fast".parse::<Profile>().is_err());
        assert_eq!("paper".parse::<Profile>().unwrap(), Profile::Paper);
    }

    #[test]
    fn the_shipped_robomimic_loss_config_is_the_default_profile_with_robomimics_loss() {
        let c: StudyConfig =
            serde_json::from_str(include_str!("../../../configs/glmm_robomimic_loss.json"))
                .unwrap();
        c.validate().unwrap();
        let expected = StudyConfig {
            kl_weight: 1.0,
            reconstruction: Reconstruction::MeanOverElements,
            out_dir: c.out_dir.clone(),
            ..StudyConfig::for_profile(Profile::Default)
        };
        assert_eq!(c, expected);
    }

    #[test]
    fn serde_round_trip_and_unknown_fields_rejected() {
        let c = StudyConfig::for_profile(Profile::Default);
        let s = serde_json::to_string(&c).unwrap();
        let back: StudyConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c);
        assert!(serde_json::from_str::<StudyConfig>(r#"{"sed": 3}"#).is_err());
    }
}
