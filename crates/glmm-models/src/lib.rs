#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod adam;
pub mod bf16;
pub mod checkpoint;
pub mod diffusion;
pub mod error;
pub mod gmm_prior;
pub mod host;
pub mod legibility_classifier;
pub mod mlp;
mod mlp_backprop;
pub mod policy;
pub mod subnormal;
pub mod training;
pub mod vae;
pub mod vae_backprop;
pub mod windows;

pub use adam::{Adam, AdamConfig};
pub use bf16::{Bf16Backend, bf16_backend};
pub use checkpoint::{load_trained, load_trained_expecting};
pub use diffusion::{
    ActionScaling, DdimConfig, Denoiser, DenoiserConfig, DiffusionPlan, DiffusionPolicy,
    DiffusionPolicyConfig, Guidance, NoiseAwareClassifier, NoiseAwareClassifierConfig,
    NoiseSchedule, NoiseScheduleConfig,
};
pub use error::{Error, Result};
/// The old name of [`Error`], kept for one release.
#[deprecated(note = "renamed to `Error`")]
pub type ModelsError = Error;
pub use gmm_prior::{GaussianMixture, GmmPriorConfig, PriorConditioning};
pub use legibility_classifier::{ClassifierConfig, LegibilityClassifier};
pub use policy::{
    GlmmConfig, GlmmPlan, GlmmPolicy, InferencePrecision, OodFilter, Policy, VaePolicy,
    VaePolicyConfig,
};
pub use training::{
    CheckpointFiles, EmaConfig, EpochRecord, EvalContext, FitObserver, FitOptions, FitReport,
    TrainConfig, TrainableModel, Trained, Trainer,
};
pub use vae::{Reconstruction, Vae, VaeConfig};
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
