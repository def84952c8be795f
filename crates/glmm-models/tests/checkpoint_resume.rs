//! Checkpoints: round trip, bit-identical resume, best-checkpoint hook, typed mismatch errors,
//! and same seed ⇒ same losses and policy outputs.

mod common;
use common::*;
use glmm_models::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn set() -> TrainingSet {
    TrainingSet::from_demos(&bimodal_demos(10, 12, 0.7, 3), &layout(), &windows()).unwrap()
}

fn weights<M: TrainableModel>(m: &M) -> Vec<HostTensor> {
    m.params().to_host().unwrap()
}

fn glmm_actions(vae: &Trained<Vae>, clf: &Trained<LegibilityClassifier>) -> Vec<Vec<f64>> {
    let mut p = GlmmPolicy::new(
        vae,
        clf,
        GlmmConfig {
            n_proposals: 16,
            ..Default::default()
        },
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    (0..5)
        .map(|i| {
            p.act(&[0.1 * i as f64, -0.2, 0.3], i % 2, &mut rng)
                .unwrap()
        })
        .collect()
}

#[test]
fn checkpoint_round_trip_preserves_weights_and_policy_outputs() {
    let s = set();
    let dir = tempfile::tempdir().unwrap();
    let mut v = Trainer::<Vae>::new(small_vae(2), quick_train(1, 3), &s).unwrap();
    v.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
    let mut c =
        Trainer::<LegibilityClassifier>::new(small_classifier(), quick_train(2, 3), &s).unwrap();
    c.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
    let (vp, cp) = (
        dir.path().join("vae.safetensors"),
        dir.path().join("clf.safetensors"),
    );
    v.save_checkpoint(&vp).unwrap();
    c.save_checkpoint(&cp).unwrap();
    let v2 = load_trained::<Vae>(&vp).unwrap();
    let c2 = load_trained_expecting::<LegibilityClassifier>(&cp, &small_classifier()).unwrap();
    assert_eq!(weights(&v2.model), weights(v.model()));
    assert_eq!(weights(&c2.model), weights(c.model()));
    assert_eq!(&v2.normaliser, s.normaliser());
    assert_eq!(v2.windows, windows());
    let before = glmm_actions(&v.trained().unwrap(), &c.trained().unwrap());
    assert_eq!(glmm_actions(&v2, &c2), before);
    // No temp files are left behind by the atomic writes.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

#[test]
fn resume_continues_bit_identically_to_an_uninterrupted_run() {
    let s = set();
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("latest.safetensors");
    // Uninterrupted: 6 epochs.
    let mut full = Trainer::<Vae>::new(small_vae(0), quick_train(8, 6), &s).unwrap();
    let full_report = full
        .fit(&s, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    // Interrupted after epoch 2 (n_epochs = 2 run that checkpoints at its end), then resumed.
    let mut first = Trainer::<Vae>::new(small_vae(0), quick_train(8, 2), &s).unwrap();
    let opts = FitOptions {
        checkpoint_path: Some(ck.clone()),
        checkpoint_every: 1,
        ..Default::default()
    };
    first.fit(&s, &opts, &mut (), no_eval).unwrap();
    drop(first);
    let fresh = Trainer::<Vae>::resume_or_new(
        &dir.path().join("absent"),
        small_vae(0),
        quick_train(8, 6),
        &s,
    )
    .unwrap();
    assert_eq!(fresh.epoch(), 0);
    let mut resumed =
        Trainer::<Vae>::resume_or_new(&ck, small_vae(0), quick_train(8, 6), &s).unwrap();
    assert_eq!(resumed.epoch(), 2);
    let resumed_report = resumed
        .fit(&s, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    assert_eq!(resumed_report.history, full_report.history);
    assert_eq!(weights(resumed.model()), weights(full.model()));
    assert_eq!(resumed.optimizer(), full.optimizer());
    assert_eq!(resumed.state(), full.state());
}

#[test]
fn eval_hook_keeps_the_best_checkpoint() {
    let s = set();
    let dir = tempfile::tempdir().unwrap();
    let best = dir.path().join("best.safetensors");
    let scores = [0.1, 0.5, 0.3, 0.5];
    let mut snapshots = Vec::new();
    let mut t =
        Trainer::<LegibilityClassifier>::new(small_classifier(), quick_train(4, 4), &s).unwrap();
    let opts = FitOptions {
        eval_every: 1,
        best_path: Some(best.clone()),
        ..Default::default()
    };
    let report = t
        .fit(&s, &opts, &mut (), |ctx| {
            snapshots.push(weights(&ctx.trained()?.model));
            Ok::<_, Error>(Some(scores[ctx.record.epoch - 1]))
        })
        .unwrap();
    let b = report.best.unwrap();
    assert_eq!(
        (b.epoch, b.score),
        (2, 0.5),
        "ties keep the earlier checkpoint"
    );
    assert_eq!(report.history[2].eval_score, Some(0.3));
    let loaded = load_trained::<LegibilityClassifier>(&best).unwrap();
    assert_eq!(weights(&loaded.model), snapshots[1]);
    assert_ne!(snapshots[1], snapshots[3]);
    // A hook error is reported as such.
    let mut t =
        Trainer::<LegibilityClassifier>::new(small_classifier(), quick_train(4, 2), &s).unwrap();
    let e = t
        .fit(&s, &opts, &mut (), |_| {
            Err::<Option<f64>, _>("sim exploded")
        })
        .unwrap_err();
    assert!(
        matches!(e, Error::Hook(ref m) if m.to_string().contains("sim exploded")),
        "{e}"
    );
}

#[test]
fn mismatching_checkpoints_and_layouts_are_typed_errors() {
    let s = set();
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("vae.safetensors");
    let mut t = Trainer::<Vae>::new(small_vae(0), quick_train(1, 1), &s).unwrap();
    t.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
    t.save_checkpoint(&ck).unwrap();
    // Wrong model kind.
    assert!(matches!(
        load_trained::<LegibilityClassifier>(&ck),
        Err(Error::CheckpointMismatch { .. })
    ));
    // Different config (latent width → different shapes).
    let other = VaeConfig {
        latent_dim: 3,
        ..small_vae(0)
    };
    assert!(matches!(
        load_trained_expecting::<Vae>(&ck, &other),
        Err(Error::CheckpointMismatch { .. })
    ));
    assert!(matches!(
        Trainer::<Vae>::resume(&ck, other, quick_train(1, 2), &s),
        Err(Error::CheckpointMismatch { .. })
    ));
    // Different training config.
    let lr = TrainConfig {
        adam: AdamConfig {
            lr: 5e-4,
            ..Default::default()
        },
        ..quick_train(1, 2)
    };
    assert!(matches!(
        Trainer::<Vae>::resume(&ck, small_vae(0), lr, &s),
        Err(Error::CheckpointMismatch { .. })
    ));
    // Dataset with another observation layout.
    let other_layout = ObsLayout::new([("pos", 2), ("speed", 1)]).unwrap();
    let s2 =
        TrainingSet::from_demos(&bimodal_demos(10, 12, 0.7, 3), &other_layout, &windows()).unwrap();
    assert!(matches!(
        Trainer::<Vae>::resume(&ck, small_vae(0), quick_train(1, 2), &s2),
        Err(Error::LayoutMismatch { .. })
    ));
    assert!(matches!(
        t.run_epoch(&s2),
        Err(Error::LayoutMismatch { .. })
    ));
    // A model whose dimensions do not fit the data.
    let wide = VaeConfig {
        obs_dim: 4,
        ..small_vae(0)
    };
    assert!(matches!(
        Trainer::<Vae>::new(wide, quick_train(1, 1), &s),
        Err(Error::DimensionMismatch { .. })
    ));
    // Garbage and missing files.
    let junk = dir.path().join("junk.safetensors");
    std::fs::write(&junk, b"not a checkpoint").unwrap();
    assert!(matches!(
        load_trained::<Vae>(&junk),
        Err(Error::MalformedCheckpoint { .. })
    ));
    assert!(matches!(
        load_trained::<Vae>(&dir.path().join("missing")),
        Err(Error::Io { .. })
    ));
}

#[test]
fn same_seed_gives_same_losses_and_policy_outputs() {
    let s = set();
    let run = |seed| {
        let mut v = Trainer::<Vae>::new(small_vae(0), quick_train(seed, 3), &s).unwrap();
        let h = v
            .fit(&s, &FitOptions::default(), &mut (), no_eval)
            .unwrap()
            .history;
        let mut c =
            Trainer::<LegibilityClassifier>::new(small_classifier(), quick_train(seed, 3), &s)
                .unwrap();
        c.fit(&s, &FitOptions::default(), &mut (), no_eval).unwrap();
        let a = glmm_actions(&v.trained().unwrap(), &c.trained().unwrap());
        let mut vp =
            VaePolicy::new(&v.trained().unwrap(), VaePolicyConfig { action_horizon: 2 }).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let b: Vec<Vec<f64>> = (0..4)
            .map(|_| vp.act(&[0.0, 0.1, 0.2], 0, &mut rng).unwrap())
            .collect();
        (h, a, b)
    };
    let (h1, a1, b1) = run(17);
    let (h2, a2, b2) = run(17);
    assert_eq!(h1, h2);
    assert_eq!(a1, a2);
    assert_eq!(b1, b2);
    let (h3, a3, _) = run(18);
    assert_ne!(h1, h3);
    assert_ne!(a1, a3);
}

/// The EMA of the weights (`TrainConfig::ema`): it follows the documented recurrence step by
/// step, it is what evaluation, `trained()` and `load_trained` return, and a resumed run continues
/// it bit-identically.
#[test]
fn ema_follows_its_recurrence_is_deployed_and_resumes_bit_identically() {
    let s = set();
    let ema = EmaConfig {
        max_decay: 0.9,
        ..EmaConfig::default()
    };
    let train = |n| TrainConfig {
        ema: Some(ema.clone()),
        ..quick_train(5, n)
    };
    // Step by step: the average against the recurrence computed here from the weights.
    let mut t = Trainer::<Vae>::new(small_vae(0), train(3), &s).unwrap();
    let mut expected = weights(t.model());
    for n in 0..12u64 {
        t.train_step(&s).unwrap();
        let d = ema.decay(n);
        for (e, (_, _, p)) in expected.iter_mut().zip(weights(t.model())) {
            for (ev, pv) in e.2.iter_mut().zip(&p) {
                *ev = (d * *ev as f64 + (1.0 - d) * *pv as f64) as f32;
            }
        }
        assert_eq!(weights(t.ema_model().unwrap()), expected, "step {n}");
    }
    // The average moved away from the weights (decay > 0 after step 1) and is what is deployed.
    assert_ne!(weights(t.ema_model().unwrap()), weights(t.model()));
    assert_eq!(weights(&t.trained().unwrap().model), expected);

    // Evaluation sees the average; checkpoints carry it; load_trained returns it; resume continues it.
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("ema.safetensors");
    let mut full = Trainer::<Vae>::new(small_vae(0), train(4), &s).unwrap();
    let mut seen = Vec::new();
    let opts = FitOptions {
        eval_every: 1,
        ..Default::default()
    };
    full.fit(&s, &opts, &mut (), |ctx| {
        seen.push(weights(&ctx.trained()?.model));
        Ok::<_, Error>(None)
    })
    .unwrap();
    assert_eq!(seen.last().unwrap(), &weights(full.ema_model().unwrap()));
    let mut first = Trainer::<Vae>::new(small_vae(0), train(2), &s).unwrap();
    let opts = FitOptions {
        checkpoint_path: Some(ck.clone()),
        ..Default::default()
    };
    first.fit(&s, &opts, &mut (), no_eval).unwrap();
    let loaded = load_trained::<Vae>(&ck).unwrap();
    assert_eq!(weights(&loaded.model), weights(first.ema_model().unwrap()));
    assert_ne!(weights(&loaded.model), weights(first.model()));
    assert_eq!(
        seen[1],
        weights(&loaded.model),
        "epoch 2's evaluation saw the average"
    );
    let mut resumed = Trainer::<Vae>::resume(&ck, small_vae(0), train(4), &s).unwrap();
    resumed
        .fit(&s, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    assert_eq!(weights(resumed.model()), weights(full.model()));
    assert_eq!(
        weights(resumed.ema_model().unwrap()),
        weights(full.ema_model().unwrap())
    );
    // The EMA setting is part of the resume key, and its absence keeps the JSON as it was.
    let plain = quick_train(5, 4);
    let err = Trainer::<Vae>::resume(&ck, small_vae(0), plain.clone(), &s).unwrap_err();
    assert!(err.to_string().contains("training config differs"), "{err}");
    assert!(!serde_json::to_string(&plain).unwrap().contains("ema"));
    assert!(
        Trainer::<Vae>::new(small_vae(0), plain, &s)
            .unwrap()
            .ema_model()
            .is_none()
    );
}
