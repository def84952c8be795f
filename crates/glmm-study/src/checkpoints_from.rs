//! Starting a run from another finished run's trained models (robomimic's "evaluate a trained
//! agent"): when two configurations differ only in what the test rollouts roll out
//! ([`ROLLOUT_ONLY`]), the second run's training, by the same code, would give the first run's
//! checkpoints bit for bit (same seed ⇒ same bits on any CPU), so it can take them instead of
//! training again. Models trained by an older commit stay that commit's: the record names it.
//!
//! [`CheckpointSource::copy_into`] checks that, copies the source's `checkpoints/` into the new
//! run's output folder and writes its fingerprint ([`crate::resume`]) with the new
//! configuration and the source's demos hash and classifier parent. The run then resumes every
//! model at its last epoch (each training record says `resumed_from_epoch`), regenerates the
//! demonstrations and checks them against that hash, checks the classifier's parent against the
//! copied VAE checkpoint, and rolls out its own algorithms. The copy is recorded in the folder
//! as [`RECORD_FILE`] ([`CheckpointsFrom`]: where from, what trained them, which fields differ,
//! the copied files' SHA-256).
//!
//! Which fields are rollout-only: the diffusion actor's guidance lists and best-of-N. Neither
//! network's training nor the denoiser's checkpoint selection reads them (it selects by the
//! unguided policy, `diffusion_actor::train`), and the diffusion family comes after the paper's
//! algorithms, with the unguided policy first, so no other algorithm's policy stream moves.
//! Every other field must be equal, with no exemption (a grown `train.n_epochs`, which a resume
//! allows, would train on in the new folder). The list is kept to what the guidance sweep needs:
//! `n_rollouts`, `nth_best` and `ood_drop_fraction` feed no training either and could join it,
//! with a test; `horizon` and `n_proposals` shape checkpoint selection and cannot.
//!
//! Crash safety: the record is written first, then each checkpoint atomically, then the
//! fingerprint. A folder with a fingerprint is left alone (the run's own resume checks it); a
//! folder with checkpoints but neither a fingerprint nor a record from the same source is
//! refused, so nothing of another run's is overwritten.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::StudyConfig;
use crate::error::{Error, Result, io, read_json};
use crate::resume::{
    CHECKPOINT_STEMS, CHECKPOINTS_FROM_RECORD, FILE_NAME as FINGERPRINT, FORMAT_VERSION,
    FieldDifference, Fingerprint, config_value, every_difference, sha256_hex,
};

/// The config fields (dotted paths) in which a run may differ from the run whose checkpoints it
/// takes (module docs).
pub const ROLLOUT_ONLY: [&str; 3] = [
    "diffusion.best_of_n",
    "diffusion.classifier_weights",
    "diffusion.free_scales",
];

/// The record of a copy, in the run's output folder.
pub const RECORD_FILE: &str = CHECKPOINTS_FROM_RECORD;

/// The file a finished study writes just before `timings.json` and `provenance.json`: a
/// source without it has not finished.
const SUMMARY: &str = "summary.json";

/// One copied file: its path in the output folder and the SHA-256 of its bytes.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct FileDigest {
    /// Relative to the output folder, e.g. `checkpoints/vae.best.safetensors`.
    pub file: String,
    /// SHA-256 (hex).
    pub sha256: String,
}

/// What [`RECORD_FILE`] holds.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CheckpointsFrom {
    /// The folder the checkpoints were copied from (canonical).
    pub from: PathBuf,
    /// The folder that trained them: `from`, or the folder `from` itself took them from.
    pub trained_in: PathBuf,
    /// `trained_in`'s `provenance.json` (commit, CPU, versions), when it has one.
    pub trained_by: Option<study_kit::Provenance>,
    /// The fields in which this run's configuration differs from `from`'s (all
    /// [`ROLLOUT_ONLY`]).
    pub differences: Vec<FieldDifference>,
    /// The copied checkpoints.
    pub files: Vec<FileDigest>,
}

/// A finished run's output folder whose checkpoints another run may take.
#[derive(Debug)]
pub struct CheckpointSource {
    dir: PathBuf,
    fingerprint: Fingerprint,
    taken: Option<CheckpointsFrom>,
}

/// The checkpoint files of `dir/checkpoints/`, in [`CHECKPOINT_STEMS`] order (last, then best).
fn checkpoint_files(dir: &Path) -> Vec<PathBuf> {
    let ckpt = dir.join("checkpoints");
    CHECKPOINT_STEMS
        .iter()
        .flat_map(|stem| {
            let f = glmm_models::CheckpointFiles::in_dir(&ckpt, stem);
            [f.last, f.best]
        })
        .filter(|p| p.exists())
        .collect()
}

impl CheckpointSource {
    /// Opens the finished run in `dir`: its fingerprint, and its own [`RECORD_FILE`] if it took
    /// its checkpoints from a third folder.
    ///
    /// # Errors
    /// [`Error::CheckpointsFrom`] when `dir` has no `summary.json` (the run has not finished),
    /// no fingerprint (or one of another format version) or no checkpoint; I/O and JSON errors
    /// naming the file.
    pub fn open(dir: &Path) -> Result<Self> {
        let dir = std::fs::canonicalize(dir).map_err(io(dir, "open the source run's folder"))?;
        let refuse = |reason: &str| Error::CheckpointsFrom {
            from: dir.clone(),
            reason: reason.into(),
        };
        if !dir.join(SUMMARY).exists() {
            return Err(refuse(
                "has no summary.json: the run has not finished, so its models may still train",
            ));
        }
        let fp = dir.join(FINGERPRINT);
        if !fp.exists() {
            return Err(refuse(
                "has no fingerprint.json: what trained it cannot be checked",
            ));
        }
        let fingerprint: Fingerprint = read_json(&fp, "read the source run's fingerprint")?;
        if fingerprint.format_version != FORMAT_VERSION {
            return Err(refuse(&format!(
                "its fingerprint.json has format version {}, this version writes {FORMAT_VERSION}",
                fingerprint.format_version
            )));
        }
        if checkpoint_files(&dir).is_empty() {
            return Err(refuse("holds no checkpoint"));
        }
        let record = dir.join(RECORD_FILE);
        let taken = if record.exists() {
            Some(read_json(
                &record,
                "read the source run's record of its checkpoints",
            )?)
        } else {
            None
        };
        Ok(Self {
            dir,
            fingerprint,
            taken,
        })
    }

    /// The source's folder (canonical).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Every field in which `cfg` differs from the source's configuration, in dotted-path
    /// order, with no exemption (a grown `train.n_epochs` is a difference here); the run may
    /// take the checkpoints when each is [`ROLLOUT_ONLY`] ([`CheckpointSource::blocking`] is
    /// empty).
    ///
    /// # Errors
    /// `cfg` cannot be serialised.
    pub fn differences(&self, cfg: &StudyConfig) -> Result<Vec<FieldDifference>> {
        every_difference(&self.fingerprint.config, cfg)
    }

    /// The differences that are not [`ROLLOUT_ONLY`]: what stops `cfg` from taking the source's
    /// checkpoints.
    ///
    /// # Errors
    /// `cfg` cannot be serialised.
    pub fn blocking(&self, cfg: &StudyConfig) -> Result<Vec<FieldDifference>> {
        let mut d = self.differences(cfg)?;
        d.retain(|d| !ROLLOUT_ONLY.contains(&d.field.as_str()));
        Ok(d)
    }

    /// Copies the source's checkpoints into `cfg.out_dir` and writes its fingerprint and
    /// [`RECORD_FILE`] (module docs). Returns the record, or `None` when `cfg.out_dir` already
    /// has a fingerprint (a run already started there, or a copy already made: the run's
    /// resume checks it).
    ///
    /// # Errors
    /// [`Error::CheckpointsFromMismatch`] naming the first field that is not
    /// [`ROLLOUT_ONLY`]; [`Error::CheckpointsFrom`] when the output folder holds checkpoints
    /// of its own, or a record of a copy from another folder; I/O errors naming the file.
    pub fn copy_into(&self, cfg: &StudyConfig) -> Result<Option<CheckpointsFrom>> {
        cfg.validate()?;
        if let Some(d) = self.blocking(cfg)?.into_iter().next() {
            return Err(Error::CheckpointsFromMismatch {
                from: self.dir.clone(),
                field: d.field,
                stored: d.stored,
                found: d.found,
            });
        }
        let out = &cfg.out_dir;
        if out.join(FINGERPRINT).exists() {
            return Ok(None);
        }
        let record_file = out.join(RECORD_FILE);
        if record_file.exists() {
            let earlier: CheckpointsFrom =
                read_json(&record_file, "read the record of an earlier copy")?;
            if earlier.from != self.dir {
                return Err(Error::CheckpointsFrom {
                    from: self.dir.clone(),
                    reason: format!(
                        "{} holds an unfinished copy from {}: finish it from there, or use a \
                         fresh --out",
                        out.display(),
                        earlier.from.display()
                    ),
                });
            }
        } else if let Some(own) = checkpoint_files(out).first() {
            return Err(Error::CheckpointsFrom {
                from: self.dir.clone(),
                reason: format!(
                    "{} holds the checkpoint {} of its own: use a fresh --out",
                    out.display(),
                    own.display()
                ),
            });
        }
        let sources = checkpoint_files(&self.dir);
        let mut copies = Vec::with_capacity(sources.len());
        let mut files = Vec::with_capacity(sources.len());
        for src in &sources {
            let bytes = std::fs::read(src).map_err(io(src, "read the source checkpoint"))?;
            let rel = src.strip_prefix(&self.dir).unwrap_or(src);
            files.push(FileDigest {
                file: rel.to_string_lossy().into_owned(),
                sha256: sha256_hex(&bytes),
            });
            copies.push((out.join(rel), bytes));
        }
        let (trained_in, trained_by) = match &self.taken {
            Some(t) => (t.trained_in.clone(), t.trained_by.clone()),
            None => (self.dir.clone(), study_kit::Provenance::read(&self.dir)?),
        };
        let record = CheckpointsFrom {
            from: self.dir.clone(),
            trained_in,
            trained_by,
            differences: self.differences(cfg)?,
            files,
        };
        std::fs::create_dir_all(out.join("checkpoints"))
            .map_err(io(&out.join("checkpoints"), "create the checkpoint folder"))?;
        study_kit::fs::write_json_atomic(&record_file, &record)?;
        for (file, bytes) in &copies {
            study_kit::fs::write_atomic(file, bytes)?;
        }
        let fingerprint = Fingerprint {
            config: config_value(cfg)?,
            ..self.fingerprint.clone()
        };
        study_kit::fs::write_json_atomic(&out.join(FINGERPRINT), &fingerprint)?;
        Ok(Some(record))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rollout_only_fields_are_config_fields() {
        // Each name is a path of the serialised config (a renamed field would otherwise make
        // every run refuse, or, worse, a typo allow nothing).
        let cfg = StudyConfig {
            diffusion: Some(Default::default()),
            ..Default::default()
        };
        let v = config_value(&cfg).unwrap();
        for f in ROLLOUT_ONLY {
            let mut at = &v;
            for part in f.split('.') {
                at = at
                    .get(part)
                    .unwrap_or_else(|| panic!("{f}: no `{part}` in the config JSON"));
            }
        }
    }
}
