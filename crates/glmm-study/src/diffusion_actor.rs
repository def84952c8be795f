//! Beyond the paper (issue 15; the paper's §3.3 and §8): a diffusion actor on the same windows,
//! made legible by explicit classifier guidance (weight w), by classifier-free guidance (scale γ)
//! or by GLMM's best-of-N selection with the study's legibility classifier, and rolled out beside
//! VAE, G-VAE and GLMM on the same demos, seeds and start states.
//!
//! What trains, on the study's windows, when [`StudyConfig::diffusion`](crate::StudyConfig::diffusion) is set:
//! * the denoiser ([`glmm_models::Denoiser`], DDPM ε-prediction, goal token dropped with
//!   probability `denoiser.p_uncond` so that one network is both the unconditional and the
//!   goal-conditioned model) on every demo, like the VAEs. Its checkpoint is selected like the
//!   VAE's: by the success of the unguided policy on evaluation rollouts, never by legibility;
//! * the noise-aware goal classifier ([`glmm_models::NoiseAwareClassifier`]) on the legibility
//!   classifier's windows (the held-out split, when `classifier_holdout` is on), its last epoch.
//!
//! With [`DiffusionStudyConfig::fit_action_scaling`], both train on actions scaled to [−1, 1]
//! by the range of the denoiser's windows (every demo), fitted once and stored in both configs,
//! so in both checkpoints.
//!
//! With [`DiffusionStudyConfig::unet`] (issue 31) the actor is diffusion_policy's conditional
//! 1-D U-Net instead ([`glmm_models::UnetDenoiser`] and [`glmm_models::UnetNoiseAwareClassifier`],
//! [`DiffusionModels::Unet`]): the same two roles, demos, budgets, trainer seeds and selection,
//! on windows of its own — T_o observations `s_{t−T_o+1..t}` and H actions from `a_{t−T_o+1}`
//! (2 and 16 by default), cut from the same demos — with the action scaling fitted on the
//! denoiser's H-step windows, and its own action horizon ([`UnetActorConfig::action_horizon`],
//! 8 by default, executed from window entry T_o − 1). The policy keeps the observation history
//! itself (reset with every rollout); best-of-N scores the legibility classifier's T_p actions
//! from the first executed one. Its checkpoints are `unet_denoiser` and
//! `unet_noise_aware_classifier`; its algorithms keep their names (`Diffusion …`), the network
//! is recorded in `config.json`.
//!
//! The actor plugs into the study as one more algorithm family: [`train`] trains its networks
//! (the study calls it after the G-VAE, on the G-VAE's thread with `jobs ≥ 2`), and
//! [`DiffusionAlgorithms`] gives its algorithms ([`algorithms`]) and their policies through
//! [`AlgorithmFamily`], as [`PaperAlgorithms`](crate::policies::PaperAlgorithms) does for VAE,
//! G-VAE and GLMM. Its configuration, [`DiffusionStudyConfig`], is a part of
//! [`StudyConfig`](crate::StudyConfig) and lives with it in the crate's `config` module.
//!
//! Their trainer seeds are models 3 and 4 of the study's training stream, so adding the diffusion
//! actor changes no other model, and its algorithms come after the others in the study list, so
//! no other algorithm's rollouts change either (`tests/diffusion_study.rs`).

use glmm_models::{
    ActionScaling, Denoiser, DenoiserSource, DiffusionPolicy, DiffusionPolicyConfig, Guidance,
    GuideSource, LegibilityClassifier, NoiseAwareClassifier, Trained, TrainingSet, UnetDenoiser,
    UnetNoiseAwareClassifier, WindowConfig,
};

use super::classifier_holdout::ClassifierData;
use super::evaluation::EvalSettings;
use super::policies::{
    Algorithm, AlgorithmFamily, DiffusionVariant, GuidanceWeight, RolloutPolicy, Seeded,
};
use super::resume::CHECKPOINT_STEMS;
use super::training::{ModelRun, TrainingContext, TrainingSummary, train_model};
use crate::config::{DiffusionStudyConfig, UnetActorConfig};
use crate::error::{Error, Result};

/// The name the denoiser's training reports under.
pub const DENOISER: &str = "denoiser";
/// The name the noise-aware classifier's training reports under.
pub const NOISE_AWARE_CLASSIFIER: &str = "noise-aware classifier";
/// The name the U-Net denoiser's training reports under.
pub const UNET_DENOISER: &str = "U-Net denoiser";
/// The name the U-Net noise-aware classifier's training reports under.
pub const UNET_NOISE_AWARE_CLASSIFIER: &str = "U-Net noise-aware classifier";

/// The trained diffusion networks: the MLP pair or, with
/// [`DiffusionStudyConfig::unet`], the U-Net pair.
// One per study, built once: the size difference does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum DiffusionModels {
    /// The MLP denoiser and noise-aware classifier on the study's windows.
    Mlp {
        /// The denoiser (its selected checkpoint).
        denoiser: Trained<Denoiser>,
        /// The noise-aware classifier (its last epoch).
        noise_aware_classifier: Trained<NoiseAwareClassifier>,
    },
    /// The U-Net denoiser and noise-aware classifier on their own windows (T_o, H).
    Unet {
        /// The denoiser (its selected checkpoint).
        denoiser: Trained<UnetDenoiser>,
        /// The noise-aware classifier (its last epoch).
        noise_aware_classifier: Trained<UnetNoiseAwareClassifier>,
    },
}

impl DiffusionModels {
    /// The denoiser, whichever network it is.
    pub fn denoiser(&self) -> &dyn DenoiserSource {
        match self {
            Self::Mlp { denoiser, .. } => denoiser,
            Self::Unet { denoiser, .. } => denoiser,
        }
    }

    /// The noise-aware classifier of classifier guidance, whichever network it is.
    pub fn guide(&self) -> &dyn GuideSource {
        match self {
            Self::Mlp {
                noise_aware_classifier,
                ..
            } => noise_aware_classifier,
            Self::Unet {
                noise_aware_classifier,
                ..
            } => noise_aware_classifier,
        }
    }
}

/// The diffusion policy of `guidance` and `n_samples` on the trained models (`selector`, the
/// study's legibility classifier, is used when `n_samples > 1`).
pub fn diffusion_rollout(
    models: &DiffusionModels,
    selector: &Trained<LegibilityClassifier>,
    cfg: DiffusionPolicyConfig,
) -> Result<Seeded<DiffusionPolicy>> {
    Ok(Seeded::new(DiffusionPolicy::new(
        models.denoiser(),
        Some(models.guide()),
        Some(selector),
        cfg,
    )?))
}

/// The diffusion algorithms of `d`, in the study list's order: unguided, CG at each weight,
/// CFG at each scale, best-of-N (when `best_of_n` ≥ 2).
///
/// # Errors
/// A weight or scale out of range, named `diffusion.classifier_weights` or
/// `diffusion.free_scales`.
pub fn algorithms(d: &DiffusionStudyConfig) -> Result<Vec<Algorithm>> {
    let mut v = vec![Algorithm::Diffusion(DiffusionVariant::Unguided)];
    for &w in &d.classifier_weights {
        v.push(Algorithm::Diffusion(DiffusionVariant::Classifier(
            GuidanceWeight::new(w, "diffusion.classifier_weights")?,
        )));
    }
    for &g in &d.free_scales {
        v.push(Algorithm::Diffusion(DiffusionVariant::ClassifierFree(
            GuidanceWeight::new(g, "diffusion.free_scales")?,
        )));
    }
    if d.best_of_n >= 2 {
        v.push(Algorithm::Diffusion(DiffusionVariant::BestOfN(d.best_of_n)));
    }
    Ok(v)
}

/// The diffusion policy configuration of a diffusion algorithm (`None` for the others).
pub fn policy_config(
    alg: Algorithm,
    d: &DiffusionStudyConfig,
    action_horizon: usize,
) -> Option<DiffusionPolicyConfig> {
    let Algorithm::Diffusion(variant) = alg else {
        return None;
    };
    let (guidance, n) = match variant {
        DiffusionVariant::Unguided => (Guidance::None, 1),
        DiffusionVariant::Classifier(w) => (Guidance::Classifier { weight: w.value() }, 1),
        DiffusionVariant::ClassifierFree(g) => (Guidance::ClassifierFree { scale: g.value() }, 1),
        DiffusionVariant::BestOfN(n) => (Guidance::None, n),
    };
    Some(d.policy_config(guidance, n, action_horizon))
}

/// The diffusion actor's algorithms on its trained networks, best-of-N selecting with the
/// study's legibility classifier.
#[derive(Debug)]
pub struct DiffusionAlgorithms<'a> {
    models: &'a DiffusionModels,
    selector: &'a Trained<LegibilityClassifier>,
    config: &'a DiffusionStudyConfig,
    action_horizon: usize,
    list: Vec<Algorithm>,
}

impl<'a> DiffusionAlgorithms<'a> {
    /// The family of `config` ([`algorithms`]) on `models`, with `selector` for best-of-N and
    /// the study's action horizon `action_horizon` (the MLP actor's; the U-Net actor has its
    /// own, [`UnetActorConfig::action_horizon`]).
    ///
    /// # Errors
    /// As [`algorithms`].
    pub fn new(
        models: &'a DiffusionModels,
        selector: &'a Trained<LegibilityClassifier>,
        config: &'a DiffusionStudyConfig,
        action_horizon: usize,
    ) -> Result<Self> {
        Ok(Self {
            models,
            selector,
            config,
            action_horizon: config.actor_action_horizon(action_horizon),
            list: algorithms(config)?,
        })
    }
}

impl AlgorithmFamily for DiffusionAlgorithms<'_> {
    fn algorithms(&self) -> &[Algorithm] {
        &self.list
    }

    fn policy(&self, alg: Algorithm) -> Result<Box<dyn RolloutPolicy>> {
        let cfg = policy_config(alg, self.config, self.action_horizon)
            .ok_or_else(|| Error::UnknownAlgorithm { found: alg.name() })?;
        Ok(Box::new(diffusion_rollout(
            self.models,
            self.selector,
            cfg,
        )?))
    }
}

/// `data` (the data's width) against the `configured` one of `field` (below `diffusion.`).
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

/// Train the actor's denoiser (on every demo; selected by the unguided policy's success on the
/// evaluation rollouts of `eval`, model 3) and noise-aware classifier (on the legibility
/// classifier's demos, its last epoch, model 4) one after the other: the MLP pair on the
/// study's windows (`set` and `classifier_data.train`), or with [`DiffusionStudyConfig::unet`]
/// the U-Net pair on windows of its own T_o and H cut from the same demos. `action_horizon` is
/// the study's (the MLP actor's T_a). Resumes like the other models ([`crate::training`]:
/// Resuming).
pub fn train(
    ctx: &TrainingContext<'_, '_>,
    dcfg: &DiffusionStudyConfig,
    eval: &EvalSettings<'_>,
    action_horizon: usize,
    set: &TrainingSet,
    classifier_data: &ClassifierData,
) -> Result<(DiffusionModels, Vec<TrainingSummary>)> {
    match &dcfg.unet {
        None => train_mlp(ctx, dcfg, eval, action_horizon, set, classifier_data),
        Some(u) => train_unet(ctx, dcfg, u, eval, set, classifier_data),
    }
}

fn train_mlp(
    ctx: &TrainingContext<'_, '_>,
    dcfg: &DiffusionStudyConfig,
    eval: &EvalSettings<'_>,
    action_horizon: usize,
    set: &TrainingSet,
    classifier_data: &ClassifierData,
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
    let (mut denoiser_cfg, mut guide_cfg) =
        (dcfg.denoiser.clone(), dcfg.noise_aware_classifier.clone());
    if dcfg.fit_action_scaling {
        let scaling = ActionScaling::fit(set)?;
        denoiser_cfg.action_scaling = Some(scaling.clone());
        guide_cfg.action_scaling = Some(scaling);
    }
    // The denoiser, selected by the unguided policy's success (model 3).
    let training = &dcfg.denoiser_training;
    let mut evaluation = eval.for_model(&training.selection, 3)?;
    let unguided = dcfg.policy_config(Guidance::None, 1, action_horizon);
    let run = ModelRun {
        name: DENOISER,
        stem: CHECKPOINT_STEMS[3],
        model_idx: 3,
        training,
    };
    let (denoiser, s_denoiser, _) = train_model::<Denoiser>(ctx, run, denoiser_cfg, set, |c| {
        let model = c.trained()?;
        let mut policy = Seeded::new(DiffusionPolicy::new(&model, None, None, unguided.clone())?);
        Ok(Some(evaluation.success_rate(&mut policy)?))
    })?;

    // The noise-aware classifier on the legibility classifier's windows, last epoch (model 4).
    let run = ModelRun {
        name: NOISE_AWARE_CLASSIFIER,
        stem: CHECKPOINT_STEMS[4],
        model_idx: 4,
        training: &dcfg.noise_aware_classifier_training,
    };
    let (noise_aware_classifier, s_guide, _) =
        train_model::<NoiseAwareClassifier>(ctx, run, guide_cfg, &classifier_data.train, |_| {
            Ok(None)
        })?;
    Ok((
        DiffusionModels::Mlp {
            denoiser,
            noise_aware_classifier,
        },
        vec![s_denoiser, s_guide],
    ))
}

/// The U-Net pair: as [`train_mlp`], on windows of T_o observations and H actions
/// (`s_{t−T_o+1..t}`, `a_{t−T_o+1..t−T_o+H}`) cut from the MLP pair's demos (every demo for the
/// denoiser, the legibility classifier's for the noise-aware classifier), with the same
/// budgets, trainer seeds (models 3 and 4) and selection, the U-Net's own T_a.
fn train_unet(
    ctx: &TrainingContext<'_, '_>,
    dcfg: &DiffusionStudyConfig,
    u: &UnetActorConfig,
    eval: &EvalSettings<'_>,
    set: &TrainingSet,
    classifier_data: &ClassifierData,
) -> Result<(DiffusionModels, Vec<TrainingSummary>)> {
    let d = &u.denoiser;
    for (f, configured, data) in [
        ("unet.denoiser.obs_dim", d.obs_dim, set.obs_dim()),
        (
            "unet.denoiser.action_dim",
            d.action_dim,
            set.windows().action_dim,
        ),
        ("unet.denoiser.n_goals", d.n_goals, set.windows().n_goals),
    ] {
        width(f, configured, data)?;
    }
    let windows = WindowConfig {
        horizon: d.horizon,
        obs_horizon: d.obs_horizon,
        action_dim: set.windows().action_dim,
        n_goals: set.windows().n_goals,
    };
    let denoiser_set =
        TrainingSet::from_demos(&classifier_data.every_demo, set.layout(), &windows)?;
    let (mut denoiser_cfg, mut guide_cfg) = (d.clone(), u.noise_aware_classifier.clone());
    if dcfg.fit_action_scaling {
        let scaling = ActionScaling::fit(&denoiser_set)?;
        denoiser_cfg.action_scaling = Some(scaling.clone());
        guide_cfg.action_scaling = Some(scaling);
    }
    // The denoiser, selected by the unguided policy's success (model 3).
    let training = &dcfg.denoiser_training;
    let mut evaluation = eval.for_model(&training.selection, 3)?;
    let unguided = dcfg.policy_config(Guidance::None, 1, u.action_horizon);
    let run = ModelRun {
        name: UNET_DENOISER,
        stem: CHECKPOINT_STEMS[5],
        model_idx: 3,
        training,
    };
    let (denoiser, s_denoiser, _) =
        train_model::<UnetDenoiser>(ctx, run, denoiser_cfg, &denoiser_set, |c| {
            let model = c.trained()?;
            let mut policy =
                Seeded::new(DiffusionPolicy::new(&model, None, None, unguided.clone())?);
            Ok(Some(evaluation.success_rate(&mut policy)?))
        })?;
    drop(denoiser_set);

    // The noise-aware classifier on the legibility classifier's demos, last epoch (model 4).
    let guide_set = TrainingSet::from_demos(
        &classifier_data.train_demos,
        classifier_data.train.layout(),
        &windows,
    )?;
    let run = ModelRun {
        name: UNET_NOISE_AWARE_CLASSIFIER,
        stem: CHECKPOINT_STEMS[6],
        model_idx: 4,
        training: &dcfg.noise_aware_classifier_training,
    };
    let (noise_aware_classifier, s_guide, _) =
        train_model::<UnetNoiseAwareClassifier>(ctx, run, guide_cfg, &guide_set, |_| Ok(None))?;
    Ok((
        DiffusionModels::Unet {
            denoiser,
            noise_aware_classifier,
        },
        vec![s_denoiser, s_guide],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MAX_WEIGHT;
    use crate::policies::{GlmmVariant, Quantile};

    #[test]
    fn diffusion_algorithms_are_named_ordered_and_configured() {
        let d = DiffusionStudyConfig {
            classifier_weights: vec![2.0, 0.5],
            free_scales: vec![0.0, 8.0],
            best_of_n: 64,
            ..DiffusionStudyConfig::default()
        };
        let list = algorithms(&d).unwrap();
        let names: Vec<String> = list.iter().map(Algorithm::name).collect();
        assert_eq!(
            names,
            [
                "Diffusion",
                "Diffusion CG (w=2)",
                "Diffusion CG (w=0.5)",
                "Diffusion CFG (scale=0)",
                "Diffusion CFG (scale=8)",
                "Diffusion best-of-N (N=64)"
            ]
        );
        for a in &list {
            assert!(a.is_diffusion() && !a.is_glmm());
            assert_eq!(a.name().parse::<Algorithm>().unwrap(), *a);
            // after every GLMM variant in the display order
            assert!(*a > Algorithm::Glmm(GlmmVariant::OodReencoded(Quantile::new(0.9).unwrap())));
        }
        let mut sorted = list.clone();
        sorted.sort();
        assert_eq!(sorted[1].name(), "Diffusion CG (w=0.5)");
        let cfg = policy_config(list[1], &d, 2).unwrap();
        assert_eq!(cfg.guidance, Guidance::Classifier { weight: 2.0 });
        assert_eq!((cfg.n_samples, cfg.action_horizon), (1, 2));
        let cfg = policy_config(list[4], &d, 1).unwrap();
        assert_eq!(cfg.guidance, Guidance::ClassifierFree { scale: 8.0 });
        let cfg = policy_config(list[5], &d, 1).unwrap();
        assert_eq!((cfg.guidance, cfg.n_samples), (Guidance::None, 64));
        assert_eq!(policy_config(Algorithm::GLMM, &d, 1), None);
        // best-of-1 is no selection: not listed
        let one = DiffusionStudyConfig {
            best_of_n: 1,
            ..d.clone()
        };
        assert_eq!(algorithms(&one).unwrap().len(), 5);
        // −0 is 0 (one algorithm, one name)
        assert_eq!(
            GuidanceWeight::new(-0.0, "w").unwrap(),
            GuidanceWeight::new(0.0, "w").unwrap()
        );
        for bad in [-1.0, f64::INFINITY, f64::NAN, MAX_WEIGHT * 2.0] {
            assert!(GuidanceWeight::new(bad, "w").is_err(), "{bad}");
        }
        for bad in [
            "Diffusion CG (w=-1)",
            "Diffusion CFG (γ=1)",
            "Diffusion best-of-N (N=x)",
        ] {
            assert!(bad.parse::<Algorithm>().is_err(), "{bad}");
        }
    }
}
