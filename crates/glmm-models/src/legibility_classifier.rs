//! The goal-conditioned legibility classifier f_l (GLMM §4.3): an MLP over
//! `s_t ⊕ a_t … a_{t+T_p−1}` → (300, 400, ReLU) → n_goals logits, softmax cross-entropy
//! `L_c = −Σ_i g_v^i log p_i`, trained on demo windows labelled with the demo's target.
//! `P(g* | s_t, τ)` is its softmax output at the commanded goal.

use candle_core::{D, Tensor};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config};
use crate::mlp::{HostMlp, Mlp, ParamSet, ParamSpec, mlp_specs};
use crate::training::{Batch, TrainableModel, dim_check};
use crate::windows::TrainingSet;

/// Classifier configuration (defaults: the paper, two-block 29-d observation).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ClassifierConfig {
    /// Observation width (29).
    pub obs_dim: usize,
    /// Action width (4).
    pub action_dim: usize,
    /// Window length T_p (10).
    pub horizon: usize,
    /// Number of goals (2).
    pub n_goals: usize,
    /// Hidden widths (300, 400).
    pub hidden: Vec<usize>,
}

impl Default for ClassifierConfig {
    fn default() -> Self {
        Self {
            obs_dim: 29,
            action_dim: 4,
            horizon: 10,
            n_goals: 2,
            hidden: vec![300, 400],
        }
    }
}

impl ClassifierConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        for (f, v) in [
            ("obs_dim", self.obs_dim),
            ("action_dim", self.action_dim),
            ("horizon", self.horizon),
        ] {
            if v == 0 {
                return Err(invalid_config(f, "must be ≥ 1"));
            }
        }
        if self.n_goals < 2 {
            return Err(invalid_config("n_goals", "must be ≥ 2"));
        }
        if self.hidden.contains(&0) {
            return Err(invalid_config("hidden", "widths must be ≥ 1"));
        }
        Ok(())
    }

    /// Input width obs_dim + horizon × action_dim.
    pub fn input_dim(&self) -> usize {
        self.obs_dim + self.horizon * self.action_dim
    }

    /// Parameter specs (prefix `classifier`).
    pub fn specs(&self) -> Vec<ParamSpec> {
        mlp_specs("classifier", self.input_dim(), &self.hidden, self.n_goals)
    }
}

/// The legibility classifier (candle, trainable).
#[derive(Clone, Debug)]
pub struct LegibilityClassifier {
    cfg: ClassifierConfig,
    params: ParamSet,
    mlp: Mlp,
}

impl LegibilityClassifier {
    /// A freshly initialised classifier.
    pub fn new(cfg: ClassifierConfig, rng: &mut ChaCha8Rng) -> Result<Self> {
        cfg.validate()?;
        let params = ParamSet::init(&cfg.specs(), rng)?;
        Self::from_params(cfg, params)
    }

    /// Binds to existing parameters.
    pub fn from_params(cfg: ClassifierConfig, params: ParamSet) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            mlp: Mlp::bind(&params, "classifier", cfg.hidden.len())?,
            cfg,
            params,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ClassifierConfig {
        &self.cfg
    }

    /// The parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Logits (B, n_goals) for normalised observations (B, obs_dim) and windows (B, 40).
    pub fn logits(&self, obs: &Tensor, actions: &Tensor) -> Result<Tensor> {
        self.mlp.forward(&Tensor::cat(&[obs, actions], 1)?)
    }

    /// log P(g | s, τ) for every goal, (B, n_goals).
    pub fn log_probs(&self, obs: &Tensor, actions: &Tensor) -> Result<Tensor> {
        Ok(candle_nn::ops::log_softmax(
            &self.logits(obs, actions)?,
            D::Minus1,
        )?)
    }

    /// Mean softmax cross-entropy against `targets` (B,) u32.
    pub fn loss(&self, obs: &Tensor, actions: &Tensor, targets: &Tensor) -> Result<Tensor> {
        Ok(candle_nn::loss::cross_entropy(
            &self.logits(obs, actions)?,
            targets,
        )?)
    }

    /// An f32 host snapshot for fast scoring.
    pub fn host(&self) -> Result<HostClassifier> {
        Ok(HostClassifier {
            cfg: self.cfg.clone(),
            mlp: HostMlp::from_params(&self.params, "classifier", self.cfg.hidden.len())?,
        })
    }
}

/// Host (f32) snapshot of a classifier.
#[derive(Clone, Debug, PartialEq)]
pub struct HostClassifier {
    pub(crate) cfg: ClassifierConfig,
    pub(crate) mlp: HostMlp,
}

impl HostClassifier {
    /// The configuration.
    pub fn config(&self) -> &ClassifierConfig {
        &self.cfg
    }

    /// log P(g | s, τ) for `rows` rows of `s ⊕ τ` (row-major, input_dim wide), (rows × n_goals).
    pub fn log_probs(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut out = self.mlp.forward(x, rows);
        log_softmax_rows(&mut out, self.cfg.n_goals);
        out
    }
}

/// In-place row-wise log-softmax of a (rows × n) buffer.
pub(crate) fn log_softmax_rows(x: &mut [f32], n: usize) {
    for r in x.chunks_exact_mut(n) {
        let m = r.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let lse = m + r.iter().map(|v| (v - m).exp()).sum::<f32>().ln();
        r.iter_mut().for_each(|v| *v -= lse);
    }
}

impl TrainableModel for LegibilityClassifier {
    type Config = ClassifierConfig;
    type Scratch = ();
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
