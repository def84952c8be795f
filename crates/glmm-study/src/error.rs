//! The error type of the GLMM study.

use std::path::{Path, PathBuf};

/// Errors of the GLMM two-block study.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An operating-system I/O error on `file` (open, create, rename, sync).
    #[error("{}: {action}: {source}", file.display())]
    Io {
        /// The file involved.
        file: PathBuf,
        /// What was being done ("create temporary file", "rename", ...).
        action: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A JSON document could not be serialised or parsed.
    #[error("{}: JSON: {source}", file.display())]
    Json {
        /// The file involved.
        file: PathBuf,
        /// The serde_json error.
        #[source]
        source: serde_json::Error,
    },

    /// A field of the GLMM study configuration is out of range (`field` may be nested, e.g.
    /// `vae.train.n_epochs`).
    #[error("invalid study config: field `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },

    /// A run into an output folder that was produced with something else: a config field
    /// (named by its dotted path, e.g. `vae.selection.eval_rollouts`), the demonstrations file
    /// (`demos file`) or the VAE checkpoint the classifier was selected with (`classifier parent
    /// (VAE best checkpoint)`) differs from the folder's fingerprint (`crate::resume`).
    /// Resuming would mix the two settings in one folder.
    #[error(
        "{}: cannot resume: `{field}` was {stored} in this output folder, now {found}; \
         resuming would mix the two settings: use a fresh --out{}",
        dir.display(),
        n_epochs_hint(.field)
    )]
    ResumeMismatch {
        /// The field that differs.
        field: String,
        /// Its value recorded in the folder (JSON, or a digest).
        stored: String,
        /// Its value in this run.
        found: String,
        /// The output folder.
        dir: PathBuf,
    },

    /// The output folder holds checkpoints but no fingerprint (written by a version without
    /// resume checks): what they were trained with cannot be checked, so they are not resumed.
    #[error(
        "{}: holds the checkpoint {} but no fingerprint.json (written before resume checks \
         existed): the selection settings, horizons and demos it was trained with cannot be \
         checked; use a fresh --out, or delete its checkpoints/ to retrain there",
        dir.display(),
        checkpoint.display()
    )]
    ResumeWithoutFingerprint {
        /// The output folder.
        dir: PathBuf,
        /// A checkpoint found in it.
        checkpoint: PathBuf,
    },

    /// A run cannot take the checkpoints of the finished run in `from`
    /// (`crate::checkpoints_from`): a config field other than the rollout-only ones differs.
    #[error(
        "{}: cannot take its checkpoints: `{field}` was {stored} there, now {found}; only \
         what the test rollouts roll out may differ (diffusion.best_of_n, \
         diffusion.classifier_weights, diffusion.free_scales): train this configuration instead",
        from.display()
    )]
    CheckpointsFromMismatch {
        /// The field that differs (dotted path).
        field: String,
        /// Its value in the source run's fingerprint (JSON).
        stored: String,
        /// Its value in this run (JSON).
        found: String,
        /// The source run's folder.
        from: PathBuf,
    },

    /// A run cannot take the checkpoints of `from`: the source has not finished or has no
    /// fingerprint, or the output folder already holds models of its own (`reason` says which).
    #[error("{}: cannot take its checkpoints: {reason}", from.display())]
    CheckpointsFrom {
        /// The source run's folder.
        from: PathBuf,
        /// What stops it.
        reason: String,
    },

    /// The number of goals (`goals`) and what the scene, a model or the demonstrations hold
    /// differ (issue 30); refused before any training or writing.
    #[error("{what} has {found} cubes (`{field}`), but the study's `goals` is {goals}")]
    GoalCount {
        /// The field or file holding the other number (`scene.layout.n_cubes`, a demos file).
        field: String,
        /// What it is (`the scene`, `demonstration demo_3 of <file>`).
        what: String,
        /// The study's `goals`.
        goals: usize,
        /// What `field` holds.
        found: usize,
    },

    /// A name that is not the display name of an algorithm of the study
    /// ([`crate::Algorithm::name`]).
    #[error("unknown algorithm {found:?}")]
    UnknownAlgorithm {
        /// The name found.
        found: String,
    },

    /// A dataset error (reading, writing or validating the demonstrations).
    #[error(transparent)]
    Dataset(#[from] robomimic::Error),

    /// An error of the scripted demonstrator.
    #[error(transparent)]
    Demonstrator(#[from] demonstrator::Error),

    /// An error of the `glmm-metrics` crate.
    #[error(transparent)]
    Metrics(#[from] glmm_metrics::Error),
    /// A `replays.safetensors` file that cannot be written as the layout says (`legible-replay`).
    #[error(transparent)]
    Replays(#[from] legible_replay::Error),

    /// A run folder's records that `failure_anatomy` cannot read together (an algorithm without
    /// replays, replay and rollout counts that differ, a rollout without frames).
    #[error("{}: {reason}", file.display())]
    FailureAnatomy {
        /// The file involved.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// A rollout whose recorded frames are not one per executed action plus the final state.
    #[error(
        "{algorithm} rollout {index}: {frames} replay frames for {steps} steps (expected steps + 1)"
    )]
    ReplayFrames {
        /// The algorithm.
        algorithm: String,
        /// The rollout's index.
        index: usize,
        /// Frames recorded.
        frames: usize,
        /// Control steps executed.
        steps: usize,
    },
    /// An error of the `legible-stats` crate (a statistical test or interval).
    #[error(transparent)]
    Stats(#[from] legible_stats::Error),

    /// An error of the `glmm-sim` crate.
    #[error(transparent)]
    Sim(#[from] glmm_sim::Error),

    /// An error of the `glmm-models` crate (training, checkpoints, policies).
    #[error(transparent)]
    Models(#[from] glmm_models::Error),

    /// A figure could not be drawn or written.
    #[error(transparent)]
    Figure(#[from] legible_figures::Error),

    /// An atomic write failed.
    #[error(transparent)]
    Write(#[from] study_kit::Error),

    /// The instruction-set switch (`LEGIBLE_ISA`) names no level, or one this CPU lacks.
    #[error(transparent)]
    Isa(#[from] kernels::Error),
}

/// What a shrinking (or oddly grown) `train.n_epochs` may do instead.
fn n_epochs_hint(field: &str) -> &'static str {
    if field.ends_with("train.n_epochs") {
        " (a model's `train.n_epochs` may only grow, from a multiple of its \
         `selection.eval_every_epochs`)"
    } else {
        ""
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// The `Io` error of `action` on `file`, for `map_err`.
pub(crate) fn io(file: &Path, action: &str) -> impl FnOnce(std::io::Error) -> Error {
    let (file, action) = (file.to_path_buf(), action.to_string());
    move |source| Error::Io {
        file,
        action,
        source,
    }
}

/// The JSON document in `file` (`action` names the read in an I/O error).
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(file: &Path, action: &str) -> Result<T> {
    let bytes = std::fs::read(file).map_err(io(file, action))?;
    serde_json::from_slice(&bytes).map_err(|source| Error::Json {
        file: file.to_path_buf(),
        source,
    })
}
