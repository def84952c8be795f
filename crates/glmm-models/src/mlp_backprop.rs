//! Hand-written forward and backward passes of the crate's MLPs on host buffers: direct
//! single-threaded [`kernels::matmul()`] calls on the weights held in the candle `Var`s (no copies), fused bias /
//! ReLU loops and reusable tapes. Shared by the VAE step (`vae_backprop.rs`) and the
//! classifier step (`legibility_classifier.rs`); each is checked against candle's
//! autograd in its own tests.

use candle_core::{CpuStorage, Storage, StorageRef, Var};

use crate::error::{Result, invalid_input};
use crate::mlp::ParamSet;

/// General-stride product: `dst (m×n, row-major) (+)= A · B` where `A[i][p] = a[i*a_rs + p*a_cs]`
/// and `B[p][j] = b[p*b_rs + j*b_cs]`, by [`kernels::matmul()`] (fixed order: the same bits on
/// every CPU).
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul_strided(
    dst: &mut [f32],
    a: &[f32],
    a_rs: usize,
    a_cs: usize,
    b: &[f32],
    b_rs: usize,
    b_cs: usize,
    m: usize,
    k: usize,
    n: usize,
    accumulate: bool,
) {
    let view = |data, rs, cs| kernels::MatRef { data, rs, cs };
    kernels::matmul(
        dst,
        n,
        view(a, a_rs, a_cs),
        view(b, b_rs, b_cs),
        m,
        k,
        n,
        accumulate,
    );
}

/// One linear layer viewed in place: weight (out × in, row-major), bias (out).
#[derive(Clone, Copy)]
pub(crate) struct LayerView<'a> {
    pub(crate) w: &'a [f32],
    pub(crate) b: &'a [f32],
    pub(crate) n_in: usize,
    pub(crate) n_out: usize,
}

/// The parameters of a [`ParamSet`] read in place for one hand-written step: a read guard on
/// each `Var`'s storage, held until the value is dropped (so drop it before the optimiser writes
/// the weights). [`HostParams::mlp`] views consecutive (weight, bias) pairs as the layers of one
/// MLP. The one binding of the VAE, classifier and denoiser steps.
pub(crate) struct HostParams<'a> {
    vars: &'a [Var],
    guards: Vec<StorageRef<'a>>,
}

impl<'a> HostParams<'a> {
    /// Locks every parameter of `params` for reading; errors unless each is a contiguous f32
    /// CPU tensor.
    pub(crate) fn lock(params: &'a ParamSet) -> Result<Self> {
        let vars = params.vars();
        let guards: Vec<_> = vars
            .iter()
            .map(|v| v.as_tensor().storage_and_layout().0)
            .collect();
        let this = Self { vars, guards };
        for i in 0..this.vars.len() {
            this.slice(i)?;
        }
        Ok(this)
    }

    /// The data of parameter `i`.
    pub(crate) fn slice(&self, i: usize) -> Result<&[f32]> {
        f32_slice(&self.guards[i], &self.vars[i])
    }

    /// The layers of the MLP whose (weight, bias) pairs start at parameter `offset`, with layer
    /// widths `dims` (input, hidden…, output; see [`mlp_dims`]).
    pub(crate) fn mlp(&self, offset: usize, dims: &[usize]) -> Result<Vec<LayerView<'_>>> {
        (0..dims.len() - 1)
            .map(|i| {
                Ok(LayerView {
                    w: self.slice(offset + 2 * i)?,
                    b: self.slice(offset + 2 * i + 1)?,
                    n_in: dims[i],
                    n_out: dims[i + 1],
                })
            })
            .collect()
    }

    /// Number of parameters (weights and biases).
    pub(crate) fn len(&self) -> usize {
        self.vars.len()
    }

    /// The data of every parameter, in order.
    pub(crate) fn slices(&self) -> Result<Vec<&[f32]>> {
        (0..self.len()).map(|i| self.slice(i)).collect()
    }
}

/// The layer widths of an MLP: `input`, `hidden`…, `output`.
pub(crate) fn mlp_dims(input: usize, hidden: &[usize], output: usize) -> Vec<usize> {
    let mut d = Vec::with_capacity(hidden.len() + 2);
    d.push(input);
    d.extend_from_slice(hidden);
    d.push(output);
    d
}

/// Per-MLP activations kept for the backward pass.
#[derive(Default, Clone, Debug)]
pub(crate) struct Tape {
    /// `inputs[l]` = input of layer l (rows × n_in); inputs[0] is the MLP input.
    pub(crate) inputs: Vec<Vec<f32>>,
    /// The MLP output (rows × n_out of the last layer).
    pub(crate) out: Vec<f32>,
}

pub(crate) fn mlp_forward(layers: &[LayerView<'_>], rows: usize, tape: &mut Tape) {
    let n = layers.len();
    tape.inputs.resize_with(n, Vec::new);
    for (l, ly) in layers.iter().enumerate() {
        let (before, after) = tape.inputs.split_at_mut(l + 1);
        let x = &before[l];
        let dst: &mut Vec<f32> = if l + 1 == n {
            &mut tape.out
        } else {
            &mut after[0]
        };
        dst.clear();
        for _ in 0..rows {
            dst.extend_from_slice(ly.b);
        }
        matmul_strided(
            dst, x, ly.n_in, 1, ly.w, 1, ly.n_in, rows, ly.n_in, ly.n_out, true,
        );
        if l + 1 < n {
            dst.iter_mut().for_each(|v| *v = v.max(0.0));
        }
    }
}

/// Backward through an MLP given d(out) in `dy` (consumed). Writes weight/bias gradients into
/// `gw[l]`, `gb[l]` (overwriting). Returns d(input) if `need_dx`.
pub(crate) fn mlp_backward(
    layers: &[LayerView<'_>],
    tape: &Tape,
    rows: usize,
    mut dy: Vec<f32>,
    gw: &mut [&mut Vec<f32>],
    gb: &mut [&mut Vec<f32>],
    need_dx: bool,
) -> Option<Vec<f32>> {
    for l in (0..layers.len()).rev() {
        let ly = layers[l];
        let x = &tape.inputs[l];
        // dW (out × in) = dYᵀ · X
        gw[l].resize(ly.n_out * ly.n_in, 0.0);
        matmul_strided(
            gw[l], &dy, 1, ly.n_out, x, ly.n_in, 1, ly.n_out, rows, ly.n_in, false,
        );
        gb[l].clear();
        gb[l].resize(ly.n_out, 0.0);
        for r in dy.chunks_exact(ly.n_out) {
            gb[l].iter_mut().zip(r).for_each(|(g, d)| *g += d);
        }
        if l == 0 && !need_dx {
            return None;
        }
        // dX (rows × in) = dY · W
        let mut dx = vec![0f32; rows * ly.n_in];
        matmul_strided(
            &mut dx, &dy, ly.n_out, 1, ly.w, ly.n_in, 1, rows, ly.n_out, ly.n_in, false,
        );
        if l == 0 {
            return Some(dx);
        }
        // Through the ReLU that produced x: x > 0 ⇔ pre-activation > 0.
        dx.iter_mut()
            .zip(x)
            .for_each(|(d, &xi)| *d = if xi > 0.0 { *d } else { 0.0 });
        dy = dx;
    }
    None
}

/// Splits interleaved (weight, bias) gradient buffers into two lists.
pub(crate) fn split_wb(g: &mut [Vec<f32>]) -> (Vec<&mut Vec<f32>>, Vec<&mut Vec<f32>>) {
    let mut ws = Vec::new();
    let mut bs = Vec::new();
    for (i, v) in g.iter_mut().enumerate() {
        if i % 2 == 0 {
            ws.push(v);
        } else {
            bs.push(v);
        }
    }
    (ws, bs)
}

/// The contiguous f32 data of a CPU `Var` (borrowed from its storage guard).
pub(crate) fn f32_slice<'a>(s: &'a Storage, var: &Var) -> Result<&'a [f32]> {
    let l = var.as_tensor().layout();
    match (s, l.contiguous_offsets()) {
        (Storage::Cpu(CpuStorage::F32(v)), Some((a, b))) => Ok(&v[a..b]),
        _ => Err(invalid_input(
            "vae parameters",
            "expected contiguous f32 CPU tensors",
        )),
    }
}
