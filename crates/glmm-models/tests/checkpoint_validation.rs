//! Crafted checkpoints: a real tiny checkpoint with one field of its metadata (or one tensor
//! value) edited is a typed error naming the file and the field when it is loaded or resumed,
//! never a panic (regression: an out-of-range batch-sampler index used to panic on the first
//! resumed step).

mod common;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use common::*;
use glmm_models::*;
use serde_json::{Value, json};

fn set() -> TrainingSet {
    TrainingSet::from_demos(&bimodal_demos(10, 12, 0.7, 3), &layout(), &windows()).unwrap()
}

/// A VAE checkpoint after 2 epochs of 10 steps (`steps`: its sampler holds a permutation of
/// the set's windows, its history two records, its best record epoch 2) or after none.
fn tiny_checkpoint(dir: &Path, steps: bool) -> PathBuf {
    let s = set();
    let mut t = Trainer::<Vae>::new(small_vae(0), quick_train(5, 2), &s).unwrap();
    let path = dir.join(if steps {
        "tiny.safetensors"
    } else {
        "fresh.safetensors"
    });
    if steps {
        let files = CheckpointFiles::in_dir(dir, "run");
        t.fit(&s, &files.fit_options(1, 1), &mut (), |ctx| {
            Ok::<_, Error>(Some(ctx.record.epoch as f64))
        })
        .unwrap();
    }
    t.save_checkpoint(&path).unwrap();
    path
}

type Tensors = HashMap<String, (Vec<usize>, Vec<f32>)>;

/// Rewrites checkpoint `src` into `dst` after `edit` changed its `legible` metadata JSON and
/// its tensors.
fn rewrite(src: &Path, dst: &Path, edit: impl FnOnce(&mut Value, &mut Tensors)) {
    let bytes = std::fs::read(src).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let mut info = header.metadata().clone().unwrap();
    let mut meta: Value = serde_json::from_str(&info["legible"]).unwrap();
    let mut tensors: Tensors = st
        .tensors()
        .into_iter()
        .map(|(name, v)| {
            let data = v
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            (name, (v.shape().to_vec(), data))
        })
        .collect();
    edit(&mut meta, &mut tensors);
    info.insert("legible".into(), meta.to_string());
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|(n, (shape, d))| (n, shape, d.iter().flat_map(|x| x.to_le_bytes()).collect()))
        .collect();
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = bytes
        .iter()
        .map(|(n, shape, b)| {
            let v = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), b)
                .unwrap();
            (n.clone(), v)
        })
        .collect();
    std::fs::write(dst, safetensors::serialize(views, Some(info)).unwrap()).unwrap();
}

fn resume(path: &Path) -> Result<Trainer<Vae>> {
    Trainer::<Vae>::resume(path, small_vae(0), quick_train(5, 4), &set())
}

/// Asserts that resuming `path` fails with an `InvalidCheckpointField` naming `path` and a field
/// starting with `field`; returns the error text.
fn assert_field_error(path: &Path, field: &str) -> String {
    match resume(path) {
        Err(e @ Error::InvalidCheckpointField { .. }) => {
            let Error::InvalidCheckpointField {
                path: p, field: f, ..
            } = &e
            else {
                unreachable!()
            };
            assert_eq!(p, path);
            assert!(f.starts_with(field), "field `{f}`, expected `{field}…`");
            e.to_string()
        }
        Err(e) => panic!("expected InvalidCheckpointField `{field}`, got {e}"),
        Ok(_) => panic!("resumed from a checkpoint with a bad `{field}`"),
    }
}

#[test]
fn out_of_range_sampler_index_is_a_typed_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_checkpoint(dir.path(), true);
    let bad = dir.path().join("bad.safetensors");
    rewrite(&src, &bad, |m, _| {
        let perm = m["state"]["sampler"]["perm"].as_array_mut().unwrap();
        assert!(perm.len() > 3, "the tiny run sampled");
        perm[3] = json!(1_000_000);
    });
    let msg = assert_field_error(&bad, "state.sampler.perm[3]");
    assert!(
        msg.contains("bad.safetensors") && msg.contains("1000000"),
        "{msg}"
    );
    // The same file through the other entry points.
    assert!(matches!(
        load_trained::<Vae>(&bad),
        Err(Error::InvalidCheckpointField { .. })
    ));
    let files = CheckpointFiles {
        last: bad.clone(),
        best: dir.path().join("missing.safetensors"),
    };
    assert!(matches!(
        Trainer::<Vae>::resume_last_or_best(&files, small_vae(0), quick_train(5, 4), &set()),
        Err(Error::InvalidCheckpointField { .. })
    ));
    let good = resume(&src).unwrap();
    assert!(matches!(
        good.selected(&bad),
        Err(Error::InvalidCheckpointField { .. })
    ));
    // The unedited rewrite resumes: the errors above are the edit's.
    let same = dir.path().join("same.safetensors");
    rewrite(&src, &same, |_, _| {});
    let mut t = resume(&same).unwrap();
    t.train_step(&set()).unwrap();
}

#[test]
fn every_restored_field_is_validated() {
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_checkpoint(dir.path(), true);
    let bad = dir.path().join("bad.safetensors");
    type Edit = Box<dyn FnOnce(&mut Value, &mut Tensors)>;
    let cases: Vec<(&str, Edit)> = vec![
        (
            "state.sampler.perm[1]",
            Box::new(|m, _| {
                let p = &mut m["state"]["sampler"]["perm"];
                p[1] = p[0].clone();
            }),
        ),
        (
            "state.sampler.cursor",
            Box::new(|m, _| m["state"]["sampler"]["cursor"] = json!(u32::MAX)),
        ),
        ("adam_step", Box::new(|m, _| m["adam_step"] = json!(7))),
        (
            "state.history",
            Box::new(|m, _| {
                m["state"]["history"].as_array_mut().unwrap().pop();
            }),
        ),
        (
            "state.history[1].epoch",
            Box::new(|m, _| m["state"]["history"][1]["epoch"] = json!(5)),
        ),
        (
            "state.history[0].step",
            Box::new(|m, _| m["state"]["history"][0]["step"] = json!(1_000)),
        ),
        (
            "state.best.epoch",
            Box::new(|m, _| m["state"]["best"]["epoch"] = json!(9)),
        ),
        (
            "train.batch_size",
            Box::new(|m, _| m["train"]["batch_size"] = json!(0)),
        ),
        (
            "adam.lr",
            Box::new(|m, _| m["train"]["adam"]["lr"] = json!(-1.0)),
        ),
        (
            "windows.horizon",
            Box::new(|m, _| m["windows"]["horizon"] = json!(0)),
        ),
        (
            "normaliser.std[1]",
            Box::new(|m, _| m["normaliser"]["std"][1] = json!(0.0)),
        ),
        (
            "normaliser",
            Box::new(|m, _| {
                m["normaliser"]["mean"].as_array_mut().unwrap().pop();
            }),
        ),
        (
            "normaliser.layout.fields[1]",
            Box::new(|m, _| m["normaliser"]["layout"]["fields"][1][1] = json!(0)),
        ),
        (
            "param/encoder.l0.weight[4]",
            Box::new(|_, t| t.get_mut("param/encoder.l0.weight").unwrap().1[4] = f32::NAN),
        ),
        (
            "adam_m/decoder.out.bias[0]",
            Box::new(|_, t| t.get_mut("adam_m/decoder.out.bias").unwrap().1[0] = f32::INFINITY),
        ),
        (
            "adam_v/prior.l1.weight[2]",
            Box::new(|_, t| t.get_mut("adam_v/prior.l1.weight").unwrap().1[2] = -1e-6),
        ),
    ];
    for (field, edit) in cases {
        rewrite(&src, &bad, edit);
        let msg = assert_field_error(&bad, field);
        eprintln!("{msg}");
    }
}

#[test]
fn shapes_and_sizes_that_do_not_fit_are_mismatches() {
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_checkpoint(dir.path(), true);
    let bad = dir.path().join("bad.safetensors");
    // A consistent permutation of a different number of windows: not this training set's.
    rewrite(&src, &bad, |m, _| {
        m["state"]["sampler"] = json!({"perm": [2, 0, 1], "cursor": 1});
    });
    let e = resume(&bad).expect_err("resumed a sampler of another set");
    assert!(
        matches!(&e, Error::CheckpointMismatch { reason, .. } if reason.contains("state.sampler")),
        "{e}"
    );
    // A moment tensor of the wrong shape.
    rewrite(&src, &bad, |_, t| {
        t.insert("adam_v/decoder.out.bias".into(), (vec![1], vec![0.0]));
    });
    assert!(matches!(
        resume(&bad),
        Err(Error::CheckpointMismatch { .. })
    ));
    // A missing moment tensor.
    rewrite(&src, &bad, |_, t| {
        t.remove("adam_m/encoder.l0.bias");
    });
    assert!(matches!(
        resume(&bad),
        Err(Error::CheckpointMismatch { .. })
    ));
}

#[test]
fn a_checkpoint_before_the_first_step_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_checkpoint(dir.path(), false);
    let mut t = resume(&src).unwrap();
    assert_eq!(t.step(), 0);
    t.train_step(&set()).unwrap();
}

#[test]
fn checkpoints_of_earlier_versions_resume() {
    // Written before the flush moved into software: `flush_denormals` (then the MXCSR mode)
    // and the pre-0.1 `progress` flag in the training config.
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_checkpoint(dir.path(), true);
    let old = dir.path().join("old.safetensors");
    rewrite(&src, &old, |m, _| {
        assert_eq!(m["train"]["flush_denormals"], json!(true));
        m["train"]["progress"] = json!(false);
    });
    let mut t = resume(&old).unwrap();
    assert!(t.optimizer().flushes_subnormals());
    t.train_step(&set()).unwrap();
    // One written with the flush off resumes only into a run with the flush off.
    rewrite(&src, &old, |m, _| {
        m["train"]["flush_denormals"] = json!(false)
    });
    assert!(matches!(
        resume(&old),
        Err(Error::CheckpointMismatch { .. })
    ));
    let t = Trainer::<Vae>::resume(
        &old,
        small_vae(0),
        TrainConfig {
            flush_denormals: false,
            ..quick_train(5, 4)
        },
        &set(),
    )
    .unwrap();
    assert!(!t.optimizer().flushes_subnormals());
}

#[test]
fn train_step_with_another_set_is_an_error_not_a_panic() {
    let s = set();
    let mut t = Trainer::<Vae>::new(small_vae(0), quick_train(5, 2), &s).unwrap();
    t.train_step(&s).unwrap();
    // Fewer windows than a batch (and other statistics).
    let small =
        TrainingSet::from_demos(&bimodal_demos(2, 4, 0.7, 9), &layout(), &windows()).unwrap();
    assert!(small.len() < 20);
    assert!(t.train_step(&small).is_err());
    t.train_step(&s).unwrap();
}
