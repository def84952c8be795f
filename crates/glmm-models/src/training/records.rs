//! What a training run records: per-epoch losses, the best evaluation, the resumable state and
//! the [`Trained`] result.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::sampler::BatchSampler;
use crate::windows::{ObsNormaliser, WindowConfig};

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
