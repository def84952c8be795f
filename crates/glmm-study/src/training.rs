//! Training the three networks (§4.2–4.3, §5.2): the VAE (GLMM's actor and the unconditioned
//! baseline), the goal-conditioned G-VAE and the legibility classifier, all on the same windows
//! of the demonstrations; and [`train_model`], the one training loop of every model of the study
//! (the diffusion actor's too).
//!
//! This module runs no rollout: checkpoint selection is the trainer's evaluation hook, which the
//! caller passes in (the study builds it in [`crate::evaluation`]).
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
//! checkpoint; [`Resume`](crate::Resume)); a difference is [`Error::ResumeMismatch`] naming the field.
//! A larger `train.n_epochs` continues training when the recorded one is a multiple of the
//! model's `selection.eval_every_epochs`. A checkpoint that does not fit the model, training,
//! normaliser or window config (e.g. copied in by hand) is the trainer's typed error naming the
//! file.

use std::path::{Path, PathBuf};

use glmm_models::{
    CheckpointFiles, ClassifierConfig, EvalContext, FitObserver, FitOptions, LegibilityClassifier,
    TrainConfig, Trained, Trainer, TrainingSet, Vae, VaeConfig,
};
use serde::{Deserialize, Serialize};
use study_kit::progress::Bars;

pub use super::classifier_holdout::ClassifierAccuracy;
use super::classifier_holdout::{self, ClassifierData};
use super::config::ModelTraining;
use super::progress::{Tee, TrainingBar};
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

/// The trained networks of the paper's algorithms.
#[derive(Debug)]
pub struct TrainedModels {
    /// The unconditioned VAE (baseline and GLMM's actor).
    pub vae: Trained<Vae>,
    /// The goal-conditioned VAE.
    pub gvae: Trained<Vae>,
    /// The legibility classifier.
    pub classifier: Trained<LegibilityClassifier>,
}

/// The name the VAE's training reports under (its [`Algorithm::name`](crate::Algorithm::name)).
pub const VAE: &str = "VAE";
/// The name the G-VAE's training reports under (its [`Algorithm::name`](crate::Algorithm::name)).
pub const GVAE: &str = "G-VAE";
/// The name the classifier's training reports under.
pub const CLASSIFIER: &str = "classifier";

/// Makes the caller's [`FitObserver`] for one model's training, given the model's name ([`VAE`],
/// [`GVAE`], [`CLASSIFIER`], or the diffusion actor's); called once per model, also for a model
/// that is already trained. Models may train at the same time on different threads (`jobs ≥ 2`),
/// each with its own observer.
pub type ObserverFactory<'a> = dyn Fn(&str) -> Box<dyn FitObserver + Send + 'a> + Sync + 'a;

/// What every model's training shares: the study's master seed (each model's trainer seed is
/// derived from it), the checkpoint folder, the progress bars and the caller's observers.
#[derive(Clone, Copy)]
pub struct TrainingContext<'a, 'o> {
    /// The study's master seed.
    pub seed: u64,
    /// No "resuming" messages.
    pub quiet: bool,
    /// `out_dir/checkpoints`.
    pub ckpt_dir: &'a Path,
    /// One progress bar per model.
    pub bars: &'a Bars,
    /// The caller's observers.
    pub observers: &'a ObserverFactory<'o>,
}

impl std::fmt::Debug for TrainingContext<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrainingContext")
            .field("seed", &self.seed)
            .field("quiet", &self.quiet)
            .field("ckpt_dir", &self.ckpt_dir)
            .field("bars", &self.bars)
            .finish_non_exhaustive()
    }
}

/// The trainer configuration of model `model` (0 = VAE, 1 = G-VAE, 2 = classifier, 3 =
/// denoiser, 4 = noise-aware classifier, of either diffusion actor): the configured one with the seed derived from the
/// study's master seed.
fn train_config(master_seed: u64, training: &ModelTraining, model: u64) -> TrainConfig {
    TrainConfig {
        seed: seeds::derive(master_seed, Stream::Training, model, 0),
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
/// the study's training seeds (its trainer seed derives from the master seed and it; 0 VAE, 1 G-VAE, 2 classifier, 3 denoiser,
/// 4 noise-aware classifier) and its training settings.
#[derive(Clone, Copy, Debug)]
pub struct ModelRun<'a> {
    /// Display name (what the bar and the observer are given).
    pub name: &'a str,
    /// Checkpoint stem (one of the study's seven: `vae`, `gvae`, `classifier`, and the MLP and
    /// U-Net diffusion actors' denoiser and noise-aware classifier).
    pub stem: &'a str,
    /// Index among the study's training seeds.
    pub model_idx: u64,
    /// Its budget and checkpoint selection.
    pub training: &'a ModelTraining,
}

/// The one training loop of the study's models: start or resume `run` in `ctx.ckpt_dir`
/// (from the later of its last and best checkpoints), train it to its budget on `set` with `eval` as the checkpoint-selection
/// hook, called on the epochs due for evaluation only (it returns the success rate, or `None`
/// for no evaluation), drawing a progress bar and calling the caller's observer. Returns the
/// selected model, its summary and the file holding the selected weights (the best one, or the
/// last without evaluation).
pub fn train_model<M: glmm_models::TrainableModel>(
    ctx: &TrainingContext<'_, '_>,
    run: ModelRun<'_>,
    model_cfg: M::Config,
    set: &TrainingSet,
    mut eval: impl FnMut(&EvalContext<'_, M>) -> Result<Option<f64>>,
) -> Result<(Trained<M>, TrainingSummary, PathBuf)> {
    let files = CheckpointFiles::in_dir(ctx.ckpt_dir, run.stem);
    let mut trainer = start_or_resume::<M>(
        run.name,
        &files,
        model_cfg,
        train_config(ctx.seed, run.training, run.model_idx),
        set,
        ctx.quiet,
    )?;
    let opts = fit_options(&files, run.training);
    let resumed = (trainer.epoch() > 0).then_some(trainer.epoch());
    let mut bar = TrainingBar::new(ctx.bars.clone(), run.name);
    let mut caller = (ctx.observers)(run.name);
    let mut observers = Tee(&mut bar, caller.as_mut());
    trainer.fit(set, &opts, &mut observers, |c| {
        if due(run.training, c.record.epoch) {
            eval(c)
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

/// Train one (G-)VAE of `vae_model` (the G-VAE with the goal one-hot of `set`'s goals) with
/// `eval` as its checkpoint selection ([`crate::evaluation::vae_selection`]). Returns the model,
/// its summary and the file of its selected weights.
pub fn train_vae(
    ctx: &TrainingContext<'_, '_>,
    vae_model: &VaeConfig,
    training: &ModelTraining,
    goal_conditioned: bool,
    set: &TrainingSet,
    eval: impl FnMut(&EvalContext<'_, Vae>) -> Result<Option<f64>>,
) -> Result<(Trained<Vae>, TrainingSummary, PathBuf)> {
    let (name, stem, model_idx) = if goal_conditioned {
        (GVAE, "gvae", 1)
    } else {
        (VAE, "vae", 0)
    };
    let vae_cfg = VaeConfig {
        goal_dim: if goal_conditioned {
            set.windows().n_goals
        } else {
            0
        },
        ..vae_model.clone()
    };
    let run = ModelRun {
        name,
        stem,
        model_idx,
        training,
    };
    train_model::<Vae>(ctx, run, vae_cfg, set, eval)
}

/// Train the legibility classifier on `data.train` (windows of `horizon` steps) with `eval` as
/// its checkpoint selection ([`crate::evaluation::glmm_selection`]: GLMM rollouts with the
/// selected VAE as the actor), then measure it on its training windows and, with a hold-out, on
/// the held-out demos.
pub fn train_classifier(
    ctx: &TrainingContext<'_, '_>,
    horizon: usize,
    training: &ModelTraining,
    data: &ClassifierData,
    eval: impl FnMut(&EvalContext<'_, LegibilityClassifier>) -> Result<Option<f64>>,
) -> Result<(Trained<LegibilityClassifier>, TrainingSummary)> {
    let set = &data.train;
    let clf_cfg = ClassifierConfig {
        obs_dim: set.obs_dim(),
        action_dim: set.windows().action_dim,
        horizon,
        n_goals: set.windows().n_goals,
        ..ClassifierConfig::default()
    };
    let run = ModelRun {
        name: CLASSIFIER,
        stem: "classifier",
        model_idx: 2,
        training,
    };
    let (model, mut summary, _) =
        train_model::<LegibilityClassifier>(ctx, run, clf_cfg, set, eval)?;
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
///
/// # Errors
/// [`Error::InvalidConfig`] naming `vae_model.obs_dim` or `vae_model.action_dim`.
pub fn check_widths(vae_model: &VaeConfig, set: &TrainingSet) -> Result<()> {
    for (field, configured, data) in [
        ("vae_model.obs_dim", vae_model.obs_dim, set.obs_dim()),
        (
            "vae_model.action_dim",
            vae_model.action_dim,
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
