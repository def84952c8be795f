//! One whole rollout of the study: GLMM (64 proposals, classifier, argmax, every step) and the
//! VAE baseline in the two-block task, for a fixed 200-step episode (`run_episode` with a
//! 200-step horizon; the briefly trained models below do not lift a cube, so every episode runs
//! to the horizon and the numbers are per 200 env + policy steps).
//!
//! `RAYON_NUM_THREADS=1 cargo bench --bench glmm`

use criterion::{Criterion, criterion_group, criterion_main};
use legible::glmm_models::{GlmmConfig, TrainConfig, WindowConfig};
use legible::glmm_sim::{TwoBlockConfig, TwoBlockEnv};
use legible::glmm_study::run_episode;
use legible::glmm_study::{ModelTraining, SelectionConfig, StudyConfig, demos};
use legible::glmm_study::{RolloutPolicy, glmm_rollout, vae_rollout};

fn rollouts(c: &mut Criterion) {
    // SAFETY: first thing in the process, before any candle call or other thread.
    unsafe { legible::glmm_models::set_single_compute_thread() };
    let tmp = tempfile::tempdir().unwrap();
    let budget = ModelTraining {
        train: TrainConfig {
            n_epochs: 1,
            steps_per_epoch: 50,
            batch_size: 100,
            ..TrainConfig::default()
        },
        selection: SelectionConfig {
            eval_every_epochs: 0,
            eval_rollouts: 0,
        },
    };
    let cfg = StudyConfig {
        n_demos: 10,
        vae: budget.clone(),
        gvae: budget.clone(),
        classifier: budget,
        out_dir: tmp.path().to_path_buf(),
        quiet: true,
        ..StudyConfig::default()
    };
    let mut resume = legible::glmm_study::Resume::open(&cfg).unwrap();
    let d = demos::obtain(&cfg, &indicatif::ProgressBar::hidden(), &mut resume).unwrap();
    let set = legible::glmm_models::TrainingSet::from_demos(
        &d.model_demos,
        &d.layout,
        &WindowConfig::default(),
    )
    .unwrap();
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let bars = legible::study_kit::progress::Bars::new(true);
    let clf_data = legible::glmm_study::classifier_holdout::classifier_data(
        false,
        &d,
        &WindowConfig::default(),
    )
    .unwrap();
    let (models, _) =
        legible::glmm_study::train_all(&cfg, &set, &clf_data, &mut resume, 1, &bars, &|_| {
            Box::new(())
        })
        .unwrap();
    let horizon = 200;

    let mut glmm = glmm_rollout(
        &models.paper.vae,
        &models.paper.classifier,
        GlmmConfig::default(),
    )
    .unwrap();
    c.bench_function("glmm_rollout_200_steps_64_proposals", |b| {
        b.iter(|| {
            run_episode(
                &mut env,
                &mut glmm as &mut dyn RolloutPolicy,
                0,
                7,
                0,
                11,
                horizon,
            )
            .unwrap()
        })
    });
    let mut vae = vae_rollout(&models.paper.vae, 1).unwrap();
    c.bench_function("vae_rollout_200_steps", |b| {
        b.iter(|| {
            run_episode(
                &mut env,
                &mut vae as &mut dyn RolloutPolicy,
                0,
                7,
                0,
                11,
                horizon,
            )
            .unwrap()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = rollouts
}
criterion_main!(benches);
