//! The diffusion actor across modules: training through the crate's `Trainer`, DDIM sampling,
//! classifier guidance, classifier-free guidance and best-of-N on a 2-D bimodal toy; seeds,
//! checkpoints and resume; typed errors.
//!
//! The toy: a 1-d uninformative observation (uniform noise) and a one-step window of 2 actions
//! drawn from one of two Gaussian blobs, N((−0.5, 0), 0.1²) for target 0 and N((+0.5, 0), 0.1²)
//! for target 1, equally often. A sample "is class 1" when its first coordinate is > 0.

use std::sync::OnceLock;

use glmm_models::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const K: usize = 50;

fn layout() -> ObsLayout {
    ObsLayout::new([("o", 1)]).unwrap()
}

fn windows() -> WindowConfig {
    WindowConfig {
        horizon: 1,
        action_dim: 2,
        n_goals: 2,
        ..Default::default()
    }
}

fn demos(n: usize, t: usize, seed: u64) -> Vec<Demo> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let target = i % 2;
            let cx = if target == 0 { -0.5 } else { 0.5 };
            let mut actions = Vec::with_capacity(2 * t);
            for _ in 0..t {
                let (a, b): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
                actions.extend([cx + 0.1 * a, 0.1 * b]);
            }
            Demo {
                obs: (0..t).map(|_| rng.random_range(-1.0..1.0)).collect(),
                actions,
                target,
            }
        })
        .collect()
}

fn set() -> TrainingSet {
    TrainingSet::from_demos(&demos(20, 50, 7), &layout(), &windows()).unwrap()
}

fn schedule() -> NoiseScheduleConfig {
    NoiseScheduleConfig {
        steps: K,
        ..Default::default()
    }
}

fn denoiser_cfg() -> DenoiserConfig {
    DenoiserConfig {
        obs_dim: 1,
        action_dim: 2,
        horizon: 1,
        n_goals: 2,
        hidden: vec![64, 64],
        time_embedding_dim: 16,
        schedule: schedule(),
        p_uncond: 0.3,
        action_scaling: None,
    }
}

fn guide_cfg() -> NoiseAwareClassifierConfig {
    NoiseAwareClassifierConfig {
        obs_dim: 1,
        action_dim: 2,
        horizon: 1,
        n_goals: 2,
        hidden: vec![64, 64],
        time_embedding_dim: 16,
        schedule: schedule(),
        action_scaling: None,
    }
}

fn train(seed: u64, n_epochs: usize) -> TrainConfig {
    TrainConfig {
        adam: AdamConfig {
            lr: 2e-3,
            ..Default::default()
        },
        batch_size: 100,
        steps_per_epoch: 100,
        n_epochs,
        seed,
        ..Default::default()
    }
}

type Models = (
    Trained<Denoiser>,
    Trained<NoiseAwareClassifier>,
    Trained<LegibilityClassifier>,
);

/// The toy's three trained models (trained once per test binary).
fn models() -> &'static Models {
    static M: OnceLock<Models> = OnceLock::new();
    M.get_or_init(|| {
        let s = set();
        let mut d = Trainer::<Denoiser>::new(denoiser_cfg(), train(1, 40), &s).unwrap();
        let r = d
            .fit(&s, &FitOptions::default(), &mut (), |_| {
                Ok::<_, Error>(None)
            })
            .unwrap();
        println!("denoiser eps_mse: {:?}", r.history.last().unwrap().losses);
        let mut g = Trainer::<NoiseAwareClassifier>::new(guide_cfg(), train(2, 20), &s).unwrap();
        g.fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
        let clf_cfg = ClassifierConfig {
            obs_dim: 1,
            action_dim: 2,
            horizon: 1,
            n_goals: 2,
            hidden: vec![32, 32],
        };
        let mut c = Trainer::<LegibilityClassifier>::new(clf_cfg, train(3, 10), &s).unwrap();
        c.fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
        (
            d.trained().unwrap(),
            g.trained().unwrap(),
            c.trained().unwrap(),
        )
    })
}

fn policy(guidance: Guidance, n_samples: usize) -> DiffusionPolicy {
    let m = models();
    DiffusionPolicy::new(
        &m.0,
        Some(&m.1),
        Some(&m.2),
        DiffusionPolicyConfig {
            guidance,
            n_samples,
            ..Default::default()
        },
    )
    .unwrap()
}

/// Share of class-1 samples among `n` samples for goal `goal` (seeded, so every weight sees the
/// same initial noise), and whether the samples sit in the blobs.
fn class1_share(p: &mut DiffusionPolicy, goal: usize, n: usize) -> (f64, f64) {
    let s = p
        .sample(&[0.0], goal, n, &mut ChaCha8Rng::seed_from_u64(99))
        .unwrap();
    let ones = s.chunks_exact(2).filter(|w| w[0] > 0.0).count();
    let in_blob = s
        .chunks_exact(2)
        .filter(|w| ((w[0].abs() - 0.5).powi(2) + w[1].powi(2)).sqrt() < 0.35)
        .count();
    (ones as f64 / n as f64, in_blob as f64 / n as f64)
}

#[test]
fn the_unguided_model_samples_both_modes() {
    let mut p = policy(Guidance::None, 1);
    let (share, in_blob) = class1_share(&mut p, 0, 400);
    println!("unguided: class-1 share {share:.3}, in a blob {in_blob:.3}");
    assert!((0.25..=0.75).contains(&share), "class-1 share {share}");
    assert!(
        in_blob >= 0.8,
        "only {in_blob} of the samples lie in a blob"
    );
}

fn assert_monotone(name: &str, shares: &[(f64, f64)]) {
    for w in shares.windows(2) {
        assert!(
            w[1].1 >= w[0].1,
            "{name}: target share fell from {} to {} (weights {} → {})",
            w[0].1,
            w[1].1,
            w[0].0,
            w[1].0
        );
    }
    let (first, last) = (shares[0].1, shares[shares.len() - 1].1);
    assert!(last >= 0.9 && last >= first + 0.3, "{name}: {shares:?}");
    // Graded, not a switch: until the target share saturates, every larger weight moves it
    // further (strictly), over at least four weights. (Measured 2026-12-20: CG goal 0 .395,
    // .418, .448, .498, .590, then 1.0 from w = 1; CFG goal 1 .605, .670, .775, .940, then 1.0.)
    let unsaturated: Vec<&(f64, f64)> = shares.iter().filter(|s| s.1 < 0.99).collect();
    assert!(
        unsaturated.len() >= 4,
        "{name}: the share saturates too early for the grid to show a trend: {shares:?}"
    );
    for w in unsaturated.windows(2) {
        assert!(
            w[1].1 > w[0].1,
            "{name}: the target share did not rise from weight {} to {}: {shares:?}",
            w[0].0,
            w[1].0
        );
    }
}

#[test]
fn classifier_guidance_moves_samples_to_the_target_monotonically() {
    for goal in [0, 1] {
        let shares: Vec<(f64, f64)> = [0.0, 0.05, 0.1, 0.2, 0.4, 1.0, 4.0, 16.0]
            .iter()
            .map(|&w| {
                let mut p = policy(Guidance::Classifier { weight: w }, 1);
                let (s1, _) = class1_share(&mut p, goal, 400);
                (w, if goal == 1 { s1 } else { 1.0 - s1 })
            })
            .collect();
        println!("CG goal {goal}: (w, target share) {shares:?}");
        assert_monotone(&format!("CG goal {goal}"), &shares);
    }
}

#[test]
fn classifier_free_guidance_moves_samples_to_the_target_monotonically() {
    for goal in [0, 1] {
        let shares: Vec<(f64, f64)> = [0.0, 0.1, 0.25, 0.5, 1.0, 4.0]
            .iter()
            .map(|&g| {
                let mut p = policy(Guidance::ClassifierFree { scale: g }, 1);
                let (s1, _) = class1_share(&mut p, goal, 400);
                (g, if goal == 1 { s1 } else { 1.0 - s1 })
            })
            .collect();
        println!("CFG goal {goal}: (γ, target share) {shares:?}");
        assert_monotone(&format!("CFG goal {goal}"), &shares);
    }
}

#[test]
fn best_of_n_picks_the_legible_sample() {
    let mut p = policy(Guidance::None, 16);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut hits = 0;
    for i in 0..40 {
        let goal = i % 2;
        let plan = p.plan(&[0.2], goal, &mut rng).unwrap();
        assert_eq!(plan.samples.len(), 32);
        assert_eq!(plan.scores.len(), 16);
        let best = plan
            .scores
            .iter()
            .cloned()
            .fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(plan.scores[plan.chosen], best);
        hits += usize::from((plan.actions[0][0] > 0.0) == (goal == 1));
    }
    assert!(
        hits >= 38,
        "best-of-16 reached the target in {hits} of 40 plans"
    );
}

/// The toy shrunk to the arm's scale: every action × 0.05 (blobs at (±0.025, 0), std 0.005, so
/// the motion is far smaller than the unit noise of the forward process, as the demos' .04–.08).
/// With min–max scaling fitted on the set, the denoiser and the noise-aware classifier train on
/// [−1, 1] windows; samples come back in the demos' units, sit in the blobs, and classifier
/// guidance (acting in the scaled space) still steers them; a guide with another scaling is a
/// typed error.
#[test]
fn action_scaling_trains_in_the_scaled_space_and_samples_in_demo_units() {
    const SHRINK: f64 = 0.05;
    let small: Vec<Demo> = demos(20, 50, 7)
        .into_iter()
        .map(|mut d| {
            d.actions.iter_mut().for_each(|a| *a *= SHRINK);
            d
        })
        .collect();
    let s = TrainingSet::from_demos(&small, &layout(), &windows()).unwrap();
    let scaling = ActionScaling::fit(&s).unwrap();
    assert!(
        scaling.max[0] > 0.025 && scaling.min[0] < -0.025,
        "{scaling:?}"
    );
    let dcfg = DenoiserConfig {
        action_scaling: Some(scaling.clone()),
        ..denoiser_cfg()
    };
    let gcfg = NoiseAwareClassifierConfig {
        action_scaling: Some(scaling.clone()),
        ..guide_cfg()
    };
    let json = serde_json::to_value(&dcfg).unwrap();
    assert!(json.get("action_scaling").is_some());
    let back: DenoiserConfig = serde_json::from_value(json).unwrap();
    assert_eq!(back, dcfg);
    let mut d = Trainer::<Denoiser>::new(dcfg, train(1, 40), &s).unwrap();
    d.fit(&s, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    let mut g = Trainer::<NoiseAwareClassifier>::new(gcfg, train(2, 20), &s).unwrap();
    g.fit(&s, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    let (d, g) = (d.trained().unwrap(), g.trained().unwrap());
    let share = |guidance| {
        let mut p = DiffusionPolicy::new(
            &d,
            Some(&g),
            None,
            DiffusionPolicyConfig {
                guidance,
                ..Default::default()
            },
        )
        .unwrap();
        let x = p
            .sample(&[0.0], 1, 400, &mut ChaCha8Rng::seed_from_u64(99))
            .unwrap();
        let r = SHRINK as f32;
        let ones = x.chunks_exact(2).filter(|w| w[0] > 0.0).count() as f64 / 400.0;
        let in_blob = x
            .chunks_exact(2)
            .filter(|w| ((w[0].abs() - 0.5 * r).powi(2) + w[1].powi(2)).sqrt() < 0.35 * r)
            .count() as f64
            / 400.0;
        (ones, in_blob)
    };
    let (unguided, in_blob) = share(Guidance::None);
    let (guided, _) = share(Guidance::Classifier { weight: 4.0 });
    println!(
        "scaled toy: unguided class-1 {unguided:.3} (in a blob {in_blob:.3}), CG w=4 {guided:.3}"
    );
    assert!(
        (0.25..=0.75).contains(&unguided),
        "class-1 share {unguided}"
    );
    assert!(
        in_blob >= 0.8,
        "only {in_blob} of the samples lie in a blob"
    );
    assert!(guided >= 0.9, "CG w = 4 reached goal 1 in {guided}");
    // A guide fitted with another scaling (here: none) is refused by name.
    let mut unscaled = g.clone();
    unscaled.model =
        NoiseAwareClassifier::from_params(guide_cfg(), g.model.params().clone()).unwrap();
    let cg = DiffusionPolicyConfig {
        guidance: Guidance::Classifier { weight: 1.0 },
        ..Default::default()
    };
    assert_eq!(
        mismatch_of(DiffusionPolicy::new(&d, Some(&unscaled), None, cg).unwrap_err()).0,
        "noise_aware_classifier.action_scaling"
    );
    // Scaling with the wrong width is refused when the trainer is built.
    let narrow = DenoiserConfig {
        action_scaling: Some(ActionScaling {
            min: vec![0.0],
            max: vec![1.0],
        }),
        ..denoiser_cfg()
    };
    assert_eq!(
        field_of(Trainer::<Denoiser>::new(narrow, train(0, 1), &s).unwrap_err()),
        "denoiser.action_scaling.min"
    );
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn same_seed_gives_bit_identical_samples() {
    for guidance in [
        Guidance::None,
        Guidance::Classifier { weight: 2.0 },
        Guidance::ClassifierFree { scale: 2.0 },
    ] {
        let mut p = policy(guidance.clone(), 4);
        let mut q = p.clone();
        let mut actions = Vec::new();
        for seed in [3, 4] {
            let a = p
                .plan(&[0.1], 1, &mut ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            let b = q
                .plan(&[0.1], 1, &mut ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            assert_eq!(bits(&a.samples), bits(&b.samples), "{guidance:?}");
            assert_eq!(a.chosen, b.chosen);
            actions.push(a.samples);
        }
        assert_ne!(bits(&actions[0]), bits(&actions[1]), "seeds must matter");
        // Through the Policy trait (dyn RngCore) too.
        let mut r1 = ChaCha8Rng::seed_from_u64(8);
        let mut r2 = ChaCha8Rng::seed_from_u64(8);
        p.reset();
        q.reset();
        for _ in 0..3 {
            assert_eq!(
                p.act(&[0.3], 0, &mut r1).unwrap(),
                q.act(&[0.3], 0, &mut r2).unwrap()
            );
        }
    }
    // Stochastic DDIM (η = 1) draws its noise from the same RNG: still reproducible.
    let m = models();
    let cfg = DiffusionPolicyConfig {
        sampler: DdimConfig {
            eta: 1.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut p = DiffusionPolicy::new(&m.0, None, None, cfg).unwrap();
    let a = p
        .sample(&[0.0], 0, 8, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap();
    let b = p
        .sample(&[0.0], 0, 8, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap();
    assert_eq!(bits(&a), bits(&b));
}

fn weights<M: TrainableModel>(m: &M) -> Vec<HostTensor> {
    m.params().to_host().unwrap()
}

#[test]
fn checkpoint_round_trip_and_resume_are_bit_identical() {
    let s = set();
    let dir = tempfile::tempdir().unwrap();
    let small = DenoiserConfig {
        hidden: vec![16, 16],
        ..denoiser_cfg()
    };
    // Uninterrupted: 4 epochs.
    let mut full = Trainer::<Denoiser>::new(small.clone(), train(4, 4), &s).unwrap();
    full.fit(&s, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    // Interrupted after 2, resumed from the checkpoint to 4.
    let path = dir.path().join("denoiser.safetensors");
    let mut half = Trainer::<Denoiser>::new(small.clone(), train(4, 2), &s).unwrap();
    half.fit(
        &s,
        &FitOptions {
            checkpoint_path: Some(path.clone()),
            ..Default::default()
        },
        &mut (),
        |_| Ok::<_, Error>(None),
    )
    .unwrap();
    let mut resumed = Trainer::<Denoiser>::resume(&path, small.clone(), train(4, 4), &s).unwrap();
    assert_eq!(resumed.epoch(), 2);
    resumed
        .fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
    assert_eq!(weights(resumed.model()), weights(full.model()));
    assert_eq!(resumed.history(), full.history());
    assert_eq!(resumed.optimizer(), full.optimizer());
    // Round trip for inference: same weights, same samples.
    full.save_checkpoint(&path).unwrap();
    let loaded = load_trained_expecting::<Denoiser>(&path, &small).unwrap();
    assert_eq!(weights(&loaded.model), weights(full.model()));
    let sample = |t: &Trained<Denoiser>| {
        DiffusionPolicy::new(t, None, None, DiffusionPolicyConfig::default())
            .unwrap()
            .sample(&[0.4], 1, 5, &mut ChaCha8Rng::seed_from_u64(2))
            .unwrap()
    };
    assert_eq!(
        bits(&sample(&loaded)),
        bits(&sample(&full.trained().unwrap()))
    );
    // A denoiser checkpoint is not a classifier's.
    assert!(matches!(
        load_trained::<NoiseAwareClassifier>(&path),
        Err(Error::CheckpointMismatch { .. })
    ));
    // The noise-aware classifier resumes bit for bit too.
    let gsmall = NoiseAwareClassifierConfig {
        hidden: vec![16],
        ..guide_cfg()
    };
    let mut gfull = Trainer::<NoiseAwareClassifier>::new(gsmall.clone(), train(5, 3), &s).unwrap();
    gfull
        .fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
    let gpath = dir.path().join("guide.safetensors");
    let mut ghalf = Trainer::<NoiseAwareClassifier>::new(gsmall.clone(), train(5, 1), &s).unwrap();
    ghalf
        .fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
    ghalf.save_checkpoint(&gpath).unwrap();
    let mut gres =
        Trainer::<NoiseAwareClassifier>::resume(&gpath, gsmall, train(5, 3), &s).unwrap();
    gres.fit(&s, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    assert_eq!(weights(gres.model()), weights(gfull.model()));
    assert_eq!(gres.history(), gfull.history());
    // Resuming with another p_uncond (part of the model config) is refused.
    let other = DenoiserConfig {
        p_uncond: 0.5,
        ..small
    };
    assert!(matches!(
        Trainer::<Denoiser>::resume(&path, other, train(4, 6), &s),
        Err(Error::CheckpointMismatch { .. })
    ));
}

/// The (field, denoiser's value, other model's value) of a shape mismatch.
fn mismatch_of(e: Error) -> (String, String, String) {
    match e {
        Error::ShapeMismatch {
            field,
            expected,
            found,
        } => (field, expected, found),
        other => panic!("expected ShapeMismatch, got {other:?}"),
    }
}

fn field_of(e: Error) -> String {
    match e {
        Error::InvalidConfig { field, .. } => field,
        other => panic!("expected InvalidConfig, got {other:?}"),
    }
}

#[test]
fn bad_configs_wrong_dimensions_and_nan_inputs_are_typed_errors() {
    let s = set();
    // Bad config.
    let bad = DenoiserConfig {
        p_uncond: -0.1,
        ..denoiser_cfg()
    };
    assert_eq!(
        field_of(Trainer::<Denoiser>::new(bad, train(0, 1), &s).unwrap_err()),
        "denoiser.p_uncond"
    );
    // Wrong dimensions against the training set.
    let wide = DenoiserConfig {
        obs_dim: 3,
        ..denoiser_cfg()
    };
    assert!(matches!(
        Trainer::<Denoiser>::new(wide, train(0, 1), &s),
        Err(Error::DimensionMismatch {
            expected: 3,
            found: 1,
            ..
        })
    ));
    let m = models();
    let mk = |guidance, n_samples, guide: bool, sel: bool| {
        DiffusionPolicy::new(
            &m.0,
            guide.then_some(&m.1),
            sel.then_some(&m.2),
            DiffusionPolicyConfig {
                guidance,
                n_samples,
                ..Default::default()
            },
        )
    };
    assert_eq!(
        field_of(mk(Guidance::Classifier { weight: 1.0 }, 1, false, false).unwrap_err()),
        "diffusion_policy.guidance"
    );
    assert_eq!(
        field_of(mk(Guidance::Classifier { weight: f64::NAN }, 1, true, false).unwrap_err()),
        "diffusion_policy.guidance.weight"
    );
    assert_eq!(
        field_of(mk(Guidance::ClassifierFree { scale: -1.0 }, 1, false, false).unwrap_err()),
        "diffusion_policy.guidance.scale"
    );
    assert_eq!(
        field_of(mk(Guidance::None, 8, false, false).unwrap_err()),
        "diffusion_policy.n_samples"
    );
    let too_many_steps = DiffusionPolicyConfig {
        sampler: DdimConfig {
            steps: K + 1,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(
        field_of(DiffusionPolicy::new(&m.0, None, None, too_many_steps).unwrap_err()),
        "sampler.steps"
    );
    // The guide must share the denoiser's schedule.
    let mut other = m.1.clone();
    let cfg = NoiseAwareClassifierConfig {
        schedule: NoiseScheduleConfig {
            steps: K + 10,
            ..Default::default()
        },
        ..guide_cfg()
    };
    other.model = NoiseAwareClassifier::from_params(cfg, m.1.model.params().clone()).unwrap();
    let cg = DiffusionPolicyConfig {
        guidance: Guidance::Classifier { weight: 1.0 },
        ..Default::default()
    };
    let (field, denoisers, guides) =
        mismatch_of(DiffusionPolicy::new(&m.0, Some(&other), None, cg.clone()).unwrap_err());
    assert_eq!(field, "noise_aware_classifier.schedule");
    assert!(
        denoisers.contains(&format!("\"steps\":{K},")),
        "{denoisers}"
    );
    assert!(
        guides.contains(&format!("\"steps\":{},", K + 10)),
        "{guides}"
    );
    // ... and its dimensions: a guide of another horizon is refused naming both values.
    let short = NoiseAwareClassifierConfig {
        horizon: guide_cfg().horizon + 1,
        ..guide_cfg()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let short_params = ParamSet::init(&short.specs(), &mut rng).unwrap();
    other.model = NoiseAwareClassifier::from_params(short.clone(), short_params).unwrap();
    assert_eq!(
        mismatch_of(DiffusionPolicy::new(&m.0, Some(&other), None, cg).unwrap_err()),
        (
            "noise_aware_classifier.horizon".to_string(),
            guide_cfg().horizon.to_string(),
            short.horizon.to_string()
        )
    );
    // Inputs: wrong width, NaN, goal out of range.
    let mut p = mk(Guidance::Classifier { weight: 1.0 }, 4, true, true).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    assert!(matches!(
        p.act(&[0.0, 1.0], 0, &mut rng),
        Err(Error::DimensionMismatch {
            expected: 1,
            found: 2,
            ..
        })
    ));
    assert!(matches!(
        p.act(&[f64::NAN], 0, &mut rng),
        Err(Error::NonFinite { index: 0, .. })
    ));
    assert!(matches!(
        p.act(&[0.0], 2, &mut rng),
        Err(Error::InvalidInput { .. })
    ));
    // Configs parse with serde defaults and reject unknown fields.
    let c: DiffusionPolicyConfig = serde_json::from_str(
        r#"{"guidance": {"kind": "classifier_free", "scale": 2.0}, "n_samples": 4}"#,
    )
    .unwrap();
    assert_eq!(c.guidance, Guidance::ClassifierFree { scale: 2.0 });
    assert_eq!(c.sampler, DdimConfig::default());
    assert!(serde_json::from_str::<DiffusionPolicyConfig>(r#"{"n_sample": 4}"#).is_err());
}
