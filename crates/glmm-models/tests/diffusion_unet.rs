//! The U-Net diffusion actor across modules: the Trainer (EMA, checkpoints, bit-identical
//! resume), the policy's observation history and action offset, unguided sampling of both modes
//! of a 2-D bimodal toy, and classifier guidance (with the U-Net classifier) and classifier-free
//! guidance moving it; typed errors when a guide or selector does not fit.
//!
//! The toy: a 1-d uninformative observation (uniform noise), To = 2, windows of 4 two-d
//! actions. Every action of a demo is drawn from its target's blob, N((−0.5, 0), 0.1²) for
//! target 0 and N((+0.5, 0), 0.1²) for target 1, equally often. A sampled window "is class 1"
//! when the mean of its first coordinates is > 0; it lies "in a blob" when every action is
//! within 0.35 of that blob's centre.

use std::sync::OnceLock;

use glmm_models::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const K: usize = 50;
const H: usize = 4;
const TO: usize = 2;
const EPOCHS: usize = 80;

fn layout() -> ObsLayout {
    ObsLayout::new([("o", 1)]).unwrap()
}

fn windows(horizon: usize, obs_horizon: usize) -> WindowConfig {
    WindowConfig {
        horizon,
        action_dim: 2,
        n_goals: 2,
        obs_horizon,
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
    TrainingSet::from_demos(&demos(20, 50, 7), &layout(), &windows(H, TO)).unwrap()
}

fn net() -> UnetConfig {
    UnetConfig {
        down_dims: vec![8, 16],
        kernel_size: 3,
        n_groups: 4,
        step_embed_dim: 8,
        cond_predict_scale: true,
    }
}

fn schedule() -> NoiseScheduleConfig {
    NoiseScheduleConfig {
        steps: K,
        ..Default::default()
    }
}

fn denoiser_cfg() -> UnetDenoiserConfig {
    UnetDenoiserConfig {
        obs_dim: 1,
        obs_horizon: TO,
        action_dim: 2,
        horizon: H,
        n_goals: 2,
        net: net(),
        schedule: schedule(),
        p_uncond: 0.3,
        action_scaling: None,
    }
}

fn guide_cfg() -> UnetClassifierConfig {
    UnetClassifierConfig {
        obs_dim: 1,
        obs_horizon: TO,
        action_dim: 2,
        horizon: H,
        n_goals: 2,
        net: net(),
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
        ema: Some(EmaConfig::default()),
        ..Default::default()
    }
}

type Models = (
    Trained<UnetDenoiser>,
    Trained<UnetNoiseAwareClassifier>,
    Trained<LegibilityClassifier>,
);

/// The toy's trained models (once per test binary).
fn models() -> &'static Models {
    static M: OnceLock<Models> = OnceLock::new();
    M.get_or_init(|| {
        let s = set();
        let mut d = Trainer::<UnetDenoiser>::new(denoiser_cfg(), train(1, EPOCHS), &s).unwrap();
        let r = d
            .fit(&s, &FitOptions::default(), &mut (), |_| {
                Ok::<_, Error>(None)
            })
            .unwrap();
        println!("unet eps_mse: {:?}", r.history.last().unwrap().losses);
        let mut g =
            Trainer::<UnetNoiseAwareClassifier>::new(guide_cfg(), train(2, 15), &s).unwrap();
        let r = g
            .fit(&s, &FitOptions::default(), &mut (), |_| {
                Ok::<_, Error>(None)
            })
            .unwrap();
        println!(
            "unet classifier xent: {:?}",
            r.history.last().unwrap().losses
        );
        // The legibility classifier scores T_p = 3 actions: the window from entry To − 1.
        let cs = TrainingSet::from_demos(&demos(20, 50, 7), &layout(), &windows(3, 1)).unwrap();
        let clf_cfg = ClassifierConfig {
            obs_dim: 1,
            action_dim: 2,
            horizon: 3,
            n_goals: 2,
            hidden: vec![32, 32],
        };
        let mut c = Trainer::<LegibilityClassifier>::new(clf_cfg, train(3, 5), &cs).unwrap();
        c.fit(&cs, &FitOptions::default(), &mut (), |_| {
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

fn policy(guidance: Guidance, n_samples: usize, action_horizon: usize) -> DiffusionPolicy {
    let m = models();
    DiffusionPolicy::new(
        &m.0,
        Some(&m.1),
        Some(&m.2),
        DiffusionPolicyConfig {
            guidance,
            n_samples,
            action_horizon,
            ..Default::default()
        },
    )
    .unwrap()
}

/// (class-1 share, share in a blob) of 400 samples for `goal`.
fn shares(guidance: Guidance, goal: usize) -> (f64, f64) {
    let mut p = policy(guidance, 1, 1);
    let x = p
        .sample(&[0.2], goal, 400, &mut ChaCha8Rng::seed_from_u64(99))
        .unwrap();
    let wins: Vec<&[f32]> = x.chunks_exact(2 * H).collect();
    let ones = wins
        .iter()
        .filter(|w| w.chunks_exact(2).map(|a| a[0]).sum::<f32>() > 0.0)
        .count() as f64
        / 400.0;
    if std::env::var("TOY_DEBUG").is_ok() {
        for w in wins.iter().take(12) {
            println!("{w:?}");
        }
    }
    let in_blob = wins
        .iter()
        .filter(|w| {
            let c = if w.chunks_exact(2).map(|a| a[0]).sum::<f32>() > 0.0 {
                0.5
            } else {
                -0.5
            };
            w.chunks_exact(2)
                .all(|a| ((a[0] - c).powi(2) + a[1].powi(2)).sqrt() < 0.35)
        })
        .count() as f64
        / 400.0;
    (ones, in_blob)
}

#[test]
fn unguided_samples_both_modes_and_guidance_moves_them() {
    let (unguided, in_blob) = shares(Guidance::None, 1);
    println!("unguided class-1 {unguided:.3}, in a blob {in_blob:.3}");
    assert!(
        (0.25..=0.75).contains(&unguided),
        "class-1 share {unguided}"
    );
    assert!(
        in_blob >= 0.8,
        "only {in_blob} of the samples lie in a blob"
    );
    // CG with the U-Net classifier: the share moves with w, towards the commanded goal.
    let mut last = unguided;
    for w in [1.0, 4.0] {
        let (s, _) = shares(Guidance::Classifier { weight: w }, 1);
        println!("CG w={w}: class-1 {s:.3}");
        assert!(s >= last, "CG w={w}: {s} < {last}");
        last = s;
    }
    assert!(last >= 0.9, "CG w = 4 reached goal 1 in {last}");
    let (to_zero, _) = shares(Guidance::Classifier { weight: 4.0 }, 0);
    assert!(to_zero <= 0.1, "CG w = 4 towards goal 0: class-1 {to_zero}");
    // CFG: the conditional model (γ = 1) and beyond.
    for (scale, goal, ok) in [(1.0, 1, 0.9), (3.0, 1, 0.95), (3.0, 0, 0.95)] {
        let (s, blob) = shares(Guidance::ClassifierFree { scale }, goal);
        let hit = if goal == 1 { s } else { 1.0 - s };
        println!("CFG γ={scale} goal {goal}: at the goal {hit:.3}, in a blob {blob:.3}");
        assert!(hit >= ok, "CFG γ={scale} goal {goal}: {hit}");
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn same_seed_gives_the_same_bits() {
    for guidance in [
        Guidance::None,
        Guidance::Classifier { weight: 2.0 },
        Guidance::ClassifierFree { scale: 2.0 },
    ] {
        let mut p = policy(guidance.clone(), 3, 2);
        let mut q = p.clone();
        let a = p
            .plan(&[0.1], 1, &mut ChaCha8Rng::seed_from_u64(3))
            .unwrap();
        let b = q
            .plan(&[0.1], 1, &mut ChaCha8Rng::seed_from_u64(3))
            .unwrap();
        assert_eq!(bits(&a.samples), bits(&b.samples), "{guidance:?}");
        assert_eq!((a.chosen, &a.scores), (b.chosen, &b.scores));
        let c = p
            .plan(&[0.1], 1, &mut ChaCha8Rng::seed_from_u64(4))
            .unwrap();
        assert_ne!(bits(&a.samples), bits(&c.samples), "seeds must matter");
    }
}

/// The history is pushed on every `act`, planning uses the last To observations, and the
/// executed actions start at window entry To − 1.
#[test]
fn the_history_shifts_on_every_act_and_actions_start_at_to_minus_one() {
    let mut p = policy(Guidance::Classifier { weight: 1.0 }, 2, 2);
    let mut reference = p.clone();
    let (o0, o1, o2) = ([0.3], [-0.4], [0.9]);
    let mut r = ChaCha8Rng::seed_from_u64(5);
    let a0 = p.act(&o0, 1, &mut r).unwrap();
    let a1 = p.act(&o1, 1, &mut r).unwrap();
    let a2 = p.act(&o2, 1, &mut r).unwrap();
    let mut r2 = ChaCha8Rng::seed_from_u64(5);
    let first = reference.plan_history(&[&o0, &o0], 1, &mut r2).unwrap();
    let second = reference.plan_history(&[&o1, &o2], 1, &mut r2).unwrap();
    assert_eq!(first.actions, vec![a0, a1]);
    assert_eq!(second.actions[0], a2);
    // `plan` is `plan_history` with the one observation To times.
    let mut r3 = ChaCha8Rng::seed_from_u64(5);
    assert_eq!(reference.plan(&o0, 1, &mut r3).unwrap(), {
        let mut r4 = ChaCha8Rng::seed_from_u64(5);
        reference.plan_history(&[&o0, &o0], 1, &mut r4).unwrap()
    });
    // The executed actions are the chosen window's entries To − 1, To.
    let w = &first.samples[first.chosen * 2 * H..(first.chosen + 1) * 2 * H];
    let at = |i: usize| vec![f64::from(w[2 * i]), f64::from(w[2 * i + 1])];
    assert_eq!(first.actions, vec![at(TO - 1), at(TO)]);
    // After a reset the history is refilled from the next observation.
    p.reset();
    let mut r5 = ChaCha8Rng::seed_from_u64(6);
    let b0 = p.act(&o2, 0, &mut r5).unwrap();
    let mut r6 = ChaCha8Rng::seed_from_u64(6);
    assert_eq!(
        reference
            .plan_history(&[&o2, &o2], 0, &mut r6)
            .unwrap()
            .actions[0],
        b0
    );
    // A history of the wrong length is a typed error.
    assert!(matches!(
        reference.plan_history(&[&o0], 0, &mut r6),
        Err(Error::DimensionMismatch { .. })
    ));
}

fn field_of(e: Error) -> String {
    match e {
        Error::InvalidConfig { field, .. } => field,
        Error::ShapeMismatch { field, .. } => field,
        Error::DimensionMismatch { what, .. } => what,
        other => panic!("expected a named error, got {other:?}"),
    }
}

#[test]
fn guides_selectors_and_horizons_that_do_not_fit_are_named() {
    let m = models();
    let cg = DiffusionPolicyConfig {
        guidance: Guidance::Classifier { weight: 1.0 },
        ..Default::default()
    };
    // T_a beyond the window from entry To − 1 (H − To + 1 = 3 actions).
    let long = DiffusionPolicyConfig {
        action_horizon: 4,
        ..Default::default()
    };
    assert_eq!(
        field_of(DiffusionPolicy::new(&m.0, None, None, long).unwrap_err()),
        "diffusion_policy.action_horizon"
    );
    // An MLP guide (To = 1, T_p = 1) does not fit the U-Net (To = 2).
    let s1 = TrainingSet::from_demos(&demos(8, 20, 1), &layout(), &windows(H, 1)).unwrap();
    let mlp_guide = NoiseAwareClassifierConfig {
        obs_dim: 1,
        action_dim: 2,
        horizon: H,
        n_goals: 2,
        hidden: vec![8],
        time_embedding_dim: 8,
        schedule: schedule(),
        action_scaling: None,
    };
    let mut g = Trainer::<NoiseAwareClassifier>::new(mlp_guide, train(0, 1), &s1).unwrap();
    g.fit(&s1, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    let g = g.trained().unwrap();
    assert_eq!(
        field_of(DiffusionPolicy::new(&m.0, Some(&g), None, cg.clone()).unwrap_err()),
        "noise_aware_classifier.obs_horizon"
    );
    // A legibility classifier longer than the executable part of the window.
    let s4 = TrainingSet::from_demos(&demos(8, 20, 1), &layout(), &windows(H, 1)).unwrap();
    let long_clf = ClassifierConfig {
        obs_dim: 1,
        action_dim: 2,
        horizon: H,
        n_goals: 2,
        hidden: vec![8],
    };
    let mut c = Trainer::<LegibilityClassifier>::new(long_clf, train(0, 1), &s4).unwrap();
    c.fit(&s4, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    let best_of = DiffusionPolicyConfig {
        n_samples: 4,
        ..Default::default()
    };
    assert_eq!(
        field_of(
            DiffusionPolicy::new(&m.0, None, Some(&c.trained().unwrap()), best_of).unwrap_err()
        ),
        "legibility classifier window"
    );
    // With To = 1 the selector scores a sub-window too (H = 4 actions, the classifier's T_p = 3).
    let to1 = UnetDenoiserConfig {
        obs_horizon: 1,
        ..denoiser_cfg()
    };
    let mut d1 = Trainer::<UnetDenoiser>::new(to1, train(0, 1), &s1).unwrap();
    d1.fit(&s1, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    let best_of = DiffusionPolicyConfig {
        n_samples: 4,
        ..Default::default()
    };
    let mut p1 = DiffusionPolicy::new(&d1.trained().unwrap(), None, Some(&m.2), best_of).unwrap();
    let plan = p1
        .plan(&[0.1], 0, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap();
    assert_eq!(plan.scores.len(), 4);
    // The U-Net refuses a set cut without the history, naming the field.
    assert_eq!(
        field_of(Trainer::<UnetDenoiser>::new(denoiser_cfg(), train(0, 1), &s1).unwrap_err()),
        "unet_denoiser.obs_horizon vs training set"
    );
}

fn weights<M: TrainableModel>(m: &M) -> Vec<HostTensor> {
    m.params().to_host().unwrap()
}

#[test]
fn checkpoint_round_trip_and_resume_are_bit_identical() {
    let s = set();
    let dir = tempfile::tempdir().unwrap();
    let cfg = denoiser_cfg();
    let mut full = Trainer::<UnetDenoiser>::new(cfg.clone(), train(4, 4), &s).unwrap();
    full.fit(&s, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    let path = dir.path().join("unet.safetensors");
    let mut half = Trainer::<UnetDenoiser>::new(cfg.clone(), train(4, 2), &s).unwrap();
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
    let mut resumed = Trainer::<UnetDenoiser>::resume(&path, cfg.clone(), train(4, 4), &s).unwrap();
    assert_eq!(resumed.epoch(), 2);
    resumed
        .fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
    assert_eq!(weights(resumed.model()), weights(full.model()));
    assert_eq!(resumed.history(), full.history());
    assert_eq!(resumed.optimizer(), full.optimizer());
    // The EMA weights (what `trained()` returns) too.
    let (a, b) = (resumed.trained().unwrap(), full.trained().unwrap());
    assert_eq!(weights(&a.model), weights(&b.model));
    // Round trip for inference: same weights, same samples.
    full.save_checkpoint(&path).unwrap();
    let loaded = load_trained_expecting::<UnetDenoiser>(&path, &cfg).unwrap();
    assert_eq!(weights(&loaded.model), weights(&b.model));
    let sample = |t: &Trained<UnetDenoiser>| {
        DiffusionPolicy::new(t, None, None, DiffusionPolicyConfig::default())
            .unwrap()
            .sample(&[0.4], 1, 5, &mut ChaCha8Rng::seed_from_u64(2))
            .unwrap()
    };
    assert_eq!(bits(&sample(&loaded)), bits(&sample(&b)));
    // A U-Net checkpoint is neither the MLP denoiser's nor the classifier's.
    assert!(matches!(
        load_trained::<Denoiser>(&path),
        Err(Error::CheckpointMismatch { .. })
    ));
    assert!(matches!(
        load_trained::<UnetNoiseAwareClassifier>(&path),
        Err(Error::CheckpointMismatch { .. })
    ));
    // The classifier resumes bit for bit too.
    let gcfg = guide_cfg();
    let mut gfull =
        Trainer::<UnetNoiseAwareClassifier>::new(gcfg.clone(), train(5, 3), &s).unwrap();
    gfull
        .fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
    let gpath = dir.path().join("guide.safetensors");
    let mut ghalf =
        Trainer::<UnetNoiseAwareClassifier>::new(gcfg.clone(), train(5, 1), &s).unwrap();
    ghalf
        .fit(&s, &FitOptions::default(), &mut (), |_| {
            Ok::<_, Error>(None)
        })
        .unwrap();
    ghalf.save_checkpoint(&gpath).unwrap();
    let mut gres =
        Trainer::<UnetNoiseAwareClassifier>::resume(&gpath, gcfg, train(5, 3), &s).unwrap();
    gres.fit(&s, &FitOptions::default(), &mut (), |_| {
        Ok::<_, Error>(None)
    })
    .unwrap();
    assert_eq!(weights(gres.model()), weights(gfull.model()));
    assert_eq!(gres.history(), gfull.history());
    // Resuming with other widths is refused.
    let other = UnetDenoiserConfig {
        net: UnetConfig {
            down_dims: vec![16, 16],
            ..net()
        },
        ..cfg
    };
    assert!(matches!(
        Trainer::<UnetDenoiser>::resume(&path, other, train(4, 6), &s),
        Err(Error::CheckpointMismatch { .. })
    ));
}
