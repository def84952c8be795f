//! Resuming into an output folder: the folder's [`Fingerprint`] and the checks of [`Resume`].
//!
//! A study run into an `out_dir` that already holds checkpoints continues them (module
//! [`crate::training`]: Resuming). That is only sound if everything that shaped those checkpoints
//! and the folder's other outputs is what the new run would use, so the folder records it in
//! `out_dir/fingerprint.json` ([`FILE_NAME`], written atomically):
//!
//! * `config` — every [`StudyConfig`] field except `out_dir` and `quiet` (where the outputs go
//!   and whether progress is drawn change no result). That includes the fields that only shape
//!   the test rollouts after training (`n_rollouts`, `n_proposals`, `nth_best`,
//!   `ood_drop_fraction`): the test rollouts are redone on every run, but one folder's outputs
//!   (a figure per algorithm, `rollouts.json`, the checkpoints) then belong to one
//!   configuration, and `n_proposals` and `horizon` also shape the checkpoint-selection
//!   rollouts. `demos_path` and `n_demos` are compared as fields too, even when the demos'
//!   bytes are the same;
//! * `demos_sha256` — SHA-256 of the demonstrations file's bytes: the `demos_path` file when
//!   one is given (its content may change under the same path), otherwise the generated
//!   `out_dir/demos.hdf5`. Generated demos are determined by the config, so this only differs
//!   when the demonstrator's code does; it is checked before the folder's file is replaced;
//! * `classifier_parent` — SHA-256 of the VAE checkpoint the classifier's checkpoint selection
//!   ran its GLMM rollouts with (`vae.best.safetensors`, or `vae.last.safetensors` when the VAE
//!   is not evaluated), recorded before the classifier starts training. It is only recorded when
//!   `classifier.selection.eval_every_epochs > 0`: otherwise the classifier's training does not
//!   use the VAE. The VAE and the G-VAE have no parent (their inputs are the config and the
//!   demos).
//!
//! A difference is [`Error::ResumeMismatch`] naming the field by its config path (e.g.
//! `vae.selection.eval_rollouts`), `demos file` or `classifier parent (VAE best checkpoint)`,
//! raised before the folder is changed (for the parent: before the G-VAE and the classifier
//! train). One exception keeps the trainer's "a larger budget continues training": a model's
//! `train.n_epochs` may grow when the recorded value is a multiple of that model's
//! `selection.eval_every_epochs` (or that is 0): then every evaluation the shorter run made is
//! one the longer run makes too, and the result is the longer run's. A grown VAE whose best
//! checkpoint changes is then refused at the classifier's parent.
//!
//! A folder with checkpoints but no fingerprint (written before these checks existed) is refused
//! ([`Error::ResumeWithoutFingerprint`]): the checkpoints record their model, training,
//! normaliser and window configs, but not the selection settings, horizons, proposals or the
//! VAE the classifier was selected against, so adopting them could not be checked.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};

use super::config::StudyConfig;
use crate::error::{Error, Result};

/// The fingerprint's file name in the output folder.
pub const FILE_NAME: &str = "fingerprint.json";

/// Version of the fingerprint layout; another version is refused like any other difference.
pub(crate) const FORMAT_VERSION: u32 = 1;

/// The checkpoint stems of the study's models (`checkpoints/<stem>.{last,best}.safetensors`):
/// VAE, G-VAE, legibility classifier, the diffusion actor's denoiser and noise-aware
/// classifier, and the U-Net actor's ([`crate::diffusion_actor`]; a checkpoint of one network
/// under the other's stem is refused by the trainer, by its kind).
pub(crate) const CHECKPOINT_STEMS: [&str; 7] = [
    "vae",
    "gvae",
    "classifier",
    "denoiser",
    "noise_aware_classifier",
    "unet_denoiser",
    "unet_noise_aware_classifier",
];

/// The record a copy of another run's checkpoints writes first (`crate::checkpoints_from`): a
/// folder with it and no fingerprint holds an unfinished copy.
pub(crate) const CHECKPOINTS_FROM_RECORD: &str = "checkpoints_from.json";

/// The config fields that are not part of the fingerprint.
pub(crate) const UNFINGERPRINTED: [&str; 2] = ["out_dir", "quiet"];

/// Field name of the demonstrations file in [`Error::ResumeMismatch`].
pub const DEMOS_FIELD: &str = "demos file";

/// What an output folder was produced with (`out_dir/fingerprint.json`; module docs).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fingerprint {
    /// The fingerprint file's format (1).
    pub format_version: u32,
    /// The [`StudyConfig`] as JSON without the fields that do not change a result (`out_dir`, `quiet`).
    pub config: Value,
    /// SHA-256 (hex) of the demonstrations file (None until the demos are obtained).
    pub demos_sha256: Option<String>,
    /// The classifier's parent (None when its selection does not use the VAE, or before it
    /// starts).
    pub classifier_parent: Option<CheckpointDigest>,
}

/// The SHA-256 of one checkpoint file.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct CheckpointDigest {
    /// Its file name in `out_dir/checkpoints/`.
    pub checkpoint: String,
    /// SHA-256 of its bytes (hex).
    pub sha256: String,
}

impl std::fmt::Display for CheckpointDigest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "sha256 {} ({})", self.sha256, self.checkpoint)
    }
}

/// SHA-256 of `bytes` as lower-case hex.
pub(crate) fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `cfg` as JSON without the fields that do not change a result (`out_dir`, `quiet`).
pub(crate) fn config_value(cfg: &StudyConfig) -> Result<Value> {
    let mut v = serde_json::to_value(cfg).map_err(|source| Error::Json {
        file: PathBuf::from(FILE_NAME),
        source,
    })?;
    if let Some(m) = v.as_object_mut() {
        for k in UNFINGERPRINTED {
            m.remove(k);
        }
    }
    Ok(v)
}

impl Fingerprint {
    /// The fingerprint of a run of `cfg` before its demos are obtained.
    pub fn of_config(cfg: &StudyConfig) -> Result<Self> {
        Ok(Self {
            format_version: FORMAT_VERSION,
            config: config_value(cfg)?,
            demos_sha256: None,
            classifier_parent: None,
        })
    }
}

/// One differing config field: its dotted path, the recorded and the current value as JSON
/// (`(absent)` when the field is missing on one side).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct FieldDifference {
    /// Dotted config path, e.g. `vae.selection.eval_rollouts`.
    pub field: String,
    /// The recorded value.
    pub stored: String,
    /// The current value.
    pub found: String,
}

fn show(v: Option<&Value>) -> String {
    match v {
        Some(v) => v.to_string(),
        None => "(absent)".into(),
    }
}

fn collect(
    path: &str,
    stored: Option<&Value>,
    found: Option<&Value>,
    out: &mut Vec<FieldDifference>,
) {
    match (stored, found) {
        (Some(Value::Object(a)), Some(Value::Object(b))) => {
            let keys: BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                collect(&p, a.get(k), b.get(k), out);
            }
        }
        (a, b) if a == b => {}
        (a, b) => out.push(FieldDifference {
            field: path.to_string(),
            stored: show(a),
            found: show(b),
        }),
    }
}

/// Every difference between a recorded config (`stored`, JSON) and `cfg`, in the order of the
/// dotted paths (no exemption: what a copy of another run's checkpoints compares,
/// `crate::checkpoints_from`).
pub(crate) fn every_difference(stored: &Value, cfg: &StudyConfig) -> Result<Vec<FieldDifference>> {
    let found = config_value(cfg)?;
    let mut out = Vec::new();
    collect("", Some(stored), Some(&found), &mut out);
    Ok(out)
}

/// The differences between a recorded config (`stored`, JSON) and `cfg`, in the order of the
/// dotted paths, without the allowed ones: a model's `train.n_epochs` that grows from a multiple
/// of its `selection.eval_every_epochs` (module docs).
pub fn config_differences(stored: &Value, cfg: &StudyConfig) -> Result<Vec<FieldDifference>> {
    let mut out = every_difference(stored, cfg)?;
    let grows = |d: &FieldDifference| {
        let training = match d.field.as_str() {
            "vae.train.n_epochs" => &cfg.vae,
            "gvae.train.n_epochs" => &cfg.gvae,
            "classifier.train.n_epochs" => &cfg.classifier,
            _ => return false,
        };
        let (Ok(old), Ok(new)) = (d.stored.parse::<usize>(), d.found.parse::<usize>()) else {
            return false;
        };
        let every = training.selection.eval_every_epochs;
        new >= old && (every == 0 || old.is_multiple_of(every))
    };
    out.retain(|d| !grows(d));
    Ok(out)
}

/// The first checkpoint file of the study in `dir/checkpoints/`, if any.
fn first_checkpoint(dir: &Path, stems: &[&str]) -> Option<PathBuf> {
    let ckpt = dir.join("checkpoints");
    stems.iter().find_map(|stem| {
        let files = glmm_models::CheckpointFiles::in_dir(&ckpt, stem);
        [files.last, files.best].into_iter().find(|p| p.exists())
    })
}

/// The checks of one run against its output folder's [`Fingerprint`] (module docs); the run
/// calls them in order: [`Resume::open`], [`Resume::check_demos`], then (when the classifier is
/// evaluated) [`Resume::check_classifier_parent`].
#[derive(Debug)]
pub struct Resume {
    dir: PathBuf,
    stored: Option<Fingerprint>,
    current: Fingerprint,
}

impl Resume {
    /// Reads `cfg.out_dir`'s fingerprint, if any, and compares its config with `cfg`. Writes
    /// nothing.
    ///
    /// # Errors
    /// [`Error::ResumeMismatch`] for a differing field (the first by dotted path) or format
    /// version; [`Error::ResumeWithoutFingerprint`] when the folder holds checkpoints but no
    /// fingerprint; [`Error::Io`] / [`Error::Json`] for an unreadable fingerprint file.
    pub fn open(cfg: &StudyConfig) -> Result<Self> {
        let dir = cfg.out_dir.clone();
        let file = dir.join(FILE_NAME);
        let mut current = Fingerprint::of_config(cfg)?;
        let stored = match std::fs::read(&file) {
            Ok(bytes) => Some(
                serde_json::from_slice::<Fingerprint>(&bytes).map_err(|source| Error::Json {
                    file: file.clone(),
                    source,
                })?,
            ),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(source) => {
                return Err(Error::Io {
                    file,
                    action: "read the output folder's fingerprint".into(),
                    source,
                });
            }
        };
        match &stored {
            None => {
                // A copy of another run's checkpoints that stopped before its fingerprint
                // (`crate::checkpoints_from`): finishing it is the copy's job, not a resume's.
                let record = dir.join(CHECKPOINTS_FROM_RECORD);
                if record.exists() {
                    let from = std::fs::read(&record)
                        .ok()
                        .and_then(|b| serde_json::from_slice::<Value>(&b).ok())
                        .and_then(|v| v.get("from").and_then(Value::as_str).map(PathBuf::from))
                        .unwrap_or_else(|| record.clone());
                    return Err(Error::CheckpointsFrom {
                        reason: format!(
                            "{} holds an unfinished copy of its checkpoints ({}, no fingerprint.json): \
                             run again with --checkpoints-from {} to finish it, or use a fresh --out",
                            dir.display(),
                            CHECKPOINTS_FROM_RECORD,
                            from.display()
                        ),
                        from,
                    });
                }
                if let Some(checkpoint) = first_checkpoint(&dir, &CHECKPOINT_STEMS) {
                    return Err(Error::ResumeWithoutFingerprint { dir, checkpoint });
                }
            }
            Some(s) => {
                if s.format_version != FORMAT_VERSION {
                    return Err(Error::ResumeMismatch {
                        field: "fingerprint format_version".into(),
                        stored: s.format_version.to_string(),
                        found: FORMAT_VERSION.to_string(),
                        dir,
                    });
                }
                if let Some(d) = config_differences(&s.config, cfg)?.into_iter().next() {
                    return Err(Error::ResumeMismatch {
                        field: d.field,
                        stored: d.stored,
                        found: d.found,
                        dir,
                    });
                }
                // Kept until the classifier's parent is checked again.
                current.classifier_parent = s.classifier_parent.clone();
            }
        }
        Ok(Self {
            dir,
            stored,
            current,
        })
    }

    /// The fingerprint this run has built so far (what [`Resume::write`] writes).
    pub fn fingerprint(&self) -> &Fingerprint {
        &self.current
    }

    /// The output folder's fingerprint file.
    pub fn file(&self) -> PathBuf {
        self.dir.join(FILE_NAME)
    }

    /// Compares the demonstrations file's `bytes` with the recorded hash, then records them
    /// and writes the fingerprint (the first write of a fresh run).
    ///
    /// # Errors
    /// [`Error::ResumeMismatch`] with field [`DEMOS_FIELD`]; a write error.
    pub fn check_demos(&mut self, bytes: &[u8]) -> Result<()> {
        let found = sha256_hex(bytes);
        if let Some(stored) = self.stored.as_ref().and_then(|s| s.demos_sha256.as_ref())
            && *stored != found
        {
            return Err(Error::ResumeMismatch {
                field: DEMOS_FIELD.into(),
                stored: format!("sha256 {stored}"),
                found: format!("sha256 {found}"),
                dir: self.dir.clone(),
            });
        }
        self.current.demos_sha256 = Some(found);
        self.write()
    }

    /// Compares the VAE checkpoint the classifier will be selected with (`vae_checkpoint`, in
    /// `out_dir/checkpoints/`) with the recorded parent, then records it and writes the
    /// fingerprint. Call it before the classifier trains.
    ///
    /// # Errors
    /// [`Error::ResumeMismatch`] with field `classifier parent (VAE best checkpoint)` (or `…
    /// last checkpoint)` when the VAE is not evaluated) if the recorded digest differs, or if
    /// none is recorded but the classifier already has checkpoints; a read or write error.
    pub fn check_classifier_parent(&mut self, vae_checkpoint: &Path) -> Result<()> {
        let bytes = std::fs::read(vae_checkpoint).map_err(|source| Error::Io {
            file: vae_checkpoint.to_path_buf(),
            action: "read the VAE checkpoint the classifier is selected with".into(),
            source,
        })?;
        let name = vae_checkpoint
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let found = CheckpointDigest {
            sha256: sha256_hex(&bytes),
            checkpoint: name,
        };
        let which = if found.checkpoint.contains(".best.") {
            "best"
        } else {
            "last"
        };
        let field = format!("classifier parent (VAE {which} checkpoint)");
        let mismatch = |stored: String| Error::ResumeMismatch {
            field: field.clone(),
            stored,
            found: found.to_string(),
            dir: self.dir.clone(),
        };
        match &self.current.classifier_parent {
            Some(stored) if *stored != found => return Err(mismatch(stored.to_string())),
            Some(_) => {}
            None => {
                if first_checkpoint(&self.dir, &["classifier"]).is_some() {
                    return Err(mismatch("(not recorded)".into()));
                }
            }
        }
        self.current.classifier_parent = Some(found);
        self.write()
    }

    /// Writes the fingerprint built so far to the output folder, atomically.
    pub fn write(&self) -> Result<()> {
        Ok(study_kit::fs::write_json_atomic(
            &self.file(),
            &self.current,
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Profile;

    fn differences(stored: &StudyConfig, found: &StudyConfig) -> Vec<String> {
        config_differences(&config_value(stored).unwrap(), found)
            .unwrap()
            .into_iter()
            .map(|d| d.field)
            .collect()
    }

    #[test]
    fn sha256_is_the_standard_one() {
        // FIPS 180-2, appendix B.1.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn out_dir_and_quiet_are_not_fingerprinted_everything_else_is_named() {
        let a = StudyConfig::for_profile(Profile::Default);
        let b = StudyConfig {
            out_dir: "elsewhere".into(),
            quiet: !a.quiet,
            ..a.clone()
        };
        assert!(differences(&a, &b).is_empty());
        let mut c = a.clone();
        c.vae.selection.eval_rollouts += 1;
        c.vae_model.prior.n_modes += 1;
        c.demos_path = Some("d.hdf5".into());
        assert_eq!(
            differences(&a, &c),
            [
                "demos_path",
                "vae.selection.eval_rollouts",
                "vae_model.prior.n_modes"
            ]
        );
        let d = differences(&a, &c);
        assert_eq!(d.len(), 3);
        let full = config_differences(&config_value(&a).unwrap(), &c).unwrap();
        assert_eq!(full[0].stored, "null");
        assert_eq!(full[0].found, "\"d.hdf5\"");
    }

    #[test]
    fn other_proposal_counts_are_fingerprinted_only_when_given() {
        // Folders written before the field existed have no such key: an empty list must match
        // them, and a non-empty one must not.
        let a = StudyConfig::for_profile(Profile::Default);
        let v = config_value(&a).unwrap();
        assert!(v.get("other_proposal_counts").is_none());
        let b = StudyConfig {
            other_proposal_counts: vec![8, 256],
            ..a.clone()
        };
        assert_eq!(differences(&a, &b), ["other_proposal_counts"]);
        let d = config_differences(&v, &b).unwrap();
        assert_eq!(
            (d[0].stored.as_str(), d[0].found.as_str()),
            ("(absent)", "[8,256]")
        );
    }

    #[test]
    fn a_field_absent_on_one_side_is_named() {
        let a = StudyConfig::for_profile(Profile::Default);
        let mut v = config_value(&a).unwrap();
        v["vae"]["selection"]
            .as_object_mut()
            .unwrap()
            .remove("eval_rollouts");
        v["retired_field"] = Value::from(3);
        let d = config_differences(&v, &a).unwrap();
        assert_eq!(d[0].field, "retired_field");
        assert_eq!(
            (d[0].stored.as_str(), d[0].found.as_str()),
            ("3", "(absent)")
        );
        assert_eq!(d[1].field, "vae.selection.eval_rollouts");
        assert_eq!(d[1].stored, "(absent)");
    }

    #[test]
    fn n_epochs_may_only_grow_from_an_evaluated_epoch() {
        let mut a = StudyConfig::for_profile(Profile::Default);
        a.vae.train.n_epochs = 50;
        a.vae.selection.eval_every_epochs = 25;
        a.classifier.train.n_epochs = 7;
        a.classifier.selection.eval_every_epochs = 0;
        let with = |edit: fn(&mut StudyConfig)| {
            let mut b = a.clone();
            edit(&mut b);
            differences(&a, &b)
        };
        // 50 is a multiple of 25: growing is the longer run.
        assert!(with(|b| b.vae.train.n_epochs = 80).is_empty());
        // Shrinking never is.
        assert_eq!(with(|b| b.vae.train.n_epochs = 25), ["vae.train.n_epochs"]);
        // Without evaluation any growth is.
        assert!(with(|b| b.classifier.train.n_epochs = 9).is_empty());
        let mut c = a.clone();
        c.gvae.train.n_epochs = 30;
        c.gvae.selection.eval_every_epochs = 25;
        let mut d = c.clone();
        // 30 is not a multiple of 25: the short run evaluated epoch 30, the long one would not.
        d.gvae.train.n_epochs = 60;
        assert_eq!(differences(&c, &d), ["gvae.train.n_epochs"]);
    }
}
