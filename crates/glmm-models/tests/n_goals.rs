//! The models with N goals (issue 30): the legibility classifier over 5 classes, the G-VAE with
//! a goal one-hot of 5 (training, decoding, checkpoints), GLMM's selection by the commanded
//! goal's column, and the diffusion actor's guidance with 5 goals.
//!
//! The observations have glmm-sim's layout for N cubes, `9 + 10·N` wide (`obs_dim(n)`; built
//! here, glmm-models does not depend on glmm-sim): the robot's 9 entries, then 10 per cube.
//! They are uniform noise, so only the actions reveal the target: demo `i` has target `i % N`
//! and pushes the first two action entries towards the unit direction at angle `2πk/N`.

mod common;
use candle_core::{Device, Tensor};
use common::{no_eval, quick_train};
use glmm_models::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const HORIZON: usize = 3;
const ACTION_DIM: usize = 4;
const WINDOW: usize = HORIZON * ACTION_DIM;

/// glmm-sim's observation width for `n` cubes.
fn obs_dim(n: usize) -> usize {
    9 + 10 * n
}

/// glmm-sim's observation layout for `n` cubes: the robot, then position, orientation and
/// gripper-relative position per cube.
fn layout(n: usize) -> ObsLayout {
    let mut fields = vec![
        ("robot0_eef_pos".to_string(), 3),
        ("robot0_eef_quat".to_string(), 4),
        ("robot0_gripper_qpos".to_string(), 2),
    ];
    for k in 0..n {
        fields.push((format!("cube{k}_pos"), 3));
        fields.push((format!("cube{k}_quat"), 4));
        fields.push((format!("gripper_to_cube{k}_pos"), 3));
    }
    let l = ObsLayout::new(fields).unwrap();
    assert_eq!(l.fields.iter().map(|(_, d)| d).sum::<usize>(), obs_dim(n));
    l
}

fn windows(n: usize) -> WindowConfig {
    WindowConfig {
        horizon: HORIZON,
        action_dim: ACTION_DIM,
        n_goals: n,
        ..Default::default()
    }
}

/// `count` demos of `t` steps over `n` goals (module docs), `amp` the push, ±`noise` uniform.
fn demos(n: usize, count: usize, t: usize, amp: f64, noise: f64, seed: u64) -> Vec<Demo> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|i| {
            let target = i % n;
            let a = std::f64::consts::TAU * target as f64 / n as f64;
            let (c, s) = (amp * a.cos(), amp * a.sin());
            let obs = (0..t * obs_dim(n))
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut actions = Vec::with_capacity(t * ACTION_DIM);
            for _ in 0..t {
                actions.push(c + rng.random_range(-noise..noise));
                actions.push(s + rng.random_range(-noise..noise));
                actions.push(0.1);
                actions.push(rng.random_range(-noise..noise));
            }
            Demo {
                obs,
                actions,
                target,
            }
        })
        .collect()
}

fn set(n: usize, count: usize, seed: u64) -> TrainingSet {
    TrainingSet::from_demos(
        &demos(n, count, 10, 0.5, 0.05, seed),
        &layout(n),
        &windows(n),
    )
    .unwrap()
}

fn classifier_cfg(n: usize) -> ClassifierConfig {
    ClassifierConfig {
        obs_dim: obs_dim(n),
        action_dim: ACTION_DIM,
        horizon: HORIZON,
        n_goals: n,
        hidden: vec![32, 32],
    }
}

fn vae_cfg(n: usize, goal_dim: usize) -> VaeConfig {
    VaeConfig {
        obs_dim: obs_dim(n),
        action_dim: ACTION_DIM,
        horizon: HORIZON,
        goal_dim,
        latent_dim: 2,
        encoder_hidden: vec![32, 32],
        decoder_hidden: vec![32, 32],
        prior: GmmPriorConfig {
            n_modes: n,
            hidden: vec![32, 32],
            ..Default::default()
        },
        ..Default::default()
    }
}

fn train(seed: u64, n_epochs: usize, lr: f64) -> TrainConfig {
    TrainConfig {
        adam: AdamConfig {
            lr,
            ..Default::default()
        },
        ..quick_train(seed, n_epochs)
    }
}

/// Every window of `set`, as (obs, actions, targets) tensors.
fn all_windows(set: &TrainingSet) -> (Tensor, Tensor, Vec<usize>) {
    let (mut o, mut a, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..set.len() {
        let (oi, ai, ti) = set.window(i);
        o.extend_from_slice(oi);
        a.extend_from_slice(ai);
        y.push(ti);
    }
    let n = set.len();
    let od = o.len() / n;
    (
        Tensor::from_vec(o, (n, od), &Device::Cpu).unwrap(),
        Tensor::from_vec(a, (n, WINDOW), &Device::Cpu).unwrap(),
        y,
    )
}

fn train_classifier(n: usize, s: &TrainingSet) -> Trainer<LegibilityClassifier> {
    let mut t =
        Trainer::<LegibilityClassifier>::new(classifier_cfg(n), train(11, 20, 3e-3), s).unwrap();
    t.fit(s, &FitOptions::default(), &mut (), no_eval).unwrap();
    t
}

fn weights<M: TrainableModel>(m: &M) -> Vec<HostTensor> {
    m.params().to_host().unwrap()
}

/// Held-out accuracy threshold of the 5-class classifier (chance 0.2).
const HELD_OUT_ACCURACY: f64 = 0.95;

#[test]
fn the_classifier_separates_five_goals_on_held_out_demos_and_outputs_a_distribution_over_five() {
    for n in [3, 5] {
        let train_set = set(n, 10 * n, 21);
        let t = train_classifier(n, &train_set);
        // Held-out demos: another seed, normalised with the training set's statistics.
        let held_out = TrainingSet::with_normaliser(
            &demos(n, 5 * n, 10, 0.5, 0.05, 22),
            train_set.normaliser().clone(),
            &windows(n),
        )
        .unwrap();
        let (o, a, y) = all_windows(&held_out);
        let lp = t
            .model()
            .log_probs(&o, &a)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        let mut correct = 0;
        for (row, &target) in lp.iter().zip(&y) {
            assert_eq!(row.len(), n, "one log-probability per goal");
            assert!(row.iter().all(|v| v.is_finite() && *v <= 0.0), "{row:?}");
            let total: f64 = row.iter().map(|&v| (v as f64).exp()).sum();
            approx::assert_abs_diff_eq!(total, 1.0, epsilon = 1e-5);
            let best = (0..n).max_by(|&i, &j| row[i].total_cmp(&row[j])).unwrap();
            correct += usize::from(best == target);
        }
        let acc = correct as f64 / y.len() as f64;
        println!("N = {n}: held-out accuracy {acc} over {} windows", y.len());
        assert!(acc >= HELD_OUT_ACCURACY, "N = {n}: held-out accuracy {acc}");
        // Every goal is predicted somewhere (not a collapse onto a few classes).
        for g in 0..n {
            assert!(y.contains(&g));
        }
    }
}

#[test]
fn the_g_vae_with_five_goals_trains_decodes_by_goal_and_round_trips_its_checkpoint() {
    let n = 5;
    let s = set(n, 10 * n, 31);
    let cfg = vae_cfg(n, n);
    let mut t = Trainer::<Vae>::new(cfg.clone(), train(3, 1, 1e-3), &s).unwrap();
    let before = weights(t.model());
    let losses = t.train_step(&s).unwrap();
    assert!(losses.iter().all(|l| l.is_finite()), "one step: {losses:?}");
    assert_ne!(weights(t.model()), before, "the step moved the weights");
    assert_eq!(t.step(), 1);

    // Decoding conditions on the one-hot: the same latent and state, five different windows.
    let dev = Device::Cpu;
    let z = Tensor::from_vec(vec![0.3f32, -0.7], (1, 2), &dev).unwrap();
    let o = Tensor::zeros((1, obs_dim(n)), candle_core::DType::F32, &dev).unwrap();
    let outs: Vec<Vec<f32>> = (0..n)
        .map(|g| {
            let hot: Vec<f32> = (0..n).map(|k| f32::from(u8::from(k == g))).collect();
            let hot = Tensor::from_vec(hot, (1, n), &dev).unwrap();
            t.model()
                .decode(&z, &o, Some(&hot))
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        })
        .collect();
    for i in 0..n {
        assert_eq!(outs[i].len(), WINDOW);
        for j in i + 1..n {
            assert_ne!(outs[i], outs[j], "goals {i} and {j} decode alike");
        }
    }

    // Checkpoint round trip: n_goals and the weights bit for bit.
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("gvae5.safetensors");
    t.save_checkpoint(&ck).unwrap();
    let loaded = load_trained_expecting::<Vae>(&ck, &cfg).unwrap();
    assert_eq!(loaded.model.config().goal_dim, n);
    assert_eq!(loaded.windows.n_goals, n);
    assert_eq!(loaded.normaliser.layout, layout(n));
    let bits = |w: Vec<HostTensor>| -> Vec<(String, Vec<usize>, Vec<u32>)> {
        w.into_iter()
            .map(|(name, shape, d)| (name, shape, d.iter().map(|x| x.to_bits()).collect()))
            .collect()
    };
    assert_eq!(bits(weights(&loaded.model)), bits(weights(t.model())));
    let resumed = Trainer::<Vae>::resume(&ck, cfg.clone(), train(3, 1, 1e-3), &s).unwrap();
    assert_eq!(resumed.step(), 1);
    assert_eq!(bits(weights(resumed.model())), bits(weights(t.model())));

    // Another goal count: a typed error naming the field and both numbers.
    let three = VaeConfig {
        goal_dim: 3,
        ..cfg.clone()
    };
    let reason = |e: Error| match e {
        Error::CheckpointMismatch { reason, .. } => reason,
        other => panic!("expected CheckpointMismatch, got {other:?}"),
    };
    let r = reason(load_trained_expecting::<Vae>(&ck, &three).unwrap_err());
    assert!(r.contains("`goal_dim` (checkpoint 5, requested 3)"), "{r}");
    let r = reason(Trainer::<Vae>::resume(&ck, three, train(3, 1, 1e-3), &s).unwrap_err());
    assert!(r.contains("`goal_dim` (checkpoint 5, requested 3)"), "{r}");
    // A 5-goal G-VAE cannot train on a 3-goal set either.
    let s3 = set(3, 30, 32);
    assert!(matches!(
        Trainer::<Vae>::new(vae_cfg(3, 5), train(3, 1, 1e-3), &s3),
        Err(Error::DimensionMismatch {
            expected: 5,
            found: 3,
            ..
        })
    ));
}

#[test]
fn a_classifier_checkpoint_with_five_goals_names_n_goals_when_three_are_requested() {
    let n = 5;
    let s = set(n, 10 * n, 41);
    let mut t =
        Trainer::<LegibilityClassifier>::new(classifier_cfg(n), train(1, 1, 1e-3), &s).unwrap();
    t.train_step(&s).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("clf5.safetensors");
    t.save_checkpoint(&ck).unwrap();
    let loaded = load_trained_expecting::<LegibilityClassifier>(&ck, &classifier_cfg(n)).unwrap();
    assert_eq!(loaded.model.config().n_goals, n);
    assert_eq!(loaded.windows.n_goals, n);
    let three = ClassifierConfig {
        n_goals: 3,
        ..classifier_cfg(n)
    };
    match load_trained_expecting::<LegibilityClassifier>(&ck, &three) {
        Err(Error::CheckpointMismatch { reason, .. }) => assert!(
            reason.contains("`n_goals` (checkpoint 5, requested 3)"),
            "{reason}"
        ),
        other => panic!("expected CheckpointMismatch, got {other:?}"),
    }
}

/// log P(goal | s, τ_i) of each proposal by the candle classifier.
fn candle_scores(
    clf: &Trained<LegibilityClassifier>,
    obs: &[f64],
    proposals: &[f32],
    goal: usize,
) -> Vec<f32> {
    let n = proposals.len() / WINDOW;
    let mut o = Vec::new();
    clf.normaliser.normalise_into(obs, &mut o).unwrap();
    let od = o.len();
    let o: Vec<f32> = (0..n).flat_map(|_| o.clone()).collect();
    let o = Tensor::from_vec(o, (n, od), &Device::Cpu).unwrap();
    let a = Tensor::from_vec(proposals.to_vec(), (n, WINDOW), &Device::Cpu).unwrap();
    let lp = clf
        .model
        .log_probs(&o, &a)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    lp.iter().map(|r| r[goal]).collect()
}

#[test]
fn glmm_with_five_goals_picks_by_the_commanded_goals_column_and_refuses_goal_five() {
    let n = 5;
    let s = set(n, 10 * n, 51);
    let clf = train_classifier(n, &s).trained().unwrap();
    // The plain VAE: the proposals do not depend on the goal (same seed ⇒ same proposals), so
    // only the classifier's column can change the choice.
    let mut v = Trainer::<Vae>::new(vae_cfg(n, 0), train(5, 5, 1e-3), &s).unwrap();
    v.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
    let vae = v.trained().unwrap();
    let obs: Vec<f64> = (0..obs_dim(n)).map(|i| (i as f64 * 0.37).sin()).collect();
    let cfg = GlmmConfig {
        n_proposals: 64,
        ..Default::default()
    };
    let mut p = GlmmPolicy::new(&vae, &clf, cfg.clone()).unwrap();
    assert_eq!(p.n_goals(), n);
    let mut chosen = Vec::new();
    let mut proposals = None;
    for goal in 0..n {
        let plan = p
            .plan(&obs, goal, &mut ChaCha8Rng::seed_from_u64(9))
            .unwrap();
        let reference = candle_scores(&clf, &obs, &plan.proposals, goal);
        for (s, r) in plan.scores.iter().zip(&reference) {
            approx::assert_abs_diff_eq!(s, r, epsilon = 1e-4);
        }
        let best = (0..reference.len())
            .max_by(|&a, &b| reference[a].total_cmp(&reference[b]).then(b.cmp(&a)))
            .unwrap();
        assert_eq!(plan.chosen, best, "goal {goal}");
        match &proposals {
            None => proposals = Some(plan.proposals.clone()),
            Some(p0) => assert_eq!(p0, &plan.proposals, "plain VAE: same proposals"),
        }
        chosen.push(plan.chosen);
    }
    chosen.sort_unstable();
    chosen.dedup();
    assert!(
        chosen.len() >= 3,
        "the commanded goal changes the choice: {chosen:?}"
    );
    for goal in [n, n + 3] {
        match p.plan(&obs, goal, &mut ChaCha8Rng::seed_from_u64(0)) {
            Err(Error::InvalidInput { what, reason }) => {
                assert_eq!(what, "goal");
                assert!(
                    reason.contains(&format!("{goal} is not < n_goals {n}")),
                    "{reason}"
                );
            }
            other => panic!("expected InvalidInput, got {other:?}"),
        }
    }
    // With the G-VAE (one-hot of 5) GLMM plans for the last goal too.
    let mut g = Trainer::<Vae>::new(vae_cfg(n, n), train(6, 2, 1e-3), &s).unwrap();
    g.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
    let gvae = g.trained().unwrap();
    let mut pg = GlmmPolicy::new(&gvae, &clf, cfg).unwrap();
    let plan = pg
        .plan(&obs, n - 1, &mut ChaCha8Rng::seed_from_u64(3))
        .unwrap();
    assert_eq!(plan.actions[0].len(), ACTION_DIM);
    assert!(pg.plan(&obs, n, &mut ChaCha8Rng::seed_from_u64(3)).is_err());
    // A G-VAE with a one-hot of 5 does not pair with a 3-goal classifier of the same
    // observation width (the 5-cube demos relabelled onto 3 goals).
    let relabelled: Vec<Demo> = demos(n, 30, 10, 0.5, 0.05, 52)
        .into_iter()
        .map(|d| Demo {
            target: d.target % 3,
            ..d
        })
        .collect();
    let s3 = TrainingSet::from_demos(&relabelled, &layout(n), &windows(3)).unwrap();
    let c3 = Trainer::<LegibilityClassifier>::new(
        ClassifierConfig {
            n_goals: 3,
            ..classifier_cfg(n)
        },
        train(6, 1, 1e-3),
        &s3,
    )
    .unwrap()
    .trained()
    .unwrap();
    assert!(GlmmPolicy::new(&vae, &c3, GlmmConfig::default()).is_ok());
    match GlmmPolicy::new(&gvae, &c3, GlmmConfig::default()) {
        Err(Error::InvalidInput { reason, .. }) => assert!(
            reason.contains("G-VAE goal_dim 5 ≠ classifier n_goals 3"),
            "{reason}"
        ),
        Err(other) => panic!("expected InvalidInput, got {other:?}"),
        Ok(_) => panic!("a 5-goal G-VAE paired with a 3-goal classifier"),
    }
}

#[test]
fn the_diffusion_actor_guides_towards_any_of_five_goals_and_refuses_goal_five() {
    let n = 5;
    let s = set(n, 10 * n, 61);
    let schedule = NoiseScheduleConfig {
        steps: 20,
        ..Default::default()
    };
    let dcfg = DenoiserConfig {
        obs_dim: obs_dim(n),
        action_dim: ACTION_DIM,
        horizon: HORIZON,
        n_goals: n,
        hidden: vec![32, 32],
        time_embedding_dim: 16,
        schedule: schedule.clone(),
        p_uncond: 0.3,
        action_scaling: None,
    };
    assert_eq!(
        dcfg.goal_dim(),
        n + 1,
        "five goals and the \"no goal\" token"
    );
    let gcfg = NoiseAwareClassifierConfig {
        obs_dim: obs_dim(n),
        action_dim: ACTION_DIM,
        horizon: HORIZON,
        n_goals: n,
        hidden: vec![32, 32],
        time_embedding_dim: 16,
        schedule,
        action_scaling: None,
    };
    let mut d = Trainer::<Denoiser>::new(dcfg, train(1, 20, 2e-3), &s).unwrap();
    d.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
    let mut g = Trainer::<NoiseAwareClassifier>::new(gcfg, train(2, 20, 2e-3), &s).unwrap();
    g.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
    let clf = train_classifier(n, &s).trained().unwrap();
    let (d, g) = (d.trained().unwrap(), g.trained().unwrap());
    let obs: Vec<f64> = (0..obs_dim(n)).map(|i| (i as f64 * 0.21).cos()).collect();
    for guidance in [
        Guidance::Classifier { weight: 2.0 },
        Guidance::ClassifierFree { scale: 2.0 },
    ] {
        for n_samples in [1, 4] {
            let mut p = DiffusionPolicy::new(
                &d,
                Some(&g),
                Some(&clf),
                DiffusionPolicyConfig {
                    guidance: guidance.clone(),
                    n_samples,
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(p.n_goals(), n);
            for goal in [0, n - 1] {
                let plan = p
                    .plan(&obs, goal, &mut ChaCha8Rng::seed_from_u64(7))
                    .unwrap();
                assert_eq!(plan.actions.len(), 1);
                assert_eq!(plan.actions[0].len(), ACTION_DIM);
                assert!(plan.samples.iter().all(|x| x.is_finite()), "{guidance:?}");
                assert_eq!(plan.scores.len(), if n_samples > 1 { n_samples } else { 0 });
            }
            // The guided samples depend on the goal (same noise, different goal).
            let a = p
                .sample(&obs, 0, 2, &mut ChaCha8Rng::seed_from_u64(5))
                .unwrap();
            let b = p
                .sample(&obs, n - 1, 2, &mut ChaCha8Rng::seed_from_u64(5))
                .unwrap();
            assert_ne!(a, b, "{guidance:?}");
            match p.plan(&obs, n, &mut ChaCha8Rng::seed_from_u64(7)) {
                Err(Error::InvalidInput { what, reason }) => {
                    assert_eq!(what, "goal");
                    assert!(reason.contains("5 is not < n_goals 5"), "{reason}");
                }
                other => panic!("{guidance:?}: expected InvalidInput, got {other:?}"),
            }
        }
    }
}
