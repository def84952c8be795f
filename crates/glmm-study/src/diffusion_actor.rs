//! Beyond the paper (issue 15; the paper's §3.3 and §8): a diffusion actor on the same windows,
//! made legible by explicit classifier guidance (weight w), by classifier-free guidance (scale γ)
//! or by GLMM's best-of-N selection with the study's legibility classifier, and rolled out beside
//! VAE, G-VAE and GLMM on the same demos, seeds and start states.
//!
//! What trains, on the study's windows, when [`StudyConfig::diffusion`] is set:
//! * the denoiser ([`glmm_models::Denoiser`], DDPM ε-prediction, goal token dropped with
//!   probability `denoiser.p_uncond` so that one network is both the unconditional and the
//!   goal-conditioned model) on every demo, like the VAEs. Its checkpoint is selected like the
//!   VAE's: by the success of the unguided policy on evaluation rollouts, never by legibility;
//! * the noise-aware goal classifier ([`glmm_models::NoiseAwareClassifier`]) on the legibility
//!   classifier's windows (the held-out split, when `classifier_holdout` is on), its last epoch.
//!
//! Their trainer seeds are models 3 and 4 of the study's training stream, so adding the diffusion
//! actor changes no other model, and its algorithms come after the others in the study list, so
//! no other algorithm's rollouts change either (`tests/diffusion_study.rs`).

use std::path::Path;

use glmm_models::{
    DdimConfig, Denoiser, DenoiserConfig, DiffusionPolicy, DiffusionPolicyConfig, Guidance,
    LegibilityClassifier, NoiseAwareClassifier, NoiseAwareClassifierConfig, Trained, TrainingSet,
};
use serde::{Deserialize, Serialize};
use study_kit::progress::Bars;

use super::classifier_holdout::ClassifierData;
use super::config::{ModelTraining, SelectionConfig, StudyConfig, nested};
use super::policies::Seeded;
use super::resume::CHECKPOINT_STEMS;
use super::rollouts;
use super::training::{ModelRun, ObserverFactory, TrainingSummary, eval_success_rate, train_model};
use crate::error::{Error, Result};

/// The name the denoiser's training reports under.
pub const DENOISER: &str = "denoiser";
/// The name the noise-aware classifier's training reports under.
pub const NOISE_AWARE_CLASSIFIER: &str = "noise-aware classifier";

/// Largest number of guidance weights or scales in one run (each is one more algorithm).
pub const MAX_WEIGHTS: usize = 32;
/// Largest guidance weight or scale accepted (beyond it the guided ε dwarfs the model's).
pub const MAX_WEIGHT: f64 = 1e3;

/// The diffusion actor of the study (module docs). `Default` is the sweep at the
/// default profile's budget: w and γ ∈ {0, 0.5, 1, 2, 4, 8}, best-of-64, DDIM with 10 steps, the
/// denoiser trained like the default profile's VAE (200 × 100 steps, lr 1e-3, selection every 25
/// epochs on 20 rollouts) and the noise-aware classifier like its legibility classifier (40 ×
/// 100 steps, last epoch).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DiffusionStudyConfig {
    /// The denoiser; `obs_dim`, `action_dim` and `n_goals` must be the demonstrations', and
    /// `horizon` the study's T_p (`vae_model.horizon`).
    pub denoiser: DenoiserConfig,
    /// Its training and checkpoint selection (by the unguided policy's success).
    pub denoiser_training: ModelTraining,
    /// The noise-aware goal classifier of classifier guidance; the same widths, and the
    /// denoiser's schedule.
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
        Self {
            denoiser: DenoiserConfig::default(),
            denoiser_training: quick(200, 25),
            noise_aware_classifier: NoiseAwareClassifierConfig::default(),
            noise_aware_classifier_training: quick(40, 0),
            sampler: DdimConfig::default(),
            classifier_weights: weights.clone(),
            free_scales: weights,
            best_of_n: 64,
        }
    }
}

impl DiffusionStudyConfig {
    /// Checks every field (named from the study config's root, `diffusion.…`), and the widths
    /// against the study's window (`obs_dim`, `action_dim`, T_p; the data are checked when
    /// training starts).
    pub(crate) fn validate(&self, study: &StudyConfig) -> Result<()> {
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
        self.sampler
            .validate(self.denoiser.schedule.steps)
            .map_err(|e| nested("diffusion.sampler", e))?;
        let (d, g) = (&self.denoiser, &self.noise_aware_classifier);
        for (f, found, expected) in [
            ("denoiser.obs_dim", d.obs_dim, study.vae_model.obs_dim),
            (
                "denoiser.action_dim",
                d.action_dim,
                study.vae_model.action_dim,
            ),
            ("denoiser.horizon", d.horizon, study.vae_model.horizon),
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
        if g.schedule != d.schedule {
            return bad(
                "noise_aware_classifier.schedule",
                "must be the denoiser's schedule (guidance gradients are taken at its steps)"
                    .into(),
            );
        }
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
        if !(self.free_scales.is_empty() || (d.p_uncond > 0.0 && d.p_uncond < 1.0)) {
            return bad(
                "denoiser.p_uncond",
                format!(
                    "{}: classifier-free guidance needs the conditional and the unconditional \
                     model (0 < p_uncond < 1)",
                    d.p_uncond
                ),
            );
        }
        if d.p_uncond == 0.0 {
            return bad(
                "denoiser.p_uncond",
                "0: the unguided, classifier-guided and best-of-N algorithms sample the \
                 unconditional model, which would never be trained"
                    .into(),
            );
        }
        if self.best_of_n > super::config::MAX_PROPOSALS {
            return bad(
                "best_of_n",
                format!("{} > {}", self.best_of_n, super::config::MAX_PROPOSALS),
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

/// The trained diffusion networks.
#[derive(Debug)]
pub struct DiffusionModels {
    /// The denoiser (its selected checkpoint).
    pub denoiser: Trained<Denoiser>,
    /// The noise-aware classifier (its last epoch).
    pub noise_aware_classifier: Trained<NoiseAwareClassifier>,
}

/// The diffusion policy of `guidance` and `n_samples` on the trained models (`selector`, the
/// study's legibility classifier, is used when `n_samples > 1`).
pub fn diffusion_rollout(
    models: &DiffusionModels,
    selector: &Trained<LegibilityClassifier>,
    cfg: DiffusionPolicyConfig,
) -> Result<Seeded<DiffusionPolicy>> {
    Ok(Seeded::new(DiffusionPolicy::new(
        &models.denoiser,
        Some(&models.noise_aware_classifier),
        Some(selector),
        cfg,
    )?))
}

/// `found` (the data's width) against the configured `expected`.
fn width(field: &str, configured: usize, data: usize) -> Result<()> {
    if configured == data {
        Ok(())
    } else {
        Err(Error::InvalidConfig {
            field: format!("diffusion.{field}"),
            reason: format!("{configured}, but the demonstrations' width is {data}"),
        })
    }
}

/// Train the denoiser (on `set`, every demo) and the noise-aware classifier (on the legibility
/// classifier's windows) one after the other; checkpoints in `ckpt_dir`. Resumes like the other
/// models ([`crate::training`]: Resuming).
pub(crate) fn train_diffusion(
    cfg: &StudyConfig,
    dcfg: &DiffusionStudyConfig,
    set: &TrainingSet,
    classifier_data: &ClassifierData,
    ckpt_dir: &Path,
    bars: &Bars,
    observers: &ObserverFactory<'_>,
) -> Result<(DiffusionModels, Vec<TrainingSummary>)> {
    for (f, configured, data) in [
        ("denoiser.obs_dim", dcfg.denoiser.obs_dim, set.obs_dim()),
        (
            "denoiser.action_dim",
            dcfg.denoiser.action_dim,
            set.windows().action_dim,
        ),
        (
            "denoiser.n_goals",
            dcfg.denoiser.n_goals,
            set.windows().n_goals,
        ),
    ] {
        width(f, configured, data)?;
    }
    // The denoiser, selected by the unguided policy's success (model 3).
    let mut env = rollouts::study_env(cfg)?;
    let training = &dcfg.denoiser_training;
    let unguided = dcfg.policy_config(Guidance::None, 1, cfg.action_horizon);
    let run = ModelRun {
        name: DENOISER,
        stem: CHECKPOINT_STEMS[3],
        model_idx: 3,
        training,
    };
    let (denoiser, s_denoiser, _) = train_model::<Denoiser>(
        cfg,
        run,
        dcfg.denoiser.clone(),
        set,
        ckpt_dir,
        bars,
        observers,
        |ctx| {
            let model = ctx.trained()?;
            let mut policy =
                Seeded::new(DiffusionPolicy::new(&model, None, None, unguided.clone())?);
            Ok(Some(eval_success_rate(
                &mut env,
                &mut policy,
                cfg,
                training,
                3,
            )?))
        },
    )?;

    // The noise-aware classifier on the legibility classifier's windows, last epoch (model 4).
    let run = ModelRun {
        name: NOISE_AWARE_CLASSIFIER,
        stem: CHECKPOINT_STEMS[4],
        model_idx: 4,
        training: &dcfg.noise_aware_classifier_training,
    };
    let (noise_aware_classifier, s_guide, _) = train_model::<NoiseAwareClassifier>(
        cfg,
        run,
        dcfg.noise_aware_classifier.clone(),
        &classifier_data.train,
        ckpt_dir,
        bars,
        observers,
        |_| Ok(None),
    )?;
    Ok((
        DiffusionModels {
            denoiser,
            noise_aware_classifier,
        },
        vec![s_denoiser, s_guide],
    ))
}
