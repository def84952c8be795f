//! What a training run records: per-epoch losses, the best evaluation, the resumable state and
//! the [`Trained`] result.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::sampler::BatchSampler;
use crate::error::FieldError;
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

impl TrainerState {
    /// Errors unless a run can continue from this state (as restored from a checkpoint): the
    /// sampler's permutation ([`BatchSampler`]), one history record per completed epoch with
    /// finite losses and scores, a best epoch among those completed.
    pub(crate) fn check(&self) -> Result<(), FieldError> {
        self.sampler.check()?;
        if self.history.len() != self.epoch {
            return Err(FieldError::new(
                "state.history",
                format!(
                    "{} records for {} completed epochs",
                    self.history.len(),
                    self.epoch
                ),
            ));
        }
        let mut prev_step = 0;
        for (i, r) in self.history.iter().enumerate() {
            let field = |f: &str| format!("state.history[{i}].{f}");
            if r.epoch != i + 1 {
                return Err(FieldError::new(
                    field("epoch"),
                    format!("{}, expected {}", r.epoch, i + 1),
                ));
            }
            if r.step < prev_step || r.step > self.step {
                return Err(FieldError::new(
                    field("step"),
                    format!(
                        "{} is not between the previous record's {prev_step} and the state's {}",
                        r.step, self.step
                    ),
                ));
            }
            prev_step = r.step;
            if let Some((k, (name, v))) = r
                .losses
                .iter()
                .enumerate()
                .find(|(_, (_, v))| !v.is_finite())
            {
                return Err(FieldError::new(
                    format!("state.history[{i}].losses[{k}]"),
                    format!("`{name}` is {v}"),
                ));
            }
            if let Some(s) = r.eval_score.filter(|s| !s.is_finite()) {
                return Err(FieldError::new(field("eval_score"), format!("{s}")));
            }
        }
        if let Some(b) = &self.best {
            if b.epoch == 0 || b.epoch > self.epoch {
                return Err(FieldError::new(
                    "state.best.epoch",
                    format!("{} is not a completed epoch (1..={})", b.epoch, self.epoch),
                ));
            }
            if !b.score.is_finite() {
                return Err(FieldError::new("state.best.score", format!("{}", b.score)));
            }
        }
        Ok(())
    }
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
