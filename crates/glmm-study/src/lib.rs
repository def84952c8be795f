#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

// Each module imports only modules of earlier phases; `study` lists the phases in order.
//
// One path per public item: the modules whose items are the study's vocabulary (its config,
// algorithms, rollouts, tables, summary, resume, the run) are private and re-exported here; the
// phase modules whose names would collide when flattened (`classifier_holdout::measure`,
// `posterior_legibility::measure`, `diffusion_actor::train`, …) are public namespaces with no
// re-export at the root.
mod checkpoints_from;
pub mod classifier_holdout;
mod config;
pub mod demos;
pub mod diagnostics;
pub mod diffusion_actor;
mod error;
pub mod evaluation;
pub mod failure_anatomy;
pub mod figures;
mod policies;
pub mod posterior_legibility;
pub mod progress;
mod resume;
mod rollouts;
pub mod seeds;
mod study;
mod summary;
mod tables;
pub mod training;

pub use checkpoints_from::{
    CheckpointSource, CheckpointsFrom, FileDigest, RECORD_FILE as CHECKPOINTS_FROM_FILE,
    ROLLOUT_ONLY,
};
pub use config::{
    DiffusionStudyConfig, MAX_PROPOSALS, MAX_WEIGHT, MAX_WEIGHTS, ModelTraining, Profile,
    SelectionConfig, StudyConfig, UnetActorConfig, omitted_when_default,
};
pub use error::{Error, Result};
pub use policies::{
    Algorithm, AlgorithmFamily, DiffusionVariant, GlmmVariant, GuidanceWeight, PaperAlgorithms,
    Quantile, RolloutPolicy, Seeded, glmm_rollout, vae_rollout,
};
pub use resume::{
    CheckpointDigest, DEMOS_FIELD, FILE_NAME as FINGERPRINT_FILE, FieldDifference, Fingerprint,
    Resume, config_differences,
};
pub use rollouts::{
    Failure, Rollout, RolloutSeeds, Runs, run_episode, run_rollouts, study_env, success_rate,
};
pub use study::{StudyModels, Timings, run_study, train_all};
pub use summary::{Orderings, PaperNumbers, Summary};
pub use tables::{AlgorithmResult, BASELINES, Comparison, Tables};

/// How a run uses the machine. No field changes a result: the output files are bit-identical
/// for any `jobs` (only `timings.json` and `provenance.json` differ).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunOptions {
    /// Jobs that run at the same time (each on one core, candle on one compute thread): the
    /// G-VAE trains beside the VAE → classifier chain, and the test rollouts of the algorithms
    /// (and the proposal diagnostics) run `jobs` at a time. 0 means one per available core
    /// ([`study_kit::pool::available_jobs`]).
    pub jobs: usize,
}

impl Default for RunOptions {
    /// One job: everything in order on the calling thread.
    fn default() -> Self {
        Self { jobs: 1 }
    }
}

impl RunOptions {
    /// `jobs`, with 0 resolved to the number of available cores.
    pub fn resolved_jobs(&self) -> usize {
        if self.jobs == 0 {
            study_kit::pool::available_jobs()
        } else {
            self.jobs
        }
    }
}

/// Run the whole study with one job; see the module docs for what is written where, and
/// Resuming for what a run into a folder that holds a previous run's checkpoints checks.
pub fn run(cfg: &StudyConfig) -> Result<Summary> {
    run_with(cfg, &RunOptions::default(), &|_| Box::new(()))
}

/// [`run`] with `opts.jobs` concurrent jobs, reporting each model's training progress to an
/// observer that `observers` makes for it ([`training::ObserverFactory`]: called with "VAE",
/// "G-VAE", "classifier") as well as to the progress bars. The phases are [`run_study`]'s.
pub fn run_with(
    cfg: &StudyConfig,
    opts: &RunOptions,
    observers: &training::ObserverFactory<'_>,
) -> Result<Summary> {
    study::run_study(cfg, opts.resolved_jobs(), observers)
}
