//! What the [`crate::Trainer`] needs of a model: [`TrainableModel`], and the [`Batch`] it feeds it.

use candle_core::{Device, Tensor};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{Error, Result};
use crate::mlp::{ParamSet, ParamSpec};
use crate::vae::one_hot;
use crate::windows::TrainingSet;

/// A minibatch as candle tensors.
#[derive(Clone, Debug)]
pub struct Batch {
    /// (B, obs_row_dim) normalised observations ([`TrainingSet::obs_row_dim`]: obs_horizon
    /// of them per row).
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
            obs: Tensor::from_vec(o, (b, set.obs_row_dim()), &dev)?,
            actions: Tensor::from_vec(a, (b, set.windows().window_dim()), &dev)?,
            goal_one_hot: one_hot(&t, set.windows().n_goals)?,
            targets: Tensor::from_vec(t, b, &dev)?,
        })
    }
}

/// What [`TrainableModel::host_loss_and_grads`] returns: the loss terms and the gradient (one
/// buffer per parameter, in parameter order).
pub type HostStep<'s> = (Vec<f64>, &'s [Vec<f32>]);

/// A model the [`Trainer`](crate::Trainer) can train and checkpoint.
///
/// The crate's four models (VAE, legibility classifier, denoiser, noise-aware classifier) write
/// only what differs between them (kind, scratch, data checks, losses, gradient) and take
/// `specs`, `validate`, `bind`, `config` and `params` from their inherent methods through one
/// macro (`forward_to_inherent!` in this file): a blanket impl cannot reach inherent methods, and
/// moving those into a trait would make every caller of `cfg.validate()` or `model.config()`
/// import it.
pub trait TrainableModel: Sized + Clone {
    /// Its serde configuration.
    type Config: Clone + std::fmt::Debug + PartialEq + Serialize + DeserializeOwned;
    /// Reusable buffers of [`TrainableModel::host_loss_and_grads`] (`()` for a model without a
    /// hand-written gradient); the [`crate::Trainer`] keeps one.
    type Scratch: Default;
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
    /// loss terms and the gradient (in parameter order, borrowed from `scratch`). `None` = use
    /// candle's autograd. With `flush_subnormals` ([`crate::TrainConfig::flush_denormals`]) it
    /// keeps its tiny values out of the subnormal range (the crate docs' "Subnormals"); without, plain
    /// IEEE.
    fn host_loss_and_grads<'s>(
        &self,
        _set: &TrainingSet,
        _idx: &[usize],
        _rng: &mut ChaCha8Rng,
        _scratch: &'s mut Self::Scratch,
        _flush_subnormals: bool,
    ) -> Option<Result<HostStep<'s>>> {
        None
    }
}

/// The part of a [`TrainableModel`] impl that only forwards to the model's inherent
/// `Config::specs`, `Config::validate`, `from_params`, `config` and `params` (the one copy of
/// it; see the trait's docs).
macro_rules! forward_to_inherent {
    () => {
        fn specs(cfg: &Self::Config) -> Vec<$crate::mlp::ParamSpec> {
            cfg.specs()
        }
        fn validate(cfg: &Self::Config) -> $crate::error::Result<()> {
            cfg.validate()
        }
        fn bind(cfg: &Self::Config, params: $crate::mlp::ParamSet) -> $crate::error::Result<Self> {
            Self::from_params(cfg.clone(), params)
        }
        fn config(&self) -> &Self::Config {
            Self::config(self)
        }
        fn params(&self) -> &$crate::mlp::ParamSet {
            Self::params(self)
        }
    };
}
pub(crate) use forward_to_inherent;

/// Checks a model's observation width (per step), action width, T_p and T_o (observations per
/// window) against a training set; errors name `{model}.{field} vs training set`. The crate's
/// four models take one observation (T_o = 1).
pub(crate) fn check_window(
    model: &str,
    obs_dim: usize,
    action_dim: usize,
    horizon: usize,
    obs_horizon: usize,
    set: &TrainingSet,
) -> Result<()> {
    let w = set.windows();
    for (f, expected, found) in [
        ("obs_dim", obs_dim, set.obs_dim()),
        ("action_dim", action_dim, w.action_dim),
        ("horizon", horizon, w.horizon),
        ("obs_horizon", obs_horizon, w.obs_horizon),
    ] {
        dim_check(&format!("{model}.{f} vs training set"), expected, found)?;
    }
    Ok(())
}

/// `Ok` if `expected == found`, else a [`Error::DimensionMismatch`] about `what`.
pub(crate) fn dim_check(what: &str, expected: usize, found: usize) -> Result<()> {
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
