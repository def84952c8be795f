//! The algorithms compared (§5.2) as rollout policies: VAE and G-VAE sample one proposal from the
//! prior and execute its first T_a actions; GLMM ranks N proposals of the (unconditioned) VAE with
//! the legibility classifier; the variants pick the n-th best or filter out proposals the VAE finds
//! unlikely first (§7). Each episode reseeds the policy's own ChaCha8 stream.

use glmm_models::{
    GlmmConfig, GlmmPolicy, LegibilityClassifier, OodFilter, Policy, Trained, Vae, VaePolicy,
    VaePolicyConfig,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Result;

/// A policy that can run an episode of the two-block task.
pub trait RolloutPolicy {
    /// Start an episode commanding goal `commanded`, reseeding the policy's sampling.
    fn begin(&mut self, commanded: usize, seed: u64) -> Result<()>;
    /// The next action (4-D) for the flat observation.
    fn act(&mut self, obs: &[f64]) -> Result<Vec<f64>>;
}

/// Any [`Policy`] with its commanded goal and its own ChaCha8 stream, reseeded per episode: the
/// one rollout wrapper of the study (VAE, G-VAE, GLMM and its variants).
#[derive(Debug)]
pub struct Seeded<P> {
    policy: P,
    goal: usize,
    rng: ChaCha8Rng,
}

impl<P: Policy> Seeded<P> {
    /// Wraps `policy` (goal 0 and seed 0 until [`RolloutPolicy::begin`]).
    pub fn new(policy: P) -> Self {
        Self {
            policy,
            goal: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

/// The VAE / G-VAE policy of a trained (G-)VAE.
pub fn vae_rollout(vae: &Trained<Vae>, action_horizon: usize) -> Result<Seeded<VaePolicy>> {
    Ok(Seeded::new(VaePolicy::new(
        vae,
        VaePolicyConfig { action_horizon },
    )?))
}

/// The GLMM policy (or a variant) of the trained VAE and classifier.
pub fn glmm_rollout(
    vae: &Trained<Vae>,
    classifier: &Trained<LegibilityClassifier>,
    cfg: GlmmConfig,
) -> Result<Seeded<GlmmPolicy>> {
    Ok(Seeded::new(GlmmPolicy::new(vae, classifier, cfg)?))
}

impl<P: Policy> RolloutPolicy for Seeded<P> {
    fn begin(&mut self, commanded: usize, seed: u64) -> Result<()> {
        self.policy.reset();
        self.goal = commanded;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        Ok(())
    }

    fn act(&mut self, obs: &[f64]) -> Result<Vec<f64>> {
        Ok(self.policy.act(obs, self.goal, &mut self.rng)?)
    }
}

/// The algorithms of a study run, in display order.
#[derive(Clone, Debug, PartialEq)]
pub enum Algorithm {
    /// The unconditioned VAE.
    Vae,
    /// The goal-conditioned VAE.
    GVae,
    /// GLMM with the given selection options (the paper's GLMM: best proposal, no filter).
    Glmm {
        /// Display name.
        name: String,
        /// GLMM options.
        cfg: GlmmConfig,
    },
}

impl Algorithm {
    /// Display name ("VAE", "G-VAE", "GLMM", ...).
    pub fn name(&self) -> &str {
        match self {
            Algorithm::Vae => "VAE",
            Algorithm::GVae => "G-VAE",
            Algorithm::Glmm { name, .. } => name,
        }
    }

    /// The study's algorithm list: the paper's three and the enabled variants.
    pub fn study_list(
        n_proposals: usize,
        action_horizon: usize,
        nth_best: usize,
        ood_drop_fraction: f64,
    ) -> Vec<Algorithm> {
        let base = GlmmConfig {
            n_proposals,
            action_horizon,
            pick_rank: 0,
            ood_filter: OodFilter::None,
            ..Default::default()
        };
        let mut v = vec![
            Algorithm::Vae,
            Algorithm::GVae,
            Algorithm::Glmm {
                name: "GLMM".into(),
                cfg: base.clone(),
            },
        ];
        if nth_best >= 2 {
            v.push(Algorithm::Glmm {
                name: format!("GLMM n-th best (n={nth_best})"),
                cfg: GlmmConfig {
                    pick_rank: nth_best - 1,
                    ..base.clone()
                },
            });
        }
        if ood_drop_fraction > 0.0 {
            v.push(Algorithm::Glmm {
                name: format!("GLMM OOD latent (q={ood_drop_fraction})"),
                cfg: GlmmConfig {
                    ood_filter: OodFilter::LatentDensityQuantile {
                        quantile: ood_drop_fraction,
                    },
                    ..base.clone()
                },
            });
            v.push(Algorithm::Glmm {
                name: format!("GLMM OOD re-encoded (q={ood_drop_fraction})"),
                cfg: GlmmConfig {
                    ood_filter: OodFilter::ReencodedDensityQuantile {
                        quantile: ood_drop_fraction,
                    },
                    ..base
                },
            });
        }
        v
    }

    /// Build the rollout policy from the trained models.
    pub fn policy(
        &self,
        vae: &Trained<Vae>,
        gvae: &Trained<Vae>,
        classifier: &Trained<LegibilityClassifier>,
        action_horizon: usize,
    ) -> Result<Box<dyn RolloutPolicy>> {
        Ok(match self {
            Algorithm::Vae => Box::new(vae_rollout(vae, action_horizon)?),
            Algorithm::GVae => Box::new(vae_rollout(gvae, action_horizon)?),
            Algorithm::Glmm { cfg, .. } => Box::new(glmm_rollout(vae, classifier, cfg.clone())?),
        })
    }
}
