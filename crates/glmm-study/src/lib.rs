#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

// Each module imports only modules of earlier phases; `study` lists the phases in order.
pub mod classifier_holdout;
pub mod config;
pub mod demos;
pub mod diagnostics;
pub mod diffusion_actor;
pub mod error;
pub mod evaluation;
pub mod figures;
pub mod policies;
pub mod posterior_legibility;
pub mod progress;
pub mod resume;
pub mod rollouts;
pub mod seeds;
pub mod study;
pub mod summary;
pub mod tables;
pub mod training;

pub use config::{ModelTraining, Profile, SelectionConfig, StudyConfig};
pub use figures::slug;
pub use policies::{Algorithm, AlgorithmFamily, GlmmVariant, Quantile};
pub use resume::{Fingerprint, Resume};
pub use rollouts::{Rollout, Runs};
pub use study::{StudyModels, Timings, run_study, train_all};
pub use summary::Summary;
pub use tables::Tables;

pub use error::{Error, Result};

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
