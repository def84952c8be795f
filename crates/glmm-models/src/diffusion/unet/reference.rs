//! The U-Net in candle, from differentiable primitives only: the autograd oracle of the host
//! backward ([`super::net`]) and the `batch_losses` of its trainable models.
//!
//! Candle 0.11.1's own CPU convolutions are not used: its `Conv1D` backward gets the weight
//! gradient wrong (its CPU conv1d with a non-contiguous kernel, which the backward passes,
//! copies the kernel into a contiguous buffer and then multiplies with the original storage:
//! `cpu_backend/mod.rs`, `conv1d`), its `conv_transpose1d` with padding 0 reads a batch of more
//! than one with the wrong layout, and `ConvTranspose1D` has no backward at all. So the conv is
//! one `(C_out, C_in) · (B, C_in, L_out)` product per tap ([`conv1d_by_taps`]) and the transposed
//! conv a zero-insertion followed by that conv with the kernel flipped ([`conv_t_by_conv`]);
//! both are checked against literal loops in the ops' tests.

use candle_core::{DType, Device, Tensor};

use super::config::{ConvBlockPlan, ResBlockPlan, UnetPlan};
use super::ops::{ConvTranspose1d, GROUP_NORM_EPS};
use crate::diffusion::noise_schedule::timestep_embedding;
use crate::error::Result;

/// Conv1d from pad, narrow, reshape and matmul. `(B, C_in, L)` in, `(B, C_out, L_out)` out,
/// weight `(C_out, C_in, k)`, no bias.
pub(crate) fn conv1d_by_taps(
    x: &Tensor,
    w: &Tensor,
    padding: usize,
    stride: usize,
) -> Result<Tensor> {
    let (b, c, l) = x.dims3()?;
    let k = w.dim(2)?;
    let lo = (l + 2 * padding - k) / stride + 1;
    // Room for every tap's `lo·s` window after the padding.
    let extra = (k - 1 + lo * stride).saturating_sub(l + 2 * padding);
    let xp = x.pad_with_zeros(2, padding, padding + extra)?;
    let mut y: Option<Tensor> = None;
    for j in 0..k {
        let xj = xp
            .narrow(2, j, lo * stride)?
            .contiguous()?
            .reshape((b, c, lo, stride))?
            .narrow(3, 0, 1)?
            .squeeze(3)?
            .contiguous()?;
        let wj = w.narrow(2, j, 1)?.squeeze(2)?.contiguous()?;
        let t = wj.broadcast_matmul(&xj)?;
        y = Some(match y {
            None => t,
            Some(acc) => (acc + t)?,
        });
    }
    Ok(y.expect("a kernel has at least one tap"))
}

/// ConvTranspose1d from differentiable ops: insert `s − 1` zeros between the input steps, pad
/// `k − 1 − p` on both sides, and convolve (stride 1) with the kernel transposed to
/// `(C_out, C_in, k)` and flipped along `k`. Needs `p ≤ k − 1`. `(B, C_in, L)` in,
/// `(B, C_out, L_out)` out, weight `(C_in, C_out, k)`, no bias.
pub(crate) fn conv_t_by_conv(ct: &ConvTranspose1d, x: &Tensor, w: &Tensor) -> Result<Tensor> {
    let (b, c, l) = x.dims3()?;
    let (s, k) = (ct.stride, ct.kernel);
    let up = if s > 1 {
        let z = Tensor::zeros((b, c, l, s - 1), DType::F32, x.device())?;
        Tensor::cat(&[&x.unsqueeze(3)?, &z], 3)?
            .reshape((b, c, l * s))?
            .narrow(2, 0, (l - 1) * s + 1)?
    } else {
        x.clone()
    };
    let q = k - 1 - ct.padding;
    let up = up.pad_with_zeros(2, q, q)?;
    let flip = Tensor::new((0..k as u32).rev().collect::<Vec<_>>(), x.device())?;
    let wf = w.transpose(0, 1)?.contiguous()?.index_select(&flip, 2)?;
    conv1d_by_taps(&up.contiguous()?, &wf, 0, 1)
}

fn add_bias(y: &Tensor, b: &Tensor) -> Result<Tensor> {
    let c = b.dim(0)?;
    Ok(y.broadcast_add(&b.reshape((1, c, 1))?)?)
}

fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    Ok(x.matmul(&w.t()?)?.broadcast_add(b)?)
}

fn conv_block(blk: &ConvBlockPlan, p: &[Tensor], x: &Tensor) -> Result<Tensor> {
    let y = add_bias(
        &conv1d_by_taps(x, &p[blk.p], blk.conv.padding, blk.conv.stride)?,
        &p[blk.p + 1],
    )?;
    let norm = candle_nn::GroupNorm::new(
        p[blk.p + 2].clone(),
        p[blk.p + 3].clone(),
        blk.norm.channels,
        blk.norm.groups,
        GROUP_NORM_EPS,
    )?;
    Ok(candle_nn::ops::mish(&candle_core::Module::forward(
        &norm, &y,
    )?)?)
}

fn res_block(r: &ResBlockPlan, p: &[Tensor], x: &Tensor, m: &Tensor) -> Result<Tensor> {
    let out = conv_block(&r.block0, p, x)?;
    let e = linear(m, &p[r.cond_p], &p[r.cond_p + 1])?.unsqueeze(2)?;
    let c = r.c_out;
    let out = if r.film.predict_scale {
        let scale = e.narrow(1, 0, c)?;
        let bias = e.narrow(1, c, c)?;
        out.broadcast_mul(&scale)?.broadcast_add(&bias)?
    } else {
        out.broadcast_add(&e)?
    };
    let out = conv_block(&r.block1, p, &out)?;
    let res = match r.residual {
        Some((cv, rp)) => add_bias(
            &conv1d_by_taps(x, &p[rp], cv.padding, cv.stride)?,
            &p[rp + 1],
        )?,
        None => x.clone(),
    };
    Ok((out + res)?)
}

/// The forward of the network in candle. `x` is `(B, H, input_dim)` (channels-last, as the
/// host's), `steps` one step per sample, `global` `(B, global_cond_dim)`; `p` the parameter
/// tensors in spec order. Returns ε̂ `(B, H, input_dim)` or the logits `(B, classes)`.
pub(crate) fn forward(
    plan: &UnetPlan,
    p: &[Tensor],
    x: &Tensor,
    steps: &[usize],
    global: &Tensor,
) -> Result<Tensor> {
    let e = plan.embed;
    let mut emb = vec![0f32; steps.len() * e];
    for (row, &k) in emb.chunks_exact_mut(e).zip(steps) {
        timestep_embedding(k, row);
    }
    let emb = Tensor::from_vec(emb, (steps.len(), e), &Device::Cpu)?;
    let sp = plan.step_p;
    let h = candle_nn::ops::mish(&linear(&emb, &p[sp], &p[sp + 1])?)?;
    let feat = linear(&h, &p[sp + 2], &p[sp + 3])?;
    let m = candle_nn::ops::mish(&Tensor::cat(&[&feat, global], 1)?)?;

    let mut x = x.transpose(1, 2)?.contiguous()?;
    let mut skips = Vec::new();
    for (l, lvl) in plan.down.iter().enumerate() {
        for r in &lvl.res {
            x = res_block(r, p, &x, &m)?;
        }
        skips.push(x.clone());
        if let Some(&(cv, dp)) = plan.downsample.get(l) {
            x = add_bias(
                &conv1d_by_taps(&x, &p[dp], cv.padding, cv.stride)?,
                &p[dp + 1],
            )?;
        }
    }
    for r in &plan.mid {
        x = res_block(r, p, &x, &m)?;
    }
    match (plan.final_block, plan.head) {
        (Some((fb, fc, fp)), _) => {
            for (i, lvl) in plan.up.iter().enumerate() {
                let skip = skips.pop().expect("one skip per level");
                x = Tensor::cat(&[&x, &skip], 1)?;
                for r in &lvl.res {
                    x = res_block(r, p, &x, &m)?;
                }
                let (ct, up) = plan.upsample[i];
                x = add_bias(&conv_t_by_conv(&ct, &x, &p[up])?, &p[up + 1])?;
            }
            x = conv_block(&fb, p, &x)?;
            x = add_bias(
                &conv1d_by_taps(&x, &p[fp], fc.padding, fc.stride)?,
                &p[fp + 1],
            )?;
            Ok(x.transpose(1, 2)?.contiguous()?)
        }
        (None, Some((hp, _))) => {
            let pooled = x.mean(2)?;
            linear(&pooled, &p[hp], &p[hp + 1])
        }
        (None, None) => unreachable!("a plan has a final block or a head"),
    }
}
