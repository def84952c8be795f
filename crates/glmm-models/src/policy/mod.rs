//! Policies over f64 observations (GLMM §4.1 and the two baselines).
//!
//! * [`GlmmPolicy`]: at each planning step compute the VAE prior p(z | s_t) once, draw N latents
//!   (N = 64 default), decode them in one batch into N proposals τ (T_p × 4 windows), score each
//!   with the classifier's log P(g* | s_t, τ) in one batch, and return the first T_a actions of
//!   the best (T_a = 1 default, executed open loop). Options beyond the paper (its §7): pick the
//!   n-th best ([`GlmmConfig::pick_rank`]) and drop proposals the VAE itself finds unlikely
//!   ([`OodFilter`]).
//! * [`VaePolicy`]: plain VAE or G-VAE — sample one proposal from the prior and execute its first
//!   T_a actions (robomimic's test-time behaviour, extended to the 10-step window).
//!
//! Both implement [`Policy`], so a caller (e.g. a rollout loop) needs one wrapper for both.
//!
//! Observations are normalised with the statistics stored with each model and converted to f32
//! here (the crate's edge); inference runs on host snapshots of the weights
//! ([`crate::vae::HostVae`], [`crate::legibility_classifier::HostClassifier`]) with
//! single-threaded gemm, so a policy is independent of further training of its source model.
//! [`GlmmConfig::precision`] = [`InferencePrecision::Bf16`] runs the GLMM decoder and classifier in
//! bf16 with f32 accumulation (`bf16.rs`, Intel AMX where usable); F32 is the default.
//!
//! Layout: [`glmm`] ([`GlmmPolicy`]), `vae.rs` ([`VaePolicy`]), [`ood_filter`] ([`OodFilter`]);
//! the shared host inference helpers are in `host.rs`.

pub(crate) mod action_queue;
pub(crate) mod glmm;
pub(crate) mod ood_filter;
pub(crate) mod vae;

use rand::RngCore;

use crate::error::{Result, invalid_input};
use crate::host::Work;

pub use glmm::{GlmmConfig, GlmmPlan, GlmmPolicy, InferencePrecision};
pub use ood_filter::OodFilter;
pub use vae::{VaePolicy, VaePolicyConfig};

/// A closed-loop policy over raw f64 observations with a commanded goal: what a rollout needs.
///
/// The random source is a trait object so that the trait is object safe; a policy draws exactly
/// the values it would draw from the concrete generator, so results do not depend on the
/// indirection.
pub trait Policy {
    /// Forgets queued actions (call at episode start).
    fn reset(&mut self);
    /// The next action for observation `obs` and commanded goal `goal` (planning when the
    /// policy's open-loop queue is empty), drawing its samples from `rng`.
    fn act(&mut self, obs: &[f64], goal: usize, rng: &mut dyn RngCore) -> Result<Vec<f64>>;
}

#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    pub(crate) obs_v: Vec<f32>,
    pub(crate) obs_c: Vec<f32>,
    pub(crate) cond: Vec<f32>,
    pub(crate) z: Vec<f32>,
    pub(crate) windows: Vec<f32>,
    pub(crate) logits: Vec<f32>,
    pub(crate) work: Work,
}

pub(crate) fn goal_check(goal: usize, n: usize) -> Result<()> {
    if goal >= n {
        return Err(invalid_input(
            "goal",
            format!("{goal} is not < n_goals {n}"),
        ));
    }
    Ok(())
}
