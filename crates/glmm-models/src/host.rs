//! Host (f32, single-threaded gemm) inference helpers of the policies: a first layer split into a
//! part shared by every row (the observation / condition, computed once per plan) and a per-row
//! part, batched decoding and re-encoding. The host model copies themselves are
//! [`crate::mlp::HostMlp`], [`crate::vae::HostVae`] and
//! [`crate::legibility_classifier::HostClassifier`].

use crate::bf16::Bf16MlpScratch;
use crate::gmm_prior::GaussianMixture;
use crate::mlp::HostMlp;
use crate::vae::HostVae;

/// Reusable buffers of the helpers below.
#[derive(Clone, Debug, Default)]
pub(crate) struct Work {
    pub(crate) pre: Vec<f32>,
    pub(crate) pre_row: Vec<f32>,
    pub(crate) mlp: [Vec<f32>; 2],
    pub(crate) bf16: Bf16MlpScratch,
}

/// Fills `pre_row` (h0) with the first layer's `bias + shared · W[shared_cols]` (f32).
pub(crate) fn shared_first_row(
    mlp: &HostMlp,
    pre_row: &mut Vec<f32>,
    shared: &[f32],
    shared_cols: std::ops::Range<usize>,
) {
    pre_row.clear();
    pre_row.extend_from_slice(mlp.first_bias());
    if !shared.is_empty() {
        mlp.first_layer_partial(pre_row, shared, 1, shared_cols);
    }
}

#[allow(clippy::too_many_arguments)]
/// Fills `pre` (rows × h0) with `bias + shared · W[shared_cols]` per row, then adds
/// `per_row · W[row_cols]`.
pub(crate) fn split_first_layer(
    mlp: &HostMlp,
    pre: &mut Vec<f32>,
    pre_row: &mut Vec<f32>,
    rows: usize,
    per_row: &[f32],
    row_cols: std::ops::Range<usize>,
    shared: &[f32],
    shared_cols: std::ops::Range<usize>,
) {
    shared_first_row(mlp, pre_row, shared, shared_cols);
    pre.clear();
    for _ in 0..rows {
        pre.extend_from_slice(pre_row);
    }
    mlp.first_layer_partial(pre, per_row, rows, row_cols);
}

/// Decodes `n` latents `z` (n × L) given the condition row into tanh windows.
pub(crate) fn decode_batch(
    vae: &HostVae,
    cond: &[f32],
    z: &[f32],
    n: usize,
    s: &mut Work,
    out: &mut Vec<f32>,
) {
    let l = vae.cfg.latent_dim;
    let c = cond.len();
    split_first_layer(
        &vae.decoder,
        &mut s.pre,
        &mut s.pre_row,
        n,
        z,
        0..l,
        cond,
        l..l + c,
    );
    vae.decoder
        .forward_into(&[], n, Some(&s.pre), &mut s.mlp, out);
    out.iter_mut().for_each(|v| *v = v.tanh());
}

/// log p(μ(τ_i) | s) for the encoder mean of every decoded proposal.
pub(crate) fn reencoded_density(
    vae: &HostVae,
    mix: &GaussianMixture,
    cond: &[f32],
    windows: &[f32],
    n: usize,
    s: &mut Work,
) -> Vec<f64> {
    let w = vae.cfg.window_dim();
    let l = vae.cfg.latent_dim;
    let c = cond.len();
    split_first_layer(
        &vae.encoder,
        &mut s.pre,
        &mut s.pre_row,
        n,
        windows,
        0..w,
        cond,
        w..w + c,
    );
    let mut out = Vec::new();
    vae.encoder
        .forward_into(&[], n, Some(&s.pre), &mut s.mlp, &mut out);
    (0..n)
        .map(|i| {
            let mu: Vec<f64> = out[i * 2 * l..i * 2 * l + l]
                .iter()
                .map(|&v| v as f64)
                .collect();
            mix.log_density(&mu)
        })
        .collect()
}
