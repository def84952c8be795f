//! Training the three networks (§4.2–4.3, §5.2): the VAE (GLMM's actor and the unconditioned
//! baseline), the goal-conditioned G-VAE and the legibility classifier, all on the same windows
//! of the demonstrations.
//!
//! Checkpoint selection follows the paper ("the best performing checkpoint was used") the way
//! robomimic does it: every `selection.eval_every_epochs` epochs (and after the last epoch) the
//! current weights run `selection.eval_rollouts` rollouts on evaluation seeds disjoint from the
//! test seeds, and the checkpoint with the strictly highest success rate is kept (ties keep the
//! earlier one). The
//! VAE and G-VAE are evaluated as themselves; the classifier is evaluated as GLMM (the selected
//! VAE ranked by the classifier being trained). Selection never looks at legibility.
//!
//! # Resuming
//!
//! Each model keeps two full trainer checkpoints in `out_dir/checkpoints/`: `<model>.last` (every
//! evaluation period and at the end) and `<model>.best` (whenever the evaluation success improves).
//! Running the study again into the same `out_dir` with the same configuration resumes every model
//! from the later of the two (the best file is written first within an epoch, so after an
//! interruption between the two writes it is the newer state) and continues exactly as an
//! uninterrupted run would: the trainer's RNG, batch sampler and Adam moments are in the
//! checkpoint, the evaluation rollouts use fixed seeds, and the selection is rebuilt from the
//! checkpoint's evaluation history and the best file (the trainer's own tracking:
//! [`Trainer::resume_last_or_best`], [`Trainer::selected`]). A finished model is not retrained.
//! Before anything is resumed, the run is checked against the folder's fingerprint (every config
//! field but `out_dir` and `quiet`, the demos file's hash, the classifier's parent VAE
//! checkpoint; [`crate::resume`]); a difference is [`Error::ResumeMismatch`] naming the field.
//! A larger `train.n_epochs` continues training when the recorded one is a multiple of the
//! model's `selection.eval_every_epochs`. A checkpoint that does not fit the model, training,
//! normaliser or window config (e.g. copied in by hand) is the trainer's typed error naming the
//! file.

use std::path::{Path, PathBuf};

use glmm_models::{
    CheckpointFiles, ClassifierConfig, EvalContext, FitObserver, FitOptions, GlmmConfig,
    LegibilityClassifier, TrainConfig, Trained, Trainer, TrainingSet, Vae, VaeConfig,
};
use glmm_sim::TwoBlockEnv;
use serde::{Deserialize, Serialize};
use study_kit::progress::Bars;

use super::classifier_holdout::{self, ClassifierData};
use super::config::{ModelTraining, StudyConfig};
use super::diffusion_actor::{DiffusionModels, train_diffusion};
use super::policies::{Algorithm, RolloutPolicy, glmm_rollout, vae_rollout};
use super::progress::Tee;
use super::resume::Resume;
use super::rollouts::{self, RolloutSeeds};
use super::seeds::{self, Stream};
use crate::error::{Error, Result};

/// One checkpoint evaluation.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct EvalPoint {
    /// Epoch just finished.
    pub epoch: usize,
    /// Success rate of the evaluation rollouts.
    pub success_rate: f64,
}

/// What training one model did.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrainingSummary {
    /// "VAE", "G-VAE" or "classifier".
    pub model: String,
    /// Epochs trained.
    pub epochs: usize,
    /// Gradient steps trained.
    pub steps: u64,
    /// Mean losses of the first epoch.
    pub first_losses: Vec<(String, f64)>,
    /// Mean losses of the last epoch.
    pub final_losses: Vec<(String, f64)>,
    /// Mean total loss of every epoch.
    pub loss_curve: Vec<f64>,
    /// Checkpoint evaluations.
    pub evaluations: Vec<EvalPoint>,
    /// Epoch of the checkpoint used for the test rollouts.
    pub selected_epoch: usize,
    /// Its evaluation success rate (None without evaluation: the last epoch is used).
    pub selected_success_rate: Option<f64>,
    /// Classifier only: accuracy on the training windows, overall and per third of each demo
    /// (early / middle / late windows). Not a held-out estimate.
    pub classifier_accuracy: Option<ClassifierAccuracy>,
    /// The epoch this run resumed from (None for a fresh start).
    #[serde(default)]
    pub resumed_from_epoch: Option<usize>,
    /// Classifier only, with `classifier_holdout`: measured on the held-out demos
    /// ([`crate::classifier_holdout`]).
    #[serde(default)]
    pub held_out: Option<crate::classifier_holdout::WindowAccuracy>,
}

/// Training-window accuracy of the legibility classifier.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ClassifierAccuracy {
    /// Over all windows.
    pub overall: f64,
    /// Windows starting in the first third of their demo.
    pub early: f64,
    /// Middle third.
    pub middle: f64,
    /// Last third.
    pub late: f64,
    /// Mean P(target | window) over the first third (how confident it is early on).
    pub early_mean_p_target: f64,
}

/// The trained networks.
#[derive(Debug)]
pub struct TrainedModels {
    /// The unconditioned VAE (baseline and GLMM's actor).
    pub vae: Trained<Vae>,
    /// The goal-conditioned VAE.
    pub gvae: Trained<Vae>,
    /// The legibility classifier.
    pub classifier: Trained<LegibilityClassifier>,
    /// The diffusion actor's networks, when [`StudyConfig::diffusion`] is set.
    pub diffusion: Option<DiffusionModels>,
}

/// The trainer configuration of model `model` (0 = VAE, 1 = G-VAE, 2 = classifier): the
/// configured one with the seed derived from the study's master seed.
fn train_config(cfg: &StudyConfig, training: &ModelTraining, model: u64) -> TrainConfig {
    TrainConfig {
        seed: seeds::derive(cfg.seed, Stream::Training, model, 0),
        ..training.train.clone()
    }
}

fn due(training: &ModelTraining, epoch: usize) -> bool {
    let every = training.selection.eval_every_epochs;
    every > 0 && (epoch.is_multiple_of(every) || epoch == training.train.n_epochs)
}

/// Evaluation every epoch (the hook decides which epochs are due), the latest state every
/// evaluation period, the best state on improvement.
fn fit_options(files: &CheckpointFiles, training: &ModelTraining) -> FitOptions {
    let every = training.selection.eval_every_epochs;
    files.fit_options(
        if every > 0 { 1 } else { 0 },
        if every > 0 {
            every
        } else {
            (training.train.n_epochs / 10).max(1)
        },
    )
}

/// A fresh trainer, or the one the checkpoints of an interrupted (or finished) run describe
/// ([`Trainer::resume_last_or_best`]; module docs: Resuming).
fn start_or_resume<M: glmm_models::TrainableModel>(
    name: &str,
    files: &CheckpointFiles,
    model_cfg: M::Config,
    train: TrainConfig,
    set: &TrainingSet,
    quiet: bool,
) -> Result<Trainer<M>> {
    let trainer = Trainer::resume_last_or_best(files, model_cfg, train, set)?;
    if trainer.epoch() > 0 && !quiet {
        eprintln!(
            "{name}: resuming from {} at epoch {}",
            files.last.parent().unwrap_or(Path::new(".")).display(),
            trainer.epoch()
        );
    }
    Ok(trainer)
}

/// Success rate of `training.selection.eval_rollouts` checkpoint-selection rollouts of `policy` (model
/// `model_idx`'s evaluation seeds, the same at every evaluation).
pub(crate) fn eval_success_rate(
    env: &mut TwoBlockEnv,
    policy: &mut dyn RolloutPolicy,
    cfg: &StudyConfig,
    training: &ModelTraining,
    model_idx: u64,
) -> Result<f64> {
    let rs = rollouts::run_rollouts(
        env,
        policy,
        training.selection.eval_rollouts,
        cfg.horizon,
        RolloutSeeds::eval(cfg.seed, model_idx),
        None,
    )?;
    Ok(rollouts::success_rate(&rs))
}

fn summarise<M: glmm_models::TrainableModel>(
    name: &str,
    trainer: &Trainer<M>,
    resumed_from_epoch: Option<usize>,
) -> TrainingSummary {
    let h = trainer.history();
    let best = trainer.state().best.as_ref();
    TrainingSummary {
        model: name.to_string(),
        epochs: trainer.epoch(),
        steps: trainer.step(),
        first_losses: h.first().map(|r| r.losses.clone()).unwrap_or_default(),
        final_losses: h.last().map(|r| r.losses.clone()).unwrap_or_default(),
        loss_curve: h
            .iter()
            .map(|r| r.losses.first().map(|l| l.1).unwrap_or(f64::NAN))
            .collect(),
        evaluations: h
            .iter()
            .filter_map(|r| {
                r.eval_score.map(|s| EvalPoint {
                    epoch: r.epoch,
                    success_rate: s,
                })
            })
            .collect(),
        selected_epoch: best.map(|b| b.epoch).unwrap_or(trainer.epoch()),
        selected_success_rate: best.map(|b| b.score),
        classifier_accuracy: None,
        resumed_from_epoch,
        held_out: None,
    }
}

/// Which model a [`train_model`] call trains: its display name, checkpoint stem, index among
/// the study's training seeds ([`train_config`]; 0 VAE, 1 G-VAE, 2 classifier, 3 denoiser,
/// 4 noise-aware classifier) and its training settings.
pub(crate) struct ModelRun<'a> {
    pub name: &'a str,
    pub stem: &'a str,
    pub model_idx: u64,
    pub training: &'a ModelTraining,
}

/// The one training loop of the study's models: start or resume `run` in `ckpt_dir`
/// ([`start_or_resume`]), train it to its budget on `set` with `eval` as the checkpoint-selection
/// hook, called on the epochs [`due`] for evaluation only, drawing a progress bar and calling the
/// caller's observer. Returns the selected model, its summary and the file holding the selected
/// weights (the best one, or the last without evaluation).
#[allow(clippy::too_many_arguments)]
pub(crate) fn train_model<M: glmm_models::TrainableModel>(
    cfg: &StudyConfig,
    run: ModelRun<'_>,
    model_cfg: M::Config,
    set: &TrainingSet,
    ckpt_dir: &Path,
    bars: &Bars,
    observers: &ObserverFactory<'_>,
    mut eval: impl FnMut(&EvalContext<'_, M>) -> Result<Option<f64>>,
) -> Result<(Trained<M>, TrainingSummary, PathBuf)> {
    let files = CheckpointFiles::in_dir(ckpt_dir, run.stem);
    let mut trainer = start_or_resume::<M>(
        run.name,
        &files,
        model_cfg,
        train_config(cfg, run.training, run.model_idx),
        set,
        cfg.quiet,
    )?;
    let opts = fit_options(&files, run.training);
    let resumed = (trainer.epoch() > 0).then_some(trainer.epoch());
    let mut bar = crate::progress::TrainingBar::new(bars.clone(), run.name);
    let mut caller = observers(run.name);
    let mut observers = Tee(&mut bar, caller.as_mut());
    trainer.fit(set, &opts, &mut observers, |ctx| {
        if due(run.training, ctx.record.epoch) {
            eval(ctx)
        } else {
            Ok(None)
        }
    })?;
    let summary = summarise(run.name, &trainer, resumed);
    let selected_file = if trainer.state().best.is_some() {
        files.best.clone()
    } else {
        files.last.clone()
    };
    Ok((trainer.selected(&files.best)?, summary, selected_file))
}

/// Train one (G-)VAE with rollout-based checkpoint selection.
fn train_vae(
    cfg: &StudyConfig,
    set: &TrainingSet,
    goal_conditioned: bool,
    ckpt_dir: &Path,
    bars: &Bars,
    observers: &ObserverFactory<'_>,
) -> Result<(Trained<Vae>, TrainingSummary, PathBuf)> {
    let mut env = rollouts::study_env(cfg)?;
    let (alg, training, model_idx) = if goal_conditioned {
        (Algorithm::GVae, &cfg.gvae, 1)
    } else {
        (Algorithm::Vae, &cfg.vae, 0)
    };
    let name = alg.name();
    let name = name.as_str();
    let vae_cfg = VaeConfig {
        goal_dim: if goal_conditioned {
            set.windows().n_goals
        } else {
            0
        },
        ..cfg.vae_model.clone()
    };
    let run = ModelRun {
        name,
        stem: if goal_conditioned { "gvae" } else { "vae" },
        model_idx,
        training,
    };
    train_model::<Vae>(cfg, run, vae_cfg, set, ckpt_dir, bars, observers, |ctx| {
        let mut policy = vae_rollout(&ctx.trained()?, cfg.action_horizon)?;
        let sr = eval_success_rate(&mut env, &mut policy, cfg, training, model_idx)?;
        Ok(Some(sr))
    })
}

/// Train the classifier, selecting the checkpoint by GLMM rollouts with `vae` as the actor.
fn train_classifier(
    cfg: &StudyConfig,
    data: &ClassifierData,
    vae: &Trained<Vae>,
    ckpt_dir: &Path,
    bars: &Bars,
    observers: &ObserverFactory<'_>,
) -> Result<(Trained<LegibilityClassifier>, TrainingSummary)> {
    let set = &data.train;
    let mut env = rollouts::study_env(cfg)?;
    let training = &cfg.classifier;
    let clf_cfg = ClassifierConfig {
        obs_dim: set.obs_dim(),
        action_dim: set.windows().action_dim,
        horizon: cfg.vae_model.horizon,
        n_goals: set.windows().n_goals,
        ..ClassifierConfig::default()
    };
    let glmm_cfg = GlmmConfig {
        n_proposals: cfg.n_proposals,
        action_horizon: cfg.action_horizon,
        ..GlmmConfig::default()
    };
    let run = ModelRun {
        name: CLASSIFIER,
        stem: "classifier",
        model_idx: 2,
        training,
    };
    let (model, mut summary, _) = train_model::<LegibilityClassifier>(
        cfg,
        run,
        clf_cfg,
        set,
        ckpt_dir,
        bars,
        observers,
        |ctx| {
            let mut policy = glmm_rollout(vae, &ctx.trained()?, glmm_cfg.clone())?;
            let sr = eval_success_rate(&mut env, &mut policy, cfg, training, 2)?;
            Ok(Some(sr))
        },
    )?;
    summary.classifier_accuracy = Some(
        classifier_holdout::measure(&model, set, &data.train_lengths, &data.train_modes)?
            .as_classifier_accuracy(),
    );
    summary.held_out = data
        .held_out
        .as_ref()
        .map(|h| h.measure(&model))
        .transpose()?;
    Ok((model, summary))
}

/// `vae_model.obs_dim` and `action_dim` against the widths of the training set.
fn check_widths(cfg: &StudyConfig, set: &TrainingSet) -> Result<()> {
    for (field, configured, data) in [
        ("vae_model.obs_dim", cfg.vae_model.obs_dim, set.obs_dim()),
        (
            "vae_model.action_dim",
            cfg.vae_model.action_dim,
            set.windows().action_dim,
        ),
    ] {
        if configured != data {
            return Err(Error::InvalidConfig {
                field: field.into(),
                reason: format!("{configured}, but the demonstrations' width is {data}"),
            });
        }
    }
    Ok(())
}

/// The name the classifier's training reports under (the VAEs report as [`Algorithm::name`]:
/// "VAE", "G-VAE").
pub const CLASSIFIER: &str = "classifier";

/// Makes the caller's [`FitObserver`] for one model's training, given the model's name ("VAE",
/// "G-VAE" or [`CLASSIFIER`]); called once per model, also for a model that is already trained.
/// Models may train at the same time on different threads (`jobs ≥ 2`), each with its own observer.
pub type ObserverFactory<'a> = dyn Fn(&str) -> Box<dyn FitObserver + Send + 'a> + Sync + 'a;

/// Train VAE, G-VAE and the classifier; checkpoints go to `out_dir/checkpoints/`. Progress of
/// each model's training goes to a bar in `bars` and to the observer `observers` makes for it.
/// With `jobs ≥ 2` the G-VAE trains on its own thread while the VAE and then the classifier (whose
/// checkpoint selection needs the VAE) train on the calling thread; with `jobs = 1` the three train
/// one after the other in that order. Every model has its own seeded trainer and its own
/// environment for its evaluation rollouts, so the results do not depend on `jobs`. Before the
/// classifier trains, the VAE checkpoint it is selected with is checked against the folder's
/// fingerprint ([`Resume::check_classifier_parent`], when `classifier.selection.eval_every_epochs
/// > 0`).
///
/// # Errors
/// `vae_model.obs_dim` or `action_dim` other than the widths of `set`;
/// [`Error::ResumeMismatch`] for a changed classifier parent; any training, checkpoint or
/// evaluation error (with `jobs ≥ 2` the G-VAE's (and the diffusion actor's) training finishes before an error of the VAE or
/// the classifier is returned; the VAE's error wins when both fail).
pub fn train_all(
    cfg: &StudyConfig,
    set: &TrainingSet,
    classifier_data: &ClassifierData,
    resume: &mut Resume,
    jobs: usize,
    bars: &Bars,
    observers: &ObserverFactory<'_>,
) -> Result<(TrainedModels, Vec<TrainingSummary>)> {
    check_widths(cfg, set)?;
    let ckpt_dir = cfg.out_dir.join("checkpoints");
    std::fs::create_dir_all(&ckpt_dir).map_err(|e| Error::Io {
        file: ckpt_dir.clone(),
        action: "create checkpoint folder".into(),
        source: e,
    })?;
    let vae_then_classifier = |resume: &mut Resume| {
        let (vae, s_vae, vae_file) = train_vae(cfg, set, false, &ckpt_dir, bars, observers)?;
        if cfg.classifier.selection.eval_every_epochs > 0 {
            resume.check_classifier_parent(&vae_file)?;
        }
        let (clf, s_clf) =
            train_classifier(cfg, classifier_data, &vae, &ckpt_dir, bars, observers)?;
        Ok::<_, Error>((vae, s_vae, clf, s_clf))
    };
    let gvae = || train_vae(cfg, set, true, &ckpt_dir, bars, observers);
    let diffusion = || match &cfg.diffusion {
        Some(d) => train_diffusion(cfg, d, set, classifier_data, &ckpt_dir, bars, observers)
            .map(|(m, s)| (Some(m), s)),
        None => Ok((None, Vec::new())),
    };
    let ((vae, s_vae, classifier, s_clf), (gvae, s_gvae, _), (diffusion, s_diffusion)) =
        if jobs >= 2 {
            // The diffusion actor trains after the G-VAE on its thread (it needs neither VAE).
            std::thread::scope(|s| {
                let g = s.spawn(|| Ok::<_, Error>((gvae()?, diffusion()?)));
                let first = vae_then_classifier(resume);
                let second = g.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
                let first = first?;
                let (g, d) = second?;
                Ok::<_, Error>((first, g, d))
            })?
        } else {
            // The order of the sequential study: VAE, G-VAE, classifier, diffusion actor.
            let (vae, s_vae, vae_file) = train_vae(cfg, set, false, &ckpt_dir, bars, observers)?;
            if cfg.classifier.selection.eval_every_epochs > 0 {
                resume.check_classifier_parent(&vae_file)?;
            }
            let g = gvae()?;
            let (clf, s_clf) =
                train_classifier(cfg, classifier_data, &vae, &ckpt_dir, bars, observers)?;
            ((vae, s_vae, clf, s_clf), g, diffusion()?)
        };
    let mut summaries = vec![s_vae, s_gvae, s_clf];
    summaries.extend(s_diffusion);
    Ok((
        TrainedModels {
            vae,
            gvae,
            classifier,
            diffusion,
        },
        summaries,
    ))
}
