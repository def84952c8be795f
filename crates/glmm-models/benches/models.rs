//! glmm-models benches (issue 5): `vae_train_step` (one Adam step of the BC-VAE with GMM prior,
//! batch 100, 29-d observation, 10 × 4 action window), `glmm_step_64` (prior once + 64 latent
//! samples + 64 decodes + 64 classifications + ranking) and `classifier_forward_64`, plus their
//! opt-in bf16 variants `glmm_step_64_bf16` and `classifier_forward_64_bf16`
//! (`InferencePrecision::Bf16`: Intel AMX where usable; the backend is printed first).
//!
//! `vae_train_step_late/*` (issue 12): the same step on the two-block demos, on a fresh model
//! (`fresh`) and on a late-training one (`late_flushed`, the default software subnormal flush;
//! `late_ieee`, `flush_denormals: false`, plain IEEE: the old code path without the MXCSR
//! flush). The late model is the GLMM study's default-profile VAE after [`LATE_STEPS`] steps
//! (half its training) trained in plain IEEE, so that it holds and produces the subnormals the
//! flush removes (stuck first moments of dead units, tiny gradients, far mixture components);
//! it is built once (1–3 min) and cached in the bench's target directory.
//!
//! Run: `cargo bench --bench models` (main sets `RAYON_NUM_THREADS=1` before any candle call if
//! it is unset; candle's default thread pools are 3–4× slower on this 2-core machine);
//! `cargo bench -p glmm-models --bench models -- vae_train_step_late` for the late-training group.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, Throughput};
use glmm_models::{
    AdamConfig, Bf16Mlp, ClassifierConfig, Demo, GlmmConfig, GlmmPolicy, HostMlp,
    InferencePrecision, LegibilityClassifier, ObsLayout, Reconstruction, TrainConfig, Trainer,
    TrainingSet, Vae, VaeConfig, VaePolicy, VaePolicyConfig, WindowConfig,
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

/// Gradient steps of the cached late-training checkpoint.
const LATE_STEPS: u64 = 10_000;

/// 280 scripted two-block demos (seed 0), converted as the GLMM study does.
fn two_block_set() -> TrainingSet {
    let demos = demonstrator::make_demos(280, 0).expect("demos");
    let layout = ObsLayout::new(
        glmm_sim::OBS_LAYOUT
            .iter()
            .map(|(k, r)| (k.to_string(), r.len())),
    )
    .expect("layout");
    let demos: Vec<Demo> = demos
        .iter()
        .map(|d| {
            let mut obs = Vec::with_capacity(d.num_samples() * layout.dim());
            for t in 0..d.num_samples() {
                for (key, _) in &layout.fields {
                    obs.extend_from_slice(d.obs[key].row(t).expect("obs row"));
                }
            }
            Demo {
                obs,
                actions: d.actions.as_slice().to_vec(),
                target: d.target.expect("target"),
            }
        })
        .collect();
    TrainingSet::from_demos(&demos, &layout, &WindowConfig::default()).expect("training set")
}

/// The GLMM study's default-profile VAE and training config as it was when these figures were
/// first recorded (lr 1e-3, kl_weight 1e-3, summed reconstruction, batch 100). The default's KL
/// weight is 1e-2 since 2026-12-20 (issue 14's rule); the bench keeps 1e-3 so that its figures
/// stay comparable: the weight changes no arithmetic per step, only how often subnormals occur,
/// and 1e-3 provokes more of them.
fn study_vae(set: &TrainingSet, flush_denormals: bool) -> (VaeConfig, TrainConfig) {
    let vae = VaeConfig {
        obs_dim: set.obs_dim(),
        kl_weight: 1e-3,
        reconstruction: Reconstruction::SumOverElements,
        ..Default::default()
    };
    let train = TrainConfig {
        adam: AdamConfig {
            lr: 1e-3,
            ..Default::default()
        },
        n_epochs: 1_000_000,
        flush_denormals,
        ..Default::default()
    };
    (vae, train)
}

/// Copies the checkpoint `src` to `dst` with its training config's `flush_denormals` set to
/// `on` (the same state, resumable with the other setting).
fn with_flush(src: &Path, dst: &Path, on: bool) {
    let bytes = std::fs::read(src).expect("read checkpoint");
    let st = safetensors::SafeTensors::deserialize(&bytes).expect("safetensors");
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).expect("header");
    let mut info = header.metadata().clone().expect("metadata");
    let mut meta: serde_json::Value = serde_json::from_str(&info["legible"]).expect("json");
    meta["train"]["flush_denormals"] = on.into();
    info.insert("legible".into(), meta.to_string());
    let out = safetensors::serialize(st.tensors(), Some(info)).expect("serialize");
    std::fs::write(dst, out).expect("write checkpoint");
}

/// The late-training checkpoint (IEEE, no flush), built on first use.
fn late_checkpoint(set: &TrainingSet) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("glmm_models_bench");
    std::fs::create_dir_all(&dir).expect("bench dir");
    let path = dir.join(format!("vae_late_{LATE_STEPS}_ieee.safetensors"));
    let (vae, train) = study_vae(set, false);
    if Trainer::<Vae>::resume(&path, vae.clone(), train.clone(), set).is_ok() {
        return path;
    }
    println!(
        "building the late-training checkpoint ({LATE_STEPS} steps without the flush) at {}",
        path.display()
    );
    let mut t = Trainer::<Vae>::new(vae, train, set).expect("vae");
    while t.step() < LATE_STEPS {
        t.train_step(set).expect("step");
    }
    t.save_checkpoint(&path).expect("save");
    path
}

fn subnormals(t: &Trainer<Vae>) -> (usize, usize) {
    let count = |vs: &[Vec<f32>]| vs.iter().flatten().filter(|x| x.is_subnormal()).count();
    let o = t.optimizer();
    (count(o.first_moments()), count(o.second_moments()))
}

fn late_training_benches(c: &mut Criterion) {
    let set = two_block_set();
    let ieee_path = late_checkpoint(&set);
    let flushed_path = ieee_path.with_extension("flushed.safetensors");
    with_flush(&ieee_path, &flushed_path, true);
    let resume = |path: &Path, flush: bool| {
        let (vae, train) = study_vae(&set, flush);
        Trainer::<Vae>::resume(path, vae, train, &set).expect("resume")
    };
    let mut ieee = resume(&ieee_path, false);
    let mut flushed = resume(&flushed_path, true);
    let (vae, train) = study_vae(&set, true);
    let mut fresh = Trainer::<Vae>::new(vae, train, &set).expect("fresh vae");
    let n_params: usize = ieee.optimizer().first_moments().iter().map(Vec::len).sum();
    let (m, v) = subnormals(&ieee);
    println!(
        "late checkpoint: step {}, {m} of {n_params} first moments and {v} second moments subnormal",
        ieee.step()
    );
    let mut g = c.benchmark_group("vae_train_step_late");
    g.throughput(Throughput::Elements(1));
    g.bench_function("fresh", |b| {
        b.iter(|| black_box(fresh.train_step(&set).expect("step")))
    });
    g.bench_function("late_ieee", |b| {
        b.iter(|| black_box(ieee.train_step(&set).expect("step")))
    });
    g.bench_function("late_flushed", |b| {
        b.iter(|| black_box(flushed.train_step(&set).expect("step")))
    });
    g.finish();
    let (m, v) = subnormals(&ieee);
    let (mf, vf) = subnormals(&flushed);
    println!(
        "after the benches: IEEE run {m} / {v} subnormal moments (first / second), flushed run \
         {mf} / {vf}"
    );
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
    late_training_benches(&mut c);
    c.final_summary();
}
