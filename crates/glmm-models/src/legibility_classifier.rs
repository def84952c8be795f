//! The goal-conditioned legibility classifier f_l (GLMM §4.3): an MLP over
//! `s_t ⊕ a_t … a_{t+T_p−1}` → (300, 400, ReLU) → n_goals logits, softmax cross-entropy
//! `L_c = −Σ_i g_v^i log p_i`, trained on demo windows labelled with the demo's target.
//! `P(g* | s_t, τ)` is its softmax output at the commanded goal.
//!
//! Training uses a hand-written forward / backward pass of that loss on host buffers
//! (the crate's `mlp_backprop` helpers, checked against candle's autograd in
//! `host_gradient_matches_candle_autograd`): besides avoiding autograd's allocations, it keeps
//! the confident classifier's tiny wrong-goal probabilities (below [`crate::subnormal::TINY`])
//! out of the backward gemm, where they would be subnormal.

use candle_core::{D, Tensor};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config, invalid_input};
use crate::mlp::{HostMlp, Mlp, ParamSet, ParamSpec, mlp_specs};
use crate::mlp_backprop::{HostParams, Tape, mlp_backward, mlp_dims, mlp_forward, split_wb};
use crate::subnormal::{TINY, exp_or_zero, flush_below};
use crate::training::trainable::{check_window, forward_to_inherent};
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

/// Reusable buffers of the classifier's hand-written training step.
#[derive(Default, Clone, Debug)]
pub struct ClassifierScratch {
    tape: Tape,
    pub(crate) grads: Vec<Vec<f32>>,
}

/// Mean softmax cross-entropy of one batch (`obs` B × obs_dim normalised, `actions` B × window,
/// `targets` B goal indices) and its gradient, in parameter order in `scratch.grads`. The same
/// loss as [`LegibilityClassifier::loss`]. With `flush_subnormals`, probabilities below [`TINY`]
/// count as 0 and logit gradient entries below it are zeroed (the loss changes by less than its
/// last bit); without, plain IEEE.
#[allow(clippy::too_many_arguments)]
pub(crate) fn host_xent_and_grads(
    cfg: &ClassifierConfig,
    params: &ParamSet,
    obs: &[f32],
    actions: &[f32],
    targets: &[u32],
    rows: usize,
    flush_subnormals: bool,
    scratch: &mut ClassifierScratch,
) -> Result<f64> {
    let (od, w, n) = (cfg.obs_dim, cfg.horizon * cfg.action_dim, cfg.n_goals);
    if obs.len() != rows * od || actions.len() != rows * w || targets.len() != rows {
        return Err(invalid_input(
            "classifier batch",
            "buffer sizes do not match the config",
        ));
    }
    if let Some(t) = targets.iter().find(|&&t| t as usize >= n) {
        return Err(invalid_input(
            "classifier batch targets",
            format!("goal {t} ≥ n_goals {n}"),
        ));
    }
    let host = HostParams::lock(params)?;
    let layers = host.mlp(0, &mlp_dims(cfg.input_dim(), &cfg.hidden, n))?;
    let ClassifierScratch { tape, grads } = scratch;
    tape.inputs.resize_with(layers.len(), Vec::new);
    let x = &mut tape.inputs[0];
    x.clear();
    for r in 0..rows {
        x.extend_from_slice(&obs[r * od..(r + 1) * od]);
        x.extend_from_slice(&actions[r * w..(r + 1) * w]);
    }
    mlp_forward(&layers, rows, tape);
    let mut dy = Vec::new();
    let inv_rows = 1.0 / rows as f32;
    let loss = xent_logit_grads(&tape.out, targets, n, flush_subnormals, inv_rows, &mut dy)?;
    grads.resize_with(host.len(), Vec::new);
    let (mut gw, mut gb) = split_wb(grads);
    mlp_backward(&layers, tape, rows, dy, &mut gw, &mut gb, false);
    Ok(loss)
}

/// The mean softmax cross-entropy of `logits` (B × n) against `targets`, and `scale` times its
/// per-row gradient with respect to the logits, `(p − onehot(t))·scale`, into `dy`
/// (overwritten): `scale = 1/B` is the mean loss's gradient, `scale = −1` the gradient of
/// `log p_t` (guidance). With
/// `flush_subnormals`, probabilities below [`TINY`] count as 0 and gradient entries below it are
/// zeroed; without, plain IEEE. The one softmax cross-entropy of the crate's classifiers.
pub(crate) fn xent_logit_grads(
    logits: &[f32],
    targets: &[u32],
    n: usize,
    flush_subnormals: bool,
    scale: f32,
    dy: &mut Vec<f32>,
) -> Result<f64> {
    let ex = |x: f32| {
        if flush_subnormals {
            exp_or_zero(x)
        } else {
            x.exp()
        }
    };
    let rows = targets.len();
    if n == 0 || logits.len() != rows * n {
        return Err(invalid_input(
            "classifier logits",
            format!("{} values for {rows} rows of {n} goals", logits.len()),
        ));
    }
    if let Some(t) = targets.iter().find(|&&t| t as usize >= n) {
        return Err(invalid_input(
            "classifier targets",
            format!("goal {t} ≥ n_goals {n}"),
        ));
    }
    let mut loss = 0f64;
    dy.clear();
    dy.resize(rows * n, 0.0);
    for ((logits, d), &t) in logits
        .chunks_exact(n)
        .zip(dy.chunks_exact_mut(n))
        .zip(targets)
    {
        let mx = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = logits.iter().map(|&x| ex(x - mx)).sum();
        let lse = mx + sum.ln();
        loss += (lse - logits[t as usize]) as f64;
        for (c, (dc, &x)) in d.iter_mut().zip(logits).enumerate() {
            let p = ex(x - lse);
            let g = (p - if c == t as usize { 1.0 } else { 0.0 }) * scale;
            *dc = if flush_subnormals {
                flush_below(g, TINY)
            } else {
                g
            };
        }
    }
    Ok(loss / rows as f64)
}

impl TrainableModel for LegibilityClassifier {
    type Config = ClassifierConfig;
    type Scratch = ClassifierScratch;
    const KIND: &'static str = "legibility_classifier";
    forward_to_inherent!();
    fn check_set(cfg: &ClassifierConfig, set: &TrainingSet) -> Result<()> {
        check_window(
            "classifier",
            cfg.obs_dim,
            cfg.action_dim,
            cfg.horizon,
            1,
            set,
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
    fn host_loss_and_grads<'s>(
        &self,
        set: &TrainingSet,
        idx: &[usize],
        _rng: &mut ChaCha8Rng,
        scratch: &'s mut ClassifierScratch,
        flush_subnormals: bool,
    ) -> Option<Result<crate::training::trainable::HostStep<'s>>> {
        let (o, a, t) = set.gather(idx);
        let (cfg, b) = (self.config(), idx.len());
        Some(
            host_xent_and_grads(cfg, self.params(), &o, &a, &t, b, flush_subnormals, scratch)
                .map(|loss| (vec![loss], scratch.grads.as_slice())),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use rand::{Rng, SeedableRng};

    #[test]
    fn host_gradient_matches_candle_autograd() {
        host_gradient_matches_candle_autograd_at(3);
    }

    /// The same check with five classes (the N-goal study's largest task), glmm-sim's width
    /// 9 + 10·5 observation.
    #[test]
    fn host_gradient_matches_candle_autograd_with_five_goals() {
        host_gradient_matches_candle_autograd_at(5);
    }

    fn host_gradient_matches_candle_autograd_at(n_goals: usize) {
        let cfg = ClassifierConfig {
            obs_dim: if n_goals == 3 { 5 } else { 9 + 10 * n_goals },
            action_dim: 2,
            horizon: 3,
            n_goals,
            hidden: vec![9, 7],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let clf = LegibilityClassifier::new(cfg.clone(), &mut rng).unwrap();
        let b = 11;
        let mut draw =
            |n: usize, s: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let obs = draw(b * cfg.obs_dim, 2.0);
        let act = draw(b * 6, 1.0);
        let targets: Vec<u32> = (0..b as u32).map(|r| r % n_goals as u32).collect();
        let dev = Device::Cpu;
        let loss = clf
            .loss(
                &Tensor::from_vec(obs.clone(), (b, cfg.obs_dim), &dev).unwrap(),
                &Tensor::from_vec(act.clone(), (b, 6), &dev).unwrap(),
                &Tensor::from_vec(targets.clone(), b, &dev).unwrap(),
            )
            .unwrap();
        let want_grads = loss.backward().unwrap();
        let mut scratch = ClassifierScratch::default();
        for flush in [true, false] {
            let got = host_xent_and_grads(
                &cfg,
                clf.params(),
                &obs,
                &act,
                &targets,
                b,
                flush,
                &mut scratch,
            )
            .unwrap();
            approx::assert_relative_eq!(
                got,
                loss.to_scalar::<f32>().unwrap() as f64,
                max_relative = 1e-5
            );
            crate::mlp::assert_grads_match_autograd(
                clf.params(),
                &want_grads,
                &scratch.grads,
                1e-5,
            );
        }
        // Targets outside the goals are an error, not a panic.
        assert!(
            host_xent_and_grads(
                &cfg,
                clf.params(),
                &obs,
                &act,
                &[n_goals as u32; 11],
                b,
                true,
                &mut scratch
            )
            .is_err()
        );
    }

    /// A confident classifier: the wrong goal's probability e^-(logit gap) is subnormal for gaps
    /// in (88, 103); no subnormal reaches the gradient (through candle's autograd it would).
    #[test]
    fn confident_logits_leave_no_subnormal_in_the_gradient() {
        let cfg = ClassifierConfig {
            obs_dim: 1,
            action_dim: 1,
            horizon: 1,
            n_goals: 2,
            hidden: vec![4],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let clf = LegibilityClassifier::new(cfg.clone(), &mut rng).unwrap();
        let head = clf.params().get("classifier.out.weight").unwrap().clone();
        let w0 = head.as_tensor().copy().unwrap();
        let (obs, act) = (vec![3.0f32, -3.0], vec![1.0f32, -1.0]);
        let dev = Device::Cpu;
        let (o, a) = (
            Tensor::from_vec(obs.clone(), (2, 1), &dev).unwrap(),
            Tensor::from_vec(act.clone(), (2, 1), &dev).unwrap(),
        );
        let mut scratch = ClassifierScratch::default();
        let mut in_band = 0;
        for k in 0..500 {
            // Scale the head so that the logit gaps sweep through the subnormal band.
            head.set(&(&w0 * 1.02f64.powi(k)).unwrap()).unwrap();
            let logits = clf.logits(&o, &a).unwrap().to_vec2::<f32>().unwrap();
            let band = |l: &Vec<f32>| (88.0..103.0).contains(&(l[0] - l[1]).abs());
            if !logits.iter().any(band) {
                continue;
            }
            in_band += 1;
            let mut ieee_subnormals = 0;
            for t in [[0u32, 0], [1, 1], [0, 1], [1, 0]] {
                host_xent_and_grads(&cfg, clf.params(), &obs, &act, &t, 2, true, &mut scratch)
                    .unwrap();
                for g in &scratch.grads {
                    assert!(g.iter().all(|x| !x.is_subnormal()), "{logits:?}: {g:?}");
                }
                host_xent_and_grads(&cfg, clf.params(), &obs, &act, &t, 2, false, &mut scratch)
                    .unwrap();
                ieee_subnormals += scratch
                    .grads
                    .iter()
                    .flatten()
                    .filter(|x| x.is_subnormal())
                    .count();
            }
            assert!(
                ieee_subnormals > 0,
                "IEEE gave no subnormal at {logits:?}: test too weak"
            );
        }
        assert!(in_band > 3, "the sweep never reached the subnormal band");
    }
}
