//! The noise-aware goal classifier conditioned as the U-Net denoiser is
//! ([`UnetNoiseAwareClassifier`]): `P(g | s_{t−To+1..t}, x_k, k)` from the U-Net's down path and
//! middle blocks (FiLM on `Mish(step_feature(k) ⊕ observation history)`, no goal token), the mean
//! over time of the middle output, and `Linear(D_last, n_goals)`. It is Dhariwal & Nichol's
//! (2021) classifier — the encoder half of the diffusion model — for diffusion_policy's network
//! (which has no classifier of its own).
//!
//! Training: the noised windows of the MLP classifier (`noise_aware_classifier.rs`: per row a
//! step and the noise, no goal dropout), softmax cross-entropy against the demo's target.
//! [`HostUnetClassifier::log_prob_and_grad`] is the guidance interface: `log P(g* | …)` and its
//! gradient with respect to `x_k`, by the network's host backward to its input (no parameter
//! products).

use candle_core::{Device, Tensor};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::{UnetConfig, UnetHead, UnetPlan, unet_plan};
use super::denoiser::{check_obs_horizon, check_size};
use super::net::{self, HostNet, UnetScratch, UnetTape, Want, Weights};
use super::reference;
use crate::diffusion::action_scaling::{ActionScaling, scaled};
use crate::diffusion::ddpm_training::NoiseDraws;
use crate::diffusion::noise_schedule::{NoiseSchedule, NoiseScheduleConfig};
use crate::diffusion::shape::DiffusionShape;
use crate::error::{Result, invalid_input};
use crate::legibility_classifier::xent_logit_grads;
use crate::mlp::{ParamSet, ParamSpec};
use crate::mlp_backprop::HostParams;
use crate::training::trainable::{HostStep, check_window, forward_to_inherent};
use crate::training::{Batch, TrainableModel, dim_check};
use crate::windows::TrainingSet;

const PREFIX: &str = "unet_classifier";

/// U-Net noise-aware classifier configuration; the defaults are
/// [`super::UnetDenoiserConfig`]'s (the guide must share the denoiser's shape).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct UnetClassifierConfig {
    /// Observation width of one step (29).
    pub obs_dim: usize,
    /// Observation steps, To (2).
    pub obs_horizon: usize,
    /// Action width (4).
    pub action_dim: usize,
    /// Window length H (16).
    pub horizon: usize,
    /// Number of goals (2).
    pub n_goals: usize,
    /// The network (its down path and middle are used).
    pub net: UnetConfig,
    /// The noise schedule (must be the denoiser's when used for guidance).
    pub schedule: NoiseScheduleConfig,
    /// Min–max action scaling (must be the denoiser's when used for guidance).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_scaling: Option<ActionScaling>,
}

impl Default for UnetClassifierConfig {
    fn default() -> Self {
        let d = super::UnetDenoiserConfig::default();
        Self {
            obs_dim: d.obs_dim,
            obs_horizon: d.obs_horizon,
            action_dim: d.action_dim,
            horizon: d.horizon,
            n_goals: d.n_goals,
            net: d.net,
            schedule: d.schedule,
            action_scaling: None,
        }
    }
}

impl UnetClassifierConfig {
    /// Checks every field; errors name `unet_classifier.…`.
    pub fn validate(&self) -> Result<()> {
        self.shape().validate_as("unet_classifier")?;
        check_obs_horizon("unet_classifier.obs_horizon", self.obs_horizon)?;
        self.net.validate("unet_classifier", self.horizon)?;
        check_size("unet_classifier", self.horizon, &self.plan()?.0)
    }

    /// The fields it must share with the denoiser it guides.
    pub fn shape(&self) -> DiffusionShape {
        DiffusionShape {
            obs_dim: self.obs_dim,
            obs_horizon: self.obs_horizon,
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

    /// Width of the observation history (To × obs_dim), its global conditioning.
    pub fn obs_row_dim(&self) -> usize {
        self.obs_horizon * self.obs_dim
    }

    /// Parameter specs (prefix `unet_classifier`).
    pub fn specs(&self) -> Vec<ParamSpec> {
        self.plan().map(|(s, _)| s).unwrap_or_default()
    }

    fn plan(&self) -> Result<(Vec<ParamSpec>, UnetPlan)> {
        unet_plan(
            PREFIX,
            &self.net,
            self.action_dim,
            self.horizon,
            self.obs_row_dim(),
            UnetHead::Classifier {
                classes: self.n_goals,
            },
        )
    }
}

/// The U-Net noise-aware classifier (candle `Var`s, trainable).
#[derive(Clone, Debug)]
pub struct UnetNoiseAwareClassifier {
    cfg: UnetClassifierConfig,
    params: ParamSet,
    plan: UnetPlan,
    schedule: NoiseSchedule,
}

impl UnetNoiseAwareClassifier {
    /// A freshly initialised classifier.
    pub fn new(cfg: UnetClassifierConfig, rng: &mut ChaCha8Rng) -> Result<Self> {
        cfg.validate()?;
        let params = ParamSet::init(&cfg.plan()?.0, rng)?;
        Self::from_params(cfg, params)
    }

    /// Binds to existing parameters.
    pub fn from_params(cfg: UnetClassifierConfig, params: ParamSet) -> Result<Self> {
        cfg.validate()?;
        let (specs, plan) = cfg.plan()?;
        dim_check(
            "unet_classifier parameters",
            specs.len(),
            params.vars().len(),
        )?;
        Ok(Self {
            schedule: NoiseSchedule::new(&cfg.schedule)?,
            cfg,
            params,
            plan,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &UnetClassifierConfig {
        &self.cfg
    }

    /// The parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Logits `(B, n_goals)` (candle, differentiable) of noisy windows `x` `(B, window)` at
    /// `steps` with observation histories `obs` `(B, To·obs_dim)`.
    pub fn logits(&self, x: &Tensor, steps: &[usize], obs: &Tensor) -> Result<Tensor> {
        let b = x.dim(0)?;
        let p = self.params.tensors();
        let x = x.reshape((b, self.cfg.horizon, self.cfg.action_dim))?;
        reference::forward(&self.plan, &p, &x, steps, obs)
    }

    /// An f32 host snapshot for guidance.
    pub(crate) fn host(&self) -> Result<HostUnetClassifier> {
        Ok(HostUnetClassifier {
            net: HostNet::snapshot(&self.plan, &self.params)?,
            cfg: self.cfg.clone(),
            schedule: self.schedule.clone(),
        })
    }

    /// The noised windows and steps of one batch (the draws of the MLP classifier).
    fn noised_batch(
        &self,
        obs: &[f32],
        actions: &[f32],
        rows: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Vec<f32>, Vec<usize>)> {
        if obs.len() != rows * self.cfg.obs_row_dim()
            || actions.len() != rows * self.cfg.window_dim()
        {
            return Err(invalid_input(
                "unet_classifier batch",
                "buffer sizes do not match the config",
            ));
        }
        let d = NoiseDraws::draw(
            rng,
            rows,
            self.schedule.steps(),
            self.cfg.window_dim(),
            None,
        );
        let x0 = scaled(self.cfg.action_scaling.as_ref(), actions)?;
        Ok((d.noised(&self.schedule, &x0), d.k))
    }
}

/// Reusable buffers of the hand-written classifier step.
#[derive(Default, Clone, Debug)]
pub struct UnetClassifierScratch {
    tape: UnetTape,
    scratch: UnetScratch,
    logits: Vec<f32>,
    dy: Vec<f32>,
    grads: Vec<Vec<f32>>,
}

impl TrainableModel for UnetNoiseAwareClassifier {
    type Config = UnetClassifierConfig;
    type Scratch = UnetClassifierScratch;
    const KIND: &'static str = "noise_aware_unet_classifier";
    forward_to_inherent!();
    fn check_set(cfg: &UnetClassifierConfig, set: &TrainingSet) -> Result<()> {
        let model = "unet_classifier";
        check_window(
            model,
            cfg.obs_dim,
            cfg.action_dim,
            cfg.horizon,
            cfg.obs_horizon,
            set,
        )?;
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
        let (xk, steps) = self.noised_batch(&obs, &actions, rows, rng)?;
        let dev = Device::Cpu;
        let x = Tensor::from_vec(xk, (rows, self.cfg.window_dim()), &dev)?;
        let o = Tensor::from_vec(obs, (rows, self.cfg.obs_row_dim()), &dev)?;
        let logits = self.logits(&x, &steps, &o)?;
        Ok(vec![candle_nn::loss::cross_entropy(
            &logits,
            &batch.targets,
        )?])
    }
    fn host_loss_and_grads<'s>(
        &self,
        set: &TrainingSet,
        idx: &[usize],
        rng: &mut ChaCha8Rng,
        scratch: &'s mut UnetClassifierScratch,
        flush_subnormals: bool,
    ) -> Option<Result<HostStep<'s>>> {
        let (o, a, t) = set.gather(idx);
        let rows = idx.len();
        let step = self
            .noised_batch(&o, &a, rows, rng)
            .and_then(|(xk, steps)| {
                host_xent_and_grads(self, &xk, &steps, &o, &t, flush_subnormals, scratch)
            });
        Some(step.map(|loss| (vec![loss], scratch.grads.as_slice())))
    }
}

/// The mean cross-entropy of a batch and its parameter gradient (in `scratch.grads`).
fn host_xent_and_grads(
    model: &UnetNoiseAwareClassifier,
    xk: &[f32],
    steps: &[usize],
    obs: &[f32],
    targets: &[u32],
    flush_subnormals: bool,
    scratch: &mut UnetClassifierScratch,
) -> Result<f64> {
    let host = HostParams::lock(&model.params)?;
    let p = host.slices()?;
    let p = Weights::raw(&p);
    let rows = steps.len();
    let UnetClassifierScratch {
        tape,
        scratch: s,
        logits,
        dy,
        grads,
    } = scratch;
    net::forward(&model.plan, &p, rows, xk, steps, obs, tape, s, logits)?;
    let inv_rows = 1.0 / rows as f32;
    let loss = xent_logit_grads(
        logits,
        targets,
        model.cfg.n_goals,
        flush_subnormals,
        inv_rows,
        dy,
    )?;
    let want = Want {
        params: true,
        input: false,
    };
    net::backward(&model.plan, &p, tape, dy, want, grads, s, &mut Vec::new())?;
    Ok(loss)
}

/// Host (f32) snapshot of a U-Net noise-aware classifier.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostUnetClassifier {
    net: HostNet,
    pub(crate) cfg: UnetClassifierConfig,
    pub(crate) schedule: NoiseSchedule,
}

/// Reusable buffers of [`HostUnetClassifier::log_prob_and_grad`].
#[derive(Clone, Debug, Default)]
pub(crate) struct UnetGuidanceWork {
    tape: UnetTape,
    scratch: UnetScratch,
    logits: Vec<f32>,
    dy: Vec<f32>,
}

impl HostUnetClassifier {
    /// `log P(goal | obs, x_r, k)` for each of the `rows` windows `x` at step `k` with the
    /// normalised observation history `obs` (To × obs_dim, shared by the rows), and its
    /// gradient with respect to `x` into `grad` (rows × window); softmax gradient entries below
    /// [`crate::subnormal::TINY`] count as 0, as the MLP classifier's.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn log_prob_and_grad(
        &self,
        obs: &[f32],
        x: &[f32],
        rows: usize,
        k: usize,
        goal: usize,
        work: &mut UnetGuidanceWork,
        grad: &mut Vec<f32>,
    ) -> Result<Vec<f32>> {
        let n = self.cfg.n_goals;
        dim_check(
            "guidance observation history",
            self.cfg.obs_row_dim(),
            obs.len(),
        )?;
        dim_check("guidance windows", rows * self.cfg.window_dim(), x.len())?;
        if goal >= n || k >= self.schedule.steps() {
            return Err(invalid_input(
                "guidance",
                format!(
                    "goal {goal} (n_goals {n}) or step {k} (K {}) out of range",
                    self.schedule.steps()
                ),
            ));
        }
        let (plan, p) = (&self.net.plan, self.net.weights());
        let UnetGuidanceWork {
            tape,
            scratch,
            logits,
            dy,
        } = work;
        net::forward(plan, &p, rows, x, &[k], obs, tape, scratch, logits)?;
        // d log p_goal / d logits = onehot(goal) − p: the cross-entropy gradient of a row × −1.
        let targets = vec![goal as u32; rows];
        xent_logit_grads(logits, &targets, n, true, -1.0, dy)?;
        let logp = logits
            .chunks_exact(n)
            .map(|r| {
                let m = r.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let lse = m + r.iter().map(|v| (v - m).exp()).sum::<f32>().ln();
                r[goal] - lse
            })
            .collect();
        let want = Want {
            params: false,
            input: true,
        };
        net::backward(plan, &p, tape, dy, want, &mut Vec::new(), scratch, grad)?;
        Ok(logp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Var;
    use rand::{Rng, SeedableRng};

    fn tiny(n_goals: usize) -> UnetClassifierConfig {
        let d = super::super::denoiser::tests::tiny(n_goals);
        UnetClassifierConfig {
            obs_dim: d.obs_dim,
            obs_horizon: d.obs_horizon,
            action_dim: d.action_dim,
            horizon: d.horizon,
            n_goals,
            net: d.net,
            schedule: NoiseScheduleConfig {
                steps: 20,
                ..Default::default()
            },
            action_scaling: None,
        }
    }

    #[test]
    fn hand_gradient_matches_candle_autograd() {
        for n_goals in [2, 3] {
            let cfg = tiny(n_goals);
            let mut rng = ChaCha8Rng::seed_from_u64(21);
            let c = UnetNoiseAwareClassifier::new(cfg.clone(), &mut rng).unwrap();
            let rows = 6;
            let od = cfg.obs_row_dim();
            let obs: Vec<f32> = (0..rows * od)
                .map(|_| rng.random_range(-2.0..2.0))
                .collect();
            let act: Vec<f32> = (0..rows * 8).map(|_| rng.random_range(-1.0..1.0)).collect();
            let targets: Vec<u32> = (0..rows as u32).map(|r| r % n_goals as u32).collect();
            let dev = Device::Cpu;
            let batch = Batch {
                obs: Tensor::from_vec(obs.clone(), (rows, od), &dev).unwrap(),
                actions: Tensor::from_vec(act.clone(), (rows, 8), &dev).unwrap(),
                goal_one_hot: crate::vae::one_hot(&targets, n_goals).unwrap(),
                targets: Tensor::from_vec(targets.clone(), rows, &dev).unwrap(),
            };
            let draw_state = rng.clone();
            let loss = c.batch_losses(&batch, &mut rng).unwrap().remove(0);
            let want = loss.backward().unwrap();
            let mut rng2 = draw_state;
            let (xk, steps) = c.noised_batch(&obs, &act, rows, &mut rng2).unwrap();
            assert_eq!(rng, rng2);
            let mut scratch = UnetClassifierScratch::default();
            let got =
                host_xent_and_grads(&c, &xk, &steps, &obs, &targets, false, &mut scratch).unwrap();
            approx::assert_relative_eq!(
                got,
                f64::from(loss.to_scalar::<f32>().unwrap()),
                max_relative = 1e-5
            );
            crate::mlp::assert_grads_match_autograd(c.params(), &want, &scratch.grads, 1e-4);
        }
    }

    /// The guidance gradient `∇_x log P(g | obs, x, k)` = candle's autograd of the reference,
    /// for several rows sharing one observation history.
    #[test]
    fn guidance_gradient_matches_candle_autograd() {
        let cfg = tiny(3);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let c = UnetNoiseAwareClassifier::new(cfg.clone(), &mut rng).unwrap();
        let h = c.host().unwrap();
        let rows = 3;
        let obs: Vec<f32> = (0..cfg.obs_row_dim())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let x: Vec<f32> = (0..rows * 8).map(|_| rng.random_range(-1.5..1.5)).collect();
        for goal in 0..3 {
            let mut grad = Vec::new();
            let logp = h
                .log_prob_and_grad(
                    &obs,
                    &x,
                    rows,
                    7,
                    goal,
                    &mut UnetGuidanceWork::default(),
                    &mut grad,
                )
                .unwrap();
            let dev = Device::Cpu;
            let xv = Var::from_vec(x.clone(), (rows, 8), &dev).unwrap();
            let o: Vec<f32> = obs.iter().copied().cycle().take(rows * obs.len()).collect();
            let ot = Tensor::from_vec(o, (rows, cfg.obs_row_dim()), &dev).unwrap();
            let lp =
                candle_nn::ops::log_softmax(&c.logits(xv.as_tensor(), &[7; 3], &ot).unwrap(), 1)
                    .unwrap()
                    .narrow(1, goal, 1)
                    .unwrap();
            let want_lp = lp.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            for (a, b) in logp.iter().zip(&want_lp) {
                approx::assert_abs_diff_eq!(a, b, epsilon = 1e-5);
            }
            let g = lp.sum_all().unwrap().backward().unwrap();
            let want = g
                .get(xv.as_tensor())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            let scale = want.iter().fold(1e-3f32, |m, v| m.max(v.abs()));
            for (a, b) in grad.iter().zip(&want) {
                assert!((a - b).abs() <= 1e-4 * scale, "{a} vs {b}");
            }
        }
        let mut grad = Vec::new();
        let w = &mut UnetGuidanceWork::default();
        assert!(
            h.log_prob_and_grad(&obs[1..], &x, rows, 7, 0, w, &mut grad)
                .is_err()
        );
        assert!(
            h.log_prob_and_grad(&obs, &x, rows, 20, 0, w, &mut grad)
                .is_err()
        );
        assert!(
            h.log_prob_and_grad(&obs, &x, rows, 7, 3, w, &mut grad)
                .is_err()
        );
    }
}
