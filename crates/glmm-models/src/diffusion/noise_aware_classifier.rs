//! The noise-aware goal classifier of explicit classifier guidance (Dhariwal & Nichol 2021,
//! §4): `P(g | s_t, x_k, k)`, an MLP of the legibility classifier's size (300, 400, ReLU) over
//! `s_t ⊕ emb(k) ⊕ x_k` → n_goals logits, trained with softmax cross-entropy on demo windows
//! noised by the forward process: per row `k ~ U{0, …, K−1}`, `ε ~ N(0, I)`,
//! `x_k = √ᾱ_k x_0 + √(1−ᾱ_k) ε` (the draws of [`super::ddpm_training`], without the goal
//! dropout), labelled with the demo's target.
//!
//! It is the legibility classifier's network and loss on a widened "observation"
//! (`s_t ⊕ emb(k)`, so the hand-written cross-entropy gradient and its subnormal handling are
//! reused, not copied) with its own checkpoint kind. [`HostNoiseAwareClassifier::log_prob_and_grad`]
//! gives `log P(g* | s, x_k, k)` and its gradient with respect to `x_k` by a hand-written
//! backward pass, checked against candle's autograd and finite differences in the tests.

use candle_core::Tensor;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::action_scaling::{ActionScaling, scaled};
use super::ddpm_training::NoiseDraws;
use super::denoiser::check_embedding_dim;
use super::noise_schedule::{NoiseSchedule, NoiseScheduleConfig, timestep_embedding};
use super::shape::DiffusionShape;
use crate::error::{Result, invalid_config, invalid_input};
use crate::host::split_first_layer;
use crate::legibility_classifier::{
    ClassifierConfig, ClassifierScratch, LegibilityClassifier, host_xent_and_grads,
};
use crate::mlp::{HostMlp, ParamSet, ParamSpec, matmul_rows};
use crate::mlp_backprop::matmul_strided;
use crate::subnormal::{TINY, flush_below};
use crate::training::trainable::{HostStep, check_window, forward_to_inherent};
use crate::training::{Batch, TrainableModel, dim_check};
use crate::windows::TrainingSet;

/// Noise-aware classifier configuration (defaults: the legibility classifier's, a 32-d step
/// embedding and the denoiser's default schedule).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseAwareClassifierConfig {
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
    /// Width of the sinusoidal step embedding (32).
    pub time_embedding_dim: usize,
    /// The noise schedule (must be the denoiser's when used for guidance).
    pub schedule: NoiseScheduleConfig,
    /// Min–max action scaling ([`ActionScaling`]; must be the denoiser's when used for
    /// guidance; none: raw actions, omitted from the JSON).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_scaling: Option<ActionScaling>,
}

impl Default for NoiseAwareClassifierConfig {
    fn default() -> Self {
        let c = ClassifierConfig::default();
        Self {
            obs_dim: c.obs_dim,
            action_dim: c.action_dim,
            horizon: c.horizon,
            n_goals: c.n_goals,
            hidden: c.hidden,
            time_embedding_dim: 32,
            schedule: NoiseScheduleConfig::default(),
            action_scaling: None,
        }
    }
}

impl NoiseAwareClassifierConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.shape().validate_as("noise_aware_classifier")?;
        if self.hidden.contains(&0) {
            return Err(invalid_config(
                "noise_aware_classifier.hidden",
                "widths must be ≥ 1",
            ));
        }
        check_embedding_dim(
            "noise_aware_classifier.time_embedding_dim",
            self.time_embedding_dim,
        )
    }

    /// The fields it must share with the denoiser it guides ([`DiffusionShape`]).
    pub fn shape(&self) -> DiffusionShape {
        DiffusionShape {
            obs_dim: self.obs_dim,
            obs_horizon: 1,
            action_dim: self.action_dim,
            horizon: self.horizon,
            n_goals: self.n_goals,
            schedule: self.schedule.clone(),
            action_scaling: self.action_scaling.clone(),
        }
    }

    /// Flattened window width.
    pub fn window_dim(&self) -> usize {
        self.horizon * self.action_dim
    }

    /// The legibility-classifier network it is: observation `s ⊕ emb(k)`.
    fn inner(&self) -> ClassifierConfig {
        ClassifierConfig {
            obs_dim: self.obs_dim + self.time_embedding_dim,
            action_dim: self.action_dim,
            horizon: self.horizon,
            n_goals: self.n_goals,
            hidden: self.hidden.clone(),
        }
    }

    /// Parameter specs (prefix `classifier`; input `s ⊕ emb(k) ⊕ x_k`).
    pub fn specs(&self) -> Vec<ParamSpec> {
        self.inner().specs()
    }
}

/// The noise-aware classifier (candle, trainable).
#[derive(Clone, Debug)]
pub struct NoiseAwareClassifier {
    cfg: NoiseAwareClassifierConfig,
    inner: LegibilityClassifier,
    schedule: NoiseSchedule,
}

impl NoiseAwareClassifier {
    /// Binds to existing parameters.
    pub fn from_params(cfg: NoiseAwareClassifierConfig, params: ParamSet) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            inner: LegibilityClassifier::from_params(cfg.inner(), params)?,
            schedule: NoiseSchedule::new(&cfg.schedule)?,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NoiseAwareClassifierConfig {
        &self.cfg
    }

    /// The parameters.
    pub fn params(&self) -> &ParamSet {
        self.inner.params()
    }

    /// log P(g | s, x_k, k) for every goal, (B, n_goals); `obs_emb` is (B, obs_dim +
    /// time_embedding_dim) = `s ⊕ emb(k)` per row, `x` (B, window).
    pub fn log_probs(&self, obs_emb: &Tensor, x: &Tensor) -> Result<Tensor> {
        self.inner.log_probs(obs_emb, x)
    }

    /// An f32 host snapshot for guidance.
    pub(crate) fn host(&self) -> Result<HostNoiseAwareClassifier> {
        Ok(HostNoiseAwareClassifier {
            cfg: self.cfg.clone(),
            mlp: HostMlp::from_params(self.params(), "classifier", self.cfg.hidden.len())?,
            schedule: self.schedule.clone(),
        })
    }

    /// The classifier's inputs of one batch: rows of `s ⊕ emb(k)` and the noised windows.
    fn noised_batch(
        &self,
        obs: &[f32],
        actions: &[f32],
        rows: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Vec<f32>, Vec<f32>)> {
        let (od, e, w) = (
            self.cfg.obs_dim,
            self.cfg.time_embedding_dim,
            self.cfg.window_dim(),
        );
        if obs.len() != rows * od || actions.len() != rows * w {
            return Err(invalid_input(
                "noise-aware classifier batch",
                "buffer sizes do not match the config",
            ));
        }
        let d = NoiseDraws::draw(rng, rows, self.schedule.steps(), w, None);
        let x0 = scaled(self.cfg.action_scaling.as_ref(), actions)?;
        let xk = d.noised(&self.schedule, &x0);
        let mut oe = Vec::with_capacity(rows * (od + e));
        for r in 0..rows {
            oe.extend_from_slice(&obs[r * od..(r + 1) * od]);
            let at = oe.len();
            oe.resize(at + e, 0.0);
            timestep_embedding(d.k[r], &mut oe[at..]);
        }
        Ok((oe, xk))
    }
}

impl TrainableModel for NoiseAwareClassifier {
    type Config = NoiseAwareClassifierConfig;
    type Scratch = ClassifierScratch;
    const KIND: &'static str = "noise_aware_classifier";
    forward_to_inherent!();
    fn check_set(cfg: &NoiseAwareClassifierConfig, set: &TrainingSet) -> Result<()> {
        let model = "noise_aware_classifier";
        check_window(model, cfg.obs_dim, cfg.action_dim, cfg.horizon, 1, set)?;
        dim_check(
            &format!("{model}.n_goals vs training set"),
            cfg.n_goals,
            set.windows().n_goals,
        )
    }
    fn loss_names() -> &'static [&'static str] {
        &["xent"]
    }
    /// The candle-autograd reference of the hand-written step (same draws, same loss).
    fn batch_losses(&self, batch: &Batch, rng: &mut ChaCha8Rng) -> Result<Vec<Tensor>> {
        let obs = batch.obs.flatten_all()?.to_vec1::<f32>()?;
        let actions = batch.actions.flatten_all()?.to_vec1::<f32>()?;
        let rows = batch.targets.dim(0)?;
        let (oe, xk) = self.noised_batch(&obs, &actions, rows, rng)?;
        let dev = candle_core::Device::Cpu;
        let oe = Tensor::from_vec(
            oe,
            (rows, self.cfg.obs_dim + self.cfg.time_embedding_dim),
            &dev,
        )?;
        let xk = Tensor::from_vec(xk, (rows, self.cfg.window_dim()), &dev)?;
        Ok(vec![self.inner.loss(&oe, &xk, &batch.targets)?])
    }
    fn host_loss_and_grads<'s>(
        &self,
        set: &TrainingSet,
        idx: &[usize],
        rng: &mut ChaCha8Rng,
        scratch: &'s mut ClassifierScratch,
        flush_subnormals: bool,
    ) -> Option<Result<HostStep<'s>>> {
        let (o, a, t) = set.gather(idx);
        let rows = idx.len();
        let step = self.noised_batch(&o, &a, rows, rng).and_then(|(oe, xk)| {
            host_xent_and_grads(
                self.inner.config(),
                self.params(),
                &oe,
                &xk,
                &t,
                rows,
                flush_subnormals,
                scratch,
            )
        });
        Some(step.map(|loss| (vec![loss], scratch.grads.as_slice())))
    }
}

/// Host (f32) snapshot of a noise-aware classifier.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostNoiseAwareClassifier {
    pub(crate) cfg: NoiseAwareClassifierConfig,
    pub(crate) mlp: HostMlp,
    pub(crate) schedule: NoiseSchedule,
}

/// Reusable buffers of [`HostNoiseAwareClassifier::log_prob_and_grad`].
#[derive(Clone, Debug, Default)]
pub(crate) struct GuidanceWork {
    shared: Vec<f32>,
    pre_row: Vec<f32>,
    acts: Vec<Vec<f32>>,
    dy: Vec<f32>,
    dx: Vec<f32>,
}

impl HostNoiseAwareClassifier {
    /// `log P(goal | s, x_r, k)` for each of the `rows` windows `x` (rows × window) at step `k`
    /// with the normalised observation `obs` (one row), and its gradient with respect to `x`
    /// into `grad` (rows × window): the hand-written backward pass of the MLP (ReLU masks,
    /// transposed weights), the softmax gradient `onehot(goal) − p` with entries below
    /// [`TINY`] counted as 0.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn log_prob_and_grad(
        &self,
        obs: &[f32],
        x: &[f32],
        rows: usize,
        k: usize,
        goal: usize,
        work: &mut GuidanceWork,
        grad: &mut Vec<f32>,
    ) -> Result<Vec<f32>> {
        let (od, e, w, n) = (
            self.cfg.obs_dim,
            self.cfg.time_embedding_dim,
            self.cfg.window_dim(),
            self.cfg.n_goals,
        );
        if obs.len() != od {
            return Err(crate::Error::DimensionMismatch {
                what: "guidance observation".into(),
                expected: od,
                found: obs.len(),
            });
        }
        if x.len() != rows * w {
            return Err(crate::Error::DimensionMismatch {
                what: "guidance windows".into(),
                expected: rows * w,
                found: x.len(),
            });
        }
        if goal >= n || k >= self.schedule.steps() {
            return Err(invalid_input(
                "guidance",
                format!(
                    "goal {goal} (n_goals {n}) or step {k} (K {}) out of range",
                    self.schedule.steps()
                ),
            ));
        }
        let layers = &self.mlp.layers;
        let nl = layers.len();
        let GuidanceWork {
            shared,
            pre_row,
            acts,
            dy,
            dx,
        } = work;
        shared.clear();
        shared.extend_from_slice(obs);
        shared.resize(od + e, 0.0);
        timestep_embedding(k, &mut shared[od..]);
        acts.resize_with(nl, Vec::new);
        // Layer 0, split: shared `s ⊕ emb(k)` once, the window per row.
        split_first_layer(
            &self.mlp,
            &mut acts[0],
            pre_row,
            rows,
            x,
            od + e..od + e + w,
            shared,
            0..od + e,
        );
        for l in 0..nl {
            if l > 0 {
                let (before, after) = acts.split_at_mut(l);
                let (src, dst) = (&before[l - 1], &mut after[0]);
                let ly = &layers[l];
                dst.clear();
                for _ in 0..rows {
                    dst.extend_from_slice(&ly.b);
                }
                matmul_rows(dst, src, ly.n_in, &ly.w_t, rows, ly.n_in, ly.n_out, true);
            }
            if l + 1 < nl {
                acts[l].iter_mut().for_each(|v| *v = v.max(0.0));
            }
        }
        // log-softmax and its gradient at the goal.
        let logits = &acts[nl - 1];
        let mut logp = Vec::with_capacity(rows);
        dy.clear();
        for r in logits.chunks_exact(n) {
            let m = r.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let lse = m + r.iter().map(|v| (v - m).exp()).sum::<f32>().ln();
            logp.push(r[goal] - lse);
            for (c, &v) in r.iter().enumerate() {
                let p = (v - lse).exp();
                let g = if c == goal { 1.0 - p } else { -p };
                dy.push(flush_below(g, TINY));
            }
        }
        // Backward to the input: dX = dY · W (W out × in; `w_t` is in × out).
        for l in (0..nl).rev() {
            let ly = &layers[l];
            if l == 0 {
                // Only the window columns of the first layer.
                let wt = &ly.w_t[(od + e) * ly.n_out..];
                grad.clear();
                grad.resize(rows * w, 0.0);
                matmul_strided(
                    grad, dy, ly.n_out, 1, wt, 1, ly.n_out, rows, ly.n_out, w, false,
                );
                break;
            }
            dx.clear();
            dx.resize(rows * ly.n_in, 0.0);
            matmul_strided(
                dx, dy, ly.n_out, 1, &ly.w_t, 1, ly.n_out, rows, ly.n_out, ly.n_in, false,
            );
            // Through the ReLU that produced this layer's input.
            dx.iter_mut()
                .zip(&acts[l - 1])
                .for_each(|(d, &a)| *d = if a > 0.0 { *d } else { 0.0 });
            std::mem::swap(dy, dx);
        }
        Ok(logp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};
    use rand::{Rng, SeedableRng};

    fn small() -> (NoiseAwareClassifier, NoiseAwareClassifierConfig) {
        let cfg = NoiseAwareClassifierConfig {
            obs_dim: 3,
            action_dim: 2,
            horizon: 2,
            n_goals: 3,
            hidden: vec![16, 12],
            time_embedding_dim: 8,
            schedule: NoiseScheduleConfig {
                steps: 20,
                ..Default::default()
            },
            action_scaling: None,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let params = ParamSet::init(&cfg.specs(), &mut rng).unwrap();
        (
            NoiseAwareClassifier::from_params(cfg.clone(), params).unwrap(),
            cfg,
        )
    }

    /// The hand-written ∇_x log P(g | s, x, k) equals candle's autograd (to f32 rounding) and
    /// central finite differences of the host log-probability (h = 1e-3, tolerance
    /// 2e-3 · max(1, |∇|); ReLU kinks are rare at this h).
    #[test]
    fn guidance_gradient_matches_autograd_and_finite_differences() {
        let (clf, _) = small();
        let host = clf.host().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let rows = 6;
        let obs: Vec<f32> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let x: Vec<f32> = (0..rows * 4).map(|_| rng.random_range(-1.5..1.5)).collect();
        let (k, goal) = (7, 1);
        let mut work = GuidanceWork::default();
        let mut grad = Vec::new();
        let logp = host
            .log_prob_and_grad(&obs, &x, rows, k, goal, &mut work, &mut grad)
            .unwrap();
        // candle autograd
        let mut oe = Vec::new();
        for _ in 0..rows {
            oe.extend_from_slice(&obs);
            let at = oe.len();
            oe.resize(at + 8, 0.0);
            timestep_embedding(k, &mut oe[at..]);
        }
        let dev = Device::Cpu;
        let oe = Tensor::from_vec(oe, (rows, 11), &dev).unwrap();
        let xv = Var::from_vec(x.clone(), (rows, 4), &dev).unwrap();
        let lp = clf.log_probs(&oe, xv.as_tensor()).unwrap();
        let sel = lp.narrow(1, goal, 1).unwrap();
        let want_logp = sel.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let g = sel.sum_all().unwrap().backward().unwrap();
        let want = g
            .get(xv.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        for (a, b) in logp.iter().zip(&want_logp) {
            approx::assert_abs_diff_eq!(a, b, epsilon = 1e-5);
        }
        for (a, b) in grad.iter().zip(&want) {
            approx::assert_abs_diff_eq!(a, b, epsilon = 1e-5);
        }
        // finite differences
        let h = 1e-3f32;
        let mut scratch = Vec::new();
        for i in 0..rows * 4 {
            let mut xp = x.clone();
            xp[i] += h;
            let up = host
                .log_prob_and_grad(&obs, &xp, rows, k, goal, &mut work, &mut scratch)
                .unwrap();
            xp[i] -= 2.0 * h;
            let dn = host
                .log_prob_and_grad(&obs, &xp, rows, k, goal, &mut work, &mut scratch)
                .unwrap();
            let r = i / 4;
            let fd = (up[r] - dn[r]) / (2.0 * h);
            let tol = 2e-3 * grad[i].abs().max(1.0);
            assert!(
                (fd - grad[i]).abs() <= tol,
                "x[{i}]: finite difference {fd} vs gradient {}",
                grad[i]
            );
        }
        assert!(grad.iter().any(|g| g.abs() > 1e-3), "degenerate gradient");
    }

    #[test]
    fn bad_guidance_inputs_are_typed_errors() {
        let (clf, _) = small();
        let host = clf.host().unwrap();
        let mut w = GuidanceWork::default();
        let mut g = Vec::new();
        assert!(matches!(
            host.log_prob_and_grad(&[0.0; 2], &[0.0; 4], 1, 0, 0, &mut w, &mut g),
            Err(crate::Error::DimensionMismatch { .. })
        ));
        assert!(matches!(
            host.log_prob_and_grad(&[0.0; 3], &[0.0; 5], 1, 0, 0, &mut w, &mut g),
            Err(crate::Error::DimensionMismatch { .. })
        ));
        assert!(matches!(
            host.log_prob_and_grad(&[0.0; 3], &[0.0; 4], 1, 20, 0, &mut w, &mut g),
            Err(crate::Error::InvalidInput { .. })
        ));
        let bad = NoiseAwareClassifierConfig {
            time_embedding_dim: 2,
            ..Default::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(crate::Error::InvalidConfig { field, .. }) if field == "noise_aware_classifier.time_embedding_dim"
        ));
    }
}
