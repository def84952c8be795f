//! Taking a finished run's trained models (`glmm_study::CheckpointSource`): a run whose
//! configuration differs only in what its test rollouts roll out gives, from the copied
//! checkpoints, the files of a run that trained them itself (but for the training records'
//! `resumed_from_epoch`); any other difference is refused before anything is written, and so
//! are an unfinished source and an output folder with models of its own.

mod common;

use std::path::Path;

use common::{files, require_one_compute_thread, summary_json, tiny, tiny_diffusion, tiny_unet};
use glmm_study::{
    CHECKPOINTS_FROM_FILE, CheckpointSource, DiffusionStudyConfig, Error, FINGERPRINT_FILE,
    ROLLOUT_ONLY, StudyConfig,
};
use serde_json::json;

/// The tiny study with the diffusion actor `d`, rolled out with its guidance lists and
/// best-of-N (`guided`) or unguided only (as the issue-31 candidates).
fn with_actor(out: &Path, mut d: DiffusionStudyConfig, guided: bool) -> StudyConfig {
    if !guided {
        d.classifier_weights.clear();
        d.free_scales.clear();
        d.best_of_n = 0;
    }
    StudyConfig {
        diffusion: Some(d),
        ..tiny(out)
    }
}

/// The U-Net actor, unguided only.
fn unguided(out: &Path) -> StudyConfig {
    with_actor(out, tiny_unet(), false)
}

/// The same with CG at w ∈ {0, 2}, CFG at 1 and best-of-4 (`tiny_unet`'s lists).
fn guided(out: &Path) -> StudyConfig {
    with_actor(out, tiny_unet(), true)
}

fn checkpoints(dir: &Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    files(dir)
        .into_iter()
        .filter(|(rel, _)| rel.starts_with("checkpoints"))
        .collect()
}

/// Runs `unguided` into `dir/a`, takes its checkpoints for `guided` into `dir/b` and runs it,
/// runs `guided` from scratch into `dir/c`, and checks that `b` and `c` hold the same files (but
/// for the training records' `resumed_from_epoch`). Returns the source and the record.
fn takes_and_trains(
    dir: &Path,
    unguided: impl Fn(&Path) -> StudyConfig,
    guided: impl Fn(&Path) -> StudyConfig,
) -> (CheckpointSource, glmm_study::CheckpointsFrom) {
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    glmm_study::run(&unguided(&a)).unwrap();

    let source = CheckpointSource::open(&a).unwrap();
    let record = source
        .copy_into(&guided(&b))
        .unwrap()
        .expect("a fresh folder");
    let fields: Vec<&str> = record
        .differences
        .iter()
        .map(|d| d.field.as_str())
        .collect();
    assert_eq!(fields, ROLLOUT_ONLY);
    assert_eq!(record.from, std::fs::canonicalize(&a).unwrap());
    assert_eq!(record.trained_in, record.from);
    assert!(
        record.trained_by.is_some(),
        "a's provenance.json is recorded"
    );
    assert_eq!(checkpoints(&b), checkpoints(&a));
    assert_eq!(record.files.len(), checkpoints(&a).len());

    glmm_study::run(&guided(&b)).unwrap();
    glmm_study::run(&guided(&c)).unwrap();
    let (mut vb, vc) = (summary_json(&b), summary_json(&c));
    let n_models = vb["training"].as_array().unwrap().len();
    assert_eq!(n_models, 5);
    for k in 0..n_models {
        // Each model resumed at its last epoch: nothing trained again.
        assert_eq!(
            vb["training"][k]["resumed_from_epoch"].take(),
            json!(2),
            "model {k}"
        );
    }
    assert_eq!(vb, vc);
    assert_eq!(checkpoints(&b), checkpoints(&c));
    let (fb, fc) = (files(&b), files(&c));
    for name in [
        "rollouts.json",
        "tables.txt",
        "replays.safetensors",
        "demos.hdf5",
    ] {
        assert!(fb[Path::new(name)] == fc[Path::new(name)], "{name} differs");
    }
    let on_disk: serde_json::Value =
        serde_json::from_slice(&fb[Path::new(CHECKPOINTS_FROM_FILE)]).unwrap();
    assert_eq!(on_disk, serde_json::to_value(&record).unwrap());
    (source, record)
}

#[test]
fn the_mlp_actor_from_taken_checkpoints_equals_one_that_trains_them() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    takes_and_trains(
        tmp.path(),
        |out| with_actor(out, tiny_diffusion(), false),
        |out| with_actor(out, tiny_diffusion(), true),
    );
}

#[test]
fn a_run_that_takes_the_checkpoints_equals_one_that_trains_them() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    let (source, record) = takes_and_trains(tmp.path(), unguided, guided);
    // A copy cut off before its fingerprint is made again from the same source; the study
    // itself refuses to resume it.
    let cut = tmp.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(
        b.join(CHECKPOINTS_FROM_FILE),
        cut.join(CHECKPOINTS_FROM_FILE),
    )
    .unwrap();
    let msg = glmm_study::run(&guided(&cut)).unwrap_err().to_string();
    assert!(msg.contains("unfinished copy"), "{msg}");
    assert!(
        msg.contains(&format!("--checkpoints-from {}", record.from.display())),
        "{msg}"
    );
    // …nor may another source finish it.
    let msg = CheckpointSource::open(&c)
        .unwrap()
        .copy_into(&guided(&cut))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("unfinished copy from"), "{msg}");
    assert!(source.copy_into(&guided(&cut)).unwrap().is_some());
    assert_eq!(checkpoints(&cut), checkpoints(&a));
    // Once the fingerprint is there the folder is the run's: a second copy is a no-op.
    assert!(source.copy_into(&guided(&cut)).unwrap().is_none());

    // A run that took its checkpoints can pass them on; the record names who trained them.
    let d = tmp.path().join("d");
    let again = CheckpointSource::open(&b)
        .unwrap()
        .copy_into(&unguided(&d))
        .unwrap()
        .unwrap();
    assert_eq!(again.from, std::fs::canonicalize(&b).unwrap());
    assert_eq!(again.trained_in, record.trained_in);
    assert_eq!(again.trained_by, record.trained_by);

    // Any other difference is refused, naming the field, and writes nothing.
    let e = tmp.path().join("e");
    let mut other = guided(&e);
    other.vae.train.adam.lr *= 2.0;
    match source.copy_into(&other).unwrap_err() {
        Error::CheckpointsFromMismatch { field, from, .. } => {
            assert_eq!(field, "vae.train.adam.lr");
            assert_eq!(from, record.from);
        }
        other => panic!("{other}"),
    }
    // A grown budget, which a resume allows, would train on in the new folder: refused too.
    let mut other = guided(&e);
    other.vae.train.n_epochs += 2;
    let msg = source.copy_into(&other).unwrap_err().to_string();
    assert!(msg.contains("`vae.train.n_epochs`"), "{msg}");
    let mut other = guided(&e);
    other.n_rollouts += 1;
    let msg = source.copy_into(&other).unwrap_err().to_string();
    assert!(msg.contains("`n_rollouts`"), "{msg}");
    assert!(!e.exists());

    // A folder with models of its own is not overwritten.
    let own = tmp.path().join("own");
    std::fs::create_dir_all(own.join("checkpoints")).unwrap();
    std::fs::copy(
        c.join("checkpoints/vae.last.safetensors"),
        own.join("checkpoints/vae.last.safetensors"),
    )
    .unwrap();
    let msg = source.copy_into(&guided(&own)).unwrap_err().to_string();
    assert!(msg.contains("of its own"), "{msg}");
    assert_eq!(checkpoints(&own).len(), 1);
}

#[test]
fn an_unfinished_source_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("unfinished");
    std::fs::create_dir_all(dir.join("checkpoints")).unwrap();
    let msg = CheckpointSource::open(&dir).unwrap_err().to_string();
    assert!(msg.contains("summary.json"), "{msg}");
    std::fs::write(dir.join("summary.json"), b"{}").unwrap();
    let msg = CheckpointSource::open(&dir).unwrap_err().to_string();
    assert!(msg.contains("fingerprint.json"), "{msg}");
    std::fs::write(
        dir.join(FINGERPRINT_FILE),
        br#"{"format_version": 9, "config": {}, "demos_sha256": null, "classifier_parent": null}"#,
    )
    .unwrap();
    let msg = CheckpointSource::open(&dir).unwrap_err().to_string();
    assert!(msg.contains("format version 9"), "{msg}");
    let msg = CheckpointSource::open(&tmp.path().join("missing"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("missing"), "{msg}");
}
