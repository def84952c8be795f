//! Resuming into an output folder (`glmm_study::Resume`): a run refuses a folder produced with
//! anything else, before changing it (one test per field group, each asserting that the typed
//! error names the field); an unchanged configuration resumes to the same result; and a run
//! killed part-way through an evaluation period, twice, resumes to the files of an
//! uninterrupted run, bit for bit.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{files, require_one_compute_thread, summary_json, tiny};
use demonstrator::SpeedProfile;
use glmm_models::{FitObserver, Reconstruction};
use glmm_sim::{GraspRule, TableContact};
use glmm_study::{DEMOS_FIELD, Error, FINGERPRINT_FILE, Profile, Resume, StudyConfig};
use serde_json::json;

/// A finished tiny study, shared by the tests that only try (and fail) to resume it.
fn base() -> &'static Path {
    static BASE: OnceLock<PathBuf> = OnceLock::new();
    BASE.get_or_init(|| {
        require_one_compute_thread();
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("glmm_resume_base");
        let _ = std::fs::remove_dir_all(&dir);
        glmm_study::run(&tiny(&dir)).unwrap();
        dir
    })
}

fn copy_dir(from: &Path, to: &Path) {
    for (rel, bytes) in files(from) {
        let p = to.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
}

/// Runs `cfg` into `dir`, which must refuse with [`Error::ResumeMismatch`] and leave every file
/// of `dir` as it was; returns the field it names.
fn refused_field(dir: &Path, cfg: &StudyConfig) -> String {
    let before = files(dir);
    let err = glmm_study::run(cfg).expect_err("a changed configuration resumed");
    assert_eq!(
        files(dir),
        before,
        "a refused run changed {}",
        dir.display()
    );
    let msg = err.to_string();
    assert!(msg.contains("fresh --out"), "{msg}");
    match err {
        Error::ResumeMismatch {
            field,
            stored,
            found,
            dir: d,
        } => {
            assert_eq!(d, dir);
            assert_ne!(stored, found, "{field}");
            field
        }
        other => panic!("not a ResumeMismatch: {other}"),
    }
}

type Edit = fn(&mut StudyConfig);

/// Each edit of the base study's config is refused, naming `field`.
fn refused(edits: &[(&str, Edit)]) {
    let dir = base();
    for (field, edit) in edits {
        let mut c = tiny(dir);
        edit(&mut c);
        c.validate().unwrap();
        assert_eq!(refused_field(dir, &c), *field);
    }
}

#[test]
fn changed_checkpoint_selection_is_refused() {
    refused(&[
        ("vae.selection.eval_every_epochs", |c| {
            c.vae.selection.eval_every_epochs = 2
        }),
        ("vae.selection.eval_rollouts", |c| {
            c.vae.selection.eval_rollouts = 4
        }),
        ("gvae.selection.eval_every_epochs", |c| {
            c.gvae.selection.eval_every_epochs = 0
        }),
        ("classifier.selection.eval_rollouts", |c| {
            c.classifier.selection.eval_rollouts = 3
        }),
    ]);
}

#[test]
fn changed_horizons_are_refused() {
    refused(&[
        ("horizon", |c| c.horizon = 41),
        // The prediction horizon T_p.
        ("vae_model.horizon", |c| c.vae_model.horizon = 8),
        ("action_horizon", |c| c.action_horizon = 2),
    ]);
}

#[test]
fn changed_proposals_and_test_rollouts_are_refused() {
    refused(&[
        ("n_proposals", |c| c.n_proposals = 16),
        // Only the test rollouts after training see these; one folder still holds one setting.
        ("n_rollouts", |c| c.n_rollouts = 6),
        ("nth_best", |c| c.nth_best = 3),
        ("ood_drop_fraction", |c| c.ood_drop_fraction = 0.5),
    ]);
}

#[test]
fn changed_training_is_refused() {
    refused(&[
        ("vae.train.adam.lr", |c| c.vae.train.adam.lr = 2e-3),
        ("gvae.train.batch_size", |c| c.gvae.train.batch_size = 16),
        ("classifier.train.steps_per_epoch", |c| {
            c.classifier.train.steps_per_epoch = 6
        }),
        ("vae.train.flush_denormals", |c| {
            c.vae.train.flush_denormals = false
        }),
        // A budget may grow (tests/glmm_study_pipeline.rs), not shrink.
        ("vae.train.n_epochs", |c| c.vae.train.n_epochs = 1),
    ]);
}

#[test]
fn changed_model_is_refused() {
    refused(&[
        ("vae_model.kl_weight", |c| c.vae_model.kl_weight = 1.0),
        ("vae_model.latent_dim", |c| c.vae_model.latent_dim = 8),
        ("vae_model.prior.n_modes", |c| c.vae_model.prior.n_modes = 5),
        ("vae_model.reconstruction", |c| {
            c.vae_model.reconstruction = Reconstruction::MeanOverElements
        }),
    ]);
}

#[test]
fn changed_scene_is_refused() {
    refused(&[
        // The base study runs the default rule (between the pads).
        ("scene.grasp.rule", |c| {
            c.scene.grasp.rule = GraspRule::Proximity
        }),
        ("scene.table_contact.mode", |c| {
            c.scene.table_contact.mode = TableContact::Report
        }),
        ("scene.placement_noise", |c| c.scene.placement_noise = 0.03),
    ]);
}

#[test]
fn changed_demonstrator_is_refused() {
    // The base study generated its demos, which these would change (every config field is
    // compared, so a study on a `--demos` file refuses them too).
    refused(&[
        ("demonstrator.speed_profile", |c| {
            c.demonstrator.speed_profile = match c.demonstrator.speed_profile {
                SpeedProfile::MinimumJerk => SpeedProfile::Constant,
                SpeedProfile::Constant => SpeedProfile::MinimumJerk,
            }
        }),
        ("demonstrator.hover_height", |c| {
            c.demonstrator.hover_height += 0.01
        }),
    ]);
}

#[test]
fn changed_classifier_holdout_is_refused() {
    refused(&[("classifier_holdout", |c| {
        c.classifier_holdout = !c.classifier_holdout
    })]);
}

#[test]
fn changed_seed_demos_or_profile_are_refused() {
    refused(&[
        ("seed", |c| c.seed = 1),
        ("n_demos", |c| c.n_demos = 6),
        ("profile", |c| c.profile = Profile::Paper),
        // The folder's own generated demos, the same bytes, but another field.
        ("demos_path", |c| {
            c.demos_path = Some(c.out_dir.join("demos.hdf5"))
        }),
    ]);
}

#[test]
fn a_changed_demos_file_is_refused() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    // Another set of demos (generated from seed 1, 4 demos).
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    let c1 = StudyConfig {
        seed: 1,
        ..tiny(&other)
    };
    let mut r1 = Resume::open(&c1).unwrap();
    glmm_study::demos::obtain(&c1, &indicatif::ProgressBar::hidden(), &mut r1).unwrap();

    // A study on a `--demos` file, whose content then changes under the same path.
    let demos = tmp.path().join("demos.hdf5");
    std::fs::copy(base().join("demos.hdf5"), &demos).unwrap();
    let dir = tmp.path().join("run");
    let c = StudyConfig {
        demos_path: Some(demos.clone()),
        ..tiny(&dir)
    };
    glmm_study::run(&c).unwrap();
    std::fs::copy(other.join("demos.hdf5"), &demos).unwrap();
    assert_eq!(refused_field(&dir, &c), DEMOS_FIELD);
    assert_eq!(refused_field(&dir, &c), "demos file");

    // Generated demos are recorded too: they are the config's, unless the demonstrator's code
    // changed (simulated here by the record). The folder's demos.hdf5 is not replaced.
    let generated = tmp.path().join("generated");
    copy_dir(base(), &generated);
    let file = generated.join(FINGERPRINT_FILE);
    let mut fp: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    fp["demos_sha256"] = json!("0".repeat(64));
    std::fs::write(&file, serde_json::to_vec_pretty(&fp).unwrap()).unwrap();
    assert_eq!(refused_field(&generated, &tiny(&generated)), "demos file");
}

#[test]
fn a_changed_classifier_parent_is_refused() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    copy_dir(base(), &dir);
    // The VAE checkpoint the classifier was selected with, one weight byte changed (as a VAE
    // trained by other code would differ); its configs still match, so the VAE itself resumes.
    let best = dir.join("checkpoints/vae.best.safetensors");
    let mut bytes = std::fs::read(&best).unwrap();
    *bytes.last_mut().unwrap() ^= 1;
    std::fs::write(&best, bytes).unwrap();
    assert_eq!(
        refused_field(&dir, &tiny(&dir)),
        "classifier parent (VAE best checkpoint)"
    );
}

#[test]
fn a_folder_without_a_fingerprint_is_refused() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("old");
    copy_dir(base(), &dir);
    // As written before the fingerprint existed.
    std::fs::remove_file(dir.join(FINGERPRINT_FILE)).unwrap();
    let before = files(&dir);
    match glmm_study::run(&tiny(&dir)) {
        Err(Error::ResumeWithoutFingerprint { dir: d, checkpoint }) => {
            assert_eq!(d, dir);
            assert!(checkpoint.starts_with(dir.join("checkpoints")));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(files(&dir), before);
    // An unreadable fingerprint is a typed error too.
    std::fs::write(dir.join(FINGERPRINT_FILE), b"{ not json").unwrap();
    assert!(matches!(
        glmm_study::run(&tiny(&dir)),
        Err(Error::Json { .. })
    ));
}

#[test]
fn an_unchanged_configuration_resumes_to_the_same_result() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    glmm_study::run(&tiny(&dir)).unwrap();
    let (first, before) = (summary_json(&dir), files(&dir));
    glmm_study::run(&tiny(&dir)).unwrap();
    let mut again = summary_json(&dir);
    // The one difference: each (finished) model says it resumed from its last epoch.
    for k in 0..3 {
        assert_eq!(again["training"][k]["resumed_from_epoch"].take(), json!(2));
    }
    assert_eq!(again, first);
    let after = files(&dir);
    for (rel, bytes) in &before {
        if !["summary.json", "timings.json", "provenance.json"].contains(&rel.to_str().unwrap()) {
            assert!(after[rel] == *bytes, "{} changed", rel.display());
        }
    }
    assert_eq!(after.len(), before.len());
    // Neither where the folder is nor `quiet` is part of the fingerprint.
    let moved = tmp.path().join("moved");
    copy_dir(&dir, &moved);
    glmm_study::run(&StudyConfig {
        quiet: false,
        ..tiny(&moved)
    })
    .unwrap();
}

/// `<model>,<step>,<jobs>,<out dir>`: this test binary is a child to be killed.
const KILL_ENV: &str = "GLMM_STUDY_TEST_KILL";
const KILLED: i32 = 86;

/// 4 epochs × 5 steps per model, evaluated every 2 epochs: the evaluation periods are gradient
/// steps 1–10 and 11–20, and the latest checkpoint is written at steps 10 and 20.
fn periods(out: &Path) -> StudyConfig {
    let mut c = tiny(out);
    for m in [&mut c.vae, &mut c.gvae, &mut c.classifier] {
        m.train.n_epochs = 4;
        m.selection.eval_every_epochs = 2;
    }
    c
}

/// The models in the order of their names' indices in the kill spec.
const MODELS: [&str; 3] = ["VAE", "G-VAE", "classifier"];

/// Ends the process at gradient step `step` of the model it observes, as a kill would: no
/// destructor runs, nothing more is written. Unarmed, it observes nothing.
struct KillAt {
    armed: bool,
    step: u64,
}

impl FitObserver for KillAt {
    fn on_step(&mut self, step: u64) {
        if self.armed && step == self.step {
            std::process::exit(KILLED);
        }
    }
}

/// If this process is a child of [`run_killed`] (`KILL_ENV` set): run the study until the
/// planned kill (never returns).
fn child_run_until_killed() {
    let Ok(spec) = std::env::var(KILL_ENV) else {
        return;
    };
    require_one_compute_thread();
    let mut it = spec.splitn(4, ',');
    let model: usize = it.next().unwrap().parse().unwrap();
    let step: u64 = it.next().unwrap().parse().unwrap();
    let jobs: usize = it.next().unwrap().parse().unwrap();
    let out = PathBuf::from(it.next().unwrap());
    let r = glmm_study::run_with(
        &periods(&out),
        &glmm_study::RunOptions { jobs },
        &|name: &str| {
            Box::new(KillAt {
                armed: name == MODELS[model],
                step,
            })
        },
    );
    panic!("not killed at step {step} of model {model}: {r:?}");
}

/// Runs the study into `out` with `jobs` jobs in a child process (this test binary, test `test`)
/// that is killed at `step` of `model`; bounded by a timeout.
fn run_killed(test: &str, out: &Path, model: usize, step: u64, jobs: usize) {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([test, "--exact", "--test-threads=1"])
        .env(KILL_ENV, format!("{model},{step},{jobs},{}", out.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(600);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the child run did not end within 600 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        status.code(),
        Some(KILLED),
        "the child was not killed where planned ({status}):\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every file of `cut` equals the one of `full` but `timings.json` and `provenance.json` (wall
/// times), and `summary.json` but the `resumed_from_epoch` of each model, which are returned.
fn same_files_but_resume_epochs(full: &Path, cut: &Path) -> Vec<serde_json::Value> {
    let (a, mut b) = (summary_json(full), summary_json(cut));
    let resumed: Vec<_> = (0..3)
        .map(|k| b["training"][k]["resumed_from_epoch"].take())
        .collect();
    assert_eq!(a, b);
    // Every other file, checkpoints, rollouts.json, demos, fingerprint and figures included.
    let (fa, fb) = (files(full), files(cut));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (rel, bytes) in &fa {
        if !["summary.json", "timings.json", "provenance.json"].contains(&rel.to_str().unwrap()) {
            assert!(fb[rel] == *bytes, "{} differs", rel.display());
        }
    }
    resumed
}

/// The uninterrupted one-job run of [`periods`], shared by the kill tests.
fn periods_full() -> &'static Path {
    static FULL: OnceLock<PathBuf> = OnceLock::new();
    FULL.get_or_init(|| {
        require_one_compute_thread();
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("glmm_periods_full");
        let _ = std::fs::remove_dir_all(&dir);
        glmm_study::run(&periods(&dir)).unwrap();
        dir
    })
}

#[test]
fn a_study_killed_mid_evaluation_period_resumes_bit_identical() {
    child_run_until_killed();
    let tmp = tempfile::tempdir().unwrap();
    let cut = tmp.path().join("cut");
    let test = "a_study_killed_mid_evaluation_period_resumes_bit_identical";
    // Killed at step 13 of the VAE, in epoch 3, the middle of its second evaluation period (its
    // checkpoints hold epoch 2); the G-VAE has not started.
    run_killed(test, &cut, 0, 13, 1);
    let ckpt = cut.join("checkpoints");
    assert!(ckpt.join("vae.last.safetensors").is_file());
    assert!(!ckpt.join("gvae.last.safetensors").exists());
    // Resumed there, and killed again at step 13 of the classifier.
    run_killed(test, &cut, 2, 13, 1);
    assert!(ckpt.join("gvae.last.safetensors").is_file());
    assert!(ckpt.join("classifier.last.safetensors").is_file());
    glmm_study::run(&periods(&cut)).unwrap();
    // The VAE and the G-VAE finished in the second child, the classifier from epoch 2 here.
    let resumed = same_files_but_resume_epochs(periods_full(), &cut);
    assert_eq!(resumed, [json!(4), json!(4), json!(2)]);
}

#[test]
fn a_study_killed_mid_concurrent_training_resumes_bit_identical() {
    child_run_until_killed();
    let tmp = tempfile::tempdir().unwrap();
    let cut = tmp.path().join("cut");
    let test = "a_study_killed_mid_concurrent_training_resumes_bit_identical";
    // Two jobs: the G-VAE trains beside the VAE. Killed at step 13 of the VAE (the G-VAE is
    // wherever its thread got to), then at step 13 of the classifier (the G-VAE may or may not
    // have finished), then run to the end with two jobs: the files of the one-job run.
    run_killed(test, &cut, 0, 13, 2);
    assert!(cut.join("checkpoints/vae.last.safetensors").is_file());
    run_killed(test, &cut, 2, 13, 2);
    glmm_study::run_with(&periods(&cut), &glmm_study::RunOptions { jobs: 2 }, &|_| {
        Box::new(())
    })
    .unwrap();
    let resumed = same_files_but_resume_epochs(periods_full(), &cut);
    assert_eq!(resumed[0], json!(4), "the VAE finished in the second child");
    assert_eq!(resumed[2], json!(2), "the classifier resumed from epoch 2");
}
