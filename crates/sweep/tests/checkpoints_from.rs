//! `sweep run --checkpoints-from`: a sweep whose runs differ from another sweep's finished runs
//! only in what the test rollouts roll out (here: the diffusion actor's guidance and best-of-N)
//! takes their trained models instead of training again; each such run records the copy in
//! `checkpoints_from.json` (exported with its records) and its training records say it resumed
//! at the last epoch; a run with no such source (another seed) trains.

mod common;

use std::path::Path;

use common::{stdout, sweep, tiny_glmm};
use glmm_study::{DiffusionStudyConfig, StudyConfig};

/// The tiny GLMM base with the MLP diffusion actor on 2 epochs × 5 steps, rolled out unguided
/// only.
fn base() -> StudyConfig {
    let mut d = DiffusionStudyConfig::default();
    for m in [
        &mut d.denoiser_training,
        &mut d.noise_aware_classifier_training,
    ] {
        m.train.n_epochs = 2;
        m.train.steps_per_epoch = 5;
        m.train.batch_size = 32;
        m.selection.eval_rollouts = 2;
    }
    d.denoiser_training.selection.eval_every_epochs = 1;
    d.noise_aware_classifier_training
        .selection
        .eval_every_epochs = 0;
    d.classifier_weights.clear();
    d.free_scales.clear();
    d.best_of_n = 0;
    StudyConfig {
        diffusion: Some(d),
        ..tiny_glmm()
    }
}

fn training(run: &Path) -> Vec<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    v["training"].as_array().unwrap().clone()
}

#[test]
fn runs_that_differ_only_in_their_rollouts_take_the_trained_models() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(
        dir.join("base.json"),
        serde_json::to_string_pretty(&base()).unwrap(),
    )
    .unwrap();
    std::fs::write(
        dir.join("a.toml"),
        "study = \"glmm\"\nbase = \"base.json\"\nseeds = [0]\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("b.toml"),
        "study = \"glmm\"\nbase = \"base.json\"\nseeds = [0, 1]\nlist = [\n  { \"diffusion.classifier_weights\" = [2.0], \"diffusion.best_of_n\" = 4 },\n]\n",
    )
    .unwrap();
    let (a, b) = (dir.join("a_out"), dir.join("b_out"));
    let path = |p: &Path| p.to_str().unwrap().to_string();
    sweep(
        &[
            "run",
            &path(&dir.join("a.toml")),
            "--out",
            &path(&a),
            "--quiet",
        ],
        true,
    );
    let run_b = || {
        sweep(
            &[
                "run",
                &path(&dir.join("b.toml")),
                "--out",
                &path(&b),
                "--quiet",
                "--checkpoints-from",
                &path(&a),
            ],
            true,
        )
    };
    let out = stdout(&run_b());
    assert!(
        out.contains("1 runs took their trained models from"),
        "{out}"
    );
    assert!(out.contains("2 to run"), "{out}");

    let plan = sweep::Plan::open(&b).unwrap();
    let runs = plan.runs();
    assert_eq!(runs.len(), 2);
    let (seed0, seed1) = (plan.run_dir(&runs[0]), plan.run_dir(&runs[1]));
    assert_eq!((runs[0].seed, runs[1].seed), (0, 1));
    let record: glmm_study::CheckpointsFrom = serde_json::from_slice(
        &std::fs::read(seed0.join(glmm_study::CHECKPOINTS_FROM_FILE)).unwrap(),
    )
    .unwrap();
    let a_plan = sweep::Plan::open(&a).unwrap();
    let a_run = a_plan.run_dir(&a_plan.runs()[0]);
    assert_eq!(record.from, std::fs::canonicalize(&a_run).unwrap());
    let fields: Vec<&str> = record
        .differences
        .iter()
        .map(|d| d.field.as_str())
        .collect();
    assert_eq!(
        fields,
        ["diffusion.best_of_n", "diffusion.classifier_weights"]
    );
    assert!(!seed1.join(glmm_study::CHECKPOINTS_FROM_FILE).exists());

    // Seed 0 trained nothing and has A's training records; seed 1 trained its own.
    let (t0, t1, ta) = (training(&seed0), training(&seed1), training(&a_run));
    assert_eq!(t0.len(), 5);
    for (k, (mut mine, theirs)) in t0.into_iter().zip(ta).enumerate() {
        assert_eq!(
            mine["resumed_from_epoch"].take(),
            serde_json::json!(2),
            "{k}"
        );
        assert_eq!(mine, theirs, "model {k}");
    }
    assert!(t1.iter().all(|t| t["resumed_from_epoch"].is_null()));
    let rows = |run: &Path| {
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
        v["algorithms"].as_object().unwrap().clone()
    };
    let (r0, ra) = (rows(&seed0), rows(&a_run));
    assert_eq!(r0.len(), ra.len() + 2, "CG (w=2) and best-of-4 were added");
    for (name, row) in &ra {
        assert_eq!(
            &r0[name], row,
            "{name}: the same models give the same rollouts"
        );
    }

    // The record goes with the exported records.
    let rec = dir.join("b_records");
    sweep(&["export", &path(&b), &path(&rec)], true);
    let exported = rec.join("runs").join(&runs[0].id);
    assert!(exported.join(glmm_study::CHECKPOINTS_FROM_FILE).exists());

    // Exported records hold no models: asked to take from them, the sweep says why.
    let o = sweep(
        &[
            "run",
            &path(&dir.join("b.toml")),
            "--out",
            &path(&dir.join("b2_out")),
            "--quiet",
            "--checkpoints-from",
            &path(&rec),
        ],
        false,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("fingerprint.json"), "{err}");

    // A run another process holds (running) is left alone.
    let spec = sweep::Sweep::load(&dir.join("b.toml")).unwrap();
    let b3 = sweep::Plan::create(&spec, &dir.join("b3_out")).unwrap();
    let held = b3.run_dir(&b3.runs()[0]);
    std::fs::create_dir_all(&held).unwrap();
    let _lock = sweep::Lock::try_take(&held.join("sweep.lock")).unwrap();
    assert!(b3.take_checkpoints_from(&a_plan).unwrap().is_empty());
    assert!(!held.join(glmm_study::FINGERPRINT_FILE).exists());

    // A second run of the sweep finds every run done: nothing is taken again.
    let out = stdout(&run_b());
    assert!(out.contains("0 runs took"), "{out}");
}
