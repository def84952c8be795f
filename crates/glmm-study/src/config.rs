//! Study configuration and its two profiles.
//!
//! `StudyConfig::default()` holds the paper's values (§5: 280 demonstrations, 2000 epochs × 100
//! gradient steps per model, 100 rollouts per algorithm, T_p = 10, T_a = 1). The `default`
//! *profile* of the example is [`Profile::Default`]: the same pipeline with a training budget that
//! fits in ten minutes on a 2-core machine. [`Profile::Paper`] is `StudyConfig::default()`.
//!
//! The configuration composes the library's own configurations instead of repeating their
//! fields: `vae_model` is the [`VaeConfig`] of both VAEs (its `horizon` is the study's prediction
//! horizon T_p; the study adds the goal one-hot for the G-VAE), and each model's
//! [`ModelTraining`] holds a [`TrainConfig`] (with the Adam settings inside) and the study's
//! [`SelectionConfig`]. Nothing in it is silently overwritten: every model's training seed is
//! derived from the study's `seed`, so `train.seed` must stay 0, and `vae_model.goal_dim` must
//! stay 0 ([`StudyConfig::validate`] rejects anything else); `vae_model.obs_dim` and
//! `action_dim` must be the demonstrations' widths (checked when training starts).
//!
//! The default profile departs from the paper in three documented ways (docs/GLMM_STUDY.md):
//! * Adam lr 1e-3 instead of 1e-4, and 200 epochs per VAE instead of 2000 (the time budget);
//! * checkpoint selection every 25 epochs on 20 evaluation rollouts;
//! * KL weight 0.01 with the reconstruction error summed over the window's 40 elements, instead
//!   of robomimic's KL weight 1 with the mean. With robomimic's setting the VAE here ignores its
//!   latent (KL ≈ 0.1 nats, proposals 1–2 mm apart), so GLMM has nothing to choose between; the
//!   paper's premise is a VAE that proposes diverse sub-trajectories. The weight 0.01 is the one
//!   the rule of issue 14's question 2 picked (fixed before its sweep ran, reading success and
//!   proposal diversity only, never legibility: docs/GLMM_STUDY.md); it was 0.001 before
//!   2026-12-20. `--profile paper` keeps robomimic's setting.
//!
//! Beyond the paper, `diffusion` ([`DiffusionStudyConfig`]) adds the diffusion actor: the MLP
//! denoiser and noise-aware classifier on the study's windows, or, with `diffusion.unet`
//! ([`UnetActorConfig`], issue 31), glmm-models' U-Net pair ([`UnetDenoiserConfig`],
//! [`UnetClassifierConfig`], embedded as they are) on windows of its own T_o and H with its own
//! action horizon; the budgets, sampler and guidance sweep are shared. Without `unet` the JSON
//! (and so every fingerprint) is what it was before the U-Net existed.

use std::path::PathBuf;

use demonstrator::DemonstratorConfig;
use glmm_models::{
    AdamConfig, DdimConfig, DenoiserConfig, DiffusionPolicyConfig, DiffusionShape, Guidance,
    NoiseAwareClassifierConfig, NoiseScheduleConfig, Reconstruction, TrainConfig,
    UnetClassifierConfig, UnetDenoiserConfig, VaeConfig,
};
use glmm_sim::TwoBlockConfig;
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

/// Rollout-based checkpoint selection of one model (the paper: "the best performing checkpoint
/// was used").
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(default, deny_unknown_fields)]
pub struct SelectionConfig {
    /// Evaluate every this many epochs and after the last (0 = never: the last epoch is used);
    /// the best evaluated checkpoint is kept.
    pub eval_every_epochs: usize,
    /// Rollouts per evaluation (balanced commanded goals, on evaluation seeds disjoint from the
    /// study's test seeds).
    pub eval_rollouts: usize,
}

impl Default for SelectionConfig {
    fn default() -> Self {
        Self {
            eval_every_epochs: 50,
            eval_rollouts: 50,
        }
    }
}

/// How one model is trained: the library's [`TrainConfig`] (epochs, steps per epoch, batch size,
/// Adam) and the study's checkpoint selection. `train.seed` must stay 0: the study derives each
/// model's seed from its master seed.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ModelTraining {
    /// The trainer's configuration (the paper's: 2000 epochs × 100 steps, batch 100, Adam lr
    /// 1e-4).
    pub train: TrainConfig,
    /// Checkpoint selection.
    pub selection: SelectionConfig,
}

impl ModelTraining {
    /// Total gradient steps.
    pub fn total_steps(&self) -> usize {
        self.train.n_epochs * self.train.steps_per_epoch
    }

    pub(crate) fn validate(&self, name: &str) -> Result<()> {
        let bad = |f: &str, reason: String| {
            Err(Error::InvalidConfig {
                field: format!("{name}.{f}"),
                reason,
            })
        };
        if self.train.n_epochs == 0 {
            return bad("train.n_epochs", "must be ≥ 1".into());
        }
        if self.train.seed != 0 {
            return bad(
                "train.seed",
                format!(
                    "{} would be ignored: every model's seed is derived from the study's `seed`; \
                     leave it 0",
                    self.train.seed
                ),
            );
        }
        self.train
            .validate()
            .map_err(|e| nested(&format!("{name}.train"), e))?;
        if self.selection.eval_every_epochs > 0 && self.selection.eval_rollouts == 0 {
            return bad(
                "selection.eval_rollouts",
                "must be ≥ 1 when selection.eval_every_epochs > 0".into(),
            );
        }
        Ok(())
    }
}

/// A validation error of a library configuration, its field named from the study config's root:
/// `prefix` + the library's dotted name (the library's leading `train.` is the `prefix`'s last
/// part, so it is not repeated).
pub(crate) fn nested(prefix: &str, e: glmm_models::Error) -> Error {
    match e {
        glmm_models::Error::InvalidConfig { field, reason } => {
            let last = prefix.rsplit('.').next().unwrap_or(prefix);
            let field = field
                .strip_prefix(last)
                .and_then(|f| f.strip_prefix('.'))
                .unwrap_or(&field);
            Error::InvalidConfig {
                field: format!("{prefix}.{field}"),
                reason,
            }
        }
        other => other.into(),
    }
}

/// The largest proposal count a study config accepts (`n_proposals`, `other_proposal_counts`):
/// each control step holds N proposals of T_p × 4 actions and their classifier inputs, so an
/// unbounded N would be an unbounded allocation.
pub const MAX_PROPOSALS: usize = 4096;

/// The fields omitted from a [`StudyConfig`]'s JSON while they hold their default (so that
/// output folders written before they existed keep their fingerprint), each with the JSON an
/// override of it or of a field inside it starts from: `other_proposal_counts` (empty) and
/// `diffusion` ([`DiffusionStudyConfig::default`], so that e.g. `diffusion.best_of_n` can be
/// set on its own). The sweep runner uses it to resolve such paths.
pub fn omitted_when_default() -> Vec<(&'static str, serde_json::Value)> {
    vec![
        ("goals", serde_json::Value::from(2)),
        (
            "other_proposal_counts",
            serde_json::Value::Array(Vec::new()),
        ),
        (
            "diffusion",
            serde_json::to_value(DiffusionStudyConfig::default())
                .expect("a config of numbers and lists serialises"),
        ),
    ]
}

fn is_two(n: &usize) -> bool {
    *n == 2
}

/// Everything the GLMM two-block study needs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    /// Which profile these values came from (informational; recorded in the summary).
    pub profile: Profile,
    /// Number of goals: cubes on the table, classes of the classifier, width of the G-VAE's goal
    /// one-hot (2 ..= 5; the paper's 2). Beyond two (issue 30) the scene needs that many cubes:
    /// [`StudyConfig::resolve_goals`] gives a scene without a layout the pre-registered row, and
    /// `vae_model.obs_dim` must be `9 + 10 · goals`. Omitted from the JSON at 2, so folders
    /// written before it existed keep their fingerprint.
    #[serde(skip_serializing_if = "is_two")]
    pub goals: usize,
    /// Master seed: demos, model initialisation, minibatches, rollout resets and policy sampling
    /// all derive from it.
    pub seed: u64,
    /// Number of demonstrations to generate (paper: 280). Ignored when `demos_path` is set.
    pub n_demos: usize,
    /// Load the demonstrations from this robomimic HDF5 file instead of generating them.
    pub demos_path: Option<PathBuf>,
    /// Action horizon T_a (paper: 1).
    pub action_horizon: usize,
    /// The VAE and the G-VAE (robomimic BC-VAE: latent 14, 10 GMM modes, KL weight 1, mean
    /// reconstruction). Its `horizon` is the prediction horizon T_p (paper: 10), the window of the
    /// classifier and GLMM too; `obs_dim` and `action_dim` must be the demonstrations' (two-block:
    /// 29 and 4); `goal_dim` must be 0 (the study gives the G-VAE the goal one-hot).
    pub vae_model: VaeConfig,
    /// Training of the VAE (no goal conditioning; also GLMM's actor).
    pub vae: ModelTraining,
    /// Training of the goal-conditioned VAE.
    pub gvae: ModelTraining,
    /// Training of the legibility classifier.
    pub classifier: ModelTraining,
    /// The two-block scene of the demonstrations and of every rollout (cube layout, noise,
    /// robot, controller). Its `horizon` is the demonstrator's step limit; the rollouts use the
    /// study's `horizon`.
    pub scene: TwoBlockConfig,
    /// The scripted demonstrator (approach-mode mix, speed profile, ranges), when the demos are
    /// generated.
    pub demonstrator: DemonstratorConfig,
    /// Train the classifier on the demos of `mask/train` only and measure it on `mask/valid`
    /// (robomimic's split; the demonstrator holds out 10 %). Not in the paper, which reports no
    /// held-out measure; the VAEs train on every demo either way ([`crate::classifier_holdout`]).
    pub classifier_holdout: bool,
    /// Test rollouts per algorithm (paper: 100), balanced over the commanded goals.
    pub n_rollouts: usize,
    /// Episode horizon in control steps (robomimic: 400).
    pub horizon: usize,
    /// GLMM proposals per step N.
    pub n_proposals: usize,
    /// GLMM also runs with each of these proposal counts, as the algorithm `GLMM (N=n)`, with
    /// the same trained models (issue 14, question 4; empty = none, the paper's study). Each must
    /// be in 1..=[`MAX_PROPOSALS`], differ from `n_proposals` and appear once. Omitted from the
    /// JSON when empty, so folders written before it existed keep their fingerprint.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub other_proposal_counts: Vec<usize>,
    /// The n-th-best GLMM variant (§7's outlier protection), 1-based (2 = the second best);
    /// 0 or 1 disables the variant.
    pub nth_best: usize,
    /// The OOD-filter GLMM variants: drop this fraction of the proposals the VAE finds least
    /// likely (by the prior density of the latent, and by the prior density of the re-encoded
    /// proposal) before the classifier chooses; 0 disables both variants.
    pub ood_drop_fraction: f64,
    /// Beyond the paper (issue 15): the diffusion actor, its guidance weights and best-of-N,
    /// trained and rolled out beside the paper's algorithms ([`crate::diffusion_actor`]; None =
    /// not run, the paper's study). Omitted from the JSON when None, so folders written before
    /// it existed keep their fingerprint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diffusion: Option<DiffusionStudyConfig>,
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
            goals: 2,
            seed: 0,
            n_demos: 280,
            demos_path: None,
            action_horizon: 1,
            vae_model: VaeConfig::default(),
            vae: ModelTraining::default(),
            gvae: ModelTraining::default(),
            classifier: ModelTraining::default(),
            scene: TwoBlockConfig::default(),
            demonstrator: DemonstratorConfig::default(),
            classifier_holdout: true,
            n_rollouts: 100,
            horizon: 400,
            n_proposals: 64,
            other_proposal_counts: Vec::new(),
            diffusion: None,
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
                let quick = ModelTraining {
                    train: TrainConfig {
                        adam: AdamConfig {
                            lr: 1e-3,
                            ..AdamConfig::default()
                        },
                        n_epochs: 200,
                        ..TrainConfig::default()
                    },
                    selection: SelectionConfig {
                        eval_every_epochs: 25,
                        eval_rollouts: 20,
                    },
                };
                Self {
                    profile: Profile::Default,
                    vae_model: VaeConfig {
                        // issue 14, question 2's rule (module docs)
                        kl_weight: 1e-2,
                        reconstruction: Reconstruction::SumOverElements,
                        ..VaeConfig::default()
                    },
                    classifier: ModelTraining {
                        train: TrainConfig {
                            n_epochs: 40,
                            ..quick.train.clone()
                        },
                        selection: SelectionConfig {
                            eval_every_epochs: 0,
                            ..quick.selection
                        },
                    },
                    vae: quick.clone(),
                    gvae: quick,
                    ..Self::default()
                }
            }
        }
    }

    /// The N-goal study's scene for [`Self::goals`] when the config names none: a scene without a
    /// layout (today's two cubes) becomes the pre-registered row of `goals` cubes
    /// ([`TwoBlockConfig::with_goals`]: x = 0, 0.2 m apart, the table widened to fit), every other
    /// scene field kept. Nothing changes at 2 goals or when `scene.layout` is set ([`Self::validate`]
    /// then checks that it holds `goals` cubes). The example and the sweep runner call it before
    /// validating, so `goals = 3` (with `vae_model.obs_dim = 39`) is the whole change a config
    /// needs.
    pub fn resolve_goals(&mut self) -> Result<()> {
        if self.goals == 2 || self.scene.layout.is_some() {
            return Ok(());
        }
        let row = TwoBlockConfig::with_goals(self.goals, "goals")?;
        self.scene.layout = row.layout;
        self.scene.table_size[1] = self.scene.table_size[1].max(row.table_size[1]);
        Ok(())
    }

    /// [`Self::resolve_goals`] and the widths of every model set for `goals`: what `--goals N`
    /// does (`vae_model.obs_dim`, and the diffusion actor's `obs_dim` and `n_goals` when it runs).
    /// On an error (a count outside 2 ..= 5) the config is left as it was.
    pub fn set_goals(&mut self, goals: usize) -> Result<()> {
        let mut next = self.clone();
        next.goals = goals;
        next.resolve_goals()?;
        *self = next;
        let obs_dim = glmm_sim::obs_dim(goals);
        self.vae_model.obs_dim = obs_dim;
        if let Some(d) = &mut self.diffusion {
            d.denoiser.obs_dim = obs_dim;
            d.denoiser.n_goals = goals;
            d.noise_aware_classifier.obs_dim = obs_dim;
            d.noise_aware_classifier.n_goals = goals;
            if let Some(u) = &mut d.unet {
                u.denoiser.obs_dim = obs_dim;
                u.denoiser.n_goals = goals;
                u.noise_aware_classifier.obs_dim = obs_dim;
                u.noise_aware_classifier.n_goals = goals;
            }
        }
        Ok(())
    }

    /// Check every field, the library configurations' own checks included; the error names the
    /// bad field from the root (e.g. `vae.train.n_epochs`, `vae_model.prior.n_modes`).
    /// `vae_model.obs_dim` and `action_dim` are checked against the demonstrations when training
    /// starts.
    pub fn validate(&self) -> Result<()> {
        let bad = |f: &str, reason: String| {
            Err(Error::InvalidConfig {
                field: f.into(),
                reason,
            })
        };
        if !(glmm_sim::MIN_CUBES..=glmm_sim::MAX_CUBES).contains(&self.goals) {
            return bad(
                "goals",
                format!(
                    "{} not in {}..={}",
                    self.goals,
                    glmm_sim::MIN_CUBES,
                    glmm_sim::MAX_CUBES
                ),
            );
        }
        if self.scene.n_cubes() != self.goals {
            return Err(Error::GoalCount {
                field: "scene.layout.n_cubes".into(),
                what: "the scene".into(),
                goals: self.goals,
                found: self.scene.n_cubes(),
            });
        }
        let obs_dim = glmm_sim::obs_dim(self.goals);
        if self.vae_model.obs_dim != obs_dim {
            return bad(
                "vae_model.obs_dim",
                format!(
                    "{} but {} goals give {obs_dim}-wide observations (9 + 10 per cube)",
                    self.vae_model.obs_dim, self.goals
                ),
            );
        }
        if self.demos_path.is_none() && self.n_demos < self.goals {
            return bad(
                "n_demos",
                format!("{} < {} (need every target)", self.n_demos, self.goals),
            );
        }
        self.vae_model
            .validate()
            .map_err(|e| nested("vae_model", e))?;
        if self.vae_model.goal_dim != 0 {
            return bad(
                "vae_model.goal_dim",
                format!(
                    "{} would be ignored: the study sets it (0 for the VAE, the number of goals \
                     for the G-VAE); leave it 0",
                    self.vae_model.goal_dim
                ),
            );
        }
        let t_p = self.vae_model.horizon;
        if self.action_horizon == 0 || self.action_horizon > t_p {
            return bad(
                "action_horizon",
                format!(
                    "{} not in 1..={t_p} (vae_model.horizon, the prediction horizon)",
                    self.action_horizon
                ),
            );
        }
        self.vae.validate("vae")?;
        self.gvae.validate("gvae")?;
        self.classifier.validate("classifier")?;
        if self.n_rollouts < self.goals {
            return bad(
                "n_rollouts",
                format!(
                    "{} < {} (need every commanded goal)",
                    self.n_rollouts, self.goals
                ),
            );
        }
        if self.horizon == 0 {
            return bad("horizon", "must be ≥ 1".into());
        }
        if self.n_proposals == 0 {
            return bad("n_proposals", "must be ≥ 1".into());
        }
        if self.n_proposals > MAX_PROPOSALS {
            return bad(
                "n_proposals",
                format!("{} > {MAX_PROPOSALS}", self.n_proposals),
            );
        }
        for (i, &n) in self.other_proposal_counts.iter().enumerate() {
            let reason = if !(1..=MAX_PROPOSALS).contains(&n) {
                format!("{n} not in 1..={MAX_PROPOSALS}")
            } else if n == self.n_proposals {
                format!("{n} is n_proposals already")
            } else if self.other_proposal_counts[..i].contains(&n) {
                format!("{n} appears twice")
            } else {
                continue;
            };
            return bad("other_proposal_counts", reason);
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
        if let Err(e) = self.scene.validate() {
            return match e {
                glmm_sim::Error::InvalidConfig { field, reason } => {
                    bad(&format!("scene.{field}"), reason)
                }
                other => Err(other.into()),
            };
        }
        if let Some(d) = &self.diffusion {
            d.validate(&self.vae_model)?;
            let (f, n_goals) = match &d.unet {
                None => ("diffusion.denoiser.n_goals", d.denoiser.n_goals),
                Some(u) => ("diffusion.unet.denoiser.n_goals", u.denoiser.n_goals),
            };
            if n_goals != self.goals {
                return bad(
                    f,
                    format!("{n_goals} but the study has {} goals", self.goals),
                );
            }
        }
        if let Err(e) = self.demonstrator.validate() {
            return match e {
                demonstrator::Error::InvalidConfig { field, reason } => {
                    bad(&format!("demonstrator.{field}"), reason)
                }
                other => Err(other.into()),
            };
        }
        Ok(())
    }
}

/// Largest number of guidance weights or scales in one run (each is one more algorithm).
pub const MAX_WEIGHTS: usize = 32;
/// Largest guidance weight or scale accepted (beyond it the guided ε dwarfs the model's).
pub const MAX_WEIGHT: f64 = 1e3;

/// The diffusion actor of the study ([`crate::diffusion_actor`]). `Default` is the issue's sweep: w and γ ∈
/// {0, 0.5, 1, 2, 4, 8}, best-of-64, DDIM with 10 steps, min–max action scaling, the denoiser
/// trained with the settings docs/GLMM_STUDY.md's rule kept on unguided success (K = 20 noise
/// levels, for the noise-aware classifier too; 1500 × 100 steps, batch 100, lr 1e-3, EMA of the
/// weights, selection every 250 epochs on 40 rollouts) and
/// the noise-aware classifier like the default profile's legibility classifier (40 × 100 steps,
/// last epoch).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DiffusionStudyConfig {
    /// The denoiser; `obs_dim`, `action_dim` and `n_goals` must be the demonstrations', and
    /// `horizon` the study's T_p (`vae_model.horizon`). Unused (and not checked) with `unet`.
    pub denoiser: DenoiserConfig,
    /// Its training and checkpoint selection (by the unguided policy's success).
    pub denoiser_training: ModelTraining,
    /// The noise-aware goal classifier of classifier guidance; the same widths, and the
    /// denoiser's schedule. Unused (and not checked) with `unet`.
    pub noise_aware_classifier: NoiseAwareClassifierConfig,
    /// Its training (`selection.eval_every_epochs` must be 0: it is not a policy to roll out).
    pub noise_aware_classifier_training: ModelTraining,
    /// The DDIM sampler of every diffusion algorithm.
    pub sampler: DdimConfig,
    /// Classifier-guidance weights w: one algorithm `Diffusion CG (w=…)` each.
    pub classifier_weights: Vec<f64>,
    /// Classifier-free guidance scales γ: one algorithm `Diffusion CFG (scale=…)` each.
    pub free_scales: Vec<f64>,
    /// Best-of-N over unguided samples with the legibility classifier (GLMM's selection):
    /// `Diffusion best-of-N (N=…)`; 0 or 1 = not run.
    pub best_of_n: usize,
    /// Fit min–max action scaling ([`glmm_models::ActionScaling`]) on the denoiser's training
    /// windows and give it to both the denoiser and the noise-aware classifier (on, the rule's
    /// choice). With it on, neither may carry a scaling of its own.
    pub fit_action_scaling: bool,
    /// Issue 31: diffusion_policy's conditional 1-D U-Net and its noise-aware classifier as the
    /// actor instead of the MLP pair (`denoiser`, `noise_aware_classifier`, which are then not
    /// trained), on its own windows (T_o observations, H actions) and with its own action
    /// horizon; the training budgets, the sampler, the guidance sweep, best-of-N and
    /// `fit_action_scaling` above are shared. None: the MLP actor. Omitted from the JSON when
    /// None, so folders written before it existed keep their fingerprint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unet: Option<UnetActorConfig>,
}

/// The U-Net diffusion actor ([`DiffusionStudyConfig::unet`]; [`crate::diffusion_actor`]).
/// `Default` is glmm-models' defaults (T_o = 2, H = 16, widths [32, 64], p_uncond 0.2) with the
/// study's K = 20 noise levels (the MLP actor's) for both networks, and diffusion_policy's
/// `n_action_steps` of 8.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct UnetActorConfig {
    /// The U-Net denoiser; `obs_dim` and `action_dim` must be the study's (`vae_model`'s) and
    /// `n_goals` its `goals`.
    pub denoiser: UnetDenoiserConfig,
    /// The U-Net noise-aware classifier of classifier guidance: the denoiser's shape (widths,
    /// T_o, H, goals, schedule, action scaling).
    pub noise_aware_classifier: UnetClassifierConfig,
    /// Actions executed per plan, T_a, from window entry T_o − 1 (diffusion_policy's
    /// `n_action_steps`: 8); in 1..=H − T_o + 1. The study's `action_horizon` is the VAEs' and
    /// the MLP actor's.
    pub action_horizon: usize,
}

impl Default for UnetActorConfig {
    fn default() -> Self {
        let schedule = study_schedule();
        Self {
            denoiser: UnetDenoiserConfig {
                schedule: schedule.clone(),
                ..UnetDenoiserConfig::default()
            },
            noise_aware_classifier: UnetClassifierConfig {
                schedule,
                ..UnetClassifierConfig::default()
            },
            action_horizon: 8,
        }
    }
}

/// The diffusion actor's noise levels: K = 20 (docs/GLMM_STUDY.md's rule), the rest glmm-models'
/// defaults.
fn study_schedule() -> NoiseScheduleConfig {
    NoiseScheduleConfig {
        steps: 20,
        ..Default::default()
    }
}

/// A U-Net config's validation error, named from the study config's root: the library's
/// `lib.` prefix (`unet_denoiser.`, `unet_classifier.`) becomes `prefix.`.
fn nested_unet(prefix: &str, lib: &str, e: glmm_models::Error) -> Error {
    match e {
        glmm_models::Error::InvalidConfig { field, reason } => {
            let field = field
                .strip_prefix(lib)
                .and_then(|f| f.strip_prefix('.'))
                .unwrap_or(&field);
            Error::InvalidConfig {
                field: format!("{prefix}.{field}"),
                reason,
            }
        }
        other => other.into(),
    }
}

impl UnetActorConfig {
    /// The U-Net pair's own checks (named `diffusion.unet.…`): each config's, the widths
    /// against the study's (`vae_model`), the classifier against the denoiser, the action
    /// scaling against `fit_action_scaling`, `action_horizon`, and with best-of-N the
    /// legibility classifier's T_p actions from the first executed one inside the window.
    fn validate(
        &self,
        vae_model: &VaeConfig,
        fit_action_scaling: bool,
        best_of_n: usize,
    ) -> Result<()> {
        const P: &str = "diffusion.unet";
        let bad = |f: &str, reason: String| {
            Err(Error::InvalidConfig {
                field: format!("{P}.{f}"),
                reason,
            })
        };
        let (d, g) = (&self.denoiser, &self.noise_aware_classifier);
        d.validate()
            .map_err(|e| nested_unet(&format!("{P}.denoiser"), "unet_denoiser", e))?;
        g.validate().map_err(|e| {
            nested_unet(&format!("{P}.noise_aware_classifier"), "unet_classifier", e)
        })?;
        for (f, found, expected) in [
            ("denoiser.obs_dim", d.obs_dim, vae_model.obs_dim),
            ("denoiser.action_dim", d.action_dim, vae_model.action_dim),
        ] {
            if found != expected {
                return bad(
                    f,
                    format!("{found}, but the study's observations and actions need {expected}"),
                );
            }
        }
        if fit_action_scaling {
            for (f, given) in [
                ("denoiser.action_scaling", &d.action_scaling),
                ("noise_aware_classifier.action_scaling", &g.action_scaling),
            ] {
                if given.is_some() {
                    return bad(
                        f,
                        "given, and fit_action_scaling is on: set one or the other".into(),
                    );
                }
            }
        }
        if let Err(e) = d.shape().check_agrees("noise_aware_classifier", &g.shape()) {
            return match e {
                glmm_models::Error::ShapeMismatch {
                    field,
                    expected,
                    found,
                } => bad(
                    &field,
                    format!(
                        "{found}, but the denoiser's is {expected} (guidance gradients are \
                         taken in its window, at its steps and in its action space)"
                    ),
                ),
                other => Err(other.into()),
            };
        }
        let (h, to) = (d.horizon, d.obs_horizon);
        let room = (h + 1).saturating_sub(to);
        if self.action_horizon == 0 || self.action_horizon > room {
            return bad(
                "action_horizon",
                format!(
                    "{} not in 1..={room} (H − T_o + 1: the window of {h} from observation step \
                     T_o − 1 = {})",
                    self.action_horizon,
                    to.saturating_sub(1)
                ),
            );
        }
        let t_p = vae_model.horizon;
        if best_of_n >= 2 && room < t_p {
            return bad(
                "denoiser.horizon",
                format!(
                    "{h}: best-of-N scores the legibility classifier's {t_p} actions \
                     (vae_model.horizon) from the first executed one, so H must be ≥ \
                     T_o − 1 + {t_p} = {}",
                    to.saturating_sub(1) + t_p
                ),
            );
        }
        Ok(())
    }
}

impl Default for DiffusionStudyConfig {
    fn default() -> Self {
        let quick = |n_epochs, eval_every_epochs| ModelTraining {
            train: glmm_models::TrainConfig {
                adam: glmm_models::AdamConfig {
                    lr: 1e-3,
                    ..glmm_models::AdamConfig::default()
                },
                n_epochs,
                ..glmm_models::TrainConfig::default()
            },
            selection: SelectionConfig {
                eval_every_epochs,
                eval_rollouts: 20,
            },
        };
        let weights = vec![0.0, 0.5, 1.0, 2.0, 4.0, 8.0];
        // The denoiser's budget, averaging and noise levels are the ones the rule of
        // docs/GLMM_STUDY.md ("The rule that fixes the actor's configuration" and its second and
        // third rounds) kept, on unguided success only: K = 20 noise levels, 1500 epochs with an
        // EMA of the weights, evaluated every 250 epochs on 40 rollouts.
        let mut denoiser_training = quick(1500, 250);
        denoiser_training.train.ema = Some(glmm_models::EmaConfig::default());
        denoiser_training.selection.eval_rollouts = 40;
        let schedule = study_schedule();
        Self {
            denoiser: DenoiserConfig {
                schedule: schedule.clone(),
                ..DenoiserConfig::default()
            },
            denoiser_training,
            noise_aware_classifier: NoiseAwareClassifierConfig {
                schedule,
                ..NoiseAwareClassifierConfig::default()
            },
            noise_aware_classifier_training: quick(40, 0),
            sampler: DdimConfig::default(),
            classifier_weights: weights.clone(),
            free_scales: weights,
            best_of_n: 64,
            fit_action_scaling: true,
            unet: None,
        }
    }
}

impl DiffusionStudyConfig {
    /// Checks every field (named from the study config's root, `diffusion.…`), and the widths
    /// against the study's window (`vae_model`'s `obs_dim`, `action_dim` and T_p; the data are
    /// checked when training starts). With [`Self::unet`] the U-Net pair is checked
    /// (`diffusion.unet.…`) instead of the MLP pair, whose fields are then unused.
    pub(crate) fn validate(&self, vae_model: &VaeConfig) -> Result<()> {
        let bad = |f: &str, reason: String| {
            Err(Error::InvalidConfig {
                field: format!("diffusion.{f}"),
                reason,
            })
        };
        match &self.unet {
            None => self.validate_mlp(vae_model)?,
            Some(u) => u.validate(vae_model, self.fit_action_scaling, self.best_of_n)?,
        }
        self.denoiser_training
            .validate("diffusion.denoiser_training")?;
        self.noise_aware_classifier_training
            .validate("diffusion.noise_aware_classifier_training")?;
        if self
            .noise_aware_classifier_training
            .selection
            .eval_every_epochs
            != 0
        {
            return bad(
                "noise_aware_classifier_training.selection.eval_every_epochs",
                "must be 0: the noise-aware classifier is not a policy, its last epoch is used"
                    .into(),
            );
        }
        let (shape, p_uncond_field, p_uncond) = self.actor_shape();
        self.sampler
            .validate(shape.schedule.steps)
            .map_err(|e| nested("diffusion.sampler", e))?;
        for (f, list) in [
            ("classifier_weights", &self.classifier_weights),
            ("free_scales", &self.free_scales),
        ] {
            if list.len() > MAX_WEIGHTS {
                return bad(f, format!("{} values > {MAX_WEIGHTS}", list.len()));
            }
            for (i, &w) in list.iter().enumerate() {
                if !(w.is_finite() && (0.0..=MAX_WEIGHT).contains(&w)) {
                    return bad(f, format!("{w} not in [0, {MAX_WEIGHT}]"));
                }
                if list[..i].iter().any(|&v| v.to_bits() == w.to_bits()) {
                    return bad(f, format!("{w} appears twice"));
                }
            }
        }
        if !(self.free_scales.is_empty() || (p_uncond > 0.0 && p_uncond < 1.0)) {
            return bad(
                p_uncond_field,
                format!(
                    "{p_uncond}: classifier-free guidance needs the conditional and the \
                     unconditional model (0 < p_uncond < 1)"
                ),
            );
        }
        if p_uncond == 0.0 {
            return bad(
                p_uncond_field,
                "0: the unguided, classifier-guided and best-of-N algorithms sample the \
                 unconditional model, which would never be trained"
                    .into(),
            );
        }
        if self.best_of_n > MAX_PROPOSALS {
            return bad(
                "best_of_n",
                format!("{} > {}", self.best_of_n, MAX_PROPOSALS),
            );
        }
        Ok(())
    }

    /// The actor's denoiser shape, the name of its `p_uncond` below `diffusion.` and its value.
    fn actor_shape(&self) -> (DiffusionShape, &'static str, f64) {
        match &self.unet {
            None => (
                self.denoiser.shape(),
                "denoiser.p_uncond",
                self.denoiser.p_uncond,
            ),
            Some(u) => (
                u.denoiser.shape(),
                "unet.denoiser.p_uncond",
                u.denoiser.p_uncond,
            ),
        }
    }

    /// The action horizon T_a of the actor's policies: the U-Net's own
    /// ([`UnetActorConfig::action_horizon`]), else the study's (`study`, the MLP's).
    pub fn actor_action_horizon(&self, study: usize) -> usize {
        self.unet.as_ref().map_or(study, |u| u.action_horizon)
    }

    /// The MLP pair's checks: each config's, the widths against the study's window, the
    /// classifier against the denoiser.
    fn validate_mlp(&self, vae_model: &VaeConfig) -> Result<()> {
        let bad = |f: &str, reason: String| {
            Err(Error::InvalidConfig {
                field: format!("diffusion.{f}"),
                reason,
            })
        };
        self.denoiser
            .validate()
            .map_err(|e| nested("diffusion.denoiser", e))?;
        self.noise_aware_classifier
            .validate()
            .map_err(|e| nested("diffusion.noise_aware_classifier", e))?;
        let (d, g) = (&self.denoiser, &self.noise_aware_classifier);
        for (f, found, expected) in [
            ("denoiser.obs_dim", d.obs_dim, vae_model.obs_dim),
            ("denoiser.action_dim", d.action_dim, vae_model.action_dim),
            ("denoiser.horizon", d.horizon, vae_model.horizon),
            ("noise_aware_classifier.obs_dim", g.obs_dim, d.obs_dim),
            (
                "noise_aware_classifier.action_dim",
                g.action_dim,
                d.action_dim,
            ),
            ("noise_aware_classifier.horizon", g.horizon, d.horizon),
            ("noise_aware_classifier.n_goals", g.n_goals, d.n_goals),
        ] {
            if found != expected {
                return bad(
                    f,
                    format!("{found}, but the study's window needs {expected}"),
                );
            }
        }
        if self.fit_action_scaling {
            for (f, given) in [
                ("denoiser.action_scaling", &d.action_scaling),
                ("noise_aware_classifier.action_scaling", &g.action_scaling),
            ] {
                if given.is_some() {
                    return bad(
                        f,
                        "given, and fit_action_scaling is on: set one or the other".into(),
                    );
                }
            }
        } else if g.action_scaling != d.action_scaling {
            return bad(
                "noise_aware_classifier.action_scaling",
                "must be the denoiser's (guidance gradients are taken in its space)".into(),
            );
        }
        if g.schedule != d.schedule {
            return bad(
                "noise_aware_classifier.schedule",
                "must be the denoiser's schedule (guidance gradients are taken at its steps)"
                    .into(),
            );
        }
        Ok(())
    }

    /// The policy configuration of one diffusion algorithm.
    pub fn policy_config(
        &self,
        guidance: Guidance,
        n_samples: usize,
        action_horizon: usize,
    ) -> DiffusionPolicyConfig {
        DiffusionPolicyConfig {
            sampler: self.sampler.clone(),
            guidance,
            n_samples,
            action_horizon,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(c: &StudyConfig) -> String {
        match c.validate() {
            Err(Error::InvalidConfig { field, .. }) => field,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn default_is_the_paper_and_both_profiles_validate() {
        let d = StudyConfig::default();
        assert_eq!(d.vae.total_steps(), 200_000);
        assert_eq!(d.n_demos, 280);
        assert_eq!(d.n_rollouts, 100);
        assert_eq!(StudyConfig::for_profile(Profile::Paper), d);
        d.validate().unwrap();
        assert_eq!(d.vae_model.kl_weight, 1.0);
        assert_eq!(d.vae_model.reconstruction, Reconstruction::MeanOverElements);
        assert_eq!(d.vae_model.latent_dim, 14);
        assert_eq!(d.vae_model.prior.n_modes, 10);
        assert_eq!(d.vae_model.horizon, 10);
        assert_eq!(d.vae.train.adam.lr, 1e-4);
        let q = StudyConfig::for_profile(Profile::Default);
        q.validate().unwrap();
        assert_eq!(q.vae.total_steps(), 20_000);
        assert_eq!(q.vae_model.kl_weight, 1e-2);
        assert_eq!(q.vae_model.reconstruction, Reconstruction::SumOverElements);
        assert_eq!(q.classifier.train.n_epochs, 40);
        assert_eq!(q.classifier.train.adam.lr, 1e-3);
        assert_eq!(q.classifier.selection.eval_every_epochs, 0);
    }

    #[test]
    fn bad_fields_are_named() {
        type Edit = fn(&mut StudyConfig);
        let cases: [(Edit, &str); 17] = [
            (|c| c.n_proposals = 0, "n_proposals"),
            (|c| c.n_proposals = MAX_PROPOSALS + 1, "n_proposals"),
            (
                |c| c.other_proposal_counts = vec![8, 0],
                "other_proposal_counts",
            ),
            (
                |c| c.other_proposal_counts = vec![MAX_PROPOSALS + 1],
                "other_proposal_counts",
            ),
            (
                |c| c.other_proposal_counts = vec![8, 64],
                "other_proposal_counts",
            ),
            (
                |c| c.other_proposal_counts = vec![8, 16, 8],
                "other_proposal_counts",
            ),
            (|c| c.gvae.train.n_epochs = 0, "gvae.train.n_epochs"),
            // The library's own checks, named from the study config's root.
            (
                |c| c.classifier.train.batch_size = 0,
                "classifier.train.batch_size",
            ),
            (|c| c.vae.train.adam.lr = -1.0, "vae.train.adam.lr"),
            (|c| c.vae_model.prior.n_modes = 0, "vae_model.prior.n_modes"),
            (|c| c.vae_model.latent_dim = 0, "vae_model.latent_dim"),
            (|c| c.vae_model.horizon = 0, "vae_model.horizon"),
            (|c| c.vae_model.goal_dim = 2, "vae_model.goal_dim"),
            (
                |c| c.vae.selection.eval_rollouts = 0,
                "vae.selection.eval_rollouts",
            ),
            // A training seed would be ignored (the study derives it), so it is refused.
            (|c| c.gvae.train.seed = 7, "gvae.train.seed"),
            // The composed scene and demonstrator configs, named from the root.
            (|c| c.scene.substeps = 0, "scene.substeps"),
            (
                |c| c.demonstrator.mode_weights = [0.0; 4],
                "demonstrator.mode_weights",
            ),
        ];
        for (edit, field) in cases {
            let mut c = StudyConfig::default();
            edit(&mut c);
            assert_eq!(field_of(&c), field);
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
        let d = StudyConfig::for_profile(Profile::Default);
        let expected = StudyConfig {
            vae_model: VaeConfig {
                kl_weight: 1.0,
                reconstruction: Reconstruction::MeanOverElements,
                ..d.vae_model.clone()
            },
            out_dir: c.out_dir.clone(),
            ..d
        };
        assert_eq!(c, expected);
    }

    #[test]
    fn the_shipped_diffusion_config_is_the_default_profile_with_the_diffusion_actor() {
        let c: StudyConfig =
            serde_json::from_str(include_str!("../../../configs/glmm_diffusion.json")).unwrap();
        c.validate().unwrap();
        let expected = StudyConfig {
            diffusion: Some(DiffusionStudyConfig::default()),
            out_dir: c.out_dir.clone(),
            ..StudyConfig::for_profile(Profile::Default)
        };
        assert_eq!(c, expected);
    }

    #[test]
    fn the_shipped_unet_config_is_the_diffusion_config_with_the_default_unet_actor() {
        let c: StudyConfig =
            serde_json::from_str(include_str!("../../../configs/glmm_diffusion_unet.json"))
                .unwrap();
        c.validate().unwrap();
        let expected = StudyConfig {
            diffusion: Some(DiffusionStudyConfig {
                unet: Some(UnetActorConfig::default()),
                ..DiffusionStudyConfig::default()
            }),
            out_dir: c.out_dir.clone(),
            ..StudyConfig::for_profile(Profile::Default)
        };
        assert_eq!(c, expected);
        let u = UnetActorConfig::default();
        assert_eq!(
            u.denoiser.schedule,
            DiffusionStudyConfig::default().denoiser.schedule
        );
        assert_eq!(u.noise_aware_classifier.schedule.steps, 20);
        assert_eq!(
            (u.denoiser.obs_horizon, u.denoiser.horizon, u.action_horizon),
            (2, 16, 8)
        );
        // `{}` is the default actor; unknown fields are refused.
        let d: DiffusionStudyConfig = serde_json::from_str(r#"{"unet": {}}"#).unwrap();
        assert_eq!(d.unet, Some(u));
        assert!(serde_json::from_str::<DiffusionStudyConfig>(r#"{"unet": {"t_a": 8}}"#).is_err());
    }

    #[test]
    fn without_unet_the_json_has_no_unet_key() {
        for c in [
            StudyConfig::default(),
            StudyConfig {
                diffusion: Some(DiffusionStudyConfig::default()),
                ..StudyConfig::for_profile(Profile::Default)
            },
        ] {
            let v = serde_json::to_value(&c).unwrap();
            assert!(v.get("unet").is_none());
            if let Some(d) = v.get("diffusion") {
                assert!(d.get("unet").is_none(), "{d}");
            }
            assert!(!serde_json::to_string(&c).unwrap().contains("unet"));
        }
        let omitted = omitted_when_default();
        let (_, d) = omitted.iter().find(|(k, _)| *k == "diffusion").unwrap();
        assert!(d.get("unet").is_none());
    }

    #[test]
    fn bad_unet_fields_are_named() {
        type Edit = fn(&mut UnetActorConfig);
        let cases: [(Edit, &str); 13] = [
            (
                |u| u.denoiser.obs_dim = 30,
                "diffusion.unet.denoiser.obs_dim",
            ),
            (
                |u| u.denoiser.action_dim = 3,
                "diffusion.unet.denoiser.action_dim",
            ),
            (
                |u| {
                    u.denoiser.n_goals = 3;
                    u.noise_aware_classifier.n_goals = 3;
                },
                "diffusion.unet.denoiser.n_goals",
            ),
            (
                |u| u.noise_aware_classifier.n_goals = 3,
                "diffusion.unet.noise_aware_classifier.n_goals",
            ),
            (
                |u| u.denoiser.net.kernel_size = 4,
                "diffusion.unet.denoiser.net.kernel_size",
            ),
            (
                |u| u.denoiser.horizon = 15,
                "diffusion.unet.denoiser.horizon",
            ),
            (
                |u| u.noise_aware_classifier.net.n_groups = 0,
                "diffusion.unet.noise_aware_classifier.net.n_groups",
            ),
            (
                |u| u.noise_aware_classifier.obs_horizon = 3,
                "diffusion.unet.noise_aware_classifier.obs_horizon",
            ),
            (
                |u| u.noise_aware_classifier.schedule.steps = 100,
                "diffusion.unet.noise_aware_classifier.schedule",
            ),
            (|u| u.action_horizon = 0, "diffusion.unet.action_horizon"),
            // H − T_o + 1 = 15
            (|u| u.action_horizon = 16, "diffusion.unet.action_horizon"),
            // best-of-N: T_o − 1 + T_p = 11 > 10
            (
                |u| {
                    u.denoiser.horizon = 10;
                    u.noise_aware_classifier.horizon = 10;
                    u.action_horizon = 4;
                },
                "diffusion.unet.denoiser.horizon",
            ),
            (
                |u| u.denoiser.p_uncond = 0.0,
                "diffusion.unet.denoiser.p_uncond",
            ),
        ];
        let base = StudyConfig {
            diffusion: Some(DiffusionStudyConfig {
                unet: Some(UnetActorConfig::default()),
                ..DiffusionStudyConfig::default()
            }),
            ..StudyConfig::for_profile(Profile::Default)
        };
        base.validate().unwrap();
        for (edit, field) in cases {
            let mut c = base.clone();
            edit(c.diffusion.as_mut().unwrap().unet.as_mut().unwrap());
            assert_eq!(field_of(&c), field);
        }
        // Without best-of-N the short window is fine; a given scaling with fit_action_scaling
        // is refused, as the MLP's.
        let mut c = base.clone();
        let d = c.diffusion.as_mut().unwrap();
        d.best_of_n = 0;
        let u = d.unet.as_mut().unwrap();
        (
            u.denoiser.horizon,
            u.noise_aware_classifier.horizon,
            u.action_horizon,
        ) = (10, 10, 4);
        c.validate().unwrap();
        let mut c = base.clone();
        c.diffusion
            .as_mut()
            .unwrap()
            .unet
            .as_mut()
            .unwrap()
            .denoiser
            .action_scaling = Some(glmm_models::ActionScaling {
            min: vec![-1.0; 4],
            max: vec![1.0; 4],
        });
        assert_eq!(field_of(&c), "diffusion.unet.denoiser.action_scaling");
        // The MLP pair's fields are not checked (nor trained) with the U-Net actor.
        let mut c = base.clone();
        c.diffusion.as_mut().unwrap().denoiser.horizon = 5;
        c.validate().unwrap();
        // set_goals sets the U-Net's widths too.
        let mut c = base;
        c.set_goals(3).unwrap();
        c.validate().unwrap();
        let u = c.diffusion.as_ref().unwrap().unet.as_ref().unwrap();
        assert_eq!(
            (u.denoiser.obs_dim, u.noise_aware_classifier.n_goals),
            (39, 3)
        );
    }

    #[test]
    fn serde_round_trip_and_unknown_fields_rejected() {
        let c = StudyConfig::for_profile(Profile::Default);
        let s = serde_json::to_string(&c).unwrap();
        let back: StudyConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c);
        assert!(serde_json::from_str::<StudyConfig>(r#"{"sed": 3}"#).is_err());
        // The old mirrored fields are gone.
        assert!(serde_json::from_str::<StudyConfig>(r#"{"learning_rate": 1e-3}"#).is_err());
        assert!(serde_json::from_str::<StudyConfig>(r#"{"vae": {"epochs": 3}}"#).is_err());
        let c: StudyConfig =
            serde_json::from_str(r#"{"vae": {"train": {"n_epochs": 3}}}"#).unwrap();
        assert_eq!(c.vae.train.n_epochs, 3);
        assert_eq!(c.vae.train.steps_per_epoch, 100);
        assert_eq!(c.vae.selection, SelectionConfig::default());
    }
}
