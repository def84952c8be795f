//! The generative actor captures a bimodal action distribution (the property GLMM relies on).

mod common;
use common::*;
use glmm_models::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn fraction_per_mode(policy: &mut VaePolicy, goal: usize, n: usize) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut neg, mut pos) = (0, 0);
    for i in 0..n {
        let obs = [((i as f64) * 0.37).sin(), ((i as f64) * 0.11).cos(), 0.0];
        let w = policy.sample_window(&obs, goal, &mut rng).unwrap();
        let m = (w[0] + w[2] + w[4]) / 3.0;
        if m < -0.5 {
            neg += 1;
        } else if m > 0.5 {
            pos += 1;
        }
    }
    (neg as f64 / n as f64, pos as f64 / n as f64)
}

#[test]
fn vae_fitted_to_bimodal_toy_samples_both_modes() {
    let set =
        TrainingSet::from_demos(&bimodal_demos(40, 10, 0.8, 1), &layout(), &windows()).unwrap();
    // SumOverElements: with the per-element mean and kl_weight 1 the information "which mode"
    // (≈ ln 2 nats of KL) is worth less than the 0.64 reconstruction gain for ±0.8 actions, and
    // the decoder collapses to the mean — see the crate README.
    let cfg = VaeConfig {
        reconstruction: Reconstruction::SumOverElements,
        ..small_vae(0)
    };
    let mut t = Trainer::<Vae>::new(cfg, quick_train(3, 300), &set).unwrap();
    t.fit(&set, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    let mut p = VaePolicy::new(&t.trained().unwrap(), VaePolicyConfig::default()).unwrap();
    let (neg, pos) = fraction_per_mode(&mut p, 0, 400);
    assert!(
        neg > 0.25 && pos > 0.25,
        "modes: {neg} negative, {pos} positive"
    );
    assert!(
        neg + pos > 0.85,
        "too many samples between the modes: {}",
        1.0 - neg - pos
    );
}

#[test]
fn gvae_follows_the_commanded_goal() {
    let set =
        TrainingSet::from_demos(&bimodal_demos(40, 10, 0.8, 2), &layout(), &windows()).unwrap();
    let cfg = VaeConfig {
        reconstruction: Reconstruction::SumOverElements,
        ..small_vae(2)
    };
    let mut t = Trainer::<Vae>::new(cfg, quick_train(4, 100), &set).unwrap();
    t.fit(&set, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    let mut p = VaePolicy::new(&t.trained().unwrap(), VaePolicyConfig::default()).unwrap();
    assert!(p.is_goal_conditioned());
    let (neg0, _) = fraction_per_mode(&mut p, 0, 200);
    let (_, pos1) = fraction_per_mode(&mut p, 1, 200);
    assert!(
        neg0 > 0.9 && pos1 > 0.9,
        "goal 0 → {neg0} negative, goal 1 → {pos1} positive"
    );
}
