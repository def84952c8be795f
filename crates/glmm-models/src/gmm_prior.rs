//! The learned Gaussian-mixture prior p_φ(z | s) = Σ_k w_k(s) N(z; μ_k(s), diag σ_k²(s)) of the
//! generative actor (GLMM §4.2, robomimic's `GaussianPrior` with `use_gmm`, `gmm_learn_weights`
//! and an observation-conditioned network).
//!
//! An MLP maps the condition (normalised s_t, plus the goal one-hot for G-VAE) to K·D means,
//! K·D log-variances and K mixture logits through one linear head laid out as
//! `[means (K×D) | logvars (K×D) | logits (K)]`. Log-variances are clamped to
//! [`GmmPriorConfig::logvar_min`, `logvar_max`] (robomimic: [−8, 30]) wherever they are used.

use candle_core::{D, Tensor};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config, invalid_input};
use crate::mlp::{HostMlp, Mlp, ParamSet, ParamSpec, mlp_specs};

/// ln(2π).
pub(crate) const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// What the prior is conditioned on.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum PriorConditioning {
    /// p_φ(z | s[, g]): the network sees the normalised observation (and the G-VAE's goal).
    #[default]
    Observation,
    /// p_φ(z[ | g]): a learned mixture that does not depend on the observation, as the paper
    /// writes it and as robomimic's `GaussianPrior` without observation conditioning (learned
    /// means, variances and, with `gmm_learn_weights`, weights). Implemented by giving the same
    /// network a zero observation, so the mixture is a learned constant (its first layer's weights
    /// on the observation get no gradient); the G-VAE's prior still sees the goal.
    None,
}

/// Configuration of the GMM prior network.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct GmmPriorConfig {
    /// Number of mixture modes K (robomimic: 10).
    pub n_modes: usize,
    /// Hidden layer widths (robomimic: 300, 400).
    pub hidden: Vec<usize>,
    /// Lower log-variance clamp (robomimic: −8).
    pub logvar_min: f64,
    /// Upper log-variance clamp (robomimic: 30).
    pub logvar_max: f64,
    /// Conditioned on the observation (the workspace's default) or not.
    pub conditioning: PriorConditioning,
}

impl Default for GmmPriorConfig {
    fn default() -> Self {
        Self {
            n_modes: 10,
            hidden: vec![300, 400],
            logvar_min: -8.0,
            logvar_max: 30.0,
            conditioning: PriorConditioning::Observation,
        }
    }
}

impl GmmPriorConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if self.n_modes == 0 {
            return Err(invalid_config("prior.n_modes", "must be ≥ 1"));
        }
        if self.hidden.contains(&0) {
            return Err(invalid_config("prior.hidden", "widths must be ≥ 1"));
        }
        if !(self.logvar_min.is_finite() && self.logvar_max.is_finite())
            || self.logvar_min >= self.logvar_max
        {
            return Err(invalid_config(
                "prior.logvar_min/logvar_max",
                format!(
                    "need finite min < max, got [{}, {}]",
                    self.logvar_min, self.logvar_max
                ),
            ));
        }
        Ok(())
    }

    /// Width of the prior network's head for latent width `latent_dim`.
    pub fn head_dim(&self, latent_dim: usize) -> usize {
        2 * self.n_modes * latent_dim + self.n_modes
    }

    /// Parameter specs of the prior network (prefix `prior`).
    pub fn specs(&self, cond_dim: usize, latent_dim: usize) -> Vec<ParamSpec> {
        mlp_specs("prior", cond_dim, &self.hidden, self.head_dim(latent_dim))
    }
}

/// Batched prior parameters for B conditions (candle tensors).
#[derive(Clone, Debug)]
pub struct GmmParams {
    /// (B, K) unnormalised mixture logits.
    pub logits: Tensor,
    /// (B, K, D) component means.
    pub means: Tensor,
    /// (B, K, D) clamped component log-variances.
    pub logvars: Tensor,
}

impl GmmParams {
    /// log p(z | s) for a batch z: (B, D) → (B,).
    pub fn log_density(&self, z: &Tensor) -> Result<Tensor> {
        let (_b, _k, d) = self.means.dims3()?;
        let diff = z.unsqueeze(1)?.broadcast_sub(&self.means)?; // (B, K, D)
        let maha = (diff.sqr()? * (self.logvars.neg()?.exp()?))?;
        let comp =
            ((maha + &self.logvars)?.sum(D::Minus1)? + LN_2PI * d as f64)?.affine(-0.5, 0.0)?; // (B, K)
        let log_w = candle_nn::ops::log_softmax(&self.logits, D::Minus1)?;
        Ok((comp + log_w)?.log_sum_exp(D::Minus1)?)
    }
}

/// log N(z; mean, diag exp(logvar)) summed over dimensions, batched: (B, D) → (B,).
pub(crate) fn diag_gaussian_log_density(
    z: &Tensor,
    mean: &Tensor,
    logvar: &Tensor,
) -> Result<Tensor> {
    let d = z.dim(D::Minus1)?;
    let maha = ((z - mean)?.sqr()? * logvar.neg()?.exp()?)?;
    Ok(((maha + logvar)?.sum(D::Minus1)? + LN_2PI * d as f64)?.affine(-0.5, 0.0)?)
}

/// The prior network (candle, trainable).
#[derive(Clone, Debug)]
pub(crate) struct GmmPrior {
    cfg: GmmPriorConfig,
    latent_dim: usize,
    mlp: Mlp,
}

impl GmmPrior {
    /// Binds the prior to the `prior.*` variables of `params`.
    pub(crate) fn bind(params: &ParamSet, cfg: &GmmPriorConfig, latent_dim: usize) -> Result<Self> {
        Ok(Self {
            cfg: cfg.clone(),
            latent_dim,
            mlp: Mlp::bind(params, "prior", cfg.hidden.len())?,
        })
    }

    /// Prior parameters for a batch of conditions (B, cond_dim).
    pub(crate) fn forward(&self, cond: &Tensor) -> Result<GmmParams> {
        let b = cond.dim(0)?;
        let (k, d) = (self.cfg.n_modes, self.latent_dim);
        let head = self.mlp.forward(cond)?;
        let means = head.narrow(1, 0, k * d)?.reshape((b, k, d))?;
        let logvars = head
            .narrow(1, k * d, k * d)?
            .reshape((b, k, d))?
            .clamp(self.cfg.logvar_min, self.cfg.logvar_max)?;
        let logits = head.narrow(1, 2 * k * d, k)?;
        Ok(GmmParams {
            logits,
            means,
            logvars,
        })
    }
}

/// One mixture on the host (f64): the prior for a single condition, used by the policies to
/// sample proposals and score their latents.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianMixture {
    /// Normalised log-weights (log-softmax of the logits), length K.
    pub log_weights: Vec<f64>,
    /// Means, K × D row-major.
    pub means: Vec<f64>,
    /// Log-variances (already clamped), K × D row-major.
    pub logvars: Vec<f64>,
    /// Latent width D.
    pub dim: usize,
}

impl GaussianMixture {
    /// Builds a mixture from raw logits, means and log-variances (clamped to
    /// `[logvar_min, logvar_max]`).
    pub fn new(
        logits: &[f64],
        means: Vec<f64>,
        logvars: Vec<f64>,
        logvar_min: f64,
        logvar_max: f64,
    ) -> Result<Self> {
        let k = logits.len();
        if k == 0
            || !means.len().is_multiple_of(k)
            || means.is_empty()
            || logvars.len() != means.len()
        {
            return Err(invalid_input(
                "gaussian_mixture",
                format!(
                    "{} logits, {} means, {} logvars do not form K × D",
                    k,
                    means.len(),
                    logvars.len()
                ),
            ));
        }
        crate::error::check_finite("gaussian_mixture.logits", logits)?;
        crate::error::check_finite("gaussian_mixture.means", &means)?;
        crate::error::check_finite("gaussian_mixture.logvars", &logvars)?;
        let dim = means.len() / k;
        let mx = logits.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let lse = mx + logits.iter().map(|l| (l - mx).exp()).sum::<f64>().ln();
        Ok(Self {
            log_weights: logits.iter().map(|l| l - lse).collect(),
            means,
            logvars: logvars
                .into_iter()
                .map(|v| v.clamp(logvar_min, logvar_max))
                .collect(),
            dim,
        })
    }

    /// Number of modes K.
    pub fn n_modes(&self) -> usize {
        self.log_weights.len()
    }

    /// log N(z; μ_k, σ_k²) of mode k.
    pub fn component_log_density(&self, k: usize, z: &[f64]) -> f64 {
        let m = &self.means[k * self.dim..(k + 1) * self.dim];
        let lv = &self.logvars[k * self.dim..(k + 1) * self.dim];
        diag_gaussian_log_density_host(z, m, lv)
    }

    /// log p(z) = logsumexp_k (log w_k + log N(z; μ_k, σ_k²)).
    pub fn log_density(&self, z: &[f64]) -> f64 {
        let terms: Vec<f64> = (0..self.n_modes())
            .map(|k| self.log_weights[k] + self.component_log_density(k, z))
            .collect();
        let mx = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if mx == f64::NEG_INFINITY {
            return mx;
        }
        mx + terms.iter().map(|t| (t - mx).exp()).sum::<f64>().ln()
    }

    /// Draws a mode k ~ Categorical(w), then z = μ_k + σ_k ⊙ ε (robomimic's test-time sampling).
    /// Returns (k, z).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> (usize, Vec<f64>) {
        let u: f64 = rng.random();
        let mut acc = 0.0;
        let mut k = self.n_modes() - 1;
        for (i, lw) in self.log_weights.iter().enumerate() {
            acc += lw.exp();
            if u < acc {
                k = i;
                break;
            }
        }
        let z = (0..self.dim)
            .map(|j| {
                let e: f64 = StandardNormal.sample(rng);
                self.means[k * self.dim + j] + (0.5 * self.logvars[k * self.dim + j]).exp() * e
            })
            .collect();
        (k, z)
    }
}

/// log N(z; mean, diag exp(logvar)) on the host.
pub(crate) fn diag_gaussian_log_density_host(z: &[f64], mean: &[f64], logvar: &[f64]) -> f64 {
    let mut s = 0.0;
    for ((zi, mi), lv) in z.iter().zip(mean).zip(logvar) {
        s += LN_2PI + lv + (zi - mi) * (zi - mi) * (-lv).exp();
    }
    -0.5 * s
}

/// One-sample Monte Carlo KL estimate log q(z | x) − log p(z | s) at z (robomimic's GMM KL term,
/// per sample; the training loss averages it over the batch).
#[cfg(test)]
fn kl_one_sample(z: &[f64], q_mean: &[f64], q_logvar: &[f64], prior: &GaussianMixture) -> f64 {
    diag_gaussian_log_density_host(z, q_mean, q_logvar) - prior.log_density(z)
}

/// Host copy of the prior network: computes the mixture for one condition without candle.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostGmmPrior {
    pub(crate) mlp: HostMlp,
    pub(crate) cfg: GmmPriorConfig,
    pub(crate) latent_dim: usize,
}

impl HostGmmPrior {
    /// Snapshots the `prior.*` weights of `params`.
    pub(crate) fn from_params(
        params: &ParamSet,
        cfg: &GmmPriorConfig,
        latent_dim: usize,
    ) -> Result<Self> {
        Ok(Self {
            mlp: HostMlp::from_params(params, "prior", cfg.hidden.len())?,
            cfg: cfg.clone(),
            latent_dim,
        })
    }

    /// The mixture for one condition row (normalised observation ⊕ goal one-hot).
    pub(crate) fn mixture(&self, cond: &[f32]) -> Result<GaussianMixture> {
        if cond.len() != self.mlp.n_in() {
            return Err(crate::error::Error::DimensionMismatch {
                what: "prior condition".into(),
                expected: self.mlp.n_in(),
                found: cond.len(),
            });
        }
        let head = self.mlp.forward(cond, 1);
        let (k, d) = (self.cfg.n_modes, self.latent_dim);
        let means = head[..k * d].iter().map(|&v| v as f64).collect();
        let logvars = head[k * d..2 * k * d].iter().map(|&v| v as f64).collect();
        let logits: Vec<f64> = head[2 * k * d..].iter().map(|&v| v as f64).collect();
        GaussianMixture::new(
            &logits,
            means,
            logvars,
            self.cfg.logvar_min,
            self.cfg.logvar_max,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use candle_core::Device;

    // Reference values from scipy 1.17.1 / numpy 2.4.6 (python3, script below, output pasted):
    //
    // import numpy as np
    // from scipy.stats import multivariate_normal as mvn
    // from scipy.special import logsumexp, log_softmax
    // logits = np.array([0.3, -1.2, 0.8])
    // means = np.array([[0.0, 1.0], [-2.0, 0.5], [1.5, -1.0]])
    // logvars = np.array([[0.0, -1.0], [0.5, 0.2], [-0.7, 1.1]])
    // z = np.array([0.4, -0.3])
    // lw = log_softmax(logits)
    // comps = [mvn(means[k], np.diag(np.exp(logvars[k]))).logpdf(z) for k in range(3)]
    // print(repr(logsumexp(lw + comps)))                       # log p(z)
    // qm, qlv = np.array([0.2, -0.1]), np.array([-0.5, 0.3])
    // print(repr(mvn(qm, np.diag(np.exp(qlv))).logpdf(z) - logsumexp(lw + comps)))  # KL sample
    const REF_LOG_P: f64 = -3.505183752522332;
    const REF_KL: f64 = 1.71951589628535;

    fn mixture() -> GaussianMixture {
        GaussianMixture::new(
            &[0.3, -1.2, 0.8],
            vec![0.0, 1.0, -2.0, 0.5, 1.5, -1.0],
            vec![0.0, -1.0, 0.5, 0.2, -0.7, 1.1],
            -8.0,
            30.0,
        )
        .unwrap()
    }

    #[test]
    fn host_log_density_and_kl_match_scipy() {
        let g = mixture();
        let z = [0.4, -0.3];
        assert_relative_eq!(g.log_density(&z), REF_LOG_P, epsilon = 1e-12);
        let kl = kl_one_sample(&z, &[0.2, -0.1], &[-0.5, 0.3], &g);
        assert_relative_eq!(kl, REF_KL, epsilon = 1e-12);
    }

    #[test]
    fn tensor_log_density_matches_host() {
        let g = mixture();
        let dev = Device::Cpu;
        let logits = Tensor::from_vec(vec![0.3f32, -1.2, 0.8], (1, 3), &dev).unwrap();
        let means = Tensor::from_vec(
            g.means.iter().map(|&v| v as f32).collect::<Vec<_>>(),
            (1, 3, 2),
            &dev,
        )
        .unwrap();
        let logvars = Tensor::from_vec(
            g.logvars.iter().map(|&v| v as f32).collect::<Vec<_>>(),
            (1, 3, 2),
            &dev,
        )
        .unwrap();
        let p = GmmParams {
            logits,
            means,
            logvars,
        };
        let z = Tensor::from_vec(vec![0.4f32, -0.3], (1, 2), &dev).unwrap();
        let lp = p.log_density(&z).unwrap().to_vec1::<f32>().unwrap()[0];
        assert_relative_eq!(lp as f64, REF_LOG_P, epsilon = 1e-5);
        let q = diag_gaussian_log_density(
            &z,
            &Tensor::from_vec(vec![0.2f32, -0.1], (1, 2), &dev).unwrap(),
            &Tensor::from_vec(vec![-0.5f32, 0.3], (1, 2), &dev).unwrap(),
        )
        .unwrap()
        .to_vec1::<f32>()
        .unwrap()[0];
        assert_relative_eq!((q - lp) as f64, REF_KL, epsilon = 1e-5);
    }

    #[test]
    fn logvars_are_clamped_and_sampling_follows_weights() {
        let g = GaussianMixture::new(
            &[0.0, (3.0f64).ln()],
            vec![-10.0, 10.0],
            vec![-50.0, 40.0],
            -8.0,
            30.0,
        )
        .unwrap();
        assert_eq!(g.logvars, vec![-8.0, 30.0]);
        let g = GaussianMixture::new(
            &[0.0, (3.0f64).ln()],
            vec![-10.0, 10.0],
            vec![-8.0, -8.0],
            -8.0,
            30.0,
        )
        .unwrap();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let n = 4000;
        let ones = (0..n).filter(|_| g.sample(&mut rng).0 == 1).count();
        // weight of mode 1 is 0.75; 4000 draws → std ≈ 0.007.
        assert_relative_eq!(ones as f64 / n as f64, 0.75, epsilon = 0.03);
    }
}
