//! DDPM training of the [`Denoiser`] (Ho et al. 2020, Algorithm 1, with classifier-free
//! dropout of the goal, Ho & Salimans 2022, Algorithm 1).
//!
//! For every window `x_0` of a minibatch (the VAE's windows: [`crate::TrainingSet`], observations
//! normalised with its [`crate::ObsNormaliser`], actions as recorded and then, when the config
//! has one, scaled by its [`super::ActionScaling`]), the trainer's RNG draws,
//! in this order, a step `k ~ U{0, …, K−1}` per row, the noise `ε ~ N(0, I)` (rows × window,
//! f32), and a uniform `u` per row; the goal is replaced by the "no goal" token when
//! `u < p_uncond`. The loss is the mean over batch and window elements of
//! `(ε̂(√ᾱ_k x_0 + √(1−ᾱ_k) ε, k, s, g) − ε)²`.
//!
//! The model plugs into the crate's [`crate::Trainer`] ([`TrainableModel`]): seeding from
//! [`crate::TrainConfig::seed`] only, epochs, evaluation hook, best checkpoint, single-file
//! safetensors checkpoints and bit-identical resume, exactly as the VAE. The gradient is
//! hand-written on the crate's `mlp_backprop` helpers (an MSE head on an MLP) and checked against
//! candle's autograd (`hand_gradient_matches_candle_autograd`); the MSE gradient has no tiny
//! probabilities, so no subnormal handling is needed beyond Adam's.

use candle_core::{Device, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::action_scaling::{ActionScaling, scaled};
use super::denoiser::{Denoiser, DenoiserConfig, push_input_row};
use super::noise_schedule::NoiseSchedule;
use crate::error::{Result, invalid_input};
use crate::mlp::ParamSet;
use crate::mlp_backprop::{HostParams, Tape, mlp_backward, mlp_dims, mlp_forward, split_wb};
use crate::training::trainable::{HostStep, check_window, forward_to_inherent};
use crate::training::{Batch, TrainableModel, dim_check};
use crate::windows::TrainingSet;

/// The random draws of one training batch (module docs for their order).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct NoiseDraws {
    /// Step per row.
    pub(crate) k: Vec<usize>,
    /// ε, rows × window.
    pub(crate) eps: Vec<f32>,
    /// Whether the row's goal is dropped (empty when not drawn).
    pub(crate) drop: Vec<bool>,
}

impl NoiseDraws {
    /// Draws `rows` steps, `rows × window` normals and, if `p_drop` is given, `rows` drop flags.
    pub(crate) fn draw(
        rng: &mut ChaCha8Rng,
        rows: usize,
        steps: usize,
        window: usize,
        p_drop: Option<f64>,
    ) -> Self {
        let k = (0..rows).map(|_| rng.random_range(0..steps)).collect();
        let eps = (0..rows * window)
            .map(|_| rng.sample::<f32, _>(StandardNormal))
            .collect();
        let drop = match p_drop {
            Some(p) => (0..rows).map(|_| rng.random::<f64>() < p).collect(),
            None => Vec::new(),
        };
        Self { k, eps, drop }
    }

    /// The noised windows `x_k = √ᾱ_k x_0 + √(1−ᾱ_k) ε` (f32, coefficients rounded from f64).
    pub(crate) fn noised(&self, schedule: &NoiseSchedule, x0: &[f32]) -> Vec<f32> {
        let w = x0.len() / self.k.len().max(1);
        let mut out = Vec::with_capacity(x0.len());
        for (r, &k) in self.k.iter().enumerate() {
            let (m, v) = schedule.q_sample_coefficients(k);
            let (m, s) = (m as f32, v.sqrt() as f32);
            for j in 0..w {
                out.push(m * x0[r * w + j] + s * self.eps[r * w + j]);
            }
        }
        out
    }
}

/// What [`draw_batch`] checks a denoiser batch against: the model's name in errors and the
/// config values the draws use.
pub(crate) struct BatchSpec<'a> {
    /// Names the batch in errors (`denoiser`, `unet_denoiser`).
    pub(crate) model: &'a str,
    pub(crate) n_goals: usize,
    pub(crate) p_uncond: f64,
    pub(crate) scaling: Option<&'a ActionScaling>,
    /// Window width (H × action_dim).
    pub(crate) window: usize,
    /// Observation row width.
    pub(crate) obs_row: usize,
}

/// One conditional DDPM batch: the noised windows, the steps, the target ε and each row's goal
/// token (`n_goals` where the goal is dropped).
pub(crate) struct DrawnBatch {
    pub(crate) xk: Vec<f32>,
    pub(crate) k: Vec<usize>,
    pub(crate) eps: Vec<f32>,
    pub(crate) goals: Vec<usize>,
}

/// The draws of a denoiser batch (module docs for their order), after checking the buffers'
/// sizes and the goals against `spec`; both denoisers build their inputs from it.
pub(crate) fn draw_batch(
    spec: &BatchSpec<'_>,
    schedule: &NoiseSchedule,
    obs: &[f32],
    actions: &[f32],
    targets: &[u32],
    rng: &mut ChaCha8Rng,
) -> Result<DrawnBatch> {
    let rows = targets.len();
    if obs.len() != rows * spec.obs_row || actions.len() != rows * spec.window {
        return Err(invalid_input(
            format!("{} batch", spec.model),
            "buffer sizes do not match the config",
        ));
    }
    if let Some(t) = targets.iter().find(|&&t| t as usize >= spec.n_goals) {
        return Err(invalid_input(
            format!("{} batch targets", spec.model),
            format!("goal {t} ≥ n_goals {}", spec.n_goals),
        ));
    }
    let d = NoiseDraws::draw(
        rng,
        rows,
        schedule.steps(),
        spec.window,
        Some(spec.p_uncond),
    );
    let x0 = scaled(spec.scaling, actions)?;
    let xk = d.noised(schedule, &x0);
    let goals = (0..rows)
        .map(|r| {
            if d.drop[r] {
                spec.n_goals
            } else {
                targets[r] as usize
            }
        })
        .collect();
    Ok(DrawnBatch {
        xk,
        k: d.k,
        eps: d.eps,
        goals,
    })
}

/// The denoiser input rows of a batch and the regression target ε.
fn batch_inputs(
    cfg: &DenoiserConfig,
    schedule: &NoiseSchedule,
    obs: &[f32],
    actions: &[f32],
    targets: &[u32],
    rng: &mut ChaCha8Rng,
) -> Result<(Vec<f32>, Vec<f32>)> {
    let (w, od) = (cfg.window_dim(), cfg.obs_dim);
    let spec = BatchSpec {
        model: "denoiser",
        n_goals: cfg.n_goals,
        p_uncond: cfg.p_uncond,
        scaling: cfg.action_scaling.as_ref(),
        window: w,
        obs_row: od,
    };
    let b = draw_batch(&spec, schedule, obs, actions, targets, rng)?;
    let mut inputs = Vec::with_capacity(targets.len() * cfg.input_dim());
    for (r, &goal) in b.goals.iter().enumerate() {
        let (x, s) = (&b.xk[r * w..(r + 1) * w], &obs[r * od..(r + 1) * od]);
        push_input_row(cfg, x, b.k[r], s, goal, &mut inputs);
    }
    Ok((inputs, b.eps))
}

/// Reusable buffers of the hand-written denoiser step.
#[derive(Default, Clone, Debug)]
pub struct DenoiserScratch {
    tape: Tape,
    grads: Vec<Vec<f32>>,
}

/// The ε-MSE of input rows against `eps` and its gradient (parameter order, in `scratch`).
fn host_mse_and_grads(
    cfg: &DenoiserConfig,
    params: &ParamSet,
    inputs: Vec<f32>,
    eps: &[f32],
    rows: usize,
    scratch: &mut DenoiserScratch,
) -> Result<f64> {
    let host = HostParams::lock(params)?;
    let layers = host.mlp(0, &mlp_dims(cfg.input_dim(), &cfg.hidden, cfg.window_dim()))?;
    let DenoiserScratch { tape, grads } = scratch;
    tape.inputs.resize_with(layers.len(), Vec::new);
    tape.inputs[0] = inputs;
    mlp_forward(&layers, rows, tape);
    let scale = 2.0 / (rows * cfg.window_dim()) as f32;
    let mut loss = 0f64;
    let dy: Vec<f32> = tape
        .out
        .iter()
        .zip(eps)
        .map(|(&p, &e)| {
            let d = p - e;
            loss += (d * d) as f64;
            scale * d
        })
        .collect();
    grads.resize_with(host.len(), Vec::new);
    let (mut gw, mut gb) = split_wb(grads);
    mlp_backward(&layers, tape, rows, dy, &mut gw, &mut gb, false);
    Ok(loss / (rows * cfg.window_dim()) as f64)
}

impl TrainableModel for Denoiser {
    type Config = DenoiserConfig;
    type Scratch = DenoiserScratch;
    const KIND: &'static str = "diffusion_denoiser";
    forward_to_inherent!();
    fn check_set(cfg: &DenoiserConfig, set: &TrainingSet) -> Result<()> {
        check_window("denoiser", cfg.obs_dim, cfg.action_dim, cfg.horizon, 1, set)?;
        dim_check(
            "denoiser.n_goals vs training set",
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
        let (inputs, eps) = batch_inputs(cfg, self.schedule(), &obs, &actions, &targets, rng)?;
        let dev = Device::Cpu;
        let x = Tensor::from_vec(inputs, (rows, cfg.input_dim()), &dev)?;
        let eps = Tensor::from_vec(eps, (rows, cfg.window_dim()), &dev)?;
        let loss = (self.forward(&x)? - eps)?.sqr()?.mean_all()?;
        Ok(vec![loss])
    }
    fn host_loss_and_grads<'s>(
        &self,
        set: &TrainingSet,
        idx: &[usize],
        rng: &mut ChaCha8Rng,
        scratch: &'s mut DenoiserScratch,
        _flush_subnormals: bool,
    ) -> Option<Result<HostStep<'s>>> {
        let (o, a, t) = set.gather(idx);
        let cfg = self.config();
        let step = batch_inputs(cfg, self.schedule(), &o, &a, &t, rng)
            .and_then(|(x, eps)| host_mse_and_grads(cfg, self.params(), x, &eps, t.len(), scratch));
        Some(step.map(|loss| (vec![loss], scratch.grads.as_slice())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn hand_gradient_matches_candle_autograd() {
        hand_gradient_matches_candle_autograd_at(2);
    }

    /// Five goals: the goal input is a one-hot of 6 (the last the "no goal" token).
    #[test]
    fn hand_gradient_matches_candle_autograd_with_five_goals() {
        hand_gradient_matches_candle_autograd_at(5);
    }

    fn hand_gradient_matches_candle_autograd_at(n_goals: usize) {
        let cfg = DenoiserConfig {
            obs_dim: 3,
            action_dim: 2,
            horizon: 3,
            n_goals,
            hidden: vec![9, 7],
            time_embedding_dim: 8,
            p_uncond: 0.5,
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let d = Denoiser::new(cfg.clone(), &mut rng).unwrap();
        let rows = 13;
        let obs: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-2.0..2.0)).collect();
        let act: Vec<f32> = (0..rows * 6).map(|_| rng.random_range(-1.0..1.0)).collect();
        let targets: Vec<u32> = (0..rows as u32).map(|r| r % n_goals as u32).collect();
        let dev = Device::Cpu;
        let batch = Batch {
            obs: Tensor::from_vec(obs.clone(), (rows, 3), &dev).unwrap(),
            actions: Tensor::from_vec(act.clone(), (rows, 6), &dev).unwrap(),
            goal_one_hot: crate::vae::one_hot(&targets, n_goals).unwrap(),
            targets: Tensor::from_vec(targets.clone(), rows, &dev).unwrap(),
        };
        let draw_state = rng.clone();
        let loss = d.batch_losses(&batch, &mut rng).unwrap().remove(0);
        let want = loss.backward().unwrap();
        let mut rng2 = draw_state;
        let (x, eps) = batch_inputs(&cfg, d.schedule(), &obs, &act, &targets, &mut rng2).unwrap();
        assert_eq!(rng, rng2, "both paths draw the same values");
        let mut scratch = DenoiserScratch::default();
        let got = host_mse_and_grads(&cfg, d.params(), x, &eps, rows, &mut scratch).unwrap();
        approx::assert_relative_eq!(
            got,
            loss.to_scalar::<f32>().unwrap() as f64,
            max_relative = 1e-5
        );
        crate::mlp::assert_grads_match_autograd(d.params(), &want, &scratch.grads, 1e-5);
    }

    #[test]
    fn draws_follow_the_documented_order_and_drop_rate() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let d = NoiseDraws::draw(&mut rng, 4000, 100, 2, Some(0.25));
        assert!(d.k.iter().all(|&k| k < 100));
        assert_eq!(d.eps.len(), 8000);
        let share = d.drop.iter().filter(|&&b| b).count() as f64 / 4000.0;
        assert!((share - 0.25).abs() < 0.03, "{share}");
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let k0: usize = rng.random_range(0..100);
        assert_eq!(k0, d.k[0]);
    }
}
