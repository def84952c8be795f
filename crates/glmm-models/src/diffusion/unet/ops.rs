//! Host kernels of the 1-D U-Net: forward and backward of conv1d, transposed conv1d,
//! GroupNorm, Mish and FiLM on f32 buffers.
//!
//! # Layouts
//! * Activations are **channels-last**: a batch of `B` sequences of length `L` with `C`
//!   channels is `B·L` rows of `C` contiguous floats, row `b·L + t` = sample `b`, time `t`.
//! * Weights keep PyTorch's layouts and are read in place (the `Var` storage, as
//!   [`crate::mlp_backprop::HostParams`] exposes it): `Conv1d` `(C_out, C_in, k)`,
//!   `ConvTranspose1d` `(C_in, C_out, k)`, biases `(C_out)`, GroupNorm γ/β `(C)`. Their
//!   gradients are written in the same layouts.
//! * FiLM's conditioning is one row of `2C` per sample, `[scale | bias]` (the peer's
//!   `embed.reshape(B, 2, C)`), or `C` (bias only, `cond_predict_scale = false`).
//!
//! # Order of operations (the same bits on every CPU)
//! * Every product is one [`matmul_strided`] call, i.e. [`kernels::matmul()`]: each output
//!   element is a sequential chain of fused multiply-adds over the inner dimension, whatever
//!   the SIMD width. Conv1d is im2col, tap-major (`col[(b·L_out + t)·k·C_in + j·C_in + c] =
//!   x[b, t·s + j − p, c]`, zero in the padding: one contiguous copy per tap), and
//!   `Y = bias + col · Wₚᵀ` (bias preloaded into the destination, then accumulated, as
//!   `mlp_forward` does) with `Wₚ[o][j·C_in + c] = W[o][c][j]` packed once per call;
//!   `dWₚ = dYᵀ · col` (unpacked into PyTorch's layout), `dcol = dY · Wₚ`, then col2im.
//!   The transposed conv is the adjoint: `Z = X · W` (`W` as `C_in × C_out·k`), then col2im
//!   into the bias-preloaded output; backward `dZ = im2col(dY)`, `dX = dZ · Wᵀ`, `dW = Xᵀ · dZ`.
//! * The transposed conv packs its weight the same way (`Wₚ[c][j·C_out + o] = W[c][o][j]`), so
//!   that `Z` is tap-major too.
//! * col2im adds into each destination element in increasing window position `t`, then tap
//!   `j` (loops `b`, `t`, `j`, `c`), so the order is fixed by the shapes alone.
//! * Every other reduction (bias gradients, GroupNorm statistics and its backward means,
//!   γ/β gradients, FiLM's scale/bias gradients) accumulates in f64 in increasing row order
//!   (a GroupNorm group: per channel in increasing row, then over its channels in increasing
//!   channel) and is rounded to f32 once.
//! * Mish and its derivative are evaluated in f32 from one exponential of the module's own
//!   (plain arithmetic, so its loops vectorise with the same bits at any width).
//!
//! Shapes the caller gives are checked: bad geometry is [`crate::Error::InvalidConfig`], a
//! sequence too short for the kernel [`crate::Error::InvalidInput`], and a buffer of the wrong
//! length [`crate::Error::DimensionMismatch`]; nothing here panics on user sizes.

use crate::error::{Result, invalid_config, invalid_input};
use crate::mlp_backprop::matmul_strided;
use crate::training::dim_check;

/// The GroupNorm epsilon of PyTorch's default (and the peer's).
pub(crate) const GROUP_NORM_EPS: f64 = 1e-5;

/// `a · b · …` with an error instead of a wrap on overflow.
fn product(what: &str, factors: &[usize]) -> Result<usize> {
    factors.iter().try_fold(1usize, |acc, &f| {
        acc.checked_mul(f)
            .ok_or_else(|| invalid_input(what, "size overflows usize"))
    })
}

/// The sliding window shared by a conv and its transpose: `positions` windows of `kernel` taps
/// over a padded sequence of `len` (window `t`, tap `j` reads position `t·stride + j − padding`).
/// For a conv, `len` is its input length and `positions` its output length; for a transposed
/// conv the other way round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Unfold {
    batch: usize,
    channels: usize,
    len: usize,
    positions: usize,
    kernel: usize,
    stride: usize,
    padding: usize,
}

impl Unfold {
    /// Width of one im2col row, `C·k`.
    fn width(&self) -> usize {
        self.channels * self.kernel
    }

    /// The sequence position read by tap `j` of window `t`, `None` in the padding.
    #[inline]
    fn source(&self, t: usize, j: usize) -> Option<usize> {
        let pos = (t * self.stride + j).checked_sub(self.padding)?;
        (pos < self.len).then_some(pos)
    }

    /// Whether the im2col matrix equals the input (1×1, stride 1, no padding, same length).
    fn is_identity(&self) -> bool {
        self.kernel == 1 && self.stride == 1 && self.padding == 0 && self.len == self.positions
    }

    /// im2col, tap-major: `col[(b·P + t)·k·C + j·C + c] = x[(b·L + pos)·C + c]` (0 in the
    /// padding).
    fn gather(&self, x: &[f32], col: &mut Vec<f32>) {
        let c_n = self.channels;
        col.clear();
        col.reserve(self.batch * self.positions * self.width());
        for b in 0..self.batch {
            for t in 0..self.positions {
                for j in 0..self.kernel {
                    match self.source(t, j) {
                        Some(pos) => col.extend_from_slice(&x[(b * self.len + pos) * c_n..][..c_n]),
                        None => col.resize(col.len() + c_n, 0.0),
                    }
                }
            }
        }
    }

    /// col2im: `dst[(b·L + pos)·C + c] += col[(b·P + t)·k·C + j·C + c]`, loops `b`, `t`, `j`,
    /// `c` (each destination element receives its terms in increasing `t`).
    fn scatter_add(&self, col: &[f32], dst: &mut [f32]) {
        let (c_n, w) = (self.channels, self.width());
        for b in 0..self.batch {
            for t in 0..self.positions {
                let row = &col[(b * self.positions + t) * w..][..w];
                for j in 0..self.kernel {
                    if let Some(pos) = self.source(t, j) {
                        let d = &mut dst[(b * self.len + pos) * c_n..][..c_n];
                        d.iter_mut()
                            .zip(&row[j * c_n..][..c_n])
                            .for_each(|(v, &g)| *v += g);
                    }
                }
            }
        }
    }
}

/// A conv weight as given: PyTorch's layout, or packed tap-major once by the caller (the
/// layer's `pack`; sampling, where the weights do not change between calls).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Weight<'a> {
    Torch(&'a [f32]),
    Packed(&'a [f32]),
}

impl Weight<'_> {
    /// The values (either layout has the same length).
    fn data(&self) -> &[f32] {
        match *self {
            Weight::Torch(w) | Weight::Packed(w) => w,
        }
    }
}

/// `dst[r][j·n + c] = src[r][c·k + j]` for `rows` rows of `n·k`: a weight `(·, n, k)` tap-major.
fn pack_taps(src: &[f32], rows: usize, n: usize, k: usize, dst: &mut Vec<f32>) {
    dst.clear();
    dst.reserve(rows * n * k);
    for r in src.chunks_exact(n * k).take(rows) {
        for j in 0..k {
            dst.extend((0..n).map(|c| r[c * k + j]));
        }
    }
}

/// The inverse of [`pack_taps`]: `dst[r][c·k + j] = src[r][j·n + c]`.
fn unpack_taps(src: &[f32], rows: usize, n: usize, k: usize, dst: &mut Vec<f32>) {
    dst.clear();
    dst.reserve(rows * n * k);
    for r in src.chunks_exact(n * k).take(rows) {
        for c in 0..n {
            dst.extend((0..k).map(|j| r[j * n + c]));
        }
    }
}

/// Makes `v` hold `n` values without clearing them when it already does: for the destination of
/// a product that overwrites every element (`accumulate = false`).
fn sized(v: &mut Vec<f32>, n: usize) {
    if v.len() != n {
        v.clear();
        v.resize(n, 0.0);
    }
}

/// Bias gradient: `db[o] = Σ_rows dy[row, o]` (f64, increasing row).
fn bias_grad(dy: &[f32], width: usize, db: &mut Vec<f32>) {
    let mut acc = vec![0f64; width];
    for r in dy.chunks_exact(width) {
        acc.iter_mut().zip(r).for_each(|(a, &d)| *a += f64::from(d));
    }
    db.clear();
    db.extend(acc.iter().map(|&a| a as f32));
}

/// `rows` copies of `bias` in `dst`.
fn preload_bias(dst: &mut Vec<f32>, bias: &[f32], rows: usize) {
    dst.clear();
    dst.reserve(rows * bias.len());
    for _ in 0..rows {
        dst.extend_from_slice(bias);
    }
}

/// Where a conv's backward writes; `None` skips that gradient (and, for `dw`, its product).
/// Each requested buffer is overwritten.
#[derive(Debug, Default)]
pub(crate) struct ConvGrads<'a> {
    /// Weight gradient, in the weight's layout.
    pub(crate) dw: Option<&'a mut Vec<f32>>,
    /// Bias gradient `(C_out)`.
    pub(crate) db: Option<&'a mut Vec<f32>>,
    /// Input gradient, channels-last like the input.
    pub(crate) dx: Option<&'a mut Vec<f32>>,
}

impl<'a> ConvGrads<'a> {
    /// The gradients of the conv (or linear) layer whose weight and bias are `grads[p]` and
    /// `grads[p + 1]`: those two when `params` is set (else neither), and the input gradient `dx`.
    pub(crate) fn at(
        grads: &'a mut [Vec<f32>],
        p: usize,
        params: bool,
        dx: Option<&'a mut Vec<f32>>,
    ) -> Self {
        if params {
            let (dw, rest) = grads[p..].split_at_mut(1);
            Self {
                dw: Some(&mut dw[0]),
                db: Some(&mut rest[0]),
                dx,
            }
        } else {
            Self {
                dw: None,
                db: None,
                dx,
            }
        }
    }
}

/// Reusable buffers of the convs (the im2col matrix of the forward, or of `dY` for the
/// transposed conv's backward, and the conv's `dcol`).
#[derive(Debug, Default, Clone)]
pub(crate) struct ConvScratch {
    col: Vec<f32>,
    dcol: Vec<f32>,
    /// The weight packed tap-major, and its gradient before unpacking.
    wp: Vec<f32>,
    dwp: Vec<f32>,
}

impl ConvScratch {
    /// The last im2col matrix (conv forward: `(B·L_out) × k·C_in`; transposed conv forward:
    /// `Z`, `(B·L_in) × k·C_out`).
    #[cfg(test)]
    pub(crate) fn col(&self) -> &[f32] {
        &self.col
    }

    /// The last packed weight (`C_out × k·C_in` for a conv).
    #[cfg(test)]
    pub(crate) fn packed_weight(&self) -> &[f32] {
        &self.wp
    }
}

/// Checks the geometry common to both convs.
fn check_geometry(op: &str, c_in: usize, c_out: usize, kernel: usize, stride: usize) -> Result<()> {
    for (name, v) in [
        ("c_in", c_in),
        ("c_out", c_out),
        ("kernel", kernel),
        ("stride", stride),
    ] {
        if v == 0 {
            return Err(invalid_config(format!("{op}.{name}"), "must be at least 1"));
        }
    }
    Ok(())
}

/// `Conv1d(c_in, c_out, kernel, stride, padding)` with PyTorch's weight `(C_out, C_in, k)` and
/// a bias (dilation 1, groups 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Conv1d {
    pub(crate) c_in: usize,
    pub(crate) c_out: usize,
    pub(crate) kernel: usize,
    pub(crate) stride: usize,
    pub(crate) padding: usize,
}

impl Conv1d {
    /// Errors unless every size but `padding` is at least 1.
    pub(crate) fn new(
        c_in: usize,
        c_out: usize,
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> Result<Self> {
        check_geometry("conv1d", c_in, c_out, kernel, stride)?;
        Ok(Self {
            c_in,
            c_out,
            kernel,
            stride,
            padding,
        })
    }

    /// The length-preserving conv of the peer's `Conv1dBlock`: stride 1, padding `k / 2`;
    /// errors unless `kernel` is odd.
    pub(crate) fn same(c_in: usize, c_out: usize, kernel: usize) -> Result<Self> {
        if kernel.is_multiple_of(2) {
            return Err(invalid_config(
                "conv1d.kernel",
                format!("must be odd for a length-preserving conv (padding k / 2), got {kernel}"),
            ));
        }
        Self::new(c_in, c_out, kernel, 1, kernel / 2)
    }

    /// Number of weights, `C_out·C_in·k`.
    pub(crate) fn weight_len(&self) -> usize {
        self.c_out * self.c_in * self.kernel
    }

    /// Output length `(L + 2p − k) / s + 1`; errors if the padded input is shorter than the
    /// kernel.
    pub(crate) fn len_out(&self, len_in: usize) -> Result<usize> {
        // Again here, as the fields are writable.
        check_geometry("conv1d", self.c_in, self.c_out, self.kernel, self.stride)?;
        let padded = self
            .padding
            .checked_mul(2)
            .and_then(|p| p.checked_add(len_in))
            .ok_or_else(|| invalid_input("conv1d input length", "size overflows usize"))?;
        if len_in == 0 || padded < self.kernel {
            return Err(invalid_input(
                "conv1d input length",
                format!(
                    "{len_in} (padded {padded}) is shorter than the kernel {} or empty",
                    self.kernel
                ),
            ));
        }
        Ok((padded - self.kernel) / self.stride + 1)
    }

    fn unfold(&self, batch: usize, len_in: usize) -> Result<Unfold> {
        Ok(Unfold {
            batch,
            channels: self.c_in,
            len: len_in,
            positions: self.len_out(len_in)?,
            kernel: self.kernel,
            stride: self.stride,
            padding: self.padding,
        })
    }

    fn check_params(&self, batch: usize, len_in: usize, x: &[f32], w: &[f32]) -> Result<Unfold> {
        let u = self.unfold(batch, len_in)?;
        dim_check(
            "conv1d input",
            product("conv1d input", &[batch, len_in, self.c_in])?,
            x.len(),
        )?;
        dim_check("conv1d weight", self.weight_len(), w.len())?;
        product("conv1d im2col", &[batch, u.positions, u.width()])?;
        Ok(u)
    }

    /// `y = conv1d(x)`: `x` is `(B·L_in) × C_in`, `y` becomes `(B·L_out) × C_out`. Returns
    /// `L_out`. The weight in PyTorch's layout, packed tap-major here (see
    /// [`Conv1d::forward_with`] for a weight packed once).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forward(
        &self,
        batch: usize,
        len_in: usize,
        x: &[f32],
        w: &[f32],
        bias: &[f32],
        scratch: &mut ConvScratch,
        y: &mut Vec<f32>,
    ) -> Result<usize> {
        self.forward_with(batch, len_in, x, Weight::Torch(w), bias, scratch, y)
    }

    /// The weight `(C_out, C_in, k)` packed tap-major, `C_out × k·C_in` (`Wₚ[o][j·C_in + c]`).
    pub(crate) fn pack(&self, w: &[f32], out: &mut Vec<f32>) -> Result<()> {
        dim_check("conv1d weight", self.weight_len(), w.len())?;
        pack_taps(w, self.c_out, self.c_in, self.kernel, out);
        Ok(())
    }

    /// `forward` with the weight in either layout ([`Weight`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forward_with(
        &self,
        batch: usize,
        len_in: usize,
        x: &[f32],
        w: Weight<'_>,
        bias: &[f32],
        scratch: &mut ConvScratch,
        y: &mut Vec<f32>,
    ) -> Result<usize> {
        let u = self.check_params(batch, len_in, x, w.data())?;
        dim_check("conv1d bias", self.c_out, bias.len())?;
        let rows = batch * u.positions;
        let kw = u.width();
        preload_bias(y, bias, rows);
        let ConvScratch { col, wp, .. } = scratch;
        let col: &[f32] = if u.is_identity() {
            x
        } else {
            u.gather(x, col);
            col
        };
        // Y (rows × C_out) += col (rows × k·C_in) · Wₚᵀ, Wₚ (C_out × k·C_in).
        let wp: &[f32] = match w {
            Weight::Packed(p) => p,
            Weight::Torch(w) if self.kernel == 1 => w,
            Weight::Torch(w) => {
                pack_taps(w, self.c_out, self.c_in, self.kernel, wp);
                wp
            }
        };
        matmul_strided(y, col, kw, 1, wp, 1, kw, rows, kw, self.c_out, true);
        Ok(u.positions)
    }

    /// Backward of [`Conv1d::forward`] given `dy` `(B·L_out) × C_out`; recomputes the im2col
    /// matrix from `x` (so the tape keeps only the input).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward(
        &self,
        batch: usize,
        len_in: usize,
        x: &[f32],
        w: &[f32],
        dy: &[f32],
        scratch: &mut ConvScratch,
        grads: ConvGrads<'_>,
    ) -> Result<()> {
        let u = self.check_params(batch, len_in, x, w)?;
        let rows = batch * u.positions;
        dim_check("conv1d output gradient", rows * self.c_out, dy.len())?;
        let kw = u.width();
        let c_out = self.c_out;
        if let Some(db) = grads.db {
            bias_grad(dy, c_out, db);
        }
        let ConvScratch { col, dcol, wp, dwp } = scratch;
        let k = self.kernel;
        if let Some(dw) = grads.dw {
            let col: &[f32] = if u.is_identity() {
                x
            } else {
                u.gather(x, col);
                col
            };
            // dWₚ (C_out × k·C_in) = dYᵀ · col, then into PyTorch's (C_out, C_in, k).
            let target = if k == 1 { &mut *dw } else { &mut *dwp };
            sized(target, c_out * kw);
            matmul_strided(target, dy, 1, c_out, col, kw, 1, c_out, rows, kw, false);
            if k != 1 {
                unpack_taps(dwp, c_out, self.c_in, k, dw);
            }
        }
        if let Some(dx) = grads.dx {
            let wp: &[f32] = if k == 1 {
                w
            } else {
                pack_taps(w, c_out, self.c_in, k, wp);
                wp
            };
            // dcol (rows × k·C_in) = dY · Wₚ, then col2im; straight into dx when im2col is the
            // identity.
            if u.is_identity() {
                sized(dx, batch * len_in * self.c_in);
                matmul_strided(dx, dy, c_out, 1, wp, kw, 1, rows, c_out, kw, false);
            } else {
                dx.clear();
                dx.resize(batch * len_in * self.c_in, 0.0);
                sized(dcol, rows * kw);
                matmul_strided(dcol, dy, c_out, 1, wp, kw, 1, rows, c_out, kw, false);
                u.scatter_add(dcol, dx);
            }
        }
        Ok(())
    }
}

/// `ConvTranspose1d(c_in, c_out, kernel, stride, padding)` with PyTorch's weight
/// `(C_in, C_out, k)` and a bias (output padding 0, dilation 1, groups 1). The peer's
/// `Upsample1d` is kernel 4, stride 2, padding 1 ([`ConvTranspose1d::upsample`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ConvTranspose1d {
    pub(crate) c_in: usize,
    pub(crate) c_out: usize,
    pub(crate) kernel: usize,
    pub(crate) stride: usize,
    pub(crate) padding: usize,
}

impl ConvTranspose1d {
    /// Errors unless every size but `padding` is at least 1.
    pub(crate) fn new(
        c_in: usize,
        c_out: usize,
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> Result<Self> {
        check_geometry("conv_transpose1d", c_in, c_out, kernel, stride)?;
        Ok(Self {
            c_in,
            c_out,
            kernel,
            stride,
            padding,
        })
    }

    /// The peer's `Upsample1d(d)`: `ConvTranspose1d(d, d, 4, 2, 1)`, doubling the length.
    pub(crate) fn upsample(channels: usize) -> Result<Self> {
        Self::new(channels, channels, 4, 2, 1)
    }

    /// Number of weights, `C_in·C_out·k`.
    pub(crate) fn weight_len(&self) -> usize {
        self.c_in * self.c_out * self.kernel
    }

    /// Output length `(L − 1)·s − 2p + k`; errors if it is not positive or `L = 0`.
    pub(crate) fn len_out(&self, len_in: usize) -> Result<usize> {
        check_geometry(
            "conv_transpose1d",
            self.c_in,
            self.c_out,
            self.kernel,
            self.stride,
        )?;
        let full = len_in
            .checked_sub(1)
            .and_then(|l| l.checked_mul(self.stride))
            .and_then(|l| l.checked_add(self.kernel));
        match full.and_then(|f| f.checked_sub(self.padding.checked_mul(2)?)) {
            Some(n) if n > 0 => Ok(n),
            _ => Err(invalid_input(
                "conv_transpose1d input length",
                format!(
                    "{len_in} gives no output with kernel {}, stride {}, padding {}",
                    self.kernel, self.stride, self.padding
                ),
            )),
        }
    }

    /// The window over the **output**: the transposed conv scatters input row `t` to output
    /// positions `t·s + j − p`.
    fn unfold(&self, batch: usize, len_in: usize) -> Result<Unfold> {
        Ok(Unfold {
            batch,
            channels: self.c_out,
            len: self.len_out(len_in)?,
            positions: len_in,
            kernel: self.kernel,
            stride: self.stride,
            padding: self.padding,
        })
    }

    fn check_params(&self, batch: usize, len_in: usize, x: &[f32], w: &[f32]) -> Result<Unfold> {
        let u = self.unfold(batch, len_in)?;
        dim_check(
            "conv_transpose1d input",
            product("conv_transpose1d input", &[batch, len_in, self.c_in])?,
            x.len(),
        )?;
        dim_check("conv_transpose1d weight", self.weight_len(), w.len())?;
        product("conv_transpose1d columns", &[batch, len_in, u.width()])?;
        product("conv_transpose1d output", &[batch, u.len, self.c_out])?;
        Ok(u)
    }

    /// The weight `(C_in, C_out, k)` packed tap-major, `C_in × k·C_out` (`Wₚ[c][j·C_out + o]`).
    pub(crate) fn pack(&self, w: &[f32], out: &mut Vec<f32>) -> Result<()> {
        dim_check("conv_transpose1d weight", self.weight_len(), w.len())?;
        pack_taps(w, self.c_in, self.c_out, self.kernel, out);
        Ok(())
    }

    /// `y = conv_transpose1d(x)`: `x` is `(B·L_in) × C_in`, `y` becomes `(B·L_out) × C_out`.
    /// Returns `L_out`. The weight in PyTorch's layout or packed by [`ConvTranspose1d::pack`].
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forward(
        &self,
        batch: usize,
        len_in: usize,
        x: &[f32],
        w: Weight<'_>,
        bias: &[f32],
        scratch: &mut ConvScratch,
        y: &mut Vec<f32>,
    ) -> Result<usize> {
        let u = self.check_params(batch, len_in, x, w.data())?;
        dim_check("conv_transpose1d bias", self.c_out, bias.len())?;
        let rows = batch * len_in;
        let kw = u.width();
        // Z (rows × k·C_out) = X (rows × C_in) · Wₚ (C_in × k·C_out, tap-major).
        let ConvScratch { col: z, wp, .. } = scratch;
        let wp: &[f32] = match w {
            Weight::Packed(p) => p,
            Weight::Torch(w) => {
                pack_taps(w, self.c_in, self.c_out, self.kernel, wp);
                wp
            }
        };
        sized(z, rows * kw);
        matmul_strided(z, x, self.c_in, 1, wp, kw, 1, rows, self.c_in, kw, false);
        preload_bias(y, bias, batch * u.len);
        u.scatter_add(z, y);
        Ok(u.len)
    }

    /// Backward of [`ConvTranspose1d::forward`] given `dy` `(B·L_out) × C_out`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward(
        &self,
        batch: usize,
        len_in: usize,
        x: &[f32],
        w: &[f32],
        dy: &[f32],
        scratch: &mut ConvScratch,
        grads: ConvGrads<'_>,
    ) -> Result<()> {
        let u = self.check_params(batch, len_in, x, w)?;
        dim_check(
            "conv_transpose1d output gradient",
            batch * u.len * self.c_out,
            dy.len(),
        )?;
        let rows = batch * len_in;
        let kw = u.width();
        if let Some(db) = grads.db {
            bias_grad(dy, self.c_out, db);
        }
        if grads.dw.is_none() && grads.dx.is_none() {
            return Ok(());
        }
        // dZ (rows × k·C_out) = im2col(dY) at the positions the forward scattered to.
        let ConvScratch {
            col: dz, wp, dwp, ..
        } = scratch;
        u.gather(dy, dz);
        if let Some(dw) = grads.dw {
            // dWₚ (C_in × k·C_out) = Xᵀ · dZ, then into PyTorch's (C_in, C_out, k).
            sized(dwp, self.c_in * kw);
            matmul_strided(dwp, x, 1, self.c_in, dz, kw, 1, self.c_in, rows, kw, false);
            unpack_taps(dwp, self.c_in, self.c_out, self.kernel, dw);
        }
        if let Some(dx) = grads.dx {
            // dX (rows × C_in) = dZ · Wₚᵀ
            pack_taps(w, self.c_in, self.c_out, self.kernel, wp);
            sized(dx, rows * self.c_in);
            matmul_strided(dx, dz, kw, 1, wp, 1, kw, rows, kw, self.c_in, false);
        }
        Ok(())
    }
}

/// `GroupNorm(groups, channels)` with eps [`GROUP_NORM_EPS`] and per-channel γ/β, over
/// channels-last `(B·L) × C`: group `g` of sample `b` is channels `g·C/G .. (g+1)·C/G` at
/// every time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GroupNorm {
    pub(crate) channels: usize,
    pub(crate) groups: usize,
    pub(crate) eps: f64,
}

/// What [`GroupNorm::backward`] needs from the forward.
#[derive(Debug, Default, Clone)]
pub(crate) struct GroupNormTape {
    /// The normalised input `x̂ = (x − μ)·rstd` (rounded to f32), `(B·L) × C`.
    pub(crate) xhat: Vec<f32>,
    /// `1 / sqrt(var + eps)` per (sample, group), `B × G`.
    pub(crate) rstd: Vec<f64>,
}

impl GroupNorm {
    /// Errors unless `groups ≥ 1` divides `channels ≥ 1`.
    pub(crate) fn new(channels: usize, groups: usize) -> Result<Self> {
        Self::check_groups(channels, groups)?;
        Ok(Self {
            channels,
            groups,
            eps: GROUP_NORM_EPS,
        })
    }

    fn check_groups(channels: usize, groups: usize) -> Result<()> {
        if groups == 0 || channels == 0 {
            return Err(invalid_config(
                "group_norm.n_groups",
                format!("channels ({channels}) and groups ({groups}) must be at least 1"),
            ));
        }
        if !channels.is_multiple_of(groups) {
            return Err(invalid_config(
                "group_norm.n_groups",
                format!("{groups} groups do not divide {channels} channels"),
            ));
        }
        Ok(())
    }

    fn check(&self, batch: usize, len: usize, x_len: usize, gamma: &[f32]) -> Result<()> {
        Self::check_groups(self.channels, self.groups)?;
        if len == 0 {
            return Err(invalid_input(
                "group_norm input length",
                "must be at least 1",
            ));
        }
        dim_check(
            "group_norm input",
            product("group_norm input", &[batch, len, self.channels])?,
            x_len,
        )?;
        dim_check("group_norm gamma", self.channels, gamma.len())
    }

    /// `y = γ·x̂ + β`, statistics per (sample, group) in f64 (mean, then the mean squared
    /// deviation; biased variance as PyTorch), each accumulated per channel in increasing time,
    /// then over the group's channels in increasing channel; `x̂ = (x − μ)·rstd` in f32.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forward(
        &self,
        batch: usize,
        len: usize,
        x: &[f32],
        gamma: &[f32],
        beta: &[f32],
        tape: &mut GroupNormTape,
        y: &mut Vec<f32>,
    ) -> Result<()> {
        self.check(batch, len, x.len(), gamma)?;
        dim_check("group_norm beta", self.channels, beta.len())?;
        let (c_n, g_n) = (self.channels, self.groups);
        let cg = c_n / g_n;
        let n = (len * cg) as f64;
        tape.rstd.clear();
        sized(&mut tape.xhat, x.len());
        sized(y, x.len());
        let mut acc = vec![0f64; c_n];
        let mut mean = vec![0f64; g_n];
        let mut m2 = vec![0f64; g_n];
        // Per channel, expanded from the groups, so that the elementwise passes vectorise.
        let (mut mean_c, mut rstd_c) = (vec![0f64; c_n], vec![0f64; c_n]);
        let (mut mean32, mut rstd32) = (vec![0f32; c_n], vec![0f32; c_n]);
        for b in 0..batch {
            let xs = &x[b * len * c_n..][..len * c_n];
            // Σ_t per channel (increasing t), then Σ over a group's channels (increasing c).
            acc.iter_mut().for_each(|a| *a = 0.0);
            for row in xs.chunks_exact(c_n) {
                acc.iter_mut()
                    .zip(row)
                    .for_each(|(a, &v)| *a += f64::from(v));
            }
            for (m, grp) in mean.iter_mut().zip(acc.chunks_exact(cg)) {
                *m = grp.iter().sum::<f64>() / n;
            }
            for (mc, grp) in mean_c.chunks_exact_mut(cg).zip(&mean) {
                mc.iter_mut().for_each(|v| *v = *grp);
            }
            acc.iter_mut().for_each(|a| *a = 0.0);
            for row in xs.chunks_exact(c_n) {
                for ((a, &v), &m) in acc.iter_mut().zip(row).zip(&mean_c) {
                    let d = f64::from(v) - m;
                    *a += d * d;
                }
            }
            for (s2, grp) in m2.iter_mut().zip(acc.chunks_exact(cg)) {
                *s2 = grp.iter().sum::<f64>();
            }
            let first = tape.rstd.len();
            tape.rstd
                .extend(m2.iter().map(|&s| 1.0 / (s / n + self.eps).sqrt()));
            for (rc, &r) in rstd_c.chunks_exact_mut(cg).zip(&tape.rstd[first..]) {
                rc.iter_mut().for_each(|v| *v = r);
            }
            // The elementwise pass in f32 (the statistics stay f64), as PyTorch's.
            for c in 0..c_n {
                mean32[c] = mean_c[c] as f32;
                rstd32[c] = rstd_c[c] as f32;
            }
            let xh = &mut tape.xhat[b * len * c_n..][..len * c_n];
            let ys = &mut y[b * len * c_n..][..len * c_n];
            for ((row, xr), yr) in xs
                .chunks_exact(c_n)
                .zip(xh.chunks_exact_mut(c_n))
                .zip(ys.chunks_exact_mut(c_n))
            {
                for c in 0..c_n {
                    let h = (row[c] - mean32[c]) * rstd32[c];
                    xr[c] = h;
                    yr[c] = h * gamma[c] + beta[c];
                }
            }
        }
        Ok(())
    }

    /// Backward of [`GroupNorm::forward`] given `dy` `(B·L) × C`:
    /// `dx = rstd·(ĝ − mean(ĝ) − x̂·mean(ĝ·x̂))` with `ĝ = dy·γ` (means per (sample, group)),
    /// `dγ = Σ dy·x̂`, `dβ = Σ dy` (sums over samples and time) — the sums in f64, the
    /// elementwise `dx` in f32. `dgamma`/`dbeta`
    /// are skipped when `None`; each requested buffer is overwritten.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward(
        &self,
        batch: usize,
        len: usize,
        tape: &GroupNormTape,
        gamma: &[f32],
        dy: &[f32],
        dx: &mut Vec<f32>,
        dgamma: Option<&mut Vec<f32>>,
        dbeta: Option<&mut Vec<f32>>,
    ) -> Result<()> {
        self.check(batch, len, dy.len(), gamma)?;
        dim_check("group_norm tape x̂", dy.len(), tape.xhat.len())?;
        dim_check("group_norm tape rstd", batch * self.groups, tape.rstd.len())?;
        let (c_n, g_n) = (self.channels, self.groups);
        let cg = c_n / g_n;
        let n = (len * cg) as f64;
        sized(dx, dy.len());
        let (mut a1, mut a2) = (vec![0f64; c_n], vec![0f64; c_n]);
        let (mut m1, mut m2) = (vec![0f64; c_n], vec![0f64; c_n]);
        let mut rstd_c = vec![0f64; c_n];
        let (mut m1_32, mut m2_32, mut r32) = (vec![0f32; c_n], vec![0f32; c_n], vec![0f32; c_n]);
        let gam: Vec<f64> = gamma.iter().map(|&g| f64::from(g)).collect();
        for b in 0..batch {
            let span = b * len * c_n..(b + 1) * len * c_n;
            let (dys, xh) = (&dy[span.clone()], &tape.xhat[span.clone()]);
            // Σ_t per channel (increasing t), then over a group's channels (increasing c).
            a1.iter_mut().for_each(|m| *m = 0.0);
            a2.iter_mut().for_each(|m| *m = 0.0);
            for (dr, xr) in dys.chunks_exact(c_n).zip(xh.chunks_exact(c_n)) {
                for c in 0..c_n {
                    let gh = f64::from(dr[c]) * gam[c];
                    a1[c] += gh;
                    a2[c] += gh * f64::from(xr[c]);
                }
            }
            let rstd = &tape.rstd[b * g_n..][..g_n];
            for g in 0..g_n {
                let s1 = a1[g * cg..][..cg].iter().sum::<f64>() / n;
                let s2 = a2[g * cg..][..cg].iter().sum::<f64>() / n;
                m1[g * cg..][..cg].iter_mut().for_each(|v| *v = s1);
                m2[g * cg..][..cg].iter_mut().for_each(|v| *v = s2);
                rstd_c[g * cg..][..cg].iter_mut().for_each(|v| *v = rstd[g]);
            }
            // The elementwise pass in f32 (the means stay f64).
            for c in 0..c_n {
                m1_32[c] = m1[c] as f32;
                m2_32[c] = m2[c] as f32;
                r32[c] = rstd_c[c] as f32;
            }
            let dxs = &mut dx[span];
            for ((dr, xr), out) in dys
                .chunks_exact(c_n)
                .zip(xh.chunks_exact(c_n))
                .zip(dxs.chunks_exact_mut(c_n))
            {
                for c in 0..c_n {
                    let gh = dr[c] * gamma[c];
                    out[c] = r32[c] * ((gh - m1_32[c]) - xr[c] * m2_32[c]);
                }
            }
        }
        if dgamma.is_some() || dbeta.is_some() {
            let mut sg = vec![0f64; c_n];
            let mut sb = vec![0f64; c_n];
            for (dr, xr) in dy.chunks_exact(c_n).zip(tape.xhat.chunks_exact(c_n)) {
                for c in 0..c_n {
                    sg[c] += f64::from(dr[c]) * f64::from(xr[c]);
                    sb[c] += f64::from(dr[c]);
                }
            }
            if let Some(dg) = dgamma {
                dg.clear();
                dg.extend(sg.iter().map(|&v| v as f32));
            }
            if let Some(db) = dbeta {
                db.clear();
                db.extend(sb.iter().map(|&v| v as f32));
            }
        }
        Ok(())
    }
}

/// `eˣ` in f32 for `x ∈ [−87, 20]` from `+`, `−`, `×` and bit operations only, so that a loop
/// of it vectorises and every element has the same bits whatever the SIMD width (no libm call,
/// no fused multiply-add: Rust never contracts): `x = k·ln 2 + r` with `k` the nearest integer
/// to `x·log₂e` (the 1.5·2²³ rounding trick), `|r| ≤ ln 2 / 2`, `e^r` by its Taylor polynomial
/// of degree 8 in Horner form (truncation below 3e-9 relative), times `2^k` built from its bits.
/// Within 2 units of f32's last place of libm's `exp` (tested).
#[inline(always)]
fn exp_bounded(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // Cephes' split of ln 2: the high part has 9 significant bits, so k·LN2_HI is exact.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const ROUND: f32 = 12_582_912.0; // 1.5·2²³: the ulp of x·log₂e + ROUND is 1
    let t = x * LOG2E + ROUND;
    let k = t - ROUND;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // k = bits(t) − bits(ROUND) for |k| < 2²²; 2^k = bits (k + 127) << 23 for k ∈ [−126, 127].
    let k_int = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    p * f32::from_bits(((k_int + 127) as u32) << 23)
}

/// Mish and its derivative at `x`, in f32 from one [`exp_bounded`] (PyTorch's and candle's
/// Mish are f32 too): with `n = eˣ(eˣ + 2)`, `tanh(softplus x) = n / (n + 2)`,
/// `mish = x·n/(n + 2)` and `mish' = t + x·σ(x)·(1 − t²)` with `1 − t = 2/(n + 2)`,
/// `σ = eˣ/(1 + eˣ)`. For `x > 20` both are exact in f32 as `(x, 1)`; below −87, where both
/// are below 2e-36 in magnitude, they are `(−0, −0)`, without overflow or NaN (`−∞` included);
/// NaN propagates. Branch-free (selects), so that its loops vectorise.
#[inline(always)]
fn mish_and_grad(x: f32) -> (f32, f32) {
    // `if` rather than `max`/`min`, which would drop a NaN.
    let xc = if x < -87.0 { -87.0 } else { x };
    let xc = if xc > 20.0 { 20.0 } else { xc };
    let e = exp_bounded(xc);
    let n = e * (e + 2.0);
    let inv = 1.0 / (n + 2.0);
    let t = n * inv;
    let sigma = e / (1.0 + e);
    let grad = t + xc * sigma * (2.0 * inv) * (1.0 + t);
    let (m, g) = if x > 20.0 { (x, 1.0) } else { (xc * t, grad) };
    if x < -87.0 { (-0.0, -0.0) } else { (m, g) }
}

/// `mish(x) = x·tanh(softplus(x))`.
pub(crate) fn mish(x: f32) -> f32 {
    mish_and_grad(x).0
}

/// `y = mish(x)` elementwise (`y` is overwritten, same length as `x`).
pub(crate) fn mish_forward(x: &[f32], y: &mut Vec<f32>) {
    y.clear();
    y.extend(x.iter().map(|&v| mish(v)));
}

/// `y = mish(x)` and `dydx = mish'(x)` elementwise, from one `exp` per element (both
/// overwritten): the derivative kept for [`mish_backward_with`], so the backward needs no `exp`.
pub(crate) fn mish_forward_with_grad(x: &[f32], y: &mut Vec<f32>, dydx: &mut Vec<f32>) {
    sized(y, x.len());
    sized(dydx, x.len());
    for ((yo, go), &v) in y.iter_mut().zip(dydx.iter_mut()).zip(x) {
        let (m, g) = mish_and_grad(v);
        *yo = m;
        *go = g;
    }
}

/// Backward of Mish given its derivative at the input (from [`mish_forward_with_grad`]):
/// `grad` holds `dy` and becomes `dy·mish'(x)`, the same bits as [`mish_backward`].
pub(crate) fn mish_backward_with(dydx: &[f32], grad: &mut [f32]) -> Result<()> {
    dim_check("mish gradient", dydx.len(), grad.len())?;
    grad.iter_mut().zip(dydx).for_each(|(g, &d)| *g *= d);
    Ok(())
}

/// `mish` in place.
pub(crate) fn mish_inplace(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = mish(*x));
}

/// Backward of Mish at its input `x`: `grad` holds `dy` and becomes `dx = dy·mish'(x)`.
pub(crate) fn mish_backward(x: &[f32], grad: &mut [f32]) -> Result<()> {
    dim_check("mish gradient", x.len(), grad.len())?;
    grad.iter_mut()
        .zip(x)
        .for_each(|(g, &v)| *g *= mish_and_grad(v).1);
    Ok(())
}

/// FiLM over channels-last `(B·L) × C`: `out[b, t, c] = scale[b, c]·h[b, t, c] + bias[b, c]`
/// (the peer's `cond_predict_scale = true`) or `h + bias` (`false`). The conditioning `e` is
/// `B × 2C` (`[scale | bias]`) or `B × C` (bias only).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Film {
    pub(crate) channels: usize,
    pub(crate) predict_scale: bool,
}

impl Film {
    /// Errors if `channels` is 0.
    pub(crate) fn new(channels: usize, predict_scale: bool) -> Result<Self> {
        if channels == 0 {
            return Err(invalid_config("film.channels", "must be at least 1"));
        }
        Ok(Self {
            channels,
            predict_scale,
        })
    }

    /// Width of one conditioning row, `2C` or `C`.
    pub(crate) fn cond_width(&self) -> usize {
        if self.predict_scale {
            2 * self.channels
        } else {
            self.channels
        }
    }

    fn check(&self, batch: usize, len: usize, h_len: usize, e: &[f32]) -> Result<()> {
        if self.channels == 0 {
            return Err(invalid_config("film.channels", "must be at least 1"));
        }
        dim_check(
            "film input",
            product("film input", &[batch, len, self.channels])?,
            h_len,
        )?;
        dim_check(
            "film conditioning",
            product("film conditioning", &[batch, self.cond_width()])?,
            e.len(),
        )
    }

    /// `out = scale·h + bias` (`out` is overwritten).
    pub(crate) fn forward(
        &self,
        batch: usize,
        len: usize,
        h: &[f32],
        e: &[f32],
        out: &mut Vec<f32>,
    ) -> Result<()> {
        self.check(batch, len, h.len(), e)?;
        let (c_n, w) = (self.channels, self.cond_width());
        sized(out, h.len());
        if len == 0 {
            return Ok(());
        }
        for ((hb, ob), eb) in h
            .chunks_exact(len * c_n)
            .zip(out.chunks_exact_mut(len * c_n))
            .zip(e.chunks_exact(w))
        {
            let bias = &eb[w - c_n..];
            for (hr, or) in hb.chunks_exact(c_n).zip(ob.chunks_exact_mut(c_n)) {
                if self.predict_scale {
                    let scale = &eb[..c_n];
                    for c in 0..c_n {
                        or[c] = scale[c] * hr[c] + bias[c];
                    }
                } else {
                    for c in 0..c_n {
                        or[c] = hr[c] + bias[c];
                    }
                }
            }
        }
        Ok(())
    }

    /// Backward of [`Film::forward`] given `dout`: `dh = scale·dout` (or `dout`),
    /// `dscale[b, c] = Σ_t dout·h`, `dbias[b, c] = Σ_t dout` (f64, increasing `t`), written as
    /// `de` in `e`'s layout. Each buffer is overwritten.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward(
        &self,
        batch: usize,
        len: usize,
        h: &[f32],
        e: &[f32],
        dout: &[f32],
        dh: &mut Vec<f32>,
        de: &mut Vec<f32>,
    ) -> Result<()> {
        self.check(batch, len, h.len(), e)?;
        dim_check("film output gradient", h.len(), dout.len())?;
        let (c_n, w) = (self.channels, self.cond_width());
        sized(dh, h.len());
        sized(de, e.len());
        if len == 0 {
            return Ok(());
        }
        let mut acc = vec![0f64; w];
        for (((hb, db), dhb), (eb, deb)) in h
            .chunks_exact(len * c_n)
            .zip(dout.chunks_exact(len * c_n))
            .zip(dh.chunks_exact_mut(len * c_n))
            .zip(e.chunks_exact(w).zip(de.chunks_exact_mut(w)))
        {
            acc.iter_mut().for_each(|a| *a = 0.0);
            let (acc_s, acc_b) = acc.split_at_mut(w - c_n);
            for ((hr, dr), dhr) in hb
                .chunks_exact(c_n)
                .zip(db.chunks_exact(c_n))
                .zip(dhb.chunks_exact_mut(c_n))
            {
                for c in 0..c_n {
                    acc_b[c] += f64::from(dr[c]);
                }
                if self.predict_scale {
                    for c in 0..c_n {
                        acc_s[c] += f64::from(dr[c]) * f64::from(hr[c]);
                        dhr[c] = eb[c] * dr[c];
                    }
                } else {
                    dhr.copy_from_slice(dr);
                }
            }
            deb.iter_mut().zip(&acc).for_each(|(d, &a)| *d = a as f32);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;
    use candle_core::{Device, Module as _, Tensor, Var};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const CPU: Device = Device::Cpu;

    fn rand_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    fn var(v: &[f32], shape: &[usize]) -> Var {
        Var::from_vec(v.to_vec(), shape, &CPU).unwrap()
    }

    fn flat(t: &Tensor) -> Vec<f32> {
        t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
    }

    /// Channels-last `(B, L, C)` ↔ candle's `(B, C, L)`.
    fn swap_lc(t: &Tensor) -> Tensor {
        t.transpose(1, 2).unwrap().contiguous().unwrap()
    }

    fn grad(g: &candle_core::backprop::GradStore, v: &Var) -> Vec<f32> {
        flat(g.get(v.as_tensor()).expect("an autograd gradient"))
    }

    /// Asserts `max |got − want| ≤ tol · max(max |want|, 1e-3)` and returns that ratio.
    fn assert_close(what: &str, got: &[f32], want: &[f32], tol: f64) -> f64 {
        assert_eq!(got.len(), want.len(), "{what}: length");
        let scale = want.iter().fold(1e-3f64, |m, &w| m.max(f64::from(w).abs()));
        let err = got
            .iter()
            .zip(want)
            .map(|(&g, &w)| (f64::from(g) - f64::from(w)).abs())
            .fold(0.0, f64::max)
            / scale;
        eprintln!("{what}: max relative error {err:.2e} (tol {tol:.0e})");
        assert!(err <= tol, "{what}: relative error {err:e} > {tol:e}");
        err
    }

    fn as_f64(v: &[f32]) -> Vec<f64> {
        v.iter().map(|&x| f64::from(x)).collect()
    }

    fn as_f32(v: &[f64]) -> Vec<f32> {
        v.iter().map(|&x| x as f32).collect()
    }

    /// Central differences of `f` at `at` (f64).
    fn fd_grad(f: impl Fn(&[f64]) -> f64, at: &[f64], h: f64) -> Vec<f64> {
        let mut p = at.to_vec();
        (0..at.len())
            .map(|i| {
                p[i] = at[i] + h;
                let up = f(&p);
                p[i] = at[i] - h;
                let down = f(&p);
                p[i] = at[i];
                (up - down) / (2.0 * h)
            })
            .collect()
    }

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// The PyTorch definition, literally: `y[b, t, o] = bias[o] + Σ_{c, j} w[o, c, j]·x[b, t·s + j − p, c]`.
    fn conv1d_ref(
        cv: &Conv1d,
        batch: usize,
        len: usize,
        x: &[f64],
        w: &[f64],
        bias: &[f64],
    ) -> Vec<f64> {
        let lo = cv.len_out(len).unwrap();
        let (ci, co, k) = (cv.c_in, cv.c_out, cv.kernel);
        let mut y = vec![0.0; batch * lo * co];
        for b in 0..batch {
            for t in 0..lo {
                for o in 0..co {
                    let mut acc = bias[o];
                    for c in 0..ci {
                        for j in 0..k {
                            let pos = (t * cv.stride + j) as isize - cv.padding as isize;
                            if (0..len as isize).contains(&pos) {
                                acc +=
                                    w[(o * ci + c) * k + j] * x[(b * len + pos as usize) * ci + c];
                            }
                        }
                    }
                    y[(b * lo + t) * co + o] = acc;
                }
            }
        }
        y
    }

    /// The PyTorch definition of ConvTranspose1d, literally: input `t` adds
    /// `x[b, t, c]·w[c, o, j]` to output `t·s + j − p`.
    fn conv_t_ref(
        ct: &ConvTranspose1d,
        batch: usize,
        len: usize,
        x: &[f64],
        w: &[f64],
        bias: &[f64],
    ) -> Vec<f64> {
        let lo = ct.len_out(len).unwrap();
        let (ci, co, k) = (ct.c_in, ct.c_out, ct.kernel);
        let mut y: Vec<f64> = (0..batch * lo).flat_map(|_| bias.iter().copied()).collect();
        for b in 0..batch {
            for t in 0..len {
                for c in 0..ci {
                    for o in 0..co {
                        for j in 0..k {
                            let pos = (t * ct.stride + j) as isize - ct.padding as isize;
                            if (0..lo as isize).contains(&pos) {
                                y[(b * lo + pos as usize) * co + o] +=
                                    x[(b * len + t) * ci + c] * w[(c * co + o) * k + j];
                            }
                        }
                    }
                }
            }
        }
        y
    }

    // ---------------------------------------------------------------- conv1d

    /// Whether candle 0.11.1's CPU `conv_transpose1d` gives the right numbers: with padding 0
    /// (and output padding 0) it takes its col2im path, whose product reads the input with the
    /// wrong layout once `B > 1` (measured: errors of order 1 at `B = 2`, right at `B = 1`).
    /// Its `Conv1D` backward computes dX with that op, so the same holds for conv1d's dX.
    fn candle_conv_t_is_right(padding: usize, batch: usize) -> bool {
        padding > 0 || batch == 1
    }

    fn conv1d_by_taps(x: &Tensor, w: &Tensor, padding: usize, stride: usize) -> Tensor {
        super::super::reference::conv1d_by_taps(x, w, padding, stride).unwrap()
    }

    fn check_conv1d(cv: Conv1d, batch: usize, len: usize, seed: u64) {
        let name = format!("conv1d {cv:?} B{batch} L{len}");
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x = rand_vec(&mut rng, batch * len * cv.c_in);
        let w = rand_vec(&mut rng, cv.weight_len());
        let b = rand_vec(&mut rng, cv.c_out);
        let lo = cv.len_out(len).unwrap();
        let r = rand_vec(&mut rng, batch * lo * cv.c_out);

        let mut scratch = ConvScratch::default();
        let mut y = Vec::new();
        assert_eq!(
            cv.forward(batch, len, &x, &w, &b, &mut scratch, &mut y)
                .unwrap(),
            lo
        );
        assert_eq!(y.len(), batch * lo * cv.c_out);

        let (xv, wv, bv) = (
            var(&x, &[batch, len, cv.c_in]),
            var(&w, &[cv.c_out, cv.c_in, cv.kernel]),
            var(&b, &[cv.c_out]),
        );
        let yc = swap_lc(
            &swap_lc(xv.as_tensor())
                .conv1d(wv.as_tensor(), cv.padding, cv.stride, 1, 1)
                .unwrap()
                .broadcast_add(&bv.as_tensor().reshape((1, cv.c_out, 1)).unwrap())
                .unwrap(),
        );
        assert_eq!(yc.dims(), &[batch, lo, cv.c_out]);
        assert_close(&format!("{name} forward vs candle"), &y, &flat(&yc), 1e-5);
        let want = conv1d_ref(&cv, batch, len, &as_f64(&x), &as_f64(&w), &as_f64(&b));
        assert_close(
            &format!("{name} forward vs literal"),
            &y,
            &as_f32(&want),
            1e-5,
        );

        // The tap-by-tap construction: the same forward, and the oracle of all three gradients.
        let yt = swap_lc(
            &conv1d_by_taps(
                &swap_lc(xv.as_tensor()),
                wv.as_tensor(),
                cv.padding,
                cv.stride,
            )
            .broadcast_add(&bv.as_tensor().reshape((1, cv.c_out, 1)).unwrap())
            .unwrap(),
        );
        assert_close(
            &format!("{name} taps vs candle conv1d"),
            &flat(&yt),
            &flat(&yc),
            1e-5,
        );

        let rt = Tensor::from_vec(r.clone(), (batch, lo, cv.c_out), &CPU).unwrap();
        let g = (yc * &rt).unwrap().sum_all().unwrap().backward().unwrap();
        let gt = (yt * rt).unwrap().sum_all().unwrap().backward().unwrap();
        let (mut dw, mut db, mut dx) = (Vec::new(), Vec::new(), Vec::new());
        cv.backward(
            batch,
            len,
            &x,
            &w,
            &r,
            &mut scratch,
            ConvGrads {
                dw: Some(&mut dw),
                db: Some(&mut db),
                dx: Some(&mut dx),
            },
        )
        .unwrap();
        // candle's Conv1D backward: dX and db (its dW is wrong, see `conv1d_by_taps`).
        assert_close(
            &format!("{name} db vs conv1d autograd"),
            &db,
            &grad(&g, &bv),
            1e-5,
        );
        if candle_conv_t_is_right(cv.padding, batch) {
            assert_close(
                &format!("{name} dX vs conv1d autograd"),
                &dx,
                &grad(&g, &xv),
                1e-5,
            );
        }
        assert_close(
            &format!("{name} dW vs taps autograd"),
            &dw,
            &grad(&gt, &wv),
            1e-5,
        );
        assert_close(
            &format!("{name} db vs taps autograd"),
            &db,
            &grad(&gt, &bv),
            1e-5,
        );
        assert_close(
            &format!("{name} dX vs taps autograd"),
            &dx,
            &grad(&gt, &xv),
            1e-5,
        );

        // dX alone: the same bits as with every gradient requested.
        let mut dx2 = Vec::new();
        cv.backward(
            batch,
            len,
            &x,
            &w,
            &r,
            &mut ConvScratch::default(),
            ConvGrads {
                dx: Some(&mut dx2),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(bits(&dx), bits(&dx2), "{name}: dX alone");
    }

    #[test]
    fn conv1d_matches_candle_forward_and_autograd() {
        // The block conv (k 5, padding 2), the downsample (k 3, stride 2, padding 1) on even and
        // odd lengths, the 1×1 residual conv, and general geometries.
        check_conv1d(Conv1d::same(3, 4, 5).unwrap(), 2, 8, 1);
        check_conv1d(Conv1d::same(6, 6, 3).unwrap(), 3, 5, 2);
        check_conv1d(Conv1d::new(4, 4, 3, 2, 1).unwrap(), 2, 8, 3);
        check_conv1d(Conv1d::new(4, 5, 3, 2, 1).unwrap(), 2, 7, 4);
        check_conv1d(Conv1d::new(5, 7, 1, 1, 0).unwrap(), 3, 6, 5);
        check_conv1d(Conv1d::new(5, 7, 1, 1, 0).unwrap(), 1, 6, 9);
        check_conv1d(Conv1d::new(3, 2, 4, 2, 0).unwrap(), 2, 9, 6);
        check_conv1d(Conv1d::new(2, 3, 5, 3, 3).unwrap(), 1, 4, 7);
        check_conv1d(Conv1d::same(16, 8, 5).unwrap(), 4, 16, 8);
    }

    #[test]
    fn conv1d_backward_matches_finite_differences() {
        for (cv, batch, len) in [
            (Conv1d::same(2, 3, 3).unwrap(), 2, 4),
            (Conv1d::new(2, 2, 3, 2, 1).unwrap(), 1, 5),
            (Conv1d::new(3, 2, 1, 1, 0).unwrap(), 2, 3),
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let x = rand_vec(&mut rng, batch * len * cv.c_in);
            let w = rand_vec(&mut rng, cv.weight_len());
            let b = rand_vec(&mut rng, cv.c_out);
            let lo = cv.len_out(len).unwrap();
            let r = as_f64(&rand_vec(&mut rng, batch * lo * cv.c_out));
            let (xd, wd, bd) = (as_f64(&x), as_f64(&w), as_f64(&b));
            let (mut dw, mut db, mut dx) = (Vec::new(), Vec::new(), Vec::new());
            cv.backward(
                batch,
                len,
                &x,
                &w,
                &as_f32(&r),
                &mut ConvScratch::default(),
                ConvGrads {
                    dw: Some(&mut dw),
                    db: Some(&mut db),
                    dx: Some(&mut dx),
                },
            )
            .unwrap();
            let h = 1e-3;
            let fx = fd_grad(
                |p| dot(&r, &conv1d_ref(&cv, batch, len, p, &wd, &bd)),
                &xd,
                h,
            );
            let fw = fd_grad(
                |p| dot(&r, &conv1d_ref(&cv, batch, len, &xd, p, &bd)),
                &wd,
                h,
            );
            let fb = fd_grad(
                |p| dot(&r, &conv1d_ref(&cv, batch, len, &xd, &wd, p)),
                &bd,
                h,
            );
            assert_close("conv1d dX vs FD", &dx, &as_f32(&fx), 1e-5);
            assert_close("conv1d dW vs FD", &dw, &as_f32(&fw), 1e-5);
            assert_close("conv1d db vs FD", &db, &as_f32(&fb), 1e-5);
        }
    }

    // ---------------------------------------------------------------- conv_transpose1d

    fn conv_t_by_conv(ct: &ConvTranspose1d, x: &Tensor, w: &Tensor) -> Tensor {
        super::super::reference::conv_t_by_conv(ct, x, w).unwrap()
    }

    fn check_conv_t(ct: ConvTranspose1d, batch: usize, len: usize, seed: u64) {
        let name = format!("conv_t {ct:?} B{batch} L{len}");
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x = rand_vec(&mut rng, batch * len * ct.c_in);
        let w = rand_vec(&mut rng, ct.weight_len());
        let b = rand_vec(&mut rng, ct.c_out);
        let lo = ct.len_out(len).unwrap();
        let r = rand_vec(&mut rng, batch * lo * ct.c_out);

        let mut scratch = ConvScratch::default();
        let mut y = Vec::new();
        assert_eq!(
            ct.forward(batch, len, &x, Weight::Torch(&w), &b, &mut scratch, &mut y)
                .unwrap(),
            lo
        );
        assert_eq!(y.len(), batch * lo * ct.c_out);

        let (xv, wv, bv) = (
            var(&x, &[batch, len, ct.c_in]),
            var(&w, &[ct.c_in, ct.c_out, ct.kernel]),
            var(&b, &[ct.c_out]),
        );
        let bias = bv.as_tensor().reshape((1, ct.c_out, 1)).unwrap();
        // The literal loop first (the definition), then the differentiable construction (the
        // autograd oracle below), then candle's own (forward-only) op where it is right, so
        // that a wrong oracle cannot pass.
        let want = conv_t_ref(&ct, batch, len, &as_f64(&x), &as_f64(&w), &as_f64(&b));
        assert_close(
            &format!("{name} forward vs literal"),
            &y,
            &as_f32(&want),
            1e-5,
        );
        let yc = swap_lc(
            &conv_t_by_conv(&ct, &swap_lc(xv.as_tensor()), wv.as_tensor())
                .broadcast_add(&bias)
                .unwrap(),
        );
        assert_eq!(yc.dims(), &[batch, lo, ct.c_out]);
        assert_close(
            &format!("{name} construction vs literal"),
            &flat(&yc),
            &as_f32(&want),
            1e-5,
        );
        assert_close(
            &format!("{name} forward vs construction"),
            &y,
            &flat(&yc),
            1e-5,
        );
        if candle_conv_t_is_right(ct.padding, batch) {
            let native = swap_lc(
                &swap_lc(xv.as_tensor())
                    .conv_transpose1d(wv.as_tensor(), ct.padding, 0, ct.stride, 1, 1)
                    .unwrap()
                    .broadcast_add(&bias)
                    .unwrap(),
            );
            assert_close(
                &format!("{name} forward vs candle conv_transpose1d"),
                &y,
                &flat(&native),
                1e-5,
            );
        }

        let rt = Tensor::from_vec(r.clone(), (batch, lo, ct.c_out), &CPU).unwrap();
        let g = (yc * rt).unwrap().sum_all().unwrap().backward().unwrap();
        let (mut dw, mut db, mut dx) = (Vec::new(), Vec::new(), Vec::new());
        ct.backward(
            batch,
            len,
            &x,
            &w,
            &r,
            &mut scratch,
            ConvGrads {
                dw: Some(&mut dw),
                db: Some(&mut db),
                dx: Some(&mut dx),
            },
        )
        .unwrap();
        assert_close(&format!("{name} dW vs autograd"), &dw, &grad(&g, &wv), 1e-5);
        assert_close(&format!("{name} db vs autograd"), &db, &grad(&g, &bv), 1e-5);
        assert_close(&format!("{name} dX vs autograd"), &dx, &grad(&g, &xv), 1e-5);
    }

    #[test]
    fn conv_transpose1d_matches_candle_and_its_conv_construction() {
        // The peer's upsample (k 4, s 2, p 1) and general geometries.
        check_conv_t(ConvTranspose1d::upsample(3).unwrap(), 2, 4, 21);
        check_conv_t(ConvTranspose1d::new(3, 2, 4, 2, 1).unwrap(), 2, 5, 22);
        check_conv_t(ConvTranspose1d::new(16, 16, 4, 2, 1).unwrap(), 3, 8, 23);
        check_conv_t(ConvTranspose1d::new(2, 3, 3, 2, 0).unwrap(), 2, 4, 24);
        check_conv_t(ConvTranspose1d::new(3, 2, 5, 3, 2).unwrap(), 1, 4, 25);
        check_conv_t(ConvTranspose1d::new(4, 3, 1, 1, 0).unwrap(), 2, 3, 26);
        check_conv_t(ConvTranspose1d::new(2, 2, 2, 2, 1).unwrap(), 2, 3, 27);
        // Padding 0 at B = 1, where candle's own op can be compared too.
        check_conv_t(ConvTranspose1d::new(2, 3, 3, 2, 0).unwrap(), 1, 4, 28);
        check_conv_t(ConvTranspose1d::new(4, 3, 1, 1, 0).unwrap(), 1, 3, 29);
    }

    #[test]
    fn conv_transpose1d_backward_matches_finite_differences() {
        for (ct, batch, len) in [
            (ConvTranspose1d::upsample(2).unwrap(), 2, 3),
            (ConvTranspose1d::new(2, 3, 3, 2, 0).unwrap(), 1, 3),
            (ConvTranspose1d::new(3, 2, 5, 3, 2).unwrap(), 1, 2),
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(31);
            let x = rand_vec(&mut rng, batch * len * ct.c_in);
            let w = rand_vec(&mut rng, ct.weight_len());
            let b = rand_vec(&mut rng, ct.c_out);
            let lo = ct.len_out(len).unwrap();
            let r = as_f64(&rand_vec(&mut rng, batch * lo * ct.c_out));
            let (xd, wd, bd) = (as_f64(&x), as_f64(&w), as_f64(&b));
            let mut y = Vec::new();
            ct.forward(
                batch,
                len,
                &x,
                Weight::Torch(&w),
                &b,
                &mut ConvScratch::default(),
                &mut y,
            )
            .unwrap();
            let want = conv_t_ref(&ct, batch, len, &xd, &wd, &bd);
            assert_close("conv_t forward vs literal", &y, &as_f32(&want), 1e-5);
            let (mut dw, mut db, mut dx) = (Vec::new(), Vec::new(), Vec::new());
            ct.backward(
                batch,
                len,
                &x,
                &w,
                &as_f32(&r),
                &mut ConvScratch::default(),
                ConvGrads {
                    dw: Some(&mut dw),
                    db: Some(&mut db),
                    dx: Some(&mut dx),
                },
            )
            .unwrap();
            let h = 1e-3;
            let fx = fd_grad(
                |p| dot(&r, &conv_t_ref(&ct, batch, len, p, &wd, &bd)),
                &xd,
                h,
            );
            let fw = fd_grad(
                |p| dot(&r, &conv_t_ref(&ct, batch, len, &xd, p, &bd)),
                &wd,
                h,
            );
            let fb = fd_grad(
                |p| dot(&r, &conv_t_ref(&ct, batch, len, &xd, &wd, p)),
                &bd,
                h,
            );
            assert_close("conv_t dX vs FD", &dx, &as_f32(&fx), 1e-5);
            assert_close("conv_t dW vs FD", &dw, &as_f32(&fw), 1e-5);
            assert_close("conv_t db vs FD", &db, &as_f32(&fb), 1e-5);
        }
    }

    /// ⟨convT_W(x), y⟩ = ⟨x, conv_W(y)⟩ when the conv reads the same weights as
    /// `(C_out = C_in^T, C_in = C_out^T, k)`, no bias.
    #[test]
    fn conv_transpose1d_is_the_adjoint_of_conv1d() {
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        for (ci, co, k, s, p, len) in [(3, 4, 4, 2, 1, 5), (2, 3, 3, 2, 0, 4), (4, 2, 5, 3, 2, 3)] {
            let ct = ConvTranspose1d::new(ci, co, k, s, p).unwrap();
            let cv = Conv1d::new(co, ci, k, s, p).unwrap();
            let (batch, lo) = (2, ct.len_out(len).unwrap());
            assert_eq!(cv.len_out(lo).unwrap(), len);
            let x = rand_vec(&mut rng, batch * len * ci);
            let yv = rand_vec(&mut rng, batch * lo * co);
            let w = rand_vec(&mut rng, ct.weight_len());
            let mut sc = ConvScratch::default();
            let (mut tx, mut cy) = (Vec::new(), Vec::new());
            ct.forward(
                batch,
                len,
                &x,
                Weight::Torch(&w),
                &vec![0.0; co],
                &mut sc,
                &mut tx,
            )
            .unwrap();
            cv.forward(batch, lo, &yv, &w, &vec![0.0; ci], &mut sc, &mut cy)
                .unwrap();
            let lhs = dot(&as_f64(&tx), &as_f64(&yv));
            let rhs = dot(&as_f64(&x), &as_f64(&cy));
            assert!(
                (lhs - rhs).abs() <= 1e-5 * lhs.abs().max(1.0),
                "{lhs} vs {rhs}"
            );
        }
    }

    // ---------------------------------------------------------------- group norm

    fn group_norm_ref(
        gn: &GroupNorm,
        batch: usize,
        len: usize,
        x: &[f64],
        gamma: &[f64],
        beta: &[f64],
    ) -> Vec<f64> {
        let (c_n, cg) = (gn.channels, gn.channels / gn.groups);
        let mut y = vec![0.0; x.len()];
        for b in 0..batch {
            for g in 0..gn.groups {
                let idx = |t: usize, i: usize| (b * len + t) * c_n + g * cg + i;
                let vals: Vec<f64> = (0..len)
                    .flat_map(|t| (0..cg).map(move |i| (t, i)))
                    .map(|(t, i)| x[idx(t, i)])
                    .collect();
                let n = vals.len() as f64;
                let mean = vals.iter().sum::<f64>() / n;
                let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
                for t in 0..len {
                    for i in 0..cg {
                        let c = g * cg + i;
                        y[idx(t, i)] = (x[idx(t, i)] - mean) / (var + GROUP_NORM_EPS).sqrt()
                            * gamma[c]
                            + beta[c];
                    }
                }
            }
        }
        y
    }

    fn check_group_norm(channels: usize, groups: usize, batch: usize, len: usize, seed: u64) {
        let name = format!("group_norm C{channels} G{groups} B{batch} L{len}");
        let gn = GroupNorm::new(channels, groups).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Off-centre, scaled inputs, so that the statistics matter.
        let x: Vec<f32> = rand_vec(&mut rng, batch * len * channels)
            .iter()
            .map(|v| 0.7 + 2.5 * v)
            .collect();
        let gamma: Vec<f32> = rand_vec(&mut rng, channels)
            .iter()
            .map(|v| 1.0 + 0.5 * v)
            .collect();
        let beta = rand_vec(&mut rng, channels);
        let r = rand_vec(&mut rng, x.len());
        let mut tape = GroupNormTape::default();
        let mut y = Vec::new();
        gn.forward(batch, len, &x, &gamma, &beta, &mut tape, &mut y)
            .unwrap();
        assert_eq!((y.len(), tape.rstd.len()), (x.len(), batch * groups));

        let (xv, gv, bv) = (
            var(&x, &[batch, len, channels]),
            var(&gamma, &[channels]),
            var(&beta, &[channels]),
        );
        let norm = candle_nn::GroupNorm::new(
            gv.as_tensor().clone(),
            bv.as_tensor().clone(),
            channels,
            groups,
            1e-5,
        )
        .unwrap();
        let yc = swap_lc(&norm.forward(&swap_lc(xv.as_tensor())).unwrap());
        assert_close(&format!("{name} forward vs candle"), &y, &flat(&yc), 1e-5);
        let want = group_norm_ref(
            &gn,
            batch,
            len,
            &as_f64(&x),
            &as_f64(&gamma),
            &as_f64(&beta),
        );
        assert_close(&format!("{name} forward vs f64"), &y, &as_f32(&want), 1e-6);

        let rt = Tensor::from_vec(r.clone(), (batch, len, channels), &CPU).unwrap();
        let g = (yc * rt).unwrap().sum_all().unwrap().backward().unwrap();
        let (mut dx, mut dg, mut db) = (Vec::new(), Vec::new(), Vec::new());
        gn.backward(
            batch,
            len,
            &tape,
            &gamma,
            &r,
            &mut dx,
            Some(&mut dg),
            Some(&mut db),
        )
        .unwrap();
        assert_close(&format!("{name} dX vs autograd"), &dx, &grad(&g, &xv), 1e-5);
        assert_close(
            &format!("{name} dgamma vs autograd"),
            &dg,
            &grad(&g, &gv),
            1e-5,
        );
        assert_close(
            &format!("{name} dbeta vs autograd"),
            &db,
            &grad(&g, &bv),
            1e-5,
        );
    }

    #[test]
    fn group_norm_matches_candle_forward_and_autograd() {
        check_group_norm(8, 2, 2, 6, 51);
        check_group_norm(4, 4, 3, 5, 52); // one channel per group
        check_group_norm(6, 1, 2, 4, 53); // one group (LayerNorm over C·L)
        check_group_norm(32, 8, 4, 16, 54); // the default block's width and n_groups
        check_group_norm(8, 8, 2, 1, 55); // one value per group: x̂ = 0
    }

    #[test]
    fn group_norm_backward_matches_finite_differences() {
        let (batch, len, channels, groups) = (2, 3, 4, 2);
        let gn = GroupNorm::new(channels, groups).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(61);
        let x: Vec<f32> = rand_vec(&mut rng, batch * len * channels)
            .iter()
            .map(|v| 0.3 + v)
            .collect();
        let gamma: Vec<f32> = rand_vec(&mut rng, channels)
            .iter()
            .map(|v| 1.0 + 0.5 * v)
            .collect();
        let beta = rand_vec(&mut rng, channels);
        let r = as_f64(&rand_vec(&mut rng, x.len()));
        let (xd, gd, bd) = (as_f64(&x), as_f64(&gamma), as_f64(&beta));
        let mut tape = GroupNormTape::default();
        let mut y = Vec::new();
        gn.forward(batch, len, &x, &gamma, &beta, &mut tape, &mut y)
            .unwrap();
        let (mut dx, mut dg, mut db) = (Vec::new(), Vec::new(), Vec::new());
        gn.backward(
            batch,
            len,
            &tape,
            &gamma,
            &as_f32(&r),
            &mut dx,
            Some(&mut dg),
            Some(&mut db),
        )
        .unwrap();
        let h = 1e-5;
        let fx = fd_grad(
            |p| dot(&r, &group_norm_ref(&gn, batch, len, p, &gd, &bd)),
            &xd,
            h,
        );
        let fg = fd_grad(
            |p| dot(&r, &group_norm_ref(&gn, batch, len, &xd, p, &bd)),
            &gd,
            h,
        );
        let fb = fd_grad(
            |p| dot(&r, &group_norm_ref(&gn, batch, len, &xd, &gd, p)),
            &bd,
            h,
        );
        assert_close("group_norm dX vs FD", &dx, &as_f32(&fx), 1e-5);
        assert_close("group_norm dgamma vs FD", &dg, &as_f32(&fg), 1e-5);
        assert_close("group_norm dbeta vs FD", &db, &as_f32(&fb), 1e-5);
    }

    // ---------------------------------------------------------------- mish

    fn mish_f64(x: f64) -> f64 {
        x * x.exp().ln_1p().tanh()
    }

    #[test]
    fn exp_bounded_matches_libm() {
        let mut worst = 0f64;
        for i in 0..=107_000 {
            let x = -87.0 + i as f32 * 0.001;
            let (got, want) = (f64::from(exp_bounded(x)), f64::from(x).exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(
            worst <= 2.0 * f64::from(f32::EPSILON),
            "worst relative error {worst:e}"
        );
    }

    #[test]
    fn mish_matches_candle_and_its_f64_definition() {
        let moderate: Vec<f32> = (0..161).map(|i| -8.0 + 0.1 * i as f32).collect();
        let mut y = Vec::new();
        mish_forward(&moderate, &mut y);
        let xv = var(&moderate, &[moderate.len()]);
        let yc = candle_nn::ops::mish(xv.as_tensor()).unwrap();
        assert_close("mish forward vs candle", &y, &flat(&yc), 1e-6);
        let r: Vec<f32> = (0..moderate.len())
            .map(|i| ((i as f32) * 0.7).sin())
            .collect();
        let rt = Tensor::new(r.as_slice(), &CPU).unwrap();
        let g = (yc * rt).unwrap().sum_all().unwrap().backward().unwrap();
        let mut dx = r.clone();
        mish_backward(&moderate, &mut dx).unwrap();
        assert_close("mish backward vs autograd", &dx, &grad(&g, &xv), 1e-5);

        // The wide range, against the f64 definition and its central difference
        // (elementwise, relative to max(1, |value|)).
        let wide: Vec<f32> = (0..325).map(|i| -60.0 + 0.37 * i as f32).collect();
        for &x in &wide {
            let xd = f64::from(x);
            let (m, d) = mish_and_grad(x);
            let want = mish_f64(xd);
            // f32 arithmetic throughout: within 8 units of the last place.
            assert!(
                (f64::from(m) - want).abs() <= 1e-6 * want.abs().max(1e-30),
                "mish({x}) = {m}, want {want}"
            );
            let fd = (mish_f64(xd + 1e-5) - mish_f64(xd - 1e-5)) / 2e-5;
            assert!(
                (f64::from(d) - fd).abs() <= 1e-6 * fd.abs().max(1.0),
                "mish'({x}) = {d}, FD {fd}"
            );
        }
        // Large |x|, infinities and NaN: no overflow, the limits, NaN propagated.
        for (x, m, d) in [
            (30.0f32, 30.0f32, 1.0f32),
            (1e6, 1e6, 1.0),
            (f32::MAX, f32::MAX, 1.0),
            (f32::INFINITY, f32::INFINITY, 1.0),
            (-1e3, 0.0, 0.0),
            (-f32::MAX, 0.0, 0.0),
            (f32::NEG_INFINITY, 0.0, 0.0),
        ] {
            assert_eq!(mish_and_grad(x), (m, d), "mish at {x}");
        }
        let (m, d) = mish_and_grad(f32::NAN);
        assert!(m.is_nan() && d.is_nan());
        let mut v = moderate.clone();
        mish_inplace(&mut v);
        assert_eq!(bits(&v), bits(&y));
    }

    // ---------------------------------------------------------------- FiLM

    fn check_film(predict_scale: bool) {
        let (batch, len, channels) = (3, 5, 4);
        let film = Film::new(channels, predict_scale).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(71);
        let h = rand_vec(&mut rng, batch * len * channels);
        let e = rand_vec(&mut rng, batch * film.cond_width());
        let r = rand_vec(&mut rng, h.len());
        let mut out = Vec::new();
        film.forward(batch, len, &h, &e, &mut out).unwrap();

        let (hv, ev) = (
            var(&h, &[batch, len, channels]),
            var(&e, &[batch, film.cond_width()]),
        );
        let et = ev.as_tensor();
        let bias = et
            .narrow(1, film.cond_width() - channels, channels)
            .unwrap()
            .unsqueeze(1)
            .unwrap();
        let scaled = if predict_scale {
            let scale = et.narrow(1, 0, channels).unwrap().unsqueeze(1).unwrap();
            hv.as_tensor().broadcast_mul(&scale).unwrap()
        } else {
            hv.as_tensor().clone()
        };
        let oc = scaled.broadcast_add(&bias).unwrap();
        assert_close(
            &format!("film({predict_scale}) forward vs candle"),
            &out,
            &flat(&oc),
            1e-6,
        );
        let rt = Tensor::from_vec(r.clone(), (batch, len, channels), &CPU).unwrap();
        let g = (oc * rt).unwrap().sum_all().unwrap().backward().unwrap();
        let (mut dh, mut de) = (Vec::new(), Vec::new());
        film.backward(batch, len, &h, &e, &r, &mut dh, &mut de)
            .unwrap();
        assert_close(
            &format!("film({predict_scale}) dh vs autograd"),
            &dh,
            &grad(&g, &hv),
            1e-6,
        );
        assert_close(
            &format!("film({predict_scale}) de vs autograd"),
            &de,
            &grad(&g, &ev),
            1e-5,
        );
    }

    #[test]
    fn film_matches_candle_forward_and_autograd() {
        check_film(true);
        check_film(false);
    }

    // ---------------------------------------------------------------- errors

    fn is_config(r: Result<impl std::fmt::Debug>, field: &str) {
        match r {
            Err(Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("expected InvalidConfig({field}), got {other:?}"),
        }
    }

    fn is_dim(r: Result<impl std::fmt::Debug>, what: &str) {
        match r {
            Err(Error::DimensionMismatch { what: w, .. }) => assert_eq!(w, what),
            other => panic!("expected DimensionMismatch({what}), got {other:?}"),
        }
    }

    fn is_input(r: Result<impl std::fmt::Debug>, what: &str) {
        match r {
            Err(Error::InvalidInput { what: w, .. }) => assert_eq!(w, what),
            other => panic!("expected InvalidInput({what}), got {other:?}"),
        }
    }

    #[test]
    fn bad_shapes_are_typed_errors() {
        is_config(Conv1d::new(0, 2, 3, 1, 1), "conv1d.c_in");
        is_config(Conv1d::new(2, 0, 3, 1, 1), "conv1d.c_out");
        is_config(Conv1d::new(2, 2, 0, 1, 0), "conv1d.kernel");
        is_config(Conv1d::new(2, 2, 3, 0, 1), "conv1d.stride");
        is_config(Conv1d::same(2, 2, 4), "conv1d.kernel");
        is_config(
            ConvTranspose1d::new(2, 2, 4, 0, 1),
            "conv_transpose1d.stride",
        );
        is_config(GroupNorm::new(6, 4), "group_norm.n_groups");
        is_config(GroupNorm::new(4, 0), "group_norm.n_groups");
        is_config(Film::new(0, true), "film.channels");
        // The fields are writable: a zeroed size is still an error, not a division by zero.
        let mut bad = Conv1d::same(2, 2, 3).unwrap();
        bad.stride = 0;
        is_config(bad.len_out(4), "conv1d.stride");
        let mut bad = ConvTranspose1d::upsample(2).unwrap();
        bad.kernel = 0;
        is_config(bad.len_out(4), "conv_transpose1d.kernel");
        let mut bad = GroupNorm::new(4, 2).unwrap();
        bad.groups = 0;
        is_config(
            bad.forward(
                1,
                1,
                &[0.0; 4],
                &[1.0; 4],
                &[0.0; 4],
                &mut GroupNormTape::default(),
                &mut Vec::new(),
            ),
            "group_norm.n_groups",
        );
        let mut bad = Film::new(4, true).unwrap();
        bad.channels = 0;
        is_config(
            bad.forward(1, 1, &[], &[], &mut Vec::new()),
            "film.channels",
        );

        let cv = Conv1d::same(2, 3, 5).unwrap();
        let (mut s, mut y) = (ConvScratch::default(), Vec::new());
        let (x, w, b) = (
            vec![0.0; 2 * 4 * 2],
            vec![0.0; cv.weight_len()],
            vec![0.0; 3],
        );
        is_dim(
            cv.forward(2, 4, &x[1..], &w, &b, &mut s, &mut y),
            "conv1d input",
        );
        is_dim(
            cv.forward(2, 4, &x, &w[1..], &b, &mut s, &mut y),
            "conv1d weight",
        );
        is_dim(
            cv.forward(2, 4, &x, &w, &b[1..], &mut s, &mut y),
            "conv1d bias",
        );
        is_dim(
            cv.backward(2, 4, &x, &w, &[0.0; 5], &mut s, ConvGrads::default()),
            "conv1d output gradient",
        );
        is_input(
            Conv1d::new(2, 3, 5, 1, 0).unwrap().len_out(4),
            "conv1d input length",
        );
        is_input(cv.len_out(0), "conv1d input length");
        is_input(
            cv.forward(usize::MAX / 2, 4, &x, &w, &b, &mut s, &mut y),
            "conv1d input",
        );

        let ct = ConvTranspose1d::upsample(2).unwrap();
        let (x, w) = (vec![0.0; 3 * 2], vec![0.0; ct.weight_len()]);
        is_dim(
            ct.forward(1, 3, &x[1..], Weight::Torch(&w), &[0.0; 2], &mut s, &mut y),
            "conv_transpose1d input",
        );
        is_dim(
            ct.forward(1, 3, &x, Weight::Torch(&w[1..]), &[0.0; 2], &mut s, &mut y),
            "conv_transpose1d weight",
        );
        is_dim(
            ct.forward(1, 3, &x, Weight::Torch(&w), &[0.0; 3], &mut s, &mut y),
            "conv_transpose1d bias",
        );
        is_dim(
            ct.backward(1, 3, &x, &w, &[0.0; 11], &mut s, ConvGrads::default()),
            "conv_transpose1d output gradient",
        );
        is_input(ct.len_out(0), "conv_transpose1d input length");
        is_input(
            ConvTranspose1d::new(1, 1, 1, 1, 1).unwrap().len_out(1),
            "conv_transpose1d input length",
        );
        assert_eq!(ct.len_out(8).unwrap(), 16);

        let gn = GroupNorm::new(4, 2).unwrap();
        let mut tape = GroupNormTape::default();
        let x = vec![0.0; 2 * 3 * 4];
        is_dim(
            gn.forward(2, 3, &x[1..], &[1.0; 4], &[0.0; 4], &mut tape, &mut y),
            "group_norm input",
        );
        is_dim(
            gn.forward(2, 3, &x, &[1.0; 3], &[0.0; 4], &mut tape, &mut y),
            "group_norm gamma",
        );
        is_dim(
            gn.forward(2, 3, &x, &[1.0; 4], &[0.0; 5], &mut tape, &mut y),
            "group_norm beta",
        );
        is_input(
            gn.forward(2, 0, &[], &[1.0; 4], &[0.0; 4], &mut tape, &mut y),
            "group_norm input length",
        );
        gn.forward(2, 3, &x, &[1.0; 4], &[0.0; 4], &mut tape, &mut y)
            .unwrap();
        let mut dx = Vec::new();
        is_dim(
            gn.backward(1, 3, &tape, &[1.0; 4], &x[..12], &mut dx, None, None),
            "group_norm tape x̂",
        );

        is_dim(mish_backward(&[0.0; 3], &mut [0.0; 2]), "mish gradient");

        let film = Film::new(4, true).unwrap();
        let h = vec![0.0; 2 * 3 * 4];
        is_dim(
            film.forward(2, 3, &h, &[0.0; 12], &mut y),
            "film conditioning",
        );
        is_dim(
            film.forward(2, 3, &h[1..], &[0.0; 16], &mut y),
            "film input",
        );
        let (mut dh, mut de) = (Vec::new(), Vec::new());
        is_dim(
            film.backward(2, 3, &h, &[0.0; 16], &h[1..], &mut dh, &mut de),
            "film output gradient",
        );
    }

    // ---------------------------------------------------------------- determinism

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Every op's forward and backward on one input, flattened (a fresh scratch each time).
    fn run_all(seed: u64) -> Vec<Vec<u32>> {
        let (batch, len) = (5, 16);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        let cv = Conv1d::same(16, 32, 5).unwrap();
        let down = Conv1d::new(32, 32, 3, 2, 1).unwrap();
        let ct = ConvTranspose1d::upsample(32).unwrap();
        let gn = GroupNorm::new(32, 8).unwrap();
        let film = Film::new(32, true).unwrap();
        let x = rand_vec(&mut rng, batch * len * 16);
        let w = rand_vec(&mut rng, cv.weight_len());
        let b = rand_vec(&mut rng, 32);
        let (mut s, mut h) = (ConvScratch::default(), Vec::new());
        cv.forward(batch, len, &x, &w, &b, &mut s, &mut h).unwrap();
        let dy = rand_vec(&mut rng, h.len());
        let (mut dw, mut db, mut dx) = (Vec::new(), Vec::new(), Vec::new());
        let g = ConvGrads {
            dw: Some(&mut dw),
            db: Some(&mut db),
            dx: Some(&mut dx),
        };
        cv.backward(batch, len, &x, &w, &dy, &mut s, g).unwrap();
        out.extend([bits(&h), bits(&dw), bits(&db), bits(&dx)]);

        let wd = rand_vec(&mut rng, down.weight_len());
        let mut hd = Vec::new();
        let ld = down
            .forward(batch, len, &h, &wd, &b, &mut s, &mut hd)
            .unwrap();
        let wt = rand_vec(&mut rng, ct.weight_len());
        let mut up = Vec::new();
        ct.forward(batch, ld, &hd, Weight::Torch(&wt), &b, &mut s, &mut up)
            .unwrap();
        let dup = rand_vec(&mut rng, up.len());
        let (mut dw, mut db, mut dx) = (Vec::new(), Vec::new(), Vec::new());
        let g = ConvGrads {
            dw: Some(&mut dw),
            db: Some(&mut db),
            dx: Some(&mut dx),
        };
        ct.backward(batch, ld, &hd, &wt, &dup, &mut s, g).unwrap();
        out.extend([bits(&hd), bits(&up), bits(&dw), bits(&db), bits(&dx)]);

        let gamma = rand_vec(&mut rng, 32);
        let mut tape = GroupNormTape::default();
        let mut n = Vec::new();
        gn.forward(batch, len, &h, &gamma, &b, &mut tape, &mut n)
            .unwrap();
        let (mut dx, mut dg, mut dbt) = (Vec::new(), Vec::new(), Vec::new());
        gn.backward(
            batch,
            len,
            &tape,
            &gamma,
            &dy,
            &mut dx,
            Some(&mut dg),
            Some(&mut dbt),
        )
        .unwrap();
        out.extend([bits(&n), bits(&dx), bits(&dg), bits(&dbt)]);

        let mut m = Vec::new();
        mish_forward(&n, &mut m);
        let mut dm = dy.clone();
        mish_backward(&n, &mut dm).unwrap();
        let e = rand_vec(&mut rng, batch * 64);
        let mut f = Vec::new();
        film.forward(batch, len, &m, &e, &mut f).unwrap();
        let (mut dh, mut de) = (Vec::new(), Vec::new());
        film.backward(batch, len, &m, &e, &dy, &mut dh, &mut de)
            .unwrap();
        out.extend([bits(&m), bits(&dm), bits(&f), bits(&dh), bits(&de)]);
        out
    }

    #[test]
    fn same_inputs_give_the_same_bits() {
        let a = run_all(81);
        assert_eq!(a, run_all(81));
        assert_ne!(a, run_all(82));
    }

    /// The conv's product on every instruction set this CPU has gives the bits of
    /// [`Conv1d::forward`] (which runs on the active one).
    #[test]
    fn conv1d_bits_do_not_depend_on_the_simd_width() {
        let (batch, len) = (3, 16);
        let cv = Conv1d::same(12, 24, 5).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(91);
        let x = rand_vec(&mut rng, batch * len * 12);
        let w = rand_vec(&mut rng, cv.weight_len());
        let b = rand_vec(&mut rng, 24);
        let (mut s, mut y) = (ConvScratch::default(), Vec::new());
        cv.forward(batch, len, &x, &w, &b, &mut s, &mut y).unwrap();
        let kw = 12 * 5;
        for isa in kernels::isa::Isa::available() {
            let mut want: Vec<f32> = (0..batch * len).flat_map(|_| b.iter().copied()).collect();
            kernels::matmul_with(
                isa,
                &mut want,
                24,
                kernels::MatRef::row_major(s.col(), kw),
                kernels::MatRef::transposed(s.packed_weight(), kw),
                batch * len,
                kw,
                24,
                true,
            );
            assert_eq!(bits(&y), bits(&want), "{}", isa.name());
        }
    }
}
