//! The VAE / G-VAE baseline policy: one prior sample per planning step.

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::action_queue::{ActionQueue, first_actions};
use super::{Policy, Scratch, goal_check};
use crate::error::{Result, invalid_config};
use crate::host::decode_batch;
use crate::training::Trained;
use crate::vae::{HostVae, Vae};
use crate::windows::ObsNormaliser;

/// Plain VAE / G-VAE policy configuration.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct VaePolicyConfig {
    /// Actions executed per sampled window T_a (1).
    pub action_horizon: usize,
}

impl Default for VaePolicyConfig {
    fn default() -> Self {
        Self { action_horizon: 1 }
    }
}

/// Samples one proposal from the (G-)VAE prior and executes its first T_a actions.
#[derive(Clone, Debug)]
pub struct VaePolicy {
    vae: HostVae,
    norm: ObsNormaliser,
    n_goals: usize,
    cfg: VaePolicyConfig,
    queue: ActionQueue,
    s: Scratch,
}

impl VaePolicy {
    /// Builds the policy; `n_goals` comes from the training set's window config.
    pub fn new(vae: &Trained<Vae>, cfg: VaePolicyConfig) -> Result<Self> {
        let vc = vae.model.config();
        if cfg.action_horizon == 0 || cfg.action_horizon > vc.horizon {
            return Err(invalid_config(
                "vae_policy.action_horizon",
                format!("must be in 1..={}, got {}", vc.horizon, cfg.action_horizon),
            ));
        }
        Ok(Self {
            vae: vae.model.host()?,
            norm: vae.normaliser.clone(),
            n_goals: vae.windows.n_goals,
            cfg,
            queue: ActionQueue::new("vae_policy"),
            s: Scratch::default(),
        })
    }

    /// Whether this is the goal-conditioned variant (G-VAE).
    pub fn is_goal_conditioned(&self) -> bool {
        self.vae.cfg.goal_dim > 0
    }

    /// Samples one window; returns it (T_p × action_dim, f64). `goal` is used by the G-VAE and
    /// range-checked for both.
    pub fn sample_window(
        &mut self,
        obs: &[f64],
        goal: usize,
        rng: &mut (impl Rng + ?Sized),
    ) -> Result<Vec<f64>> {
        goal_check(goal, self.n_goals.max(self.vae.cfg.goal_dim))?;
        let vc = &self.vae.cfg;
        let s = &mut self.s;
        self.norm.normalise_into(obs, &mut s.obs_v)?;
        s.cond.clear();
        s.cond.extend_from_slice(&s.obs_v);
        if vc.goal_dim > 0 {
            s.cond
                .extend((0..vc.goal_dim).map(|g| if g == goal { 1.0 } else { 0.0 }));
        }
        let mix = self.vae.prior_mixture(&s.cond)?;
        let (_, z) = mix.sample(rng);
        s.z.clear();
        s.z.extend(z.iter().map(|&v| v as f32));
        let mut out = Vec::new();
        decode_batch(&self.vae, &s.cond, &s.z, 1, &mut s.work, &mut out);
        Ok(out.into_iter().map(|v| v as f64).collect())
    }
}

impl Policy for VaePolicy {
    fn reset(&mut self) {
        self.queue.clear();
    }

    /// Samples a new window when the open-loop queue is empty.
    fn act(&mut self, obs: &[f64], goal: usize, rng: &mut dyn RngCore) -> Result<Vec<f64>> {
        if self.queue.is_empty() {
            let win = self.sample_window(obs, goal, rng)?;
            let actions = first_actions(&win, self.vae.cfg.action_dim, self.cfg.action_horizon);
            self.queue.refill(actions);
        }
        self.queue.pop()
    }
}
