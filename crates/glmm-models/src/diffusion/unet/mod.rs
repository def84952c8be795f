//! diffusion_policy's conditional 1-D U-Net (Chi et al. 2023) as a second denoiser (issue 31).
//!
//! * [`ops`] — the host kernels (conv1d, transposed conv1d, GroupNorm, Mish, FiLM — forward and
//!   backward, on channels-last f32 buffers), each checked against candle and finite differences;
//! * [`config`] — [`UnetConfig`] and the plan it implies (the peer's blocks, names and quirks);
//! * [`net`] — the whole network's host forward and backward over that plan;
//! * [`reference`] — the same network in candle from differentiable primitives, the autograd
//!   oracle of [`net`];
//! * [`denoiser`] — [`UnetDenoiser`], the ε-prediction network, trained by the crate's Trainer;
//! * [`classifier`] — [`UnetNoiseAwareClassifier`], the noise-aware goal classifier on the
//!   U-Net's down path, with its guidance gradient.

pub(crate) mod classifier;
pub(crate) mod config;
pub(crate) mod denoiser;
pub(crate) mod net;
pub(crate) mod ops;
pub(crate) mod reference;

pub use classifier::{UnetClassifierConfig, UnetClassifierScratch, UnetNoiseAwareClassifier};
pub use config::UnetConfig;
pub use denoiser::{UnetDenoiser, UnetDenoiserConfig, UnetDenoiserScratch};
