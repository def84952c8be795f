//! The U-Net ε-prediction network ([`UnetDenoiser`]): diffusion_policy's `ConditionalUnet1D`
//! over the noisy action window (`horizon × action_dim`, as a sequence of `action_dim` channels),
//! conditioned through FiLM on `step_feature(k) ⊕ s_{t−To+1} ⊕ … ⊕ s_t ⊕ goal` (the peer's
//! `global_cond` with `obs_as_global_cond`, plus the goal one-hot of width `n_goals + 1` whose
//! last entry is the "no goal" token of classifier-free guidance).
//!
//! Training is the MLP denoiser's (`ddpm_training.rs`): the same draws in the same order (a step
//! per row, the noise, a goal-drop flag per row), the same ε-MSE, the crate's [`crate::Trainer`]
//! with its EMA, checkpoints and bit-identical resume. The gradient is the host backward of
//! [`super::net`], checked against candle's autograd of [`super::reference`].

use candle_core::{Device, Tensor};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::{UnetConfig, UnetHead, UnetPlan, unet_plan};
use super::net::{self, HostNet, UnetScratch, UnetTape, Want, Weights};
use super::reference;
use crate::diffusion::action_scaling::ActionScaling;
use crate::diffusion::ddpm_training::{BatchSpec, draw_batch};
use crate::diffusion::noise_schedule::{NoiseSchedule, NoiseScheduleConfig};
use crate::diffusion::shape::DiffusionShape;
use crate::error::{Result, invalid_config};
use crate::mlp::{ParamSet, ParamSpec};
use crate::mlp_backprop::HostParams;
use crate::training::trainable::{HostStep, check_window, forward_to_inherent};
use crate::training::{Batch, TrainableModel, dim_check};
use crate::windows::{MAX_OBS_HORIZON, TrainingSet};

/// The parameters' name prefix.
const PREFIX: &str = "unet";

/// U-Net denoiser configuration. Defaults: the two-block observation (29-d) over the last 2
/// steps, windows of 16 actions of 4, 2 goals, the network of [`UnetConfig::default`], the
/// cosine schedule with K = 100 and p_uncond = 0.2 — diffusion_policy's lowdim horizons
/// (`horizon 16`, `n_obs_steps 2`) at small widths.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct UnetDenoiserConfig {
    /// Observation width of one step (29).
    pub obs_dim: usize,
    /// Observation steps the model sees, To (2).
    pub obs_horizon: usize,
    /// Action width (4).
    pub action_dim: usize,
    /// Window length H (16), starting at `t − To + 1`.
    pub horizon: usize,
    /// Number of goals (2).
    pub n_goals: usize,
    /// The network.
    pub net: UnetConfig,
    /// The noise schedule the model is trained for.
    pub schedule: NoiseScheduleConfig,
    /// Probability of replacing the goal by the "no goal" token in training (0.2).
    pub p_uncond: f64,
    /// Min–max scaling of the actions to [−1, 1] (none: raw actions, omitted from the JSON).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_scaling: Option<ActionScaling>,
}

impl Default for UnetDenoiserConfig {
    fn default() -> Self {
        Self {
            obs_dim: 29,
            obs_horizon: 2,
            action_dim: 4,
            horizon: 16,
            n_goals: 2,
            net: UnetConfig::default(),
            schedule: NoiseScheduleConfig::default(),
            p_uncond: 0.2,
            action_scaling: None,
        }
    }
}

/// The longest window a config may ask for.
pub(crate) const MAX_HORIZON: usize = 1024;
/// The most parameters a U-Net config may ask for (the peer's robomimic widths have 66 M): a
/// larger one is a typed error, not an allocation that fails.
pub(crate) const MAX_PARAMS: usize = 200_000_000;

/// Errors unless the horizon is at most [`MAX_HORIZON`] and the plan's parameters number at most
/// [`MAX_PARAMS`] (counted with checked arithmetic, before anything is allocated).
pub(crate) fn check_size(model: &str, horizon: usize, specs: &[ParamSpec]) -> Result<()> {
    if horizon > MAX_HORIZON {
        return Err(invalid_config(
            format!("{model}.horizon"),
            format!("must be ≤ {MAX_HORIZON}, got {horizon}"),
        ));
    }
    let total = specs.iter().try_fold(0usize, |acc, s| {
        s.shape
            .iter()
            .try_fold(1usize, |n, &d| n.checked_mul(d))
            .and_then(|n| acc.checked_add(n))
    });
    match total {
        Some(n) if n <= MAX_PARAMS => Ok(()),
        _ => Err(invalid_config(
            format!("{model}.net"),
            format!(
                "asks for {} parameters, more than {MAX_PARAMS}",
                total.map_or("more than usize::MAX".to_string(), |n| n.to_string())
            ),
        )),
    }
}

impl UnetDenoiserConfig {
    /// Checks every field; errors name `unet_denoiser.…`.
    pub fn validate(&self) -> Result<()> {
        self.shape().validate_as("unet_denoiser")?;
        check_obs_horizon("unet_denoiser.obs_horizon", self.obs_horizon)?;
        self.net.validate("unet_denoiser", self.horizon)?;
        check_size("unet_denoiser", self.horizon, &self.plan()?.0)?;
        if !(0.0..=1.0).contains(&self.p_uncond) {
            return Err(invalid_config(
                "unet_denoiser.p_uncond",
                format!("must be in [0, 1], got {}", self.p_uncond),
            ));
        }
        Ok(())
    }

    /// The fields a guide must share with this denoiser.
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

    /// Flattened window width (horizon × action_dim).
    pub fn window_dim(&self) -> usize {
        self.horizon * self.action_dim
    }

    /// Width of the observation history (To × obs_dim).
    pub fn obs_row_dim(&self) -> usize {
        self.obs_horizon * self.obs_dim
    }

    /// Width of the global conditioning: the observation history and the goal token.
    pub fn global_cond_dim(&self) -> usize {
        self.obs_row_dim() + self.n_goals + 1
    }

    /// Parameter specs (prefix `unet`, then the peer's `state_dict` names).
    pub fn specs(&self) -> Vec<ParamSpec> {
        self.plan().map(|(s, _)| s).unwrap_or_default()
    }

    pub(crate) fn plan(&self) -> Result<(Vec<ParamSpec>, UnetPlan)> {
        unet_plan(
            PREFIX,
            &self.net,
            self.action_dim,
            self.horizon,
            self.global_cond_dim(),
            UnetHead::Denoiser,
        )
    }
}

pub(crate) fn check_obs_horizon(field: &str, to: usize) -> Result<()> {
    if to == 0 || to > MAX_OBS_HORIZON {
        return Err(invalid_config(
            field,
            format!("must be in 1..={MAX_OBS_HORIZON}, got {to}"),
        ));
    }
    Ok(())
}

/// Appends `obs ⊕ one_hot(goal)` (width `n_goals + 1`; `goal = n_goals` is "no goal").
pub(crate) fn push_global(obs: &[f32], goal: usize, n_goals: usize, out: &mut Vec<f32>) {
    out.extend_from_slice(obs);
    out.extend((0..=n_goals).map(|g| if g == goal { 1.0 } else { 0.0 }));
}

/// The U-Net denoiser (parameters as candle `Var`s, trainable).
#[derive(Clone, Debug)]
pub struct UnetDenoiser {
    cfg: UnetDenoiserConfig,
    params: ParamSet,
    plan: UnetPlan,
    schedule: NoiseSchedule,
}

impl UnetDenoiser {
    /// A freshly initialised denoiser (PyTorch-default init drawn from `rng`; GroupNorm γ = 1,
    /// β = 0).
    pub fn new(cfg: UnetDenoiserConfig, rng: &mut ChaCha8Rng) -> Result<Self> {
        cfg.validate()?;
        let params = ParamSet::init(&cfg.plan()?.0, rng)?;
        Self::from_params(cfg, params)
    }

    /// Binds to existing parameters (names and shapes of `cfg.specs()`).
    pub fn from_params(cfg: UnetDenoiserConfig, params: ParamSet) -> Result<Self> {
        cfg.validate()?;
        let (specs, plan) = cfg.plan()?;
        dim_check("unet_denoiser parameters", specs.len(), params.vars().len())?;
        Ok(Self {
            schedule: NoiseSchedule::new(&cfg.schedule)?,
            cfg,
            params,
            plan,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &UnetDenoiserConfig {
        &self.cfg
    }

    /// The parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// The noise schedule.
    pub fn schedule(&self) -> &NoiseSchedule {
        &self.schedule
    }

    /// Predicted ε `(B, window)` (candle, differentiable) for noisy windows `x` `(B, window)`,
    /// steps (one per row) and global conditioning rows `(B, global_cond_dim)`.
    pub fn forward(&self, x: &Tensor, steps: &[usize], global: &Tensor) -> Result<Tensor> {
        let b = x.dim(0)?;
        let p = self.params.tensors();
        let x = x.reshape((b, self.cfg.horizon, self.cfg.action_dim))?;
        Ok(reference::forward(&self.plan, &p, &x, steps, global)?
            .reshape((b, self.cfg.window_dim()))?)
    }

    /// An f32 host snapshot for sampling.
    pub(crate) fn host(&self) -> Result<HostUnet> {
        Ok(HostUnet {
            net: HostNet::snapshot(&self.plan, &self.params)?,
            cfg: self.cfg.clone(),
            schedule: self.schedule.clone(),
        })
    }
}

/// Host (f32, single-threaded) snapshot of a U-Net denoiser.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostUnet {
    net: HostNet,
    pub(crate) cfg: UnetDenoiserConfig,
    pub(crate) schedule: NoiseSchedule,
}

/// Reusable buffers of [`HostUnet::eps_into`].
#[derive(Clone, Debug, Default)]
pub(crate) struct UnetWork {
    global: Vec<f32>,
    tape: UnetTape,
    scratch: UnetScratch,
}

impl HostUnet {
    /// ε̂ for `rows` noisy windows `x` (rows × window) at step `k`, all with the same
    /// normalised observation history `obs` (To × obs_dim) and goal token `goal` (`n_goals` =
    /// "no goal"), into `out`. The step encoder and every block's FiLM run once for all rows.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn eps_into(
        &self,
        x: &[f32],
        rows: usize,
        k: usize,
        obs: &[f32],
        goal: usize,
        w: &mut UnetWork,
        out: &mut Vec<f32>,
    ) -> Result<()> {
        dim_check(
            "unet observation history",
            self.cfg.obs_row_dim(),
            obs.len(),
        )?;
        w.global.clear();
        push_global(obs, goal, self.cfg.n_goals, &mut w.global);
        net::forward(
            &self.net.plan,
            &self.net.weights(),
            rows,
            x,
            &[k],
            &w.global,
            &mut w.tape,
            &mut w.scratch,
            out,
        )
    }
}

/// The noised windows, the global conditioning rows and the target ε of a batch (the draws of
/// `ddpm_training.rs`, in its order).
#[allow(clippy::type_complexity)]
fn batch_inputs(
    cfg: &UnetDenoiserConfig,
    schedule: &NoiseSchedule,
    obs: &[f32],
    actions: &[f32],
    targets: &[u32],
    rng: &mut ChaCha8Rng,
) -> Result<(Vec<f32>, Vec<usize>, Vec<f32>, Vec<f32>)> {
    let od = cfg.obs_row_dim();
    let spec = BatchSpec {
        model: "unet_denoiser",
        n_goals: cfg.n_goals,
        p_uncond: cfg.p_uncond,
        scaling: cfg.action_scaling.as_ref(),
        window: cfg.window_dim(),
        obs_row: od,
    };
    let b = draw_batch(&spec, schedule, obs, actions, targets, rng)?;
    let mut global = Vec::with_capacity(targets.len() * cfg.global_cond_dim());
    for (r, &goal) in b.goals.iter().enumerate() {
        push_global(&obs[r * od..(r + 1) * od], goal, cfg.n_goals, &mut global);
    }
    Ok((b.xk, b.k, global, b.eps))
}

/// Reusable buffers of the hand-written U-Net step.
#[derive(Default, Clone, Debug)]
pub struct UnetDenoiserScratch {
    tape: UnetTape,
    scratch: UnetScratch,
    out: Vec<f32>,
    dy: Vec<f32>,
    grads: Vec<Vec<f32>>,
}

/// The ε-MSE and its gradient (parameter order, in `scratch.grads`).
#[allow(clippy::too_many_arguments)]
fn host_mse_and_grads(
    model: &UnetDenoiser,
    xk: &[f32],
    steps: &[usize],
    global: &[f32],
    eps: &[f32],
    scratch: &mut UnetDenoiserScratch,
) -> Result<f64> {
    let host = HostParams::lock(&model.params)?;
    let p = host.slices()?;
    let p = Weights::raw(&p);
    let rows = steps.len();
    let UnetDenoiserScratch {
        tape,
        scratch: s,
        out,
        dy,
        grads,
    } = scratch;
    net::forward(&model.plan, &p, rows, xk, steps, global, tape, s, out)?;
    let n = (rows * model.cfg.window_dim()) as f32;
    let scale = 2.0 / n;
    let mut loss = 0f64;
    dy.clear();
    dy.extend(out.iter().zip(eps).map(|(&p, &e)| {
        let d = p - e;
        loss += f64::from(d * d);
        scale * d
    }));
    let want = Want {
        params: true,
        input: false,
    };
    net::backward(&model.plan, &p, tape, dy, want, grads, s, &mut Vec::new())?;
    Ok(loss / f64::from(n))
}

impl TrainableModel for UnetDenoiser {
    type Config = UnetDenoiserConfig;
    type Scratch = UnetDenoiserScratch;
    const KIND: &'static str = "diffusion_unet_denoiser";
    forward_to_inherent!();
    fn check_set(cfg: &UnetDenoiserConfig, set: &TrainingSet) -> Result<()> {
        check_window(
            "unet_denoiser",
            cfg.obs_dim,
            cfg.action_dim,
            cfg.horizon,
            cfg.obs_horizon,
            set,
        )?;
        dim_check(
            "unet_denoiser.n_goals vs training set",
            cfg.n_goals,
            set.windows().n_goals,
        )
    }
    fn loss_names() -> &'static [&'static str] {
        &["eps_mse"]
    }
    /// The candle-autograd reference of the hand-written step (same draws, same loss).
    fn batch_losses(&self, batch: &Batch, rng: &mut ChaCha8Rng) -> Result<Vec<Tensor>> {
        let cfg = self.config();
        let obs = batch.obs.flatten_all()?.to_vec1::<f32>()?;
        let actions = batch.actions.flatten_all()?.to_vec1::<f32>()?;
        let targets = batch.targets.to_vec1::<u32>()?;
        let rows = targets.len();
        let (xk, steps, global, eps) =
            batch_inputs(cfg, self.schedule(), &obs, &actions, &targets, rng)?;
        let dev = Device::Cpu;
        let x = Tensor::from_vec(xk, (rows, cfg.window_dim()), &dev)?;
        let g = Tensor::from_vec(global, (rows, cfg.global_cond_dim()), &dev)?;
        let eps = Tensor::from_vec(eps, (rows, cfg.window_dim()), &dev)?;
        let loss = (self.forward(&x, &steps, &g)? - eps)?.sqr()?.mean_all()?;
        Ok(vec![loss])
    }
    fn host_loss_and_grads<'s>(
        &self,
        set: &TrainingSet,
        idx: &[usize],
        rng: &mut ChaCha8Rng,
        scratch: &'s mut UnetDenoiserScratch,
        _flush_subnormals: bool,
    ) -> Option<Result<HostStep<'s>>> {
        let (o, a, t) = set.gather(idx);
        let step = batch_inputs(self.config(), self.schedule(), &o, &a, &t, rng).and_then(
            |(xk, steps, global, eps)| {
                host_mse_and_grads(self, &xk, &steps, &global, &eps, scratch)
            },
        );
        Some(step.map(|loss| (vec![loss], scratch.grads.as_slice())))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    pub(crate) fn tiny(n_goals: usize) -> UnetDenoiserConfig {
        UnetDenoiserConfig {
            obs_dim: 3,
            obs_horizon: 2,
            action_dim: 2,
            horizon: 4,
            n_goals,
            net: UnetConfig {
                down_dims: vec![8, 16],
                kernel_size: 3,
                n_groups: 4,
                step_embed_dim: 8,
                cond_predict_scale: true,
            },
            p_uncond: 0.5,
            ..Default::default()
        }
    }

    #[test]
    fn defaults_validate_and_old_keys_are_refused() {
        let c = UnetDenoiserConfig::default();
        c.validate().unwrap();
        assert_eq!(c.global_cond_dim(), 2 * 29 + 3);
        assert!(
            !serde_json::to_string(&c)
                .unwrap()
                .contains("action_scaling")
        );
        let parsed: UnetDenoiserConfig =
            serde_json::from_str(r#"{"net": {"down_dims": [16, 32]}}"#).unwrap();
        assert_eq!(parsed.net.down_dims, vec![16, 32]);
        assert_eq!(parsed.net.kernel_size, 5);
        assert!(serde_json::from_str::<UnetDenoiserConfig>(r#"{"hidden": [8]}"#).is_err());
    }

    #[test]
    fn bad_configs_name_their_field() {
        let d = UnetDenoiserConfig::default;
        let cases: Vec<(UnetDenoiserConfig, &str)> = vec![
            (
                UnetDenoiserConfig {
                    p_uncond: -0.1,
                    ..d()
                },
                "unet_denoiser.p_uncond",
            ),
            (
                UnetDenoiserConfig {
                    obs_horizon: 0,
                    ..d()
                },
                "unet_denoiser.obs_horizon",
            ),
            (
                UnetDenoiserConfig {
                    obs_horizon: 1000,
                    ..d()
                },
                "unet_denoiser.obs_horizon",
            ),
            (
                UnetDenoiserConfig {
                    horizon: 10 + 1,
                    ..d()
                },
                "unet_denoiser.horizon",
            ),
            (
                UnetDenoiserConfig { n_goals: 1, ..d() },
                "unet_denoiser.n_goals",
            ),
            (
                UnetDenoiserConfig {
                    net: UnetConfig {
                        kernel_size: 2,
                        ..Default::default()
                    },
                    ..d()
                },
                "unet_denoiser.net.kernel_size",
            ),
        ];
        for (c, field) in cases {
            match c.validate() {
                Err(crate::Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    /// The hand-written step = candle's autograd of the reference (same draws, loss, gradient).
    #[test]
    fn hand_gradient_matches_candle_autograd() {
        for n_goals in [2, 5] {
            let cfg = tiny(n_goals);
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let d = UnetDenoiser::new(cfg.clone(), &mut rng).unwrap();
            let rows = 7;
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
            let loss = d.batch_losses(&batch, &mut rng).unwrap().remove(0);
            let want = loss.backward().unwrap();
            let mut rng2 = draw_state;
            let (xk, steps, global, eps) =
                batch_inputs(&cfg, d.schedule(), &obs, &act, &targets, &mut rng2).unwrap();
            assert_eq!(rng, rng2, "both paths draw the same values");
            let mut scratch = UnetDenoiserScratch::default();
            let got = host_mse_and_grads(&d, &xk, &steps, &global, &eps, &mut scratch).unwrap();
            approx::assert_relative_eq!(
                got,
                f64::from(loss.to_scalar::<f32>().unwrap()),
                max_relative = 1e-5
            );
            crate::mlp::assert_grads_match_autograd(d.params(), &want, &scratch.grads, 1e-4);
        }
    }

    #[test]
    fn host_eps_matches_candle_forward() {
        let cfg = tiny(2);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let d = UnetDenoiser::new(cfg.clone(), &mut rng).unwrap();
        let rows = 3;
        let x: Vec<f32> = (0..rows * 8).map(|_| rng.random_range(-1.0..1.0)).collect();
        let obs: Vec<f32> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
        let h = d.host().unwrap();
        for goal in [0, 2] {
            let mut out = Vec::new();
            h.eps_into(&x, rows, 17, &obs, goal, &mut UnetWork::default(), &mut out)
                .unwrap();
            let mut g = Vec::new();
            for _ in 0..rows {
                push_global(&obs, goal, 2, &mut g);
            }
            let dev = Device::Cpu;
            let want = d
                .forward(
                    &Tensor::from_vec(x.clone(), (rows, 8), &dev).unwrap(),
                    &[17; 3],
                    &Tensor::from_vec(g, (rows, cfg.global_cond_dim()), &dev).unwrap(),
                )
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            for (a, b) in out.iter().zip(&want) {
                approx::assert_abs_diff_eq!(a, b, epsilon = 1e-5);
            }
        }
        let bad = h.eps_into(
            &x,
            rows,
            17,
            &obs[..3],
            0,
            &mut UnetWork::default(),
            &mut Vec::new(),
        );
        assert!(bad.is_err());
    }
}
