//! The generative actor (GLMM §4.2): a conditional VAE over the flattened action window
//! a_t … a_{t+T_p−1} given s_t, with robomimic's BC-VAE architecture and a learned GMM prior.
//!
//! * encoder q(z | τ, s[, g]): MLP over `actions ⊕ obs ⊕ goal` → `[mean | logvar]` (2·latent);
//! * decoder: MLP over `z ⊕ obs ⊕ goal` → tanh → 40-d window;
//! * prior p(z | s[, g]): [`crate::gmm_prior::GmmPrior`] over `obs ⊕ goal`.
//!
//! `goal_dim = 0` gives the plain VAE; `goal_dim = n_goals` the G-VAE (robomimic appends the goal
//! to the inputs of all three networks). Loss = reconstruction + kl_weight · KL with the
//! one-sample Monte Carlo KL `log q(z|x) − log p(z|s)` at the encoder's reparameterised z
//! (summed over latent dims, averaged over the batch). The reconstruction term is robomimic's
//! default: squared error averaged over batch *and* elements (`reconstruction_sum_across_elements
//! = False`); [`Reconstruction::SumOverElements`] is robomimic's other option. As in robomimic,
//! the encoder's log-variance is clamped to the prior's range inside the KL density, but the
//! reparameterisation uses the raw value.

use candle_core::{DType, Device, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config};
use crate::gmm_prior::{
    GmmPrior, GmmPriorConfig, HostGmmPrior, PriorConditioning, diag_gaussian_log_density,
};
use crate::mlp::{HostMlp, Mlp, ParamSet, ParamSpec, mlp_specs};
use crate::training::trainable::{check_window, forward_to_inherent};
use crate::training::{Batch, TrainableModel, dim_check};
use crate::vae_backprop::VaeScratch;
use crate::windows::TrainingSet;

/// How squared reconstruction errors are reduced.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reconstruction {
    /// Mean over batch and window elements (robomimic's default, plain MSE).
    #[default]
    MeanOverElements,
    /// Sum over the window's elements, mean over the batch.
    SumOverElements,
}

/// VAE / G-VAE configuration. Defaults: robomimic BC-VAE + the GLMM paper (T_p = 10, 4-D
/// actions) for the two-block observation (29-d).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct VaeConfig {
    /// Observation width (two-block layout: 3 + 4 + 2 + 2 × (3 + 4 + 3) = 29).
    pub obs_dim: usize,
    /// Action width (4).
    pub action_dim: usize,
    /// Prediction horizon T_p (10).
    pub horizon: usize,
    /// Goal one-hot width appended to encoder, decoder and prior inputs: 0 = plain VAE,
    /// n_goals = G-VAE.
    pub goal_dim: usize,
    /// Latent width (robomimic: 14).
    pub latent_dim: usize,
    /// Encoder hidden widths (300, 400).
    pub encoder_hidden: Vec<usize>,
    /// Decoder hidden widths (300, 400).
    pub decoder_hidden: Vec<usize>,
    /// The GMM prior.
    pub prior: GmmPriorConfig,
    /// Weight of the KL term (1.0).
    pub kl_weight: f64,
    /// Reconstruction reduction.
    pub reconstruction: Reconstruction,
}

impl Default for VaeConfig {
    fn default() -> Self {
        Self {
            obs_dim: 29,
            action_dim: 4,
            horizon: 10,
            goal_dim: 0,
            latent_dim: 14,
            encoder_hidden: vec![300, 400],
            decoder_hidden: vec![300, 400],
            prior: GmmPriorConfig::default(),
            kl_weight: 1.0,
            reconstruction: Reconstruction::MeanOverElements,
        }
    }
}

impl VaeConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        for (f, v) in [
            ("obs_dim", self.obs_dim),
            ("action_dim", self.action_dim),
            ("horizon", self.horizon),
            ("latent_dim", self.latent_dim),
        ] {
            if v == 0 {
                return Err(invalid_config(f, "must be ≥ 1"));
            }
        }
        if self.encoder_hidden.contains(&0) {
            return Err(invalid_config("encoder_hidden", "widths must be ≥ 1"));
        }
        if self.decoder_hidden.contains(&0) {
            return Err(invalid_config("decoder_hidden", "widths must be ≥ 1"));
        }
        if !(self.kl_weight.is_finite() && self.kl_weight >= 0.0) {
            return Err(invalid_config(
                "kl_weight",
                format!("must be finite ≥ 0, got {}", self.kl_weight),
            ));
        }
        self.prior.validate()
    }

    /// Flattened window width (horizon × action_dim).
    pub fn window_dim(&self) -> usize {
        self.horizon * self.action_dim
    }

    /// All parameter specs (encoder, decoder, prior), in initialisation order.
    pub fn specs(&self) -> Vec<ParamSpec> {
        let c = self.obs_dim + self.goal_dim;
        let mut s = mlp_specs(
            "encoder",
            self.window_dim() + c,
            &self.encoder_hidden,
            2 * self.latent_dim,
        );
        s.extend(mlp_specs(
            "decoder",
            self.latent_dim + c,
            &self.decoder_hidden,
            self.window_dim(),
        ));
        s.extend(self.prior.specs(c, self.latent_dim));
        s
    }
}

/// The three loss terms of one batch (scalar tensors; `total` carries the graph).
#[derive(Clone, Debug)]
pub struct VaeLosses {
    /// reconstruction + kl_weight · kl.
    pub total: Tensor,
    /// Reconstruction term.
    pub reconstruction: Tensor,
    /// Monte Carlo KL term.
    pub kl: Tensor,
}

/// The conditional VAE (plain or goal-conditioned).
#[derive(Clone, Debug)]
pub struct Vae {
    cfg: VaeConfig,
    params: ParamSet,
    encoder: Mlp,
    decoder: Mlp,
    prior: GmmPrior,
}

impl Vae {
    /// A freshly initialised model (PyTorch-default init drawn from `rng`).
    pub fn new(cfg: VaeConfig, rng: &mut ChaCha8Rng) -> Result<Self> {
        cfg.validate()?;
        let params = ParamSet::init(&cfg.specs(), rng)?;
        Self::from_params(cfg, params)
    }

    /// Binds a model to existing parameters (names/shapes must follow `cfg.specs()`).
    pub fn from_params(cfg: VaeConfig, params: ParamSet) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            encoder: Mlp::bind(&params, "encoder", cfg.encoder_hidden.len())?,
            decoder: Mlp::bind(&params, "decoder", cfg.decoder_hidden.len())?,
            prior: GmmPrior::bind(&params, &cfg.prior, cfg.latent_dim)?,
            cfg,
            params,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VaeConfig {
        &self.cfg
    }

    /// The parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Whether this is a G-VAE.
    pub fn is_goal_conditioned(&self) -> bool {
        self.cfg.goal_dim > 0
    }

    fn cat(parts: &[&Tensor]) -> Result<Tensor> {
        Ok(Tensor::cat(parts, 1)?)
    }

    fn cond(&self, obs: &Tensor, goal: Option<&Tensor>) -> Result<Tensor> {
        match goal {
            Some(g) if self.cfg.goal_dim > 0 => Self::cat(&[obs, g]),
            _ => Ok(obs.clone()),
        }
    }

    /// Encoder: (mean, raw logvar), each (B, latent).
    pub fn encode(
        &self,
        actions: &Tensor,
        obs: &Tensor,
        goal: Option<&Tensor>,
    ) -> Result<(Tensor, Tensor)> {
        let c = self.cond(obs, goal)?;
        let h = self.encoder.forward(&Self::cat(&[actions, &c])?)?;
        let l = self.cfg.latent_dim;
        Ok((h.narrow(1, 0, l)?, h.narrow(1, l, l)?))
    }

    /// Decoder: tanh-squashed windows (B, window_dim).
    pub fn decode(&self, z: &Tensor, obs: &Tensor, goal: Option<&Tensor>) -> Result<Tensor> {
        let c = self.cond(obs, goal)?;
        Ok(self.decoder.forward(&Self::cat(&[z, &c])?)?.tanh()?)
    }

    /// The prior's mixture parameters for a batch of observations (which it ignores with
    /// [`PriorConditioning::None`]).
    pub fn prior(
        &self,
        obs: &Tensor,
        goal: Option<&Tensor>,
    ) -> Result<crate::gmm_prior::GmmParams> {
        let cond = match self.cfg.prior.conditioning {
            PriorConditioning::Observation => self.cond(obs, goal)?,
            PriorConditioning::None => self.cond(&obs.zeros_like()?, goal)?,
        };
        self.prior.forward(&cond)
    }

    /// Loss terms for a batch. `eps` is the (B, latent) standard-normal reparameterisation noise
    /// (drawn by the caller from its seeded RNG). `goal` is the (B, goal_dim) one-hot (ignored
    /// by the plain VAE).
    pub fn losses(
        &self,
        obs: &Tensor,
        actions: &Tensor,
        goal: Option<&Tensor>,
        eps: &Tensor,
    ) -> Result<VaeLosses> {
        let (mu, logvar) = self.encode(actions, obs, goal)?;
        let z = (&mu + (logvar.affine(0.5, 0.0)?.exp()? * eps)?)?;
        let recon = self.decode(&z, obs, goal)?;
        let sq = (recon - actions)?.sqr()?;
        let reconstruction = match self.cfg.reconstruction {
            Reconstruction::MeanOverElements => sq.mean_all()?,
            Reconstruction::SumOverElements => sq.sum(1)?.mean_all()?,
        };
        let lv = logvar.clamp(self.cfg.prior.logvar_min, self.cfg.prior.logvar_max)?;
        let log_q = diag_gaussian_log_density(&z, &mu, &lv)?;
        let log_p = self.prior(obs, goal)?.log_density(&z)?;
        let kl = (log_q - log_p)?.mean_all()?;
        let total = (&reconstruction + kl.affine(self.cfg.kl_weight, 0.0)?)?;
        Ok(VaeLosses {
            total,
            reconstruction,
            kl,
        })
    }

    /// An f32 host snapshot of the decoder and prior for fast sampling.
    pub(crate) fn host(&self) -> Result<HostVae> {
        Ok(HostVae {
            cfg: self.cfg.clone(),
            decoder: HostMlp::from_params(&self.params, "decoder", self.cfg.decoder_hidden.len())?,
            encoder: HostMlp::from_params(&self.params, "encoder", self.cfg.encoder_hidden.len())?,
            prior: HostGmmPrior::from_params(&self.params, &self.cfg.prior, self.cfg.latent_dim)?,
        })
    }
}

/// Host (f32, single-threaded, allocation-reusing) snapshot of a trained VAE used by the policies.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostVae {
    pub(crate) cfg: VaeConfig,
    pub(crate) decoder: HostMlp,
    pub(crate) encoder: HostMlp,
    pub(crate) prior: HostGmmPrior,
}

impl HostVae {
    /// The prior's mixture for one condition row (normalised observation ⊕ goal one-hot), the
    /// observation zeroed with [`PriorConditioning::None`].
    pub(crate) fn prior_mixture(&self, cond: &[f32]) -> Result<crate::GaussianMixture> {
        match self.cfg.prior.conditioning {
            PriorConditioning::Observation => self.prior.mixture(cond),
            PriorConditioning::None => {
                let mut c = cond.to_vec();
                let od = self.cfg.obs_dim.min(c.len());
                c[..od].fill(0.0);
                self.prior.mixture(&c)
            }
        }
    }
}

/// A (B, n) one-hot f32 tensor.
pub(crate) fn one_hot(indices: &[u32], n: usize) -> Result<Tensor> {
    let mut v = vec![0f32; indices.len() * n];
    for (r, &i) in indices.iter().enumerate() {
        v[r * n + i as usize] = 1.0;
    }
    Ok(Tensor::from_vec(v, (indices.len(), n), &Device::Cpu)?.to_dtype(DType::F32)?)
}

impl TrainableModel for Vae {
    type Config = VaeConfig;
    type Scratch = VaeScratch;
    const KIND: &'static str = "vae";
    forward_to_inherent!();
    fn check_set(cfg: &VaeConfig, set: &TrainingSet) -> Result<()> {
        check_window("vae", cfg.obs_dim, cfg.action_dim, cfg.horizon, 1, set)?;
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
    fn host_loss_and_grads<'s>(
        &self,
        set: &TrainingSet,
        idx: &[usize],
        rng: &mut ChaCha8Rng,
        scratch: &'s mut VaeScratch,
        flush_subnormals: bool,
    ) -> Option<Result<crate::training::trainable::HostStep<'s>>> {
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
                flush_subnormals,
                scratch,
            )
            .map(|v| (v.to_vec(), scratch.grads.as_slice())),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GaussianMixture;
    use rand::SeedableRng;

    fn small(conditioning: PriorConditioning, goal_dim: usize) -> VaeConfig {
        VaeConfig {
            obs_dim: 4,
            action_dim: 2,
            horizon: 2,
            goal_dim,
            latent_dim: 3,
            encoder_hidden: vec![8],
            decoder_hidden: vec![8],
            prior: GmmPriorConfig {
                n_modes: 3,
                hidden: vec![8],
                conditioning,
                ..GmmPriorConfig::default()
            },
            ..VaeConfig::default()
        }
    }

    /// The prior's host mixture and the candle one for one condition row.
    fn mixtures(vae: &Vae, obs: &[f32], goal: Option<&[f32]>) -> (GaussianMixture, Vec<f32>) {
        let dev = Device::Cpu;
        let o = Tensor::from_vec(obs.to_vec(), (1, obs.len()), &dev).unwrap();
        let g = goal.map(|g| Tensor::from_vec(g.to_vec(), (1, g.len()), &dev).unwrap());
        let p = vae.prior(&o, g.as_ref()).unwrap();
        let candle_means = p.means.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let mut cond = obs.to_vec();
        cond.extend_from_slice(goal.unwrap_or(&[]));
        (
            vae.host().unwrap().prior_mixture(&cond).unwrap(),
            candle_means,
        )
    }

    #[test]
    fn an_observation_independent_prior_ignores_the_observation_but_not_the_goal() {
        let vae = Vae::new(
            small(PriorConditioning::None, 2),
            &mut ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap();
        let (a, ca) = mixtures(&vae, &[0.3, -1.0, 2.0, 0.5], Some(&[1.0, 0.0]));
        let (b, cb) = mixtures(&vae, &[-2.0, 0.1, 0.0, 1.5], Some(&[1.0, 0.0]));
        assert_eq!(a, b);
        assert_eq!(ca, cb);
        for (h, c) in a.means.iter().zip(&ca) {
            approx::assert_relative_eq!(*h, *c as f64, epsilon = 1e-5);
        }
        let (other_goal, _) = mixtures(&vae, &[0.3, -1.0, 2.0, 0.5], Some(&[0.0, 1.0]));
        assert_ne!(a, other_goal, "the G-VAE's prior still sees the goal");

        // The default prior does depend on the observation.
        let vae = Vae::new(
            small(PriorConditioning::Observation, 0),
            &mut ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap();
        let (a, _) = mixtures(&vae, &[0.3, -1.0, 2.0, 0.5], None);
        let (b, _) = mixtures(&vae, &[-2.0, 0.1, 0.0, 1.5], None);
        assert_ne!(a, b);
    }

    #[test]
    fn configs_without_the_conditioning_field_read_as_observation_conditioned() {
        let c: GmmPriorConfig = serde_json::from_str(r#"{"n_modes": 4}"#).unwrap();
        assert_eq!(c.conditioning, PriorConditioning::Observation);
        let c: GmmPriorConfig = serde_json::from_str(r#"{"conditioning": "none"}"#).unwrap();
        assert_eq!(c.conditioning, PriorConditioning::None);
    }
}
