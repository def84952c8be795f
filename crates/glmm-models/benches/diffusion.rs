//! Diffusion actor benches (issue 15), paper-sized networks (hidden 300, 400), 29-d observation,
//! 10 × 4 action window, K = 100:
//!
//! * `diffusion_train_step` — one Adam step of the denoiser, batch 100 (hand-written ε-MSE
//!   gradient); `diffusion_train_step_ema_scaled` — the same as the study trains it, with the
//!   EMA update of the weights and min–max action scaling; `noise_aware_classifier_train_step` —
//!   the same for the guidance classifier;
//! * `diffusion_act/*` — one planning step with DDIM 10 steps: `unguided_1` (N = 1),
//!   `cfg_1` (classifier-free, two denoiser passes per step), `cg_1` (classifier guidance, the
//!   classifier's forward and input gradient included), `best_of_64` (64 unguided samples scored
//!   by the legibility classifier).
//!
//! The U-Net (issue 31; diffusion_policy's `ConditionalUnet1D`, To = 2, H = 16, K = 20, kernel
//! 5, 8 groups, FiLM with scale — the shapes of `docs/scripts/unet_peer_bench.py`, the PyTorch
//! peer), at the default widths `[32, 64]` (E 32) and at `[32, 64, 128]` (E 32):
//!
//! * `unet_train_step/{widths}` — one Adam step, batch 100, with the EMA update and min–max
//!   action scaling (as the study trains it); `unet_classifier_train_step/{widths}` — the
//!   noise-aware U-Net classifier's;
//! * `unet_act/{widths}/{unguided_1, cg_1, cfg_1}` — one planning step (DDIM 10, N = 1), CG with
//!   the U-Net classifier's forward and input gradient at every step.
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench -p glmm-models --bench diffusion` (untrained weights:
//! the cost does not depend on them).

use std::hint::black_box;

use criterion::{Criterion, Throughput};
use glmm_models::{
    ActionScaling, ClassifierConfig, Demo, Denoiser, DenoiserConfig, DiffusionPolicy,
    DiffusionPolicyConfig, EmaConfig, Guidance, LegibilityClassifier, NoiseAwareClassifier,
    NoiseAwareClassifierConfig, NoiseScheduleConfig, ObsLayout, TrainConfig, Trainer, TrainingSet,
    UnetClassifierConfig, UnetConfig, UnetDenoiser, UnetDenoiserConfig, UnetNoiseAwareClassifier,
    WindowConfig,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OBS_DIM: usize = 29;

/// 40 seeded random demos of 150 steps in a 29-d observation space (as the models bench).
fn training_set() -> TrainingSet {
    training_set_with(&WindowConfig::default())
}

fn training_set_with(windows: &WindowConfig) -> TrainingSet {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let demos: Vec<Demo> = (0..40)
        .map(|i| Demo {
            obs: (0..150 * OBS_DIM)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            actions: (0..150 * 4).map(|_| rng.random_range(-1.0..1.0)).collect(),
            target: i % 2,
        })
        .collect();
    let layout = ObsLayout::new((0..OBS_DIM).map(|i| (format!("obs{i}"), 1))).expect("layout");
    TrainingSet::from_demos(&demos, &layout, windows).expect("training set")
}

fn unet_benches(c: &mut Criterion) {
    let set = training_set_with(&WindowConfig {
        horizon: 16,
        obs_horizon: 2,
        ..Default::default()
    });
    let scaling = ActionScaling::fit(&set).expect("scaling");
    let schedule = NoiseScheduleConfig {
        steps: 20,
        ..Default::default()
    };
    let train = TrainConfig {
        ema: Some(EmaConfig::default()),
        ..TrainConfig::default()
    };
    let obs: Vec<f64> = (0..OBS_DIM).map(|i| (i as f64 * 0.3).sin() * 0.5).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (label, dims) in [("32-64", vec![32, 64]), ("32-64-128", vec![32, 64, 128])] {
        let net = UnetConfig {
            down_dims: dims,
            ..UnetConfig::default()
        };
        let dcfg = UnetDenoiserConfig {
            net: net.clone(),
            schedule: schedule.clone(),
            action_scaling: Some(scaling.clone()),
            ..UnetDenoiserConfig::default()
        };
        let gcfg = UnetClassifierConfig {
            net,
            schedule: schedule.clone(),
            action_scaling: Some(scaling.clone()),
            ..UnetClassifierConfig::default()
        };
        let mut den = Trainer::<UnetDenoiser>::new(dcfg, train.clone(), &set).expect("unet");
        let mut guide =
            Trainer::<UnetNoiseAwareClassifier>::new(gcfg, train.clone(), &set).expect("guide");
        let mut g = c.benchmark_group("unet_train_step");
        g.throughput(Throughput::Elements(1));
        g.bench_function(label, |b| {
            b.iter(|| black_box(den.train_step(&set).expect("step")))
        });
        g.finish();
        let mut g = c.benchmark_group("unet_classifier_train_step");
        g.throughput(Throughput::Elements(1));
        g.bench_function(label, |b| {
            b.iter(|| black_box(guide.train_step(&set).expect("step")))
        });
        g.finish();
        let (d, gd) = (den.trained().expect("d"), guide.trained().expect("g"));
        let mut g = c.benchmark_group("unet_act");
        g.throughput(Throughput::Elements(1));
        for (name, guidance) in [
            ("unguided_1", Guidance::None),
            ("cg_1", Guidance::Classifier { weight: 1.0 }),
            ("cfg_1", Guidance::ClassifierFree { scale: 2.0 }),
        ] {
            let mut p = DiffusionPolicy::new(
                &d,
                Some(&gd),
                None,
                DiffusionPolicyConfig {
                    guidance,
                    action_horizon: 8,
                    ..Default::default()
                },
            )
            .expect("policy");
            g.bench_function(format!("{label}/{name}"), |b| {
                b.iter(|| black_box(p.plan(&obs, 1, &mut rng).expect("plan")))
            });
        }
        g.finish();
    }
}

fn benches(c: &mut Criterion) {
    let set = training_set();
    let train = TrainConfig::default();
    let mut den =
        Trainer::<Denoiser>::new(DenoiserConfig::default(), train.clone(), &set).expect("denoiser");
    let mut g = c.benchmark_group("diffusion");
    g.throughput(Throughput::Elements(1));
    g.bench_function("diffusion_train_step", |b| {
        b.iter(|| black_box(den.train_step(&set).expect("step")))
    });
    let deployed = DenoiserConfig {
        action_scaling: Some(ActionScaling::fit(&set).expect("scaling")),
        ..DenoiserConfig::default()
    };
    let with_ema = TrainConfig {
        ema: Some(EmaConfig::default()),
        ..train.clone()
    };
    let mut den_ema = Trainer::<Denoiser>::new(deployed, with_ema, &set).expect("denoiser");
    g.bench_function("diffusion_train_step_ema_scaled", |b| {
        b.iter(|| black_box(den_ema.train_step(&set).expect("step")))
    });
    let mut guide = Trainer::<NoiseAwareClassifier>::new(
        NoiseAwareClassifierConfig::default(),
        train.clone(),
        &set,
    )
    .expect("guide");
    g.bench_function("noise_aware_classifier_train_step", |b| {
        b.iter(|| black_box(guide.train_step(&set).expect("step")))
    });
    g.finish();

    let clf = Trainer::<LegibilityClassifier>::new(ClassifierConfig::default(), train, &set)
        .expect("clf");
    let (d, gd, cl) = (
        den.trained().expect("d"),
        guide.trained().expect("g"),
        clf.trained().expect("c"),
    );
    let obs: Vec<f64> = (0..OBS_DIM).map(|i| (i as f64 * 0.3).sin() * 0.5).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut g = c.benchmark_group("diffusion_act");
    for (name, guidance, n) in [
        ("unguided_1", Guidance::None, 1),
        ("cfg_1", Guidance::ClassifierFree { scale: 2.0 }, 1),
        ("cg_1", Guidance::Classifier { weight: 2.0 }, 1),
        ("best_of_64", Guidance::None, 64),
    ] {
        let mut p = DiffusionPolicy::new(
            &d,
            Some(&gd),
            Some(&cl),
            DiffusionPolicyConfig {
                guidance,
                n_samples: n,
                ..Default::default()
            },
        )
        .expect("policy");
        g.bench_function(name, |b| {
            b.iter(|| black_box(p.plan(&obs, 1, &mut rng).expect("plan")))
        });
    }
    g.finish();
}

fn main() {
    // SAFETY: first statement of main, no other thread exists yet.
    unsafe { glmm_models::set_single_compute_thread() };
    let mut c = Criterion::default().without_plots().configure_from_args();
    benches(&mut c);
    unet_benches(&mut c);
    c.final_summary();
}
