//! Toy data shared by the integration tests.
#![allow(dead_code)]

use glmm_models::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub(crate) fn layout() -> ObsLayout {
    ObsLayout::new([("pos", 2), ("vel", 1)]).unwrap()
}

pub(crate) fn windows() -> WindowConfig {
    WindowConfig {
        horizon: 3,
        action_dim: 2,
        n_goals: 2,
        ..Default::default()
    }
}

/// Demos whose actions depend only on the target: target 0 pushes dim 0 to −`amp`, target 1 to
/// +`amp`; observations are uniform noise (so the state does not reveal the mode).
pub(crate) fn bimodal_demos(n: usize, t: usize, amp: f64, seed: u64) -> Vec<Demo> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let target = i % 2;
            let sign = if target == 0 { -1.0 } else { 1.0 };
            Demo {
                obs: (0..t * 3).map(|_| rng.random_range(-1.0..1.0)).collect(),
                actions: (0..t)
                    .flat_map(|_| [sign * amp + rng.random_range(-0.02..0.02), 0.1])
                    .collect(),
                target,
            }
        })
        .collect()
}

pub(crate) fn small_vae(goal_dim: usize) -> VaeConfig {
    VaeConfig {
        obs_dim: 3,
        action_dim: 2,
        horizon: 3,
        goal_dim,
        latent_dim: 2,
        encoder_hidden: vec![32, 32],
        decoder_hidden: vec![32, 32],
        prior: GmmPriorConfig {
            n_modes: 3,
            hidden: vec![32, 32],
            ..Default::default()
        },
        ..Default::default()
    }
}

pub(crate) fn small_classifier() -> ClassifierConfig {
    ClassifierConfig {
        obs_dim: 3,
        action_dim: 2,
        horizon: 3,
        n_goals: 2,
        hidden: vec![32, 32],
    }
}

pub(crate) fn quick_train(seed: u64, n_epochs: usize) -> TrainConfig {
    TrainConfig {
        adam: AdamConfig {
            lr: 1e-3,
            ..Default::default()
        },
        batch_size: 20,
        steps_per_epoch: 10,
        n_epochs,
        seed,
        ..Default::default()
    }
}

pub(crate) fn no_eval(_: &EvalContext<'_, impl TrainableModel>) -> Result<Option<f64>> {
    Ok(None)
}
