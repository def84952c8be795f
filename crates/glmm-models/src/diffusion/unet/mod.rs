//! diffusion_policy's conditional 1-D U-Net (Chi et al. 2023) as a second denoiser (issue 31).
//!
//! So far only its building blocks: the host kernels of [`ops`] (conv1d, transposed conv1d,
//! GroupNorm, Mish, FiLM — forward and backward, on channels-last f32 buffers), each checked
//! against candle (forward and autograd) and against finite differences in its tests. The
//! network, its candle reference and the trainer follow in later stages.

pub(crate) mod ops;
