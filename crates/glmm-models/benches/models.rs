//! glmm-models benches (issue 5): `vae_train_step` (one Adam step of the BC-VAE with GMM prior,
//! batch 100, 29-d observation, 10 × 4 action window), `glmm_step_64` (prior once + 64 latent
//! samples + 64 decodes + 64 classifications + ranking) and `classifier_forward_64`, plus their
//! opt-in bf16 variants `glmm_step_64_bf16` and `classifier_forward_64_bf16`
//! (`InferencePrecision::Bf16`: Intel AMX where usable; the backend is printed first).
//!
//! Run: `cargo bench --bench models` (main sets `RAYON_NUM_THREADS=1` before any candle call if
//! it is unset; candle's default thread pools are 3–4× slower on this 2-core machine).

use std::hint::black_box;

use criterion::{Criterion, Throughput};
use glmm_models::bf16::Bf16Mlp;
use glmm_models::mlp::HostMlp;
use glmm_models::{
    ClassifierConfig, Demo, GlmmConfig, GlmmPolicy, InferencePrecision, LegibilityClassifier,
    ObsLayout, TrainConfig, Trainer, TrainingSet, Vae, VaeConfig, VaePolicy, VaePolicyConfig,
    WindowConfig,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OBS_DIM: usize = 29;

/// 40 seeded random-walk demos of 150 steps in a 29-d observation space.
fn training_set() -> TrainingSet {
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
    TrainingSet::from_demos(&demos, &layout, &WindowConfig::default()).expect("training set")
}

fn benches(c: &mut Criterion) {
    let set = training_set();
    let train = TrainConfig {
        ..Default::default()
    };

    let mut vae = Trainer::<Vae>::new(VaeConfig::default(), train.clone(), &set).expect("vae");
    let mut g = c.benchmark_group("models");
    g.throughput(Throughput::Elements(1));
    g.bench_function("vae_train_step", |b| {
        b.iter(|| black_box(vae.train_step(&set).expect("step")))
    });
    g.finish();

    let mut clf = Trainer::<LegibilityClassifier>::new(ClassifierConfig::default(), train, &set)
        .expect("clf");
    c.bench_function("classifier_train_step", |b| {
        b.iter(|| black_box(clf.train_step(&set).expect("step")))
    });

    let vae_t = vae.trained().expect("vae snapshot");
    let clf_t = clf.trained().expect("clf snapshot");
    let mut glmm = GlmmPolicy::new(&vae_t, &clf_t, GlmmConfig::default()).expect("glmm");
    let obs: Vec<f64> = (0..OBS_DIM).map(|i| (i as f64 * 0.3).sin() * 0.5).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    c.bench_function("glmm_step_64", |b| {
        b.iter(|| black_box(glmm.plan(&obs, 1, &mut rng).expect("plan")))
    });

    let mut glmm_bf16 = GlmmPolicy::new(
        &vae_t,
        &clf_t,
        GlmmConfig {
            precision: InferencePrecision::Bf16,
            ..Default::default()
        },
    )
    .expect("glmm bf16");
    println!(
        "bf16 backend: {}",
        glmm_bf16.bf16_backend().expect("bf16 policy")
    );
    c.bench_function("glmm_step_64_bf16", |b| {
        b.iter(|| black_box(glmm_bf16.plan(&obs, 1, &mut rng).expect("plan")))
    });

    let host = clf_t.model.host().expect("host classifier");
    let rows: Vec<f32> = (0..64 * (OBS_DIM + 40))
        .map(|i| ((i as f32) * 0.01).sin())
        .collect();
    c.bench_function("classifier_forward_64", |b| {
        b.iter(|| black_box(host.log_probs(&rows, 64)))
    });
    // Logits only (the f32 bench above adds a 64 × 2 log-softmax, well under a microsecond).
    let n_hidden = clf_t.model.config().hidden.len();
    let clf_mlp = HostMlp::from_params(clf_t.model.params(), "classifier", n_hidden).expect("mlp");
    let clf_bf16 = Bf16Mlp::new(&clf_mlp);
    c.bench_function("classifier_forward_64_bf16", |b| {
        b.iter(|| black_box(clf_bf16.forward(&rows, 64)))
    });

    let mut vae_policy = VaePolicy::new(&vae_t, VaePolicyConfig::default()).expect("vae policy");
    c.bench_function("vae_policy_sample_1", |b| {
        b.iter(|| black_box(vae_policy.sample_window(&obs, 0, &mut rng).expect("sample")))
    });
}

fn main() {
    // SAFETY: first statement of main, no other thread exists yet.
    unsafe { glmm_models::set_single_compute_thread() };
    // No plots: plotters cannot find a font on this machine (criterion panics with FontUnavailable).
    let mut c = Criterion::default().without_plots().configure_from_args();
    benches(&mut c);
    c.final_summary();
}
