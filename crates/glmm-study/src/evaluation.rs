//! Checkpoint selection by rollouts (the paper: "the best performing checkpoint was used"), as
//! the trainer's evaluation hooks: every `selection.eval_every_epochs` epochs (and after the last)
//! the current weights run `selection.eval_rollouts` rollouts on evaluation seeds disjoint from
//! the test seeds ([`RolloutSeeds::eval`], the same at every evaluation), and the hook returns
//! their success rate; the trainer keeps the checkpoint with the strictly highest one
//! ([`crate::training`]). The VAE and the G-VAE are evaluated as themselves
//! ([`vae_selection`]); the classifier as GLMM, the selected VAE ranked by the classifier being
//! trained ([`glmm_selection`]); the diffusion actor's denoiser as its unguided policy
//! ([`crate::diffusion_actor`]). Selection never looks at legibility.

use glmm_models::{EvalContext, GlmmConfig, LegibilityClassifier, Trained, Vae};
use glmm_sim::{TwoBlockConfig, TwoBlockEnv};

use super::config::{SelectionConfig, StudyConfig};
use super::policies::{RolloutPolicy, glmm_rollout, vae_rollout};
use super::rollouts::{self, RolloutSeeds};
use crate::error::Result;

/// What every model's evaluation rollouts share: the scene, the episode horizon and the study's
/// master seed.
#[derive(Clone, Copy, Debug)]
pub struct EvalSettings<'a> {
    /// The study's two-block scene.
    pub scene: &'a TwoBlockConfig,
    /// Episode horizon in control steps.
    pub horizon: usize,
    /// The study's master seed.
    pub seed: u64,
}

impl<'a> EvalSettings<'a> {
    /// The evaluation part of `cfg`.
    pub fn of(cfg: &'a StudyConfig) -> Self {
        Self {
            scene: &cfg.scene,
            horizon: cfg.horizon,
            seed: cfg.seed,
        }
    }

    /// The evaluation of model `model_idx` (its evaluation seeds) under `selection`, in an
    /// environment of its own.
    ///
    /// # Errors
    /// The environment's construction.
    pub fn for_model(&self, selection: &SelectionConfig, model_idx: u64) -> Result<Evaluation> {
        Ok(Evaluation {
            env: rollouts::env(self.scene, self.horizon)?,
            n_rollouts: selection.eval_rollouts,
            horizon: self.horizon,
            seeds: RolloutSeeds::eval(self.seed, model_idx),
        })
    }
}

/// One model's checkpoint-selection rollouts.
#[derive(Debug)]
pub struct Evaluation {
    env: TwoBlockEnv,
    n_rollouts: usize,
    horizon: usize,
    seeds: RolloutSeeds,
}

impl Evaluation {
    /// Success rate of the evaluation rollouts of `policy`.
    ///
    /// # Errors
    /// The policy's or the environment's errors.
    pub fn success_rate(&mut self, policy: &mut dyn RolloutPolicy) -> Result<f64> {
        let rs = rollouts::run_rollouts(
            &mut self.env,
            policy,
            self.n_rollouts,
            self.horizon,
            self.seeds,
            None,
        )?;
        Ok(rollouts::success_rate(&rs))
    }
}

/// The checkpoint selection of a (G-)VAE: the success rate of its own policy.
pub fn vae_selection(
    mut eval: Evaluation,
    action_horizon: usize,
) -> impl FnMut(&EvalContext<'_, Vae>) -> Result<Option<f64>> {
    move |ctx: &EvalContext<'_, Vae>| {
        let mut policy = vae_rollout(&ctx.trained()?, action_horizon)?;
        Ok(Some(eval.success_rate(&mut policy)?))
    }
}

/// The checkpoint selection of the legibility classifier: the success rate of GLMM (`glmm`) with
/// `vae` as the actor and the classifier being trained as the ranker.
pub fn glmm_selection(
    mut eval: Evaluation,
    vae: &Trained<Vae>,
    glmm: GlmmConfig,
) -> impl FnMut(&EvalContext<'_, LegibilityClassifier>) -> Result<Option<f64>> + '_ {
    move |ctx: &EvalContext<'_, LegibilityClassifier>| {
        let mut policy = glmm_rollout(vae, &ctx.trained()?, glmm.clone())?;
        Ok(Some(eval.success_rate(&mut policy)?))
    }
}
