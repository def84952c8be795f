//! A denoising diffusion actor over the VAE's action window (beyond the paper: its §3.3 and §8
//! name diffusion classifier guidance as the explicit form of GLMM's best-of-N selection).
//!
//! One paper concept per file:
//! * [`action_scaling`] — min–max scaling of the actions to [−1, 1] (diffusion_policy's
//!   `LinearNormalizer`), shared by the denoiser and the noise-aware classifier;
//! * [`noise_schedule`] — the cosine schedule (Nichol & Dhariwal 2021) and the DDPM / DDIM closed
//!   forms;
//! * [`denoiser`] — the ε-prediction MLP over `x_k ⊕ emb(k) ⊕ s_t ⊕ goal` (with a "no goal" token);
//! * [`ddpm_training`] — ε-prediction MSE with classifier-free goal dropout, trained, checkpointed
//!   and resumed by the crate's [`crate::Trainer`];
//! * [`ddim_sampler`] — DDIM with S ≤ K steps and the classifier-free combination;
//! * [`noise_aware_classifier`] — `P(g | s_t, x_k, k)` trained on noised windows, with its input
//!   gradient;
//! * [`classifier_guidance`] — the ε shift of Dhariwal & Nichol;
//! * [`shape`] — what the denoiser and its guide share ([`DiffusionShape`]), checked when a policy
//!   is built;
//! * [`diffusion_policy`] — the [`crate::Policy`]: unguided, CG(w), CFG(γ), best-of-N.
//! * [`eps_model`] — the denoiser and guide traits the policy takes ([`DenoiserSource`],
//!   [`GuideSource`]), for either network;
//! * [`unet`] — diffusion_policy's conditional 1-D U-Net denoiser and its noise-aware classifier.

pub(crate) mod action_scaling;
pub(crate) mod classifier_guidance;
pub(crate) mod ddim_sampler;
pub(crate) mod ddpm_training;
pub(crate) mod denoiser;
pub(crate) mod diffusion_policy;
pub(crate) mod eps_model;
pub(crate) mod noise_aware_classifier;
pub(crate) mod noise_schedule;
pub(crate) mod shape;
pub(crate) mod unet;

pub use action_scaling::ActionScaling;
pub use ddim_sampler::DdimConfig;
pub use ddpm_training::DenoiserScratch;
pub use denoiser::{Denoiser, DenoiserConfig};
pub use diffusion_policy::{DiffusionPlan, DiffusionPolicy, DiffusionPolicyConfig, Guidance};
pub use eps_model::{DenoiserSource, GuideSource, HostEps, HostGuide};
pub use noise_aware_classifier::{NoiseAwareClassifier, NoiseAwareClassifierConfig};
pub use noise_schedule::{NoiseSchedule, NoiseScheduleConfig};
pub use shape::DiffusionShape;
pub use unet::{
    UnetClassifierConfig, UnetClassifierScratch, UnetConfig, UnetDenoiser, UnetDenoiserConfig,
    UnetDenoiserScratch, UnetNoiseAwareClassifier,
};
