#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![warn(unnameable_types)]

// Private modules, one path per public item: everything public is re-exported here, flat.
mod adam;
mod bf16;
mod checkpoint;
mod diffusion;
mod error;
mod gmm_prior;
mod host;
mod legibility_classifier;
mod mlp;
mod mlp_backprop;
mod policy;
mod subnormal;
mod training;
mod vae;
mod vae_backprop;
mod windows;

pub use adam::{Adam, AdamConfig};
pub use bf16::{Bf16Backend, Bf16Mlp, Bf16MlpScratch, bf16_backend};
pub use checkpoint::{load_trained, load_trained_expecting};
pub use diffusion::{
    ActionScaling, DdimConfig, Denoiser, DenoiserConfig, DenoiserScratch, DenoiserSource,
    DiffusionPlan, DiffusionPolicy, DiffusionPolicyConfig, DiffusionShape, Guidance, GuideSource,
    HostEps, HostGuide, NoiseAwareClassifier, NoiseAwareClassifierConfig, NoiseSchedule,
    NoiseScheduleConfig, UnetClassifierConfig, UnetClassifierScratch, UnetConfig, UnetDenoiser,
    UnetDenoiserConfig, UnetDenoiserScratch, UnetNoiseAwareClassifier,
};
pub use error::{Error, Result};
/// The old name of [`Error`], kept for one release.
#[deprecated(note = "renamed to `Error`")]
pub type ModelsError = Error;
pub use gmm_prior::{GaussianMixture, GmmParams, GmmPriorConfig, PriorConditioning};
pub use legibility_classifier::{
    ClassifierConfig, ClassifierScratch, HostClassifier, LegibilityClassifier,
};
pub use mlp::{HostMlp, HostTensor, ParamSet, ParamSpec};
pub use policy::{
    GlmmConfig, GlmmPlan, GlmmPolicy, InferencePrecision, OodFilter, Policy, VaePolicy,
    VaePolicyConfig,
};
pub use training::{
    Batch, BatchSampler, BestRecord, CheckpointFiles, EmaConfig, EpochRecord, EvalContext,
    FitObserver, FitOptions, FitReport, HostStep, TrainConfig, TrainableModel, Trained, Trainer,
    TrainerState,
};
pub use vae::{Reconstruction, Vae, VaeConfig, VaeLosses};
pub use vae_backprop::VaeScratch;
pub use windows::{Demo, ObsLayout, ObsNormaliser, TrainingSet, WindowConfig};

/// Number of compute threads candle will use (it reads `RAYON_NUM_THREADS` on every matmul).
///
/// On this crate's target machines (2 cores) candle's default (one thread per core, plus its own
/// barrier pool next to rayon's) makes the small GEMMs of these models 3–4× slower than one
/// thread. Set `RAYON_NUM_THREADS=1` in the environment before the first candle call, or call
/// [`set_single_compute_thread`] at the top of `main` (the benches do).
pub fn compute_threads() -> usize {
    candle_core::utils::get_num_threads()
}

/// Sets `RAYON_NUM_THREADS=1` unless it is already set.
///
/// # Safety
/// Modifies the process environment: call it at the very start of `main`, before any other
/// thread exists (see [`std::env::set_var`]).
pub unsafe fn set_single_compute_thread() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: the caller guarantees no other thread reads or writes the environment.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    }
}
