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
//!   uninterrupted run would (weights, Adam moments and step, RNG and sampler state are saved).

use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::adam::{Adam, AdamConfig};
use crate::error::{Error, Result, invalid_config};
use crate::legibility_classifier::{ClassifierConfig, LegibilityClassifier};
use crate::mlp::{ParamSet, ParamSpec};
use crate::vae::{Vae, VaeConfig, one_hot};
use crate::vae_backprop::VaeScratch;
use crate::windows::{ObsNormaliser, TrainingSet, WindowConfig};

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
    /// Show an indicatif progress bar with the losses.
    pub progress: bool,
    /// Flush subnormal floats to zero during each gradient step (x86-64 MXCSR FTZ + DAZ, set on
    /// the training thread for the step and restored after it; PyTorch's
    /// `torch.set_flush_denormal(True)`). Late in training, gradients and Adam moments of
    /// near-dead units underflow into subnormals, which the CPU handles ~100× slower: on the
    /// two-block demos the VAE step fell from ≈ 190 to ≈ 120 steps/s, and runs at ≈ 300 with the
    /// flush. Results stay bit-for-bit reproducible either way; `false` keeps IEEE subnormals.
    /// No effect on other architectures.
    pub flush_denormals: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            adam: AdamConfig::default(),
            batch_size: 100,
            steps_per_epoch: 100,
            n_epochs: 2000,
            seed: 0,
            progress: true,
            flush_denormals: true,
        }
    }
}

/// While alive, the calling thread's MXCSR has flush-to-zero and denormals-are-zero set; the
/// previous value is restored on drop (also on an early return or a panic).
struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: Option<u32>,
}

impl FlushDenormals {
    /// FTZ (bit 15) and DAZ (bit 6) of MXCSR.
    #[cfg(target_arch = "x86_64")]
    const BITS: u32 = 0x8040;

    fn new(on: bool) -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if !on {
                return Self { saved: None };
            }
            let saved = read_mxcsr();
            write_mxcsr(saved | Self::BITS);
            Self { saved: Some(saved) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = on;
            Self {}
        }
    }
}

impl Drop for FlushDenormals {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if let Some(v) = self.saved {
            write_mxcsr(v);
        }
    }
}

#[cfg(target_arch = "x86_64")]
fn read_mxcsr() -> u32 {
    let mut v: u32 = 0;
    // SAFETY: `stmxcsr` stores the 4-byte MXCSR (SSE, baseline on x86-64) into `v`, a valid,
    // writable u32 on this stack frame; it changes no flags.
    unsafe {
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut v, options(nostack, preserves_flags));
    }
    v
}

#[cfg(target_arch = "x86_64")]
fn write_mxcsr(v: u32) {
    // SAFETY: `ldmxcsr` loads MXCSR from the valid u32 `v`; callers only set or restore the FTZ/DAZ
    // bits of a value read with `stmxcsr`, so no reserved bit is set (which would fault).
    unsafe {
        std::arch::asm!("ldmxcsr [{}]", in(reg) &v, options(nostack, readonly, preserves_flags));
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
        Ok(())
    }

    /// The fields that must agree between a checkpoint and a resumed run (all but `n_epochs`
    /// and `progress`).
    fn resume_key(&self) -> TrainConfig {
        TrainConfig {
            n_epochs: 0,
            progress: false,
            ..self.clone()
        }
    }
}

/// A minibatch as candle tensors.
#[derive(Clone, Debug)]
pub struct Batch {
    /// (B, obs_dim) normalised observations.
    pub obs: Tensor,
    /// (B, window_dim) action windows.
    pub actions: Tensor,
    /// (B, n_goals) one-hot targets.
    pub goal_one_hot: Tensor,
    /// (B,) u32 targets.
    pub targets: Tensor,
}

impl Batch {
    /// Gathers rows `idx` of `set`.
    pub fn gather(set: &TrainingSet, idx: &[usize]) -> Result<Self> {
        let (o, a, t) = set.gather(idx);
        let b = idx.len();
        let dev = Device::Cpu;
        Ok(Self {
            obs: Tensor::from_vec(o, (b, set.obs_dim()), &dev)?,
            actions: Tensor::from_vec(a, (b, set.windows().window_dim()), &dev)?,
            goal_one_hot: one_hot(&t, set.windows().n_goals)?,
            targets: Tensor::from_vec(t, b, &dev)?,
        })
    }
}

/// A model the [`Trainer`] can train and checkpoint.
pub trait TrainableModel: Sized + Clone {
    /// Its serde configuration.
    type Config: Clone + std::fmt::Debug + PartialEq + Serialize + DeserializeOwned;
    /// Name stored in checkpoints (`"vae"`, `"legibility_classifier"`).
    const KIND: &'static str;
    /// Parameter specs implied by a config.
    fn specs(cfg: &Self::Config) -> Vec<ParamSpec>;
    /// Validates a config.
    fn validate(cfg: &Self::Config) -> Result<()>;
    /// Binds a model to parameters.
    fn bind(cfg: &Self::Config, params: ParamSet) -> Result<Self>;
    /// The config.
    fn config(&self) -> &Self::Config;
    /// The parameters.
    fn params(&self) -> &ParamSet;
    /// Errors unless the config fits the training set (dimensions, goals).
    fn check_set(cfg: &Self::Config, set: &TrainingSet) -> Result<()>;
    /// Names of the logged loss terms (first = the optimised total).
    fn loss_names() -> &'static [&'static str];
    /// The loss terms of one batch (same order as `loss_names`); draws its noise from `rng`.
    fn batch_losses(&self, batch: &Batch, rng: &mut ChaCha8Rng) -> Result<Vec<Tensor>>;
    /// Optional hand-written gradient (same loss, same RNG draws as `batch_losses`): returns the
    /// loss terms and leaves the gradient in `scratch.grads`. `None` = use candle's autograd.
    fn host_loss_and_grads(
        &self,
        _set: &TrainingSet,
        _idx: &[usize],
        _rng: &mut ChaCha8Rng,
        _scratch: &mut VaeScratch,
    ) -> Option<Result<Vec<f64>>> {
        None
    }
}

fn dim_check(what: &str, expected: usize, found: usize) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what: what.into(),
            expected,
            found,
        })
    }
}

impl TrainableModel for Vae {
    type Config = VaeConfig;
    const KIND: &'static str = "vae";
    fn specs(cfg: &VaeConfig) -> Vec<ParamSpec> {
        cfg.specs()
    }
    fn validate(cfg: &VaeConfig) -> Result<()> {
        cfg.validate()
    }
    fn bind(cfg: &VaeConfig, params: ParamSet) -> Result<Self> {
        Vae::from_params(cfg.clone(), params)
    }
    fn config(&self) -> &VaeConfig {
        Vae::config(self)
    }
    fn params(&self) -> &ParamSet {
        Vae::params(self)
    }
    fn check_set(cfg: &VaeConfig, set: &TrainingSet) -> Result<()> {
        dim_check("vae.obs_dim vs training set", cfg.obs_dim, set.obs_dim())?;
        dim_check(
            "vae.action_dim vs training set",
            cfg.action_dim,
            set.windows().action_dim,
        )?;
        dim_check(
            "vae.horizon vs training set",
            cfg.horizon,
            set.windows().horizon,
        )?;
        if cfg.goal_dim != 0 {
            dim_check(
                "vae.goal_dim vs training set n_goals",
                cfg.goal_dim,
                set.windows().n_goals,
            )?;
        }
        Ok(())
    }
    fn loss_names() -> &'static [&'static str] {
        &["loss", "recon", "kl"]
    }
    fn batch_losses(&self, batch: &Batch, rng: &mut ChaCha8Rng) -> Result<Vec<Tensor>> {
        let b = batch.obs.dim(0)?;
        let l = self.config().latent_dim;
        let eps: Vec<f32> = (0..b * l)
            .map(|_| rng.sample::<f32, _>(StandardNormal))
            .collect();
        let eps = Tensor::from_vec(eps, (b, l), &Device::Cpu)?;
        let goal = (self.config().goal_dim > 0).then_some(&batch.goal_one_hot);
        let ls = self.losses(&batch.obs, &batch.actions, goal, &eps)?;
        Ok(vec![ls.total, ls.reconstruction, ls.kl])
    }
    fn host_loss_and_grads(
        &self,
        set: &TrainingSet,
        idx: &[usize],
        rng: &mut ChaCha8Rng,
        scratch: &mut VaeScratch,
    ) -> Option<Result<Vec<f64>>> {
        let cfg = self.config();
        let (o, a, t) = set.gather(idx);
        let b = idx.len();
        let eps: Vec<f32> = (0..b * cfg.latent_dim)
            .map(|_| rng.sample::<f32, _>(StandardNormal))
            .collect();
        let mut goal = vec![0f32; b * cfg.goal_dim];
        if cfg.goal_dim > 0 {
            for (r, &ti) in t.iter().enumerate() {
                goal[r * cfg.goal_dim + ti as usize] = 1.0;
            }
        }
        Some(
            crate::vae_backprop::loss_and_grads(
                cfg,
                self.params(),
                &o,
                &a,
                &goal,
                &eps,
                b,
                scratch,
            )
            .map(|v| v.to_vec()),
        )
    }
}

impl TrainableModel for LegibilityClassifier {
    type Config = ClassifierConfig;
    const KIND: &'static str = "legibility_classifier";
    fn specs(cfg: &ClassifierConfig) -> Vec<ParamSpec> {
        cfg.specs()
    }
    fn validate(cfg: &ClassifierConfig) -> Result<()> {
        cfg.validate()
    }
    fn bind(cfg: &ClassifierConfig, params: ParamSet) -> Result<Self> {
        LegibilityClassifier::from_params(cfg.clone(), params)
    }
    fn config(&self) -> &ClassifierConfig {
        LegibilityClassifier::config(self)
    }
    fn params(&self) -> &ParamSet {
        LegibilityClassifier::params(self)
    }
    fn check_set(cfg: &ClassifierConfig, set: &TrainingSet) -> Result<()> {
        dim_check(
            "classifier.obs_dim vs training set",
            cfg.obs_dim,
            set.obs_dim(),
        )?;
        dim_check(
            "classifier.action_dim vs training set",
            cfg.action_dim,
            set.windows().action_dim,
        )?;
        dim_check(
            "classifier.horizon vs training set",
            cfg.horizon,
            set.windows().horizon,
        )?;
        dim_check(
            "classifier.n_goals vs training set",
            cfg.n_goals,
            set.windows().n_goals,
        )
    }
    fn loss_names() -> &'static [&'static str] {
        &["xent"]
    }
    fn batch_losses(&self, batch: &Batch, _rng: &mut ChaCha8Rng) -> Result<Vec<Tensor>> {
        Ok(vec![self.loss(
            &batch.obs,
            &batch.actions,
            &batch.targets,
        )?])
    }
}

/// Shuffled-epoch minibatch sampler (its state is checkpointed).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct BatchSampler {
    perm: Vec<u32>,
    cursor: usize,
}

impl BatchSampler {
    fn next_batch(&mut self, n: usize, b: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
        if self.perm.len() != n || self.cursor + b > n {
            self.perm = (0..n as u32).collect();
            for i in (1..n).rev() {
                let j = rng.random_range(0..=i);
                self.perm.swap(i, j);
            }
            self.cursor = 0;
        }
        let out = self.perm[self.cursor..self.cursor + b]
            .iter()
            .map(|&i| i as usize)
            .collect();
        self.cursor += b;
        out
    }
}

/// Mean losses of one epoch.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EpochRecord {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Gradient steps done after this epoch.
    pub step: u64,
    /// (name, mean over the epoch's steps) per loss term.
    pub losses: Vec<(String, f64)>,
    /// Evaluation score returned by the hook after this epoch, if it ran.
    pub eval_score: Option<f64>,
}

/// Best evaluation so far.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BestRecord {
    /// Epoch of the best score.
    pub epoch: usize,
    /// The score (higher is better).
    pub score: f64,
}

/// Everything besides weights and moments that a resumed run needs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrainerState {
    /// Completed epochs.
    pub epoch: usize,
    /// Completed gradient steps.
    pub step: u64,
    /// The training RNG.
    pub rng: ChaCha8Rng,
    /// The minibatch sampler.
    pub sampler: BatchSampler,
    /// Per-epoch losses so far.
    pub history: Vec<EpochRecord>,
    /// Best evaluation so far.
    pub best: Option<BestRecord>,
}

/// A trained model with what is needed to use it: the observation normaliser (and layout) and
/// the window configuration of its training set.
#[derive(Clone, Debug)]
pub struct Trained<M> {
    /// The model.
    pub model: M,
    /// Training-set observation statistics and layout.
    pub normaliser: ObsNormaliser,
    /// Window configuration of the training set.
    pub windows: WindowConfig,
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
pub struct EvalContext<'a, M> {
    /// The model as trained so far.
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
        Ok(Trained {
            model: M::bind(self.model.config(), self.model.params().deep_clone()?)?,
            normaliser: self.normaliser.clone(),
            windows: self.windows.clone(),
        })
    }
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
    pub(crate) scratch: VaeScratch,
}

impl<M: TrainableModel> Trainer<M> {
    /// A fresh run: validates both configs against the set and initialises the weights from
    /// `train.seed`.
    pub fn new(model_cfg: M::Config, train: TrainConfig, set: &TrainingSet) -> Result<Self> {
        M::validate(&model_cfg)?;
        train.validate()?;
        M::check_set(&model_cfg, set)?;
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
        let mut rng = ChaCha8Rng::seed_from_u64(train.seed);
        let specs = M::specs(&model_cfg);
        let params = ParamSet::init(&specs, &mut rng)?;
        let sizes: Vec<usize> = params.vars().iter().map(|v| v.elem_count()).collect();
        let model = M::bind(&model_cfg, params)?;
        Ok(Self {
            adam: Adam::new(train.adam.clone(), &sizes)?,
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
            scratch: VaeScratch::default(),
        })
    }

    /// Resumes from a checkpoint written by [`Trainer::save_checkpoint`]. The checkpoint's model
    /// config, training config (except `n_epochs`/`progress`, taken from `train`), observation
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
                "model config differs: checkpoint {:?}, requested {:?}",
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

    /// A deep copy of the current model with its normaliser.
    pub fn trained(&self) -> Result<Trained<M>> {
        Ok(Trained {
            model: M::bind(self.model.config(), self.model.params().deep_clone()?)?,
            normaliser: self.normaliser.clone(),
            windows: self.windows.clone(),
        })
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
        Ok(())
    }

    /// One gradient step; returns the loss terms.
    pub fn train_step(&mut self, set: &TrainingSet) -> Result<Vec<f64>> {
        let _flush = FlushDenormals::new(self.train.flush_denormals);
        let idx =
            self.state
                .sampler
                .next_batch(set.len(), self.train.batch_size, &mut self.state.rng);
        if let Some(values) =
            self.model
                .host_loss_and_grads(set, &idx, &mut self.state.rng, &mut self.scratch)
        {
            let values = values?;
            if !values[0].is_finite() {
                return Err(Error::Diverged {
                    step: self.state.step,
                    loss: values[0],
                });
            }
            self.adam
                .update_host(self.model.params().vars(), &self.scratch.grads)?;
            self.state.step += 1;
            return Ok(values);
        }
        let batch = Batch::gather(set, &idx)?;
        let losses = self.model.batch_losses(&batch, &mut self.state.rng)?;
        let grads = losses[0].backward()?;
        let vars = self.model.params().vars();
        let g: Vec<Option<Tensor>> = vars
            .iter()
            .map(|v| grads.get(v.as_tensor()).cloned())
            .collect();
        let values = losses
            .iter()
            .map(|l| Ok(l.to_scalar::<f32>()? as f64))
            .collect::<Result<Vec<f64>>>()?;
        if !values[0].is_finite() {
            return Err(Error::Diverged {
                step: self.state.step,
                loss: values[0],
            });
        }
        self.adam.update(vars, &g)?;
        self.state.step += 1;
        Ok(values)
    }

    /// One epoch of `steps_per_epoch` steps; appends and returns its record.
    pub fn run_epoch(&mut self, set: &TrainingSet) -> Result<EpochRecord> {
        self.check_same_set(set)?;
        self.run_epoch_inner(set, None)
    }

    fn run_epoch_inner(
        &mut self,
        set: &TrainingSet,
        bar: Option<&indicatif::ProgressBar>,
    ) -> Result<EpochRecord> {
        let names = M::loss_names();
        let mut sums = vec![0.0; names.len()];
        for _ in 0..self.train.steps_per_epoch {
            let v = self.train_step(set)?;
            sums.iter_mut().zip(&v).for_each(|(s, x)| *s += x);
            if let Some(b) = bar {
                b.inc(1);
            }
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
    /// `eval` every `opts.eval_every` epochs. `eval` returns a score (higher = better, e.g. the
    /// rollout success rate) or `None`; an improving score saves `opts.best_path`.
    pub fn fit<E: std::fmt::Display>(
        &mut self,
        set: &TrainingSet,
        opts: &FitOptions,
        mut eval: impl FnMut(&EvalContext<'_, M>) -> std::result::Result<Option<f64>, E>,
    ) -> Result<FitReport> {
        self.check_same_set(set)?;
        let remaining = self.train.n_epochs.saturating_sub(self.state.epoch);
        let bar = if self.train.progress {
            let b = indicatif::ProgressBar::new((remaining * self.train.steps_per_epoch) as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}) {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_prefix(M::KIND);
            b
        } else {
            indicatif::ProgressBar::hidden()
        };
        while self.state.epoch < self.train.n_epochs {
            let mut rec = self.run_epoch_inner(set, Some(&bar))?;
            let msg: Vec<String> = rec
                .losses
                .iter()
                .map(|(k, v)| format!("{k} {v:.4}"))
                .collect();
            bar.set_message(format!("epoch {} {}", rec.epoch, msg.join(" ")));
            if opts.eval_every > 0 && rec.epoch % opts.eval_every == 0 {
                let ctx = EvalContext {
                    model: &self.model,
                    normaliser: &self.normaliser,
                    windows: &self.windows,
                    record: &rec,
                };
                let score = eval(&ctx).map_err(|e| Error::Hook(e.to_string()))?;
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
            let last = self.state.epoch == self.train.n_epochs;
            if let Some(p) = &opts.checkpoint_path {
                let due = opts.checkpoint_every > 0 && rec.epoch % opts.checkpoint_every == 0;
                if due || last {
                    self.save_checkpoint(p)?;
                }
            }
        }
        bar.finish_and_clear();
        Ok(FitReport {
            history: self.state.history.clone(),
            best: self.state.best.clone(),
        })
    }

    /// Writes the full resumable state to `path` atomically (see [`crate::checkpoint`]).
    pub fn save_checkpoint(&self, path: &Path) -> Result<()> {
        crate::checkpoint::save_trainer(self, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn flush_denormals_sets_ftz_daz_for_its_lifetime_and_restores() {
        let before = read_mxcsr();
        let tiny = black_box(1.0e-39_f32); // subnormal in f32
        assert!(
            tiny * black_box(1.0_f32) != 0.0,
            "IEEE subnormals outside the guard"
        );
        {
            let _g = FlushDenormals::new(true);
            assert_eq!(read_mxcsr() & FlushDenormals::BITS, FlushDenormals::BITS);
            // DAZ: a subnormal operand reads as zero; FTZ: a subnormal result is flushed.
            assert_eq!(black_box(tiny) * black_box(1.0_f32), 0.0);
            assert_eq!(black_box(1.0e-30_f32) * black_box(1.0e-10_f32), 0.0);
        }
        // Compare the control bits only: bits 0–5 are sticky exception flags (the subnormal
        // arithmetic above sets DE).
        let control = |v: u32| v & !0x3f;
        assert_eq!(control(read_mxcsr()), control(before));
        {
            let _g = FlushDenormals::new(false);
            assert_eq!(control(read_mxcsr()), control(before));
        }
        assert!(black_box(tiny) * black_box(1.0_f32) != 0.0);
    }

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
