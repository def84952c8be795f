//! Checkpoint files: one safetensors file per checkpoint, written atomically
//! ([`study_kit::fs::write_atomic`]: temp file in the same directory + fsync + rename).
//!
//! * tensors `param/<name>` — the model weights (f32, PyTorch layout, names from the config's
//!   [`crate::mlp::ParamSpec`]s);
//! * tensors `adam_m/<name>`, `adam_v/<name>` — Adam moments;
//! * tensors `ema/<name>` — the weights' average, present exactly when the training config's
//!   `ema` is set ([`crate::training::ema`]); [`load_trained`] then returns the averaged model;
//! * metadata key `legible` — JSON with `format_version`, `kind` (`"vae"` /
//!   `"legibility_classifier"`), `model` (the model config), `train` (the training config),
//!   `normaliser` (observation layout, mean, std), `windows`, `adam_step` and `state` (epoch,
//!   step, RNG, sampler, loss history, best evaluation).
//!
//! The same file serves inference ([`load_trained`]) and resumption ([`crate::training::Trainer::resume`]).
//!
//! Reading validates everything a run restores before anything uses it, so a damaged or crafted
//! file is an error, never a panic: the stored configs (as their `validate`), the observation
//! layout and normaliser, the batch sampler (a permutation, cursor inside it), the Adam step
//! against the trainer's step, the history (one record per epoch, finite losses) and best
//! epoch, and every tensor value (finite; second moments ≥ 0). A bad field is an
//! [`Error::InvalidCheckpointField`] naming the file and the field (e.g. `state.sampler.perm[3]`,
//! `adam_v/encoder.l0.weight[17]`); a tensor of the wrong name or shape is an
//! [`Error::CheckpointMismatch`].

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::error::{Error, FieldError, Result};
use crate::mlp::ParamSet;
use crate::training::{TrainConfig, TrainableModel, Trained, Trainer, TrainerState};
use crate::windows::{ObsNormaliser, WindowConfig};

/// Version of the checkpoint layout.
pub(crate) const FORMAT_VERSION: u32 = 1;
const META_KEY: &str = "legible";

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Meta {
    format_version: u32,
    kind: String,
    model: serde_json::Value,
    #[serde(deserialize_with = "train_config_compat")]
    train: TrainConfig,
    normaliser: ObsNormaliser,
    windows: WindowConfig,
    adam_step: u64,
    state: TrainerState,
}

/// Reads a checkpoint's training config, ignoring the `progress` flag that checkpoints written
/// before the progress bar moved out of [`TrainConfig`] carry.
fn train_config_compat<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<TrainConfig, D::Error> {
    let mut v = serde_json::Value::deserialize(d)?;
    if let Some(m) = v.as_object_mut() {
        m.remove("progress");
    }
    TrainConfig::deserialize(v).map_err(serde::de::Error::custom)
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub(crate) fn save_trainer<M: TrainableModel>(t: &Trainer<M>, path: &Path) -> Result<()> {
    let params = t.model.params().to_host()?;
    let mut owned: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::with_capacity(params.len() * 3);
    for (i, (name, shape, data)) in params.iter().enumerate() {
        owned.push((format!("param/{name}"), shape.clone(), f32_bytes(data)));
        owned.push((
            format!("adam_m/{name}"),
            shape.clone(),
            f32_bytes(&t.adam.first_moments()[i]),
        ));
        owned.push((
            format!("adam_v/{name}"),
            shape.clone(),
            f32_bytes(&t.adam.second_moments()[i]),
        ));
    }
    if let Some(avg) = &t.ema {
        for (name, shape, data) in avg.params().to_host()? {
            owned.push((format!("ema/{name}"), shape, f32_bytes(&data)));
        }
    }
    let meta = Meta {
        format_version: FORMAT_VERSION,
        kind: M::KIND.to_string(),
        model: serde_json::to_value(t.model.config())?,
        train: t.train.clone(),
        normaliser: t.normaliser.clone(),
        windows: t.windows.clone(),
        adam_step: t.adam.step_count(),
        state: t.state.clone(),
    };
    let mut info = HashMap::new();
    info.insert(META_KEY.to_string(), serde_json::to_string(&meta)?);
    let views = owned
        .iter()
        .map(|(n, s, b)| {
            safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), b)
                .map(|v| (n.clone(), v))
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| Error::MalformedCheckpoint {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    let bytes =
        safetensors::serialize(views, Some(info)).map_err(|e| Error::MalformedCheckpoint {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    Ok(study_kit::fs::write_atomic(path, &bytes)?)
}

type Tensors = HashMap<String, (Vec<usize>, Vec<f32>)>;

fn read(path: &Path) -> Result<(Meta, Tensors)> {
    let bad = |reason: String| Error::MalformedCheckpoint {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let st = safetensors::SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
    let (_, md) =
        safetensors::SafeTensors::read_metadata(&bytes).map_err(|e| bad(e.to_string()))?;
    let json = md
        .metadata()
        .as_ref()
        .and_then(|m| m.get(META_KEY))
        .ok_or_else(|| {
            bad(format!(
                "no `{META_KEY}` metadata (not a legible checkpoint)"
            ))
        })?;
    let meta: Meta = serde_json::from_str(json).map_err(|e| bad(format!("metadata: {e}")))?;
    if meta.format_version != FORMAT_VERSION {
        return Err(bad(format!(
            "format_version {} (this build reads {FORMAT_VERSION})",
            meta.format_version
        )));
    }
    check_meta(&meta).map_err(|e| e.at(path))?;
    let mut tensors = HashMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != safetensors::Dtype::F32 {
            return Err(bad(format!(
                "tensor `{name}` is {:?}, expected F32",
                view.dtype()
            )));
        }
        let data: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        check_tensor(&name, &data).map_err(|e| e.at(path))?;
        tensors.insert(name, (view.shape().to_vec(), data));
    }
    Ok((meta, tensors))
}

/// Validates the metadata fields (see the module docs).
fn check_meta(meta: &Meta) -> std::result::Result<(), FieldError> {
    let named = |e: Error| {
        FieldError::from_validation(&e)
            .unwrap_or_else(|| FieldError::new("metadata", e.to_string()))
    };
    meta.train.validate().map_err(named)?;
    meta.windows.validate().map_err(named)?;
    let layout = &meta.normaliser.layout;
    crate::windows::ObsLayout::new(layout.fields.clone()).map_err(|e| {
        let mut f = named(e);
        f.field = f
            .field
            .replacen("obs_layout", "normaliser.layout.fields", 1);
        f
    })?;
    if layout
        .fields
        .iter()
        .try_fold(0usize, |a, (_, d)| a.checked_add(*d))
        .is_none()
    {
        return Err(FieldError::new(
            "normaliser.layout",
            "total width overflows",
        ));
    }
    meta.normaliser.validate().map_err(named)?;
    if meta.adam_step != meta.state.step {
        return Err(FieldError::new(
            "adam_step",
            format!(
                "{} Adam steps, but the trainer completed {} gradient steps",
                meta.adam_step, meta.state.step
            ),
        ));
    }
    meta.state.check()
}

/// Tensor values a run can use: finite, and second moments non-negative.
fn check_tensor(name: &str, data: &[f32]) -> std::result::Result<(), FieldError> {
    if let Some(i) = data.iter().position(|x| !x.is_finite()) {
        return Err(FieldError::new(
            format!("{name}[{i}]"),
            format!("non-finite value {}", data[i]),
        ));
    }
    if name.starts_with("adam_v/")
        && let Some(i) = data.iter().position(|&x| x < 0.0)
    {
        return Err(FieldError::new(
            format!("{name}[{i}]"),
            format!("negative second moment {}", data[i]),
        ));
    }
    Ok(())
}

fn split(tensors: Tensors, prefix: &str) -> Tensors {
    tensors
        .into_iter()
        .filter_map(|(k, v)| k.strip_prefix(prefix).map(|s| (s.to_string(), v)))
        .collect()
}

/// The model of the tensors `<prefix><name>` (`param/` for the weights, `ema/` for their average).
fn model_from<M: TrainableModel>(
    path: &Path,
    meta: &Meta,
    tensors: &Tensors,
    prefix: &str,
) -> Result<M> {
    if meta.kind != M::KIND {
        return Err(Error::CheckpointMismatch {
            path: path.to_path_buf(),
            reason: format!(
                "checkpoint holds a `{}`, expected a `{}`",
                meta.kind,
                M::KIND
            ),
        });
    }
    let cfg: M::Config =
        serde_json::from_value(meta.model.clone()).map_err(|e| Error::CheckpointMismatch {
            path: path.to_path_buf(),
            reason: format!("model config does not parse as {}: {e}", M::KIND),
        })?;
    M::validate(&cfg)?;
    let params = ParamSet::from_named(&M::specs(&cfg), split(tensors.clone(), prefix), path)?;
    M::bind(&cfg, params)
}

/// The tensor prefix of the weights a checkpoint deploys: their average when it has one.
fn deployed_prefix(meta: &Meta) -> &'static str {
    if meta.train.ema.is_some() {
        "ema/"
    } else {
        "param/"
    }
}

/// Loads a model (any checkpoint written by the trainer) for inference: the weights' average
/// when the run kept one (`train.ema`), the weights otherwise.
pub fn load_trained<M: TrainableModel>(path: &Path) -> Result<Trained<M>> {
    let (meta, tensors) = read(path)?;
    let model = model_from::<M>(path, &meta, &tensors, deployed_prefix(&meta))?;
    Ok(Trained {
        model,
        normaliser: meta.normaliser,
        windows: meta.windows,
    })
}

/// Loads a model and errors unless its config equals `expected`.
pub fn load_trained_expecting<M: TrainableModel>(
    path: &Path,
    expected: &M::Config,
) -> Result<Trained<M>> {
    let t = load_trained::<M>(path)?;
    if t.model.config() != expected {
        return Err(Error::CheckpointMismatch {
            path: path.to_path_buf(),
            reason: format!(
                "model config differs{}: checkpoint {:?}, expected {:?}",
                first_difference(t.model.config(), expected),
                t.model.config(),
                expected
            ),
        });
    }
    Ok(t)
}

/// `" in `field` (checkpoint X, requested Y)"` for the first field (dotted path, in
/// serialisation order) where two configs differ, so that e.g. a goal count that differs is named
/// with both numbers; empty when none is found.
pub(crate) fn first_difference<C: Serialize>(checkpoint: &C, requested: &C) -> String {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Option<String> {
        use serde_json::Value::Object;
        match (a, b) {
            (Object(ma), Object(mb)) => ma.iter().find_map(|(k, va)| {
                let field = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match mb.get(k) {
                    Some(vb) => walk(va, vb, &field),
                    None => Some(format!(" in `{field}` (checkpoint {va}, requested absent)")),
                }
            }),
            _ if a != b => Some(format!(" in `{at}` (checkpoint {a}, requested {b})")),
            _ => None,
        }
    }
    match (
        serde_json::to_value(checkpoint),
        serde_json::to_value(requested),
    ) {
        (Ok(a), Ok(b)) => walk(&a, &b, "").unwrap_or_default(),
        _ => String::new(),
    }
}

pub(crate) fn load_trainer<M: TrainableModel>(path: &Path) -> Result<Trainer<M>> {
    let (meta, tensors) = read(path)?;
    let model = model_from::<M>(path, &meta, &tensors, "param/")?;
    let ema = match &meta.train.ema {
        Some(_) => Some(model_from::<M>(path, &meta, &tensors, "ema/")?),
        None => None,
    };
    let specs = M::specs(model.config());
    let m = ParamSet::from_named(&specs, split(tensors.clone(), "adam_m/"), path)?;
    let v = ParamSet::from_named(&specs, split(tensors, "adam_v/"), path)?;
    let to_vecs = |p: ParamSet| -> Result<Vec<Vec<f32>>> {
        Ok(p.to_host()?.into_iter().map(|(_, _, d)| d).collect())
    };
    let adam = Adam::from_parts(
        meta.train.adam.clone(),
        meta.adam_step,
        to_vecs(m)?,
        to_vecs(v)?,
        meta.train.flush_denormals,
    )?;
    Ok(Trainer {
        model,
        train: meta.train,
        adam,
        state: meta.state,
        normaliser: meta.normaliser,
        windows: meta.windows,
        scratch: Default::default(),
        ema,
    })
}

#[cfg(test)]
mod tests {
    use super::first_difference;
    use crate::vae::VaeConfig;

    #[test]
    fn the_first_differing_config_field_is_named_with_both_values() {
        let five = VaeConfig {
            goal_dim: 5,
            ..Default::default()
        };
        let three = VaeConfig {
            goal_dim: 3,
            ..five.clone()
        };
        assert_eq!(
            first_difference(&five, &three),
            " in `goal_dim` (checkpoint 5, requested 3)"
        );
        let mut modes = five.clone();
        modes.prior.n_modes += 1;
        assert_eq!(
            first_difference(&five, &modes),
            format!(
                " in `prior.n_modes` (checkpoint {}, requested {})",
                five.prior.n_modes, modes.prior.n_modes
            )
        );
        assert_eq!(first_difference(&five, &five.clone()), "");
    }
}
