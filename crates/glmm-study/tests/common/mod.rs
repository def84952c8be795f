//! What the integration tests share: the tiny budget, reading a summary, the compute-thread check.
#![allow(dead_code)] // each test binary uses a part

use std::path::Path;

use glmm_models::TrainConfig;
use glmm_study::{ModelTraining, Profile, SelectionConfig, StudyConfig};

/// Fails with the reason unless candle runs one compute thread (`RAYON_NUM_THREADS=1`, as the
/// README's test command and `.ci/run` set it). Without it the tiny studies are 3–4× slower on
/// 2 cores. The tests do not set the variable themselves: `std::env::set_var` while the test
/// harness runs other threads would be unsound (see `glmm_models::set_single_compute_thread`).
pub(crate) fn require_one_compute_thread() {
    let var = std::env::var("RAYON_NUM_THREADS");
    assert!(
        var.as_deref() == Ok("1"),
        "RAYON_NUM_THREADS is {var:?}, not 1: run the glmm-study tests with RAYON_NUM_THREADS=1 \
         (the README's test command: `RAYON_NUM_THREADS=1 cargo test --locked --workspace \
         --release`); candle would run one thread per core and the tests 3-4x slower"
    );
}

/// The default profile on a budget of seconds: 4 demos, 2 epochs × 5 steps per model, an
/// evaluation of 2 rollouts after every epoch, 4 test rollouts of 40 steps.
pub(crate) fn tiny(out: &Path) -> StudyConfig {
    let d = StudyConfig::for_profile(Profile::Default);
    let budget = ModelTraining {
        train: TrainConfig {
            n_epochs: 2,
            steps_per_epoch: 5,
            batch_size: 32,
            ..d.vae.train.clone()
        },
        selection: SelectionConfig {
            eval_every_epochs: 1,
            eval_rollouts: 2,
        },
    };
    StudyConfig {
        n_demos: 4,
        vae: budget.clone(),
        gvae: budget.clone(),
        classifier: budget,
        n_rollouts: 4,
        horizon: 40,
        n_proposals: 8,
        nth_best: 2,
        ood_drop_fraction: 0.25,
        out_dir: out.to_path_buf(),
        quiet: true,
        ..d
    }
}

/// Runs [`tiny`] into `dir/a` and `tiny` changed by `extend` into `dir/b`, and checks what adding
/// algorithms or models must not change: every training record and algorithm row of the first
/// run is in the second, unchanged. Returns both summaries ([`summary_json`]) and `dir/b`.
pub(crate) fn tiny_and_extended(
    dir: &Path,
    extend: impl FnOnce(&mut StudyConfig),
) -> (serde_json::Value, serde_json::Value, std::path::PathBuf) {
    let (a, b) = (dir.join("a"), dir.join("b"));
    glmm_study::run(&tiny(&a)).unwrap();
    let mut cb = tiny(&b);
    extend(&mut cb);
    glmm_study::run(&cb).unwrap();
    let (va, vb) = (summary_json(&a), summary_json(&b));
    let ta = va["training"].as_array().unwrap();
    assert_eq!(vb["training"].as_array().unwrap()[..ta.len()], ta[..]);
    let rb = vb["algorithms"].as_object().unwrap();
    for (name, row) in va["algorithms"].as_object().unwrap() {
        assert_eq!(&rb[name], row, "{name}");
    }
    (va, vb, b)
}

/// The rollouts of algorithm `name` in `dir/rollouts.json`.
pub(crate) fn rollouts_of(dir: &Path, name: &str) -> serde_json::Value {
    let all: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("rollouts.json")).unwrap()).unwrap();
    all.as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("{name} missing from rollouts.json"))["rollouts"]
        .clone()
}

/// `dir/summary.json` with the output folder (the only config field allowed to differ between
/// two runs) nulled.
pub(crate) fn summary_json(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    v["config"]["out_dir"] = serde_json::Value::Null;
    v
}

/// Every file under `dir` (relative path → bytes).
pub(crate) fn files(dir: &Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    fn walk(
        root: &Path,
        dir: &Path,
        out: &mut std::collections::BTreeMap<std::path::PathBuf, Vec<u8>>,
    ) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The diffusion actor on a budget of seconds: 2 epochs × 5 steps for each network (the
/// denoiser evaluated after each epoch on 2 rollouts), w ∈ {0, 2}, γ = 1, best-of-4.
pub(crate) fn tiny_diffusion() -> glmm_study::DiffusionStudyConfig {
    let d = glmm_study::DiffusionStudyConfig::default();
    let budget = |m: &ModelTraining, eval_every_epochs| {
        let mut m = m.clone();
        m.train.n_epochs = 2;
        m.train.steps_per_epoch = 5;
        m.train.batch_size = 32;
        m.selection.eval_every_epochs = eval_every_epochs;
        m.selection.eval_rollouts = 2;
        m
    };
    glmm_study::DiffusionStudyConfig {
        denoiser_training: budget(&d.denoiser_training, 1),
        noise_aware_classifier_training: budget(&d.noise_aware_classifier_training, 0),
        classifier_weights: vec![0.0, 2.0],
        free_scales: vec![1.0],
        best_of_n: 4,
        ..d
    }
}

/// [`tiny_diffusion`] with a U-Net of widths [8, 16], kernel 3, 4 groups, a step embedding of 8
/// (T_o = 2, H = 16, T_a = 8: the defaults).
pub(crate) fn tiny_unet() -> glmm_study::DiffusionStudyConfig {
    let net = glmm_models::UnetConfig {
        down_dims: vec![8, 16],
        kernel_size: 3,
        n_groups: 4,
        step_embed_dim: 8,
        cond_predict_scale: true,
    };
    let u = glmm_study::UnetActorConfig::default();
    glmm_study::DiffusionStudyConfig {
        unet: Some(glmm_study::UnetActorConfig {
            denoiser: glmm_models::UnetDenoiserConfig {
                net: net.clone(),
                ..u.denoiser
            },
            noise_aware_classifier: glmm_models::UnetClassifierConfig {
                net,
                ..u.noise_aware_classifier
            },
            action_horizon: u.action_horizon,
        }),
        ..tiny_diffusion()
    }
}
