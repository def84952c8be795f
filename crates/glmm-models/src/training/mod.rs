//! Seeded training of the VAE / G-VAE and the legibility classifier.
//!
//! * One [`ChaCha8Rng`] seeded from [`TrainConfig::seed`] draws, in this order, the initial
//!   weights, then for every step the minibatch (shuffled epochs over the windows, without
//!   replacement, last partial batch dropped like robomimic's `DataLoader(drop_last=True)`) and
//!   the reparameterisation noise. candle's own RNG is never used.
//! * An "epoch" is [`TrainConfig::steps_per_epoch`] gradient steps (robomimic: 100), not a pass
//!   over the data.
//! * [`Trainer::fit`] calls the caller's evaluation hook every `eval_every` epochs (e.g. policy
//!   rollouts) and keeps the best-scoring checkpoint; it writes the latest checkpoint every
//!   `checkpoint_every` epochs. [`Trainer::resume`] continues from a checkpoint exactly as the
//!   uninterrupted run would (weights, Adam moments and step, RNG and sampler state are saved);
//!   [`Trainer::resume_last_or_best`] does so from a run's pair of [`CheckpointFiles`], and
//!   [`Trainer::selected`] returns the best-scoring model.
//! * Progress is reported to a [`FitObserver`] the caller plugs in (`()` observes nothing); the
//!   library draws nothing itself.
//!
//! Layout: [`trainable`] (the [`TrainableModel`] trait; each model implements it in its own
//! file), [`sampler`] ([`BatchSampler`]), [`records`] (epoch records, resumable state,
//! [`Trained`]) and this module ([`TrainConfig`], [`Trainer`]).

pub(crate) mod ema;
pub(crate) mod records;
pub(crate) mod sampler;
pub(crate) mod trainable;

use std::path::{Path, PathBuf};

use candle_core::Tensor;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::adam::{Adam, AdamConfig};
use crate::error::{Error, Result, invalid_config};
use crate::mlp::ParamSet;
use crate::windows::{ObsNormaliser, TrainingSet, WindowConfig};

pub use ema::EmaConfig;
pub use records::{BestRecord, EpochRecord, Trained, TrainerState};
pub use sampler::BatchSampler;
pub(crate) use trainable::dim_check;
pub use trainable::{Batch, HostStep, TrainableModel};

/// Training hyper-parameters (defaults: robomimic BC-VAE / the paper).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Adam settings (lr 1e-4).
    pub adam: AdamConfig,
    /// Minibatch size (100).
    pub batch_size: usize,
    /// Gradient steps per epoch (100).
    pub steps_per_epoch: usize,
    /// Epochs to train (paper: 2000).
    pub n_epochs: usize,
    /// Seed of the single training RNG (init, batches, noise).
    pub seed: u64,
    /// Flush subnormal floats to zero in the optimiser: every Adam update is computed as an FPU
    /// in flush-to-zero + denormals-are-zero mode computes it, emulated in software
    /// (the crate docs' "Subnormals"; the FPU's control register is never touched), so the moments and
    /// parameters never hold a subnormal. Late in training the first moments of dead ReLU units
    /// decay into the subnormal range and stay there, and tiny gradients make (1 − β₂)g²
    /// subnormal; arithmetic on subnormals is ~80× slower. `false` keeps IEEE subnormals in the
    /// update and the hand-written VAE and classifier gradients (which with the flush count
    /// values below 2⁻¹⁰⁰ as 0): plain IEEE everywhere, slower late in
    /// training (bench `vae_train_step_late`), results different only in such tiny values. Part
    /// of the resume key: a run resumes only with the value it was started with. Checkpoints of
    /// earlier versions, whose `true` meant the x86 MXCSR FTZ + DAZ mode during the whole step,
    /// resume with the software flush.
    pub flush_denormals: bool,
    /// An exponential moving average of the weights ([`EmaConfig`]; diffusion_policy's `EMAModel`):
    /// when set, evaluation, [`Trainer::trained`] and [`crate::load_trained`] use the averaged
    /// weights. `None` (the default, omitted from the JSON) trains and returns the weights
    /// themselves. Part of the resume key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ema: Option<EmaConfig>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            adam: AdamConfig::default(),
            batch_size: 100,
            steps_per_epoch: 100,
            n_epochs: 2000,
            seed: 0,
            flush_denormals: true,
            ema: None,
        }
    }
}

impl TrainConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.adam.validate()?;
        if self.batch_size == 0 {
            return Err(invalid_config("train.batch_size", "must be ≥ 1"));
        }
        if self.steps_per_epoch == 0 {
            return Err(invalid_config("train.steps_per_epoch", "must be ≥ 1"));
        }
        if let Some(e) = &self.ema {
            e.validate()?;
        }
        Ok(())
    }

    /// The fields that must agree between a checkpoint and a resumed run (all but `n_epochs`).
    fn resume_key(&self) -> TrainConfig {
        TrainConfig {
            n_epochs: 0,
            ..self.clone()
        }
    }
}

/// Progress of [`Trainer::fit`], reported to whatever the caller plugs in (a progress bar, a
/// log); every method has a no-op default, and `()` observes nothing.
pub trait FitObserver {
    /// Training of a `kind` model ([`TrainableModel::KIND`]) starts with `total_steps` gradient
    /// steps to go.
    fn on_start(&mut self, _kind: &str, _total_steps: u64) {}
    /// Gradient step `step` (the count of completed steps) is done.
    fn on_step(&mut self, _step: u64) {}
    /// An epoch is done (after its evaluation, if one ran).
    fn on_epoch(&mut self, _rec: &EpochRecord) {}
    /// Training is done.
    fn on_finish(&mut self) {}
}

impl FitObserver for () {}

/// The latest and the best checkpoint file of one training run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CheckpointFiles {
    /// Written every checkpoint period and at the end.
    pub last: PathBuf,
    /// Written whenever the evaluation score improves.
    pub best: PathBuf,
}

impl CheckpointFiles {
    /// `dir/<stem>.last.safetensors` and `dir/<stem>.best.safetensors`.
    pub fn in_dir(dir: &Path, stem: &str) -> Self {
        Self {
            last: dir.join(format!("{stem}.last.safetensors")),
            best: dir.join(format!("{stem}.best.safetensors")),
        }
    }

    /// [`FitOptions`] writing these files: evaluate every `eval_every` epochs, the latest state
    /// every `checkpoint_every` epochs.
    pub fn fit_options(&self, eval_every: usize, checkpoint_every: usize) -> FitOptions {
        FitOptions {
            eval_every,
            checkpoint_path: Some(self.last.clone()),
            checkpoint_every,
            best_path: Some(self.best.clone()),
        }
    }
}

/// Where [`Trainer::fit`] evaluates and writes checkpoints.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FitOptions {
    /// Call the evaluation hook every this many epochs (0 = never).
    pub eval_every: usize,
    /// Write the latest checkpoint here every `checkpoint_every` epochs and at the end.
    pub checkpoint_path: Option<PathBuf>,
    /// Checkpoint period in epochs (0 = only at the end).
    pub checkpoint_every: usize,
    /// Write the best-scoring checkpoint here whenever the hook's score improves.
    pub best_path: Option<PathBuf>,
}

/// What the evaluation hook sees.
#[derive(Debug)]
pub struct EvalContext<'a, M> {
    /// The model as trained so far (its weights' average when [`TrainConfig::ema`] is set).
    pub model: &'a M,
    /// Observation statistics of the training set.
    pub normaliser: &'a ObsNormaliser,
    /// Window configuration.
    pub windows: &'a WindowConfig,
    /// The epoch just finished.
    pub record: &'a EpochRecord,
}

impl<M: TrainableModel> EvalContext<'_, M> {
    /// A deep copy as a [`Trained`] model (independent of further training).
    pub fn trained(&self) -> Result<Trained<M>> {
        snapshot(self.model, self.normaliser, self.windows)
    }
}

/// A deep copy of `model` with its normaliser and windows (independent of further training).
fn snapshot<M: TrainableModel>(
    model: &M,
    normaliser: &ObsNormaliser,
    windows: &WindowConfig,
) -> Result<Trained<M>> {
    Ok(Trained {
        model: M::bind(model.config(), model.params().deep_clone()?)?,
        normaliser: normaliser.clone(),
        windows: windows.clone(),
    })
}

/// Result of [`Trainer::fit`].
#[derive(Clone, Debug, PartialEq)]
pub struct FitReport {
    /// All epochs so far (including those before a resume).
    pub history: Vec<EpochRecord>,
    /// The best evaluation, if the hook ever returned a score.
    pub best: Option<BestRecord>,
}

/// Trains one model on one [`TrainingSet`].
pub struct Trainer<M: TrainableModel> {
    pub(crate) model: M,
    pub(crate) train: TrainConfig,
    pub(crate) adam: Adam,
    pub(crate) state: TrainerState,
    pub(crate) normaliser: ObsNormaliser,
    pub(crate) windows: WindowConfig,
    pub(crate) scratch: M::Scratch,
    /// The weights' average, bound as a model (`Some` exactly when `train.ema` is).
    pub(crate) ema: Option<M>,
}

impl<M: TrainableModel> std::fmt::Debug for Trainer<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer")
            .field("kind", &M::KIND)
            .field("epoch", &self.state.epoch)
            .field("step", &self.state.step)
            .field("train", &self.train)
            .finish_non_exhaustive()
    }
}

impl<M: TrainableModel> Trainer<M> {
    /// A fresh run: validates both configs against the set and initialises the weights from
    /// `train.seed`.
    pub fn new(model_cfg: M::Config, train: TrainConfig, set: &TrainingSet) -> Result<Self> {
        M::validate(&model_cfg)?;
        train.validate()?;
        M::check_set(&model_cfg, set)?;
        check_batch_size(&train, set)?;
        let mut rng = ChaCha8Rng::seed_from_u64(train.seed);
        let specs = M::specs(&model_cfg);
        let params = ParamSet::init(&specs, &mut rng)?;
        let sizes: Vec<usize> = params.vars().iter().map(|v| v.elem_count()).collect();
        let model = M::bind(&model_cfg, params)?;
        let ema = match &train.ema {
            Some(_) => Some(M::bind(&model_cfg, model.params().deep_clone()?)?),
            None => None,
        };
        let mut adam = Adam::new(train.adam.clone(), &sizes)?;
        adam.set_flush_subnormals(train.flush_denormals);
        Ok(Self {
            adam,
            model,
            train,
            state: TrainerState {
                epoch: 0,
                step: 0,
                rng,
                sampler: BatchSampler::default(),
                history: Vec::new(),
                best: None,
            },
            normaliser: set.normaliser().clone(),
            windows: set.windows().clone(),
            scratch: M::Scratch::default(),
            ema,
        })
    }

    /// Resumes from a checkpoint written by [`Trainer::save_checkpoint`]. The checkpoint's model
    /// config, training config (except `n_epochs`, taken from `train`), observation
    /// layout, normaliser and window config must match → otherwise a typed error.
    pub fn resume(
        path: &Path,
        model_cfg: M::Config,
        train: TrainConfig,
        set: &TrainingSet,
    ) -> Result<Self> {
        train.validate()?;
        let mut t = crate::checkpoint::load_trainer::<M>(path)?;
        let mismatch = |reason: String| Error::CheckpointMismatch {
            path: path.to_path_buf(),
            reason,
        };
        if t.model.config() != &model_cfg {
            return Err(mismatch(format!(
                "model config differs{}: checkpoint {:?}, requested {:?}",
                crate::checkpoint::first_difference(t.model.config(), &model_cfg),
                t.model.config(),
                model_cfg
            )));
        }
        if t.train.resume_key() != train.resume_key() {
            return Err(mismatch(format!(
                "training config differs: checkpoint {:?}, requested {:?}",
                t.train, train
            )));
        }
        t.normaliser.layout.ensure_same(set.layout())?;
        if &t.normaliser != set.normaliser() {
            return Err(mismatch(
                "the training set's normalisation statistics differ (different demos?)".into(),
            ));
        }
        if &t.windows != set.windows() {
            return Err(mismatch(format!(
                "window config differs: {:?} vs {:?}",
                t.windows,
                set.windows()
            )));
        }
        M::check_set(t.model.config(), set)?;
        check_batch_size(&train, set)?;
        let covered = t.state.sampler.len();
        if covered != 0 && covered != set.len() {
            return Err(mismatch(format!(
                "state.sampler: its permutation covers {covered} windows, the training set has {}",
                set.len()
            )));
        }
        t.train = train;
        Ok(t)
    }

    /// Resumes from `path` if that file exists, otherwise starts a fresh run (the usual
    /// "continue after an interruption" entry point).
    pub fn resume_or_new(
        path: &Path,
        model_cfg: M::Config,
        train: TrainConfig,
        set: &TrainingSet,
    ) -> Result<Self> {
        if path.exists() {
            Self::resume(path, model_cfg, train, set)
        } else {
            Self::new(model_cfg, train, set)
        }
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Completed epochs.
    pub fn epoch(&self) -> usize {
        self.state.epoch
    }

    /// Completed gradient steps.
    pub fn step(&self) -> u64 {
        self.state.step
    }

    /// Per-epoch losses so far.
    pub fn history(&self) -> &[EpochRecord] {
        &self.state.history
    }

    /// The full resumable state.
    pub fn state(&self) -> &TrainerState {
        &self.state
    }

    /// The training configuration.
    pub fn train_config(&self) -> &TrainConfig {
        &self.train
    }

    /// The Adam state.
    pub fn optimizer(&self) -> &Adam {
        &self.adam
    }

    /// Observation statistics.
    pub fn normaliser(&self) -> &ObsNormaliser {
        &self.normaliser
    }

    /// A deep copy of the current model with its normaliser: the weights' average when
    /// [`TrainConfig::ema`] is set, the weights otherwise.
    pub fn trained(&self) -> Result<Trained<M>> {
        snapshot(self.deployed(), &self.normaliser, &self.windows)
    }

    /// The model that is evaluated and returned: the average, or the trained weights.
    fn deployed(&self) -> &M {
        self.ema.as_ref().unwrap_or(&self.model)
    }

    /// The weights' average (`None` without [`TrainConfig::ema`]).
    pub fn ema_model(&self) -> Option<&M> {
        self.ema.as_ref()
    }

    fn check_same_set(&self, set: &TrainingSet) -> Result<()> {
        self.normaliser.layout.ensure_same(set.layout())?;
        M::check_set(self.model.config(), set)?;
        if set.normaliser() != &self.normaliser {
            return Err(crate::error::invalid_input(
                "training set",
                "normalisation statistics differ from the ones this trainer was built with",
            ));
        }
        if set.windows() != &self.windows {
            return Err(crate::error::invalid_input(
                "training set",
                "window config differs from the one this trainer was built with",
            ));
        }
        check_batch_size(&self.train, set)
    }

    /// One gradient step; returns the loss terms. `set` must be the training set this trainer
    /// was built (or resumed) with (else a typed error).
    pub fn train_step(&mut self, set: &TrainingSet) -> Result<Vec<f64>> {
        self.check_same_set(set)?;
        self.train_step_unchecked(set)
    }

    fn train_step_unchecked(&mut self, set: &TrainingSet) -> Result<Vec<f64>> {
        let idx =
            self.state
                .sampler
                .next_batch(set.len(), self.train.batch_size, &mut self.state.rng);
        let (values, grads) = match self.model.host_loss_and_grads(
            set,
            &idx,
            &mut self.state.rng,
            &mut self.scratch,
            self.train.flush_denormals,
        ) {
            Some(r) => {
                let (values, grads) = r?;
                (values, Grads::Host(grads))
            }
            None => {
                let batch = Batch::gather(set, &idx)?;
                let losses = self.model.batch_losses(&batch, &mut self.state.rng)?;
                let grads = losses[0].backward()?;
                let g: Vec<Option<Tensor>> = self
                    .model
                    .params()
                    .vars()
                    .iter()
                    .map(|v| grads.get(v.as_tensor()).cloned())
                    .collect();
                let values = losses
                    .iter()
                    .map(|l| Ok(l.to_scalar::<f32>()? as f64))
                    .collect::<Result<Vec<f64>>>()?;
                (values, Grads::Autograd(g))
            }
        };
        if !values[0].is_finite() {
            return Err(Error::Diverged {
                step: self.state.step,
                loss: values[0],
            });
        }
        let vars = self.model.params().vars();
        match grads {
            Grads::Host(g) => self.adam.update_host(vars, g)?,
            Grads::Autograd(g) => self.adam.update(vars, &g)?,
        }
        if let (Some(cfg), Some(avg)) = (&self.train.ema, &self.ema) {
            ema::update(
                avg.params(),
                self.model.params(),
                cfg.decay(self.state.step),
            )?;
        }
        self.state.step += 1;
        Ok(values)
    }

    /// One epoch of `steps_per_epoch` steps; appends and returns its record.
    pub fn run_epoch(&mut self, set: &TrainingSet) -> Result<EpochRecord> {
        self.check_same_set(set)?;
        self.run_epoch_inner(set, &mut ())
    }

    fn run_epoch_inner(
        &mut self,
        set: &TrainingSet,
        observer: &mut dyn FitObserver,
    ) -> Result<EpochRecord> {
        let names = M::loss_names();
        let mut sums = vec![0.0; names.len()];
        for _ in 0..self.train.steps_per_epoch {
            let v = self.train_step_unchecked(set)?;
            sums.iter_mut().zip(&v).for_each(|(s, x)| *s += x);
            observer.on_step(self.state.step);
        }
        self.state.epoch += 1;
        let n = self.train.steps_per_epoch as f64;
        let rec = EpochRecord {
            epoch: self.state.epoch,
            step: self.state.step,
            losses: names
                .iter()
                .zip(&sums)
                .map(|(k, s)| (k.to_string(), s / n))
                .collect(),
            eval_score: None,
        };
        self.state.history.push(rec.clone());
        Ok(rec)
    }

    /// Trains until `train.n_epochs` epochs are done (continuing after a resume), calling
    /// `eval` every `opts.eval_every` epochs and reporting progress to `observer` (pass `&mut ()`
    /// for none). `eval` returns a score (higher = better, e.g. the rollout success rate) or
    /// `None`; an improving score saves `opts.best_path`. An `eval` error stops training as
    /// [`Error::Hook`], keeping the error as its source.
    pub fn fit<E>(
        &mut self,
        set: &TrainingSet,
        opts: &FitOptions,
        observer: &mut dyn FitObserver,
        mut eval: impl FnMut(&EvalContext<'_, M>) -> std::result::Result<Option<f64>, E>,
    ) -> Result<FitReport>
    where
        E: Into<Box<dyn std::error::Error + Send + Sync>>,
    {
        self.check_same_set(set)?;
        let remaining = self.train.n_epochs.saturating_sub(self.state.epoch);
        observer.on_start(M::KIND, (remaining * self.train.steps_per_epoch) as u64);
        while self.state.epoch < self.train.n_epochs {
            let mut rec = self.run_epoch_inner(set, observer)?;
            if opts.eval_every > 0 && rec.epoch % opts.eval_every == 0 {
                let ctx = EvalContext {
                    model: self.deployed(),
                    normaliser: &self.normaliser,
                    windows: &self.windows,
                    record: &rec,
                };
                let score = eval(&ctx).map_err(|e| Error::Hook(e.into()))?;
                if let Some(s) = score {
                    rec.eval_score = Some(s);
                    if let Some(last) = self.state.history.last_mut() {
                        last.eval_score = Some(s);
                    }
                    let better = self.state.best.as_ref().is_none_or(|b| s > b.score);
                    if better {
                        self.state.best = Some(BestRecord {
                            epoch: rec.epoch,
                            score: s,
                        });
                        if let Some(p) = &opts.best_path {
                            self.save_checkpoint(p)?;
                        }
                    }
                }
            }
            observer.on_epoch(&rec);
            let last = self.state.epoch == self.train.n_epochs;
            if let Some(p) = &opts.checkpoint_path {
                let due = opts.checkpoint_every > 0 && rec.epoch % opts.checkpoint_every == 0;
                if due || last {
                    self.save_checkpoint(p)?;
                }
            }
        }
        observer.on_finish();
        Ok(FitReport {
            history: self.state.history.clone(),
            best: self.state.best.clone(),
        })
    }

    /// Resumes the run whose checkpoints are `files` from the later of the two (the best file
    /// is written first within an epoch, so after an interruption between the two writes it is
    /// the newer state), or starts a fresh run when neither exists. If the resumed state records
    /// a best evaluation, the best file must hold exactly that epoch (otherwise a
    /// [`Error::CheckpointMismatch`] naming it). Every check of [`Trainer::resume`] applies to
    /// both files.
    pub fn resume_last_or_best(
        files: &CheckpointFiles,
        model_cfg: M::Config,
        train: TrainConfig,
        set: &TrainingSet,
    ) -> Result<Self> {
        let load = |p: &Path| -> Result<Option<Self>> {
            if p.exists() {
                Ok(Some(Self::resume(
                    p,
                    model_cfg.clone(),
                    train.clone(),
                    set,
                )?))
            } else {
                Ok(None)
            }
        };
        let (last, best) = (load(&files.last)?, load(&files.best)?);
        let best_epoch = best.as_ref().map(|b| b.epoch());
        let trainer = match (last, best) {
            (None, None) => return Self::new(model_cfg, train, set),
            (Some(l), Some(b)) => {
                if b.epoch() > l.epoch() {
                    b
                } else {
                    l
                }
            }
            (Some(l), None) => l,
            (None, Some(b)) => b,
        };
        if let Some(b) = &trainer.state.best {
            check_best_epoch(files, best_epoch, b.epoch)?;
        }
        Ok(trainer)
    }

    /// The model to use after training: the best-scoring checkpoint's (read back from
    /// `best_path`, which [`Trainer::fit`] wrote when the score improved; the same weights as at
    /// that epoch) if an evaluation ever scored, otherwise a copy of the current model.
    pub fn selected(&self, best_path: &Path) -> Result<Trained<M>> {
        let Some(b) = &self.state.best else {
            return self.trained();
        };
        let files = CheckpointFiles {
            last: PathBuf::new(),
            best: best_path.to_path_buf(),
        };
        if !best_path.exists() {
            check_best_epoch(&files, None, b.epoch)?;
        }
        let t = crate::checkpoint::load_trainer::<M>(best_path)?;
        check_best_epoch(&files, Some(t.epoch()), b.epoch)?;
        if t.model.config() != self.model.config() {
            return Err(Error::CheckpointMismatch {
                path: best_path.to_path_buf(),
                reason: "model config differs from the trainer's".into(),
            });
        }
        t.trained()
    }

    /// Writes the full resumable state to `path` atomically (one safetensors file, the crate docs' "Checkpoints").
    pub fn save_checkpoint(&self, path: &Path) -> Result<()> {
        crate::checkpoint::save_trainer(self, path)
    }
}

/// Errors unless a batch fits in the set (sampling is without replacement).
fn check_batch_size(train: &TrainConfig, set: &TrainingSet) -> Result<()> {
    if train.batch_size > set.len() {
        return Err(invalid_config(
            "train.batch_size",
            format!(
                "{} exceeds the {} training windows",
                train.batch_size,
                set.len()
            ),
        ));
    }
    Ok(())
}

/// Errors unless the best checkpoint (at `found`, `None` = missing) holds the run's best epoch.
fn check_best_epoch(files: &CheckpointFiles, found: Option<usize>, best: usize) -> Result<()> {
    let reason = match found {
        Some(e) if e == best => return Ok(()),
        Some(e) => format!("holds epoch {e}, the run's best is epoch {best}"),
        None => format!(
            "missing, but the run records a best epoch {best}; delete the checkpoints to start afresh"
        ),
    };
    Err(Error::CheckpointMismatch {
        path: files.best.clone(),
        reason,
    })
}

/// The gradient of one step: the model's own (host buffers) or candle's autograd.
enum Grads<'a> {
    Host(&'a [Vec<f32>]),
    Autograd(Vec<Option<Tensor>>),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flush_denormals_is_part_of_the_resume_key_and_defaults_on() {
        let t = TrainConfig::default();
        assert!(t.flush_denormals);
        let off = TrainConfig {
            flush_denormals: false,
            ..TrainConfig::default()
        };
        assert_ne!(t.resume_key(), off.resume_key());
        // Older checkpoints' JSON without the field load with the default.
        let v: TrainConfig = serde_json::from_str(r#"{"seed": 3}"#).unwrap();
        assert!(v.flush_denormals && v.seed == 3);
    }
}
