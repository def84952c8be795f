//! The U-Net's host forward and backward ([`forward`], [`backward`]) over a [`UnetPlan`], on the
//! kernels of [`super::ops`], with the parameters read in place (one slice per parameter tensor,
//! in spec order).
//!
//! Layouts are the ops' channels-last ones: the noisy window of a sample is `H` rows of
//! `input_dim` (exactly the flattened action window `a_0 ⊕ a_1 ⊕ …`), and the output of the
//! denoiser is ε̂ in the same layout. The conditioning of a row is `step_feature(k) ⊕ global`,
//! where `global` is whatever the model appends (the observation history, and the denoiser's goal
//! token). Every block reads `Mish(cond)` through its own linear map (computed once per forward).
//!
//! The conditioning rows are either one per sample or **one for all samples** (sampling: every
//! sample of a DDIM step shares the step, the observation and the goal), in which case the step
//! encoder and each block's FiLM map run once and the FiLM rows are repeated. A backward that
//! asks for parameter gradients needs one conditioning row per sample.
//!
//! The tape keeps each conv's input (im2col is recomputed from it), each GroupNorm's `x̂` and
//! `rstd`, Mish's derivative from the forward, block 0's output (FiLM's input), each block's FiLM
//! rows, the skips, the upsamples' inputs, and the conditioning with its Mish and the step
//! encoder's activations.

use super::config::{ConvBlockPlan, ResBlockPlan, UnetPlan};
use super::ops::{
    Conv1d, ConvGrads, ConvScratch, GroupNormTape, Weight, mish_backward, mish_backward_with,
    mish_forward, mish_forward_with_grad, mish_inplace,
};
use crate::diffusion::noise_schedule::timestep_embedding;
use crate::error::{Result, invalid_input};
use crate::mlp::ParamSet;
use crate::mlp_backprop::HostParams;
use crate::training::dim_check;

/// A linear layer `(out × in)` as a kernel-1 conv over sequences of length 1 (the same layout).
fn linear(n_in: usize, n_out: usize) -> Result<Conv1d> {
    Conv1d::new(n_in, n_out, 1, 1, 0)
}

/// The parameters of one forward or backward, in spec order, read in place; optionally with the
/// conv weights packed once ([`pack_weights`]; sampling, where the weights do not change).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Weights<'a> {
    raw: Raw<'a>,
    packed: &'a [Vec<f32>],
}

/// Where [`Weights`] reads the parameters: views of locked candle storage (training), or a
/// [`HostNet`]'s own copies (sampling and guidance).
#[derive(Clone, Copy, Debug)]
enum Raw<'a> {
    Slices(&'a [&'a [f32]]),
    Owned(&'a [Vec<f32>]),
}

impl<'a> Weights<'a> {
    /// The parameters as they are (PyTorch's layouts).
    pub(crate) fn raw(raw: &'a [&'a [f32]]) -> Self {
        Self {
            raw: Raw::Slices(raw),
            packed: &[],
        }
    }

    /// With `packed[i]` the packed form of conv weight `i` (empty for the other tensors).
    #[cfg(test)]
    pub(crate) fn with_packed(raw: &'a [&'a [f32]], packed: &'a [Vec<f32>]) -> Self {
        Self {
            raw: Raw::Slices(raw),
            packed,
        }
    }

    fn len(&self) -> usize {
        match self.raw {
            Raw::Slices(r) => r.len(),
            Raw::Owned(r) => r.len(),
        }
    }

    /// Parameter tensor `i` (PyTorch's layout).
    fn at(&self, i: usize) -> &'a [f32] {
        match self.raw {
            Raw::Slices(r) => r[i],
            Raw::Owned(r) => &r[i],
        }
    }

    /// Conv weight `i`: packed when these weights have it so, else as stored.
    fn weight(&self, i: usize) -> Weight<'a> {
        match self.packed.get(i).filter(|v| !v.is_empty()) {
            Some(wp) => Weight::Packed(wp),
            None => Weight::Torch(self.at(i)),
        }
    }
}

/// An f32 snapshot of a U-Net for sampling and guidance: its plan, its parameters copied once
/// from the candle `Var`s, and every conv weight packed once ([`pack_weights`]).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostNet {
    pub(crate) plan: UnetPlan,
    params: Vec<Vec<f32>>,
    packed: Vec<Vec<f32>>,
}

impl HostNet {
    /// Copies `params` (the parameters of `plan`, checked against it) and packs the conv weights.
    pub(crate) fn snapshot(plan: &UnetPlan, params: &ParamSet) -> Result<Self> {
        let host = HostParams::lock(params)?;
        let views = host.slices()?;
        let packed = pack_weights(plan, &views)?;
        Ok(Self {
            plan: plan.clone(),
            params: views.iter().map(|v| v.to_vec()).collect(),
            packed,
        })
    }

    /// The weights for [`forward`] and [`backward`], packed.
    pub(crate) fn weights(&self) -> Weights<'_> {
        Weights {
            raw: Raw::Owned(&self.params),
            packed: &self.packed,
        }
    }
}

/// The packed form of every conv weight of `plan` with a kernel wider than 1 (empty elsewhere),
/// for [`HostNet`].
pub(crate) fn pack_weights(plan: &UnetPlan, p: &[&[f32]]) -> Result<Vec<Vec<f32>>> {
    check_params(plan, &Weights::raw(p))?;
    let mut packed = vec![Vec::new(); p.len()];
    let mut convs: Vec<(Conv1d, usize)> = Vec::new();
    for r in plan.res_blocks() {
        convs.push((r.block0.conv, r.block0.p));
        convs.push((r.block1.conv, r.block1.p));
    }
    convs.extend(plan.downsample.iter().copied());
    if let Some((fb, _, _)) = plan.final_block {
        convs.push((fb.conv, fb.p));
    }
    for (cv, i) in convs {
        if cv.kernel > 1 {
            cv.pack(p[i], &mut packed[i])?;
        }
    }
    for &(ct, i) in &plan.upsample {
        ct.pack(p[i], &mut packed[i])?;
    }
    Ok(packed)
}

/// A conv's forward with weight `i` (bias `i + 1`), packed when `p` has it so.
#[allow(clippy::too_many_arguments)]
fn conv_forward(
    cv: &Conv1d,
    p: &Weights<'_>,
    i: usize,
    batch: usize,
    len: usize,
    x: &[f32],
    s: &mut ConvScratch,
    y: &mut Vec<f32>,
) -> Result<usize> {
    cv.forward_with(batch, len, x, p.weight(i), p.at(i + 1), s, y)
}

/// What a conv-block forward keeps.
#[derive(Clone, Debug, Default)]
struct ConvBlockTape {
    /// The conv's input.
    x: Vec<f32>,
    norm: GroupNormTape,
    /// GroupNorm's output = Mish's input.
    y: Vec<f32>,
    /// Mish's derivative at `y`.
    dmish: Vec<f32>,
}

#[derive(Clone, Debug, Default)]
struct ResBlockTape {
    b0: ConvBlockTape,
    /// Mish output of block 0 = FiLM's input.
    h0: Vec<f32>,
    b1: ConvBlockTape,
    /// This block's FiLM conditioning (one row per sample).
    film: Vec<f32>,
}

/// The activations of one [`forward`], read by [`backward`].
#[derive(Clone, Debug, Default)]
pub(crate) struct UnetTape {
    batch: usize,
    cond_rows: usize,
    /// Sinusoidal embeddings, `cond_rows × E`.
    emb: Vec<f32>,
    /// Step encoder hidden pre-activation, `cond_rows × 4E`, and its Mish.
    step_h: Vec<f32>,
    step_hm: Vec<f32>,
    /// `cond = step_feature ⊕ global`, `cond_rows × cond_dim`, and `Mish(cond)`.
    cond: Vec<f32>,
    m: Vec<f32>,
    /// One per residual block, in forward order (down, middle, up).
    res: Vec<ResBlockTape>,
    /// The skip of every down level (its second block's output; the downsample's input).
    skips: Vec<Vec<f32>>,
    /// The input of every upsample.
    up_in: Vec<Vec<f32>>,
    /// The final conv block, and the final 1×1 conv's input.
    final_block: ConvBlockTape,
    final_in: Vec<f32>,
    /// The classifier's pooled features, `batch × D_last`.
    pooled: Vec<f32>,
}

/// Reusable buffers of [`forward`] and [`backward`].
#[derive(Clone, Debug, Default)]
pub(crate) struct UnetScratch {
    conv: ConvScratch,
    a: Vec<f32>,
    b: Vec<f32>,
    c: Vec<f32>,
    d: Vec<f32>,
    e: Vec<f32>,
    cond_tmp: Vec<f32>,
}

/// Which gradients [`backward`] computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Want {
    /// Every parameter's gradient (into `grads`, overwritten, in spec order).
    pub(crate) params: bool,
    /// The gradient of the input sequence (into `dx`).
    pub(crate) input: bool,
}

#[allow(clippy::too_many_arguments)]
fn conv_block_forward(
    blk: &ConvBlockPlan,
    p: &Weights<'_>,
    batch: usize,
    len: usize,
    x: &[f32],
    tape: &mut ConvBlockTape,
    s: &mut ConvScratch,
    a: &mut Vec<f32>,
    out: &mut Vec<f32>,
) -> Result<()> {
    tape.x.clear();
    tape.x.extend_from_slice(x);
    conv_forward(&blk.conv, p, blk.p, batch, len, x, s, a)?;
    blk.norm.forward(
        batch,
        len,
        a,
        p.at(blk.p + 2),
        p.at(blk.p + 3),
        &mut tape.norm,
        &mut tape.y,
    )?;
    mish_forward_with_grad(&tape.y, out, &mut tape.dmish);
    Ok(())
}

/// Backward of a conv block: `dh` (its output gradient) is consumed; `dx` is overwritten when
/// asked for.
#[allow(clippy::too_many_arguments)]
fn conv_block_backward(
    blk: &ConvBlockPlan,
    p: &Weights<'_>,
    batch: usize,
    len: usize,
    tape: &ConvBlockTape,
    dh: &mut [f32],
    want: Want,
    grads: &mut [Vec<f32>],
    s: &mut ConvScratch,
    da: &mut Vec<f32>,
    dx: Option<&mut Vec<f32>>,
) -> Result<()> {
    mish_backward_with(&tape.dmish, dh)?;
    let (dg, dbe) = if want.params {
        let (dg, rest) = grads[blk.p + 2..].split_at_mut(1);
        (Some(&mut dg[0]), Some(&mut rest[0]))
    } else {
        (None, None)
    };
    blk.norm
        .backward(batch, len, &tape.norm, p.at(blk.p + 2), dh, da, dg, dbe)?;
    let g = ConvGrads::at(grads, blk.p, want.params, dx);
    blk.conv
        .backward(batch, len, &tape.x, p.at(blk.p), da, s, g)
}

/// Repeats `rows` of width `w` to `batch` rows when `rows == 1`.
fn per_sample(src: &[f32], rows: usize, batch: usize, w: usize, dst: &mut Vec<f32>) {
    dst.clear();
    if rows == batch {
        dst.extend_from_slice(src);
    } else {
        for _ in 0..batch {
            dst.extend_from_slice(&src[..w]);
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn res_forward(
    r: &ResBlockPlan,
    p: &Weights<'_>,
    batch: usize,
    cond_rows: usize,
    len: usize,
    m: &[f32],
    x: &[f32],
    tape: &mut ResBlockTape,
    s: &mut UnetScratch,
    out: &mut Vec<f32>,
) -> Result<()> {
    let cond_dim = m.len() / cond_rows;
    let lin = linear(cond_dim, r.film.cond_width())?;
    lin.forward(
        cond_rows,
        1,
        m,
        p.at(r.cond_p),
        p.at(r.cond_p + 1),
        &mut s.conv,
        &mut s.cond_tmp,
    )?;
    per_sample(
        &s.cond_tmp,
        cond_rows,
        batch,
        r.film.cond_width(),
        &mut tape.film,
    );
    conv_block_forward(
        &r.block0,
        p,
        batch,
        len,
        x,
        &mut tape.b0,
        &mut s.conv,
        &mut s.a,
        &mut tape.h0,
    )?;
    r.film.forward(batch, len, &tape.h0, &tape.film, &mut s.b)?;
    conv_block_forward(
        &r.block1,
        p,
        batch,
        len,
        &s.b,
        &mut tape.b1,
        &mut s.conv,
        &mut s.a,
        out,
    )?;
    match r.residual {
        Some((cv, rp)) => {
            cv.forward(batch, len, x, p.at(rp), p.at(rp + 1), &mut s.conv, &mut s.c)?;
            out.iter_mut().zip(&s.c).for_each(|(o, &v)| *o += v);
        }
        None => out.iter_mut().zip(x).for_each(|(o, &v)| *o += v),
    }
    Ok(())
}

/// Backward of a residual block: `dout` is its output gradient; `dx` (overwritten) gets the
/// input gradient; `dm` (accumulated) the gradient of `Mish(cond)` when parameters are wanted
/// (the FiLM rows are per sample then).
#[allow(clippy::too_many_arguments)]
fn res_backward(
    r: &ResBlockPlan,
    p: &Weights<'_>,
    batch: usize,
    len: usize,
    m: &[f32],
    tape: &ResBlockTape,
    dout: &[f32],
    want: Want,
    grads: &mut [Vec<f32>],
    s: &mut UnetScratch,
    dm: &mut [f32],
    dx: &mut Vec<f32>,
) -> Result<()> {
    let UnetScratch {
        conv,
        a,
        b,
        c,
        d,
        e,
        ..
    } = s;
    // block 1 (its output gradient is dout), into c = d(FiLM output)
    b.clear();
    b.extend_from_slice(dout);
    conv_block_backward(
        &r.block1,
        p,
        batch,
        len,
        &tape.b1,
        b,
        want,
        grads,
        conv,
        a,
        Some(c),
    )?;
    // FiLM: d = d(h0), e = d(film rows)
    r.film.backward(batch, len, &tape.h0, &tape.film, c, d, e)?;
    if want.params {
        let cond_dim = m.len() / batch;
        let lin = linear(cond_dim, r.film.cond_width())?;
        let g = ConvGrads::at(grads, r.cond_p, true, Some(c));
        lin.backward(batch, 1, m, p.at(r.cond_p), e, conv, g)?;
        dm.iter_mut().zip(c.iter()).for_each(|(a, &v)| *a += v);
    }
    // block 0 → dx
    conv_block_backward(
        &r.block0,
        p,
        batch,
        len,
        &tape.b0,
        d,
        want,
        grads,
        conv,
        a,
        Some(dx),
    )?;
    match r.residual {
        Some((cv, rp)) => {
            let g = ConvGrads::at(grads, rp, want.params, Some(c));
            cv.backward(batch, len, &tape.b0.x, p.at(rp), dout, conv, g)?;
            dx.iter_mut().zip(c.iter()).for_each(|(a, &v)| *a += v);
        }
        None => dx.iter_mut().zip(dout).for_each(|(a, &v)| *a += v),
    }
    Ok(())
}

/// Checks the parameter slices against the plan's count.
fn check_params(plan: &UnetPlan, p: &Weights<'_>) -> Result<()> {
    dim_check("unet parameter tensors", plan.n_params, p.len())
}

/// The forward pass. `x` is `batch × horizon × input_dim` (channels-last); `steps` and `global`
/// give `cond_rows` conditioning rows (`cond_rows` is `batch` or 1): step `steps[r]` and the
/// `global_cond_dim` values of row `r`. `out` becomes ε̂ (`batch × horizon × input_dim`) for a
/// denoiser plan, the logits (`batch × classes`) for a classifier plan.
#[allow(clippy::too_many_arguments)]
pub(crate) fn forward(
    plan: &UnetPlan,
    p: &Weights<'_>,
    batch: usize,
    x: &[f32],
    steps: &[usize],
    global: &[f32],
    tape: &mut UnetTape,
    s: &mut UnetScratch,
    out: &mut Vec<f32>,
) -> Result<()> {
    check_params(plan, p)?;
    let cond_rows = steps.len();
    if batch == 0 || !(cond_rows == batch || cond_rows == 1) {
        return Err(invalid_input(
            "unet conditioning rows",
            format!("{cond_rows} rows for a batch of {batch} (must be the batch or 1)"),
        ));
    }
    dim_check("unet input", batch * plan.horizon * plan.input_dim, x.len())?;
    dim_check(
        "unet global conditioning",
        cond_rows * plan.global_cond_dim,
        global.len(),
    )?;
    tape.batch = batch;
    tape.cond_rows = cond_rows;
    let e = plan.embed;
    // The step encoder: emb → Linear(E, 4E) → Mish → Linear(4E, E).
    tape.emb.clear();
    tape.emb.resize(cond_rows * e, 0.0);
    for (row, &k) in tape.emb.chunks_exact_mut(e).zip(steps) {
        timestep_embedding(k, row);
    }
    let sp = plan.step_p;
    linear(e, 4 * e)?.forward(
        cond_rows,
        1,
        &tape.emb,
        p.at(sp),
        p.at(sp + 1),
        &mut s.conv,
        &mut tape.step_h,
    )?;
    mish_forward(&tape.step_h, &mut tape.step_hm);
    linear(4 * e, e)?.forward(
        cond_rows,
        1,
        &tape.step_hm,
        p.at(sp + 2),
        p.at(sp + 3),
        &mut s.conv,
        &mut s.a,
    )?;
    let g = plan.global_cond_dim;
    tape.cond.clear();
    for r in 0..cond_rows {
        tape.cond.extend_from_slice(&s.a[r * e..(r + 1) * e]);
        tape.cond.extend_from_slice(&global[r * g..(r + 1) * g]);
    }
    tape.m.clear();
    tape.m.extend_from_slice(&tape.cond);
    mish_inplace(&mut tape.m);

    let n_res = plan.res_blocks().count();
    tape.res.resize_with(n_res, ResBlockTape::default);
    let mut ri = 0;
    let n = plan.down.len();
    tape.skips.resize_with(n, Vec::new);
    let mut cur = std::mem::take(&mut s.d);
    cur.clear();
    cur.extend_from_slice(x);
    let mut next = std::mem::take(&mut s.e);
    for (l, lvl) in plan.down.iter().enumerate() {
        for r in &lvl.res {
            res_forward(
                r,
                p,
                batch,
                cond_rows,
                lvl.len,
                &tape.m,
                &cur,
                &mut tape.res[ri],
                s,
                &mut next,
            )?;
            ri += 1;
            std::mem::swap(&mut cur, &mut next);
        }
        tape.skips[l].clear();
        tape.skips[l].extend_from_slice(&cur);
        if let Some(&(cv, dp)) = plan.downsample.get(l) {
            conv_forward(&cv, p, dp, batch, lvl.len, &cur, &mut s.conv, &mut next)?;
            std::mem::swap(&mut cur, &mut next);
        }
    }
    let mid_len = plan.down[n - 1].len;
    for r in &plan.mid {
        res_forward(
            r,
            p,
            batch,
            cond_rows,
            mid_len,
            &tape.m,
            &cur,
            &mut tape.res[ri],
            s,
            &mut next,
        )?;
        ri += 1;
        std::mem::swap(&mut cur, &mut next);
    }
    match (plan.final_block, plan.head) {
        (Some((fb, fc, fp)), _) => {
            tape.up_in.resize_with(plan.up.len(), Vec::new);
            for (i, lvl) in plan.up.iter().enumerate() {
                // cat(x, h.pop()) along channels: rows of [x | skip].
                let skip = &tape.skips[n - 1 - i];
                let (cx, cs) = (
                    cur.len() / (batch * lvl.len),
                    skip.len() / (batch * lvl.len),
                );
                next.clear();
                for (xr, sr) in cur.chunks_exact(cx).zip(skip.chunks_exact(cs)) {
                    next.extend_from_slice(xr);
                    next.extend_from_slice(sr);
                }
                std::mem::swap(&mut cur, &mut next);
                for r in &lvl.res {
                    res_forward(
                        r,
                        p,
                        batch,
                        cond_rows,
                        lvl.len,
                        &tape.m,
                        &cur,
                        &mut tape.res[ri],
                        s,
                        &mut next,
                    )?;
                    ri += 1;
                    std::mem::swap(&mut cur, &mut next);
                }
                let (ct, up) = plan.upsample[i];
                tape.up_in[i].clear();
                tape.up_in[i].extend_from_slice(&cur);
                let w = p.weight(up);
                ct.forward(
                    batch,
                    lvl.len,
                    &cur,
                    w,
                    p.at(up + 1),
                    &mut s.conv,
                    &mut next,
                )?;
                std::mem::swap(&mut cur, &mut next);
            }
            let h = plan.horizon;
            conv_block_forward(
                &fb,
                p,
                batch,
                h,
                &cur,
                &mut tape.final_block,
                &mut s.conv,
                &mut s.a,
                &mut tape.final_in,
            )?;
            fc.forward(
                batch,
                h,
                &tape.final_in,
                p.at(fp),
                p.at(fp + 1),
                &mut s.conv,
                out,
            )?;
        }
        (None, Some((hp, classes))) => {
            let c = plan.mid[1].c_out;
            tape.pooled.clear();
            tape.pooled.resize(batch * c, 0.0);
            let mut acc = vec![0f64; c];
            for (b, rows) in cur.chunks_exact(mid_len * c).enumerate() {
                acc.iter_mut().for_each(|a| *a = 0.0);
                for row in rows.chunks_exact(c) {
                    acc.iter_mut()
                        .zip(row)
                        .for_each(|(a, &v)| *a += f64::from(v));
                }
                for (o, &a) in tape.pooled[b * c..(b + 1) * c].iter_mut().zip(&acc) {
                    *o = (a / mid_len as f64) as f32;
                }
            }
            linear(c, classes)?.forward(
                batch,
                1,
                &tape.pooled,
                p.at(hp),
                p.at(hp + 1),
                &mut s.conv,
                out,
            )?;
        }
        (None, None) => unreachable!("a plan has a final block or a head"),
    }
    s.d = cur;
    s.e = next;
    Ok(())
}

/// The backward pass of the last [`forward`] recorded in `tape`, given `dout` (the gradient of
/// `out`). With `want.params`, `grads` becomes one buffer per parameter tensor (spec order);
/// with `want.input`, `dx` the gradient of `x`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn backward(
    plan: &UnetPlan,
    p: &Weights<'_>,
    tape: &UnetTape,
    dout: &[f32],
    want: Want,
    grads: &mut Vec<Vec<f32>>,
    s: &mut UnetScratch,
    dx: &mut Vec<f32>,
) -> Result<()> {
    check_params(plan, p)?;
    let batch = tape.batch;
    if want.params && tape.cond_rows != batch {
        return Err(invalid_input(
            "unet backward",
            "parameter gradients need one conditioning row per sample",
        ));
    }
    grads.resize_with(plan.n_params, Vec::new);
    let cond_dim = plan.cond_dim();
    let mut dm = vec![0f32; if want.params { batch * cond_dim } else { 0 }];
    let n = plan.down.len();
    let mid_len = plan.down[n - 1].len;
    let mut ri = tape.res.len();
    // `cur` holds the gradient of the current activation.
    let mut cur: Vec<f32> = Vec::new();
    let mut next: Vec<f32> = Vec::new();
    // The gradient of each skip from the up path's cat.
    let mut dskips: Vec<Option<Vec<f32>>> = vec![None; n];
    match (plan.final_block, plan.head) {
        (Some((fb, fc, fp)), _) => {
            let h = plan.horizon;
            dim_check(
                "unet output gradient",
                batch * h * plan.input_dim,
                dout.len(),
            )?;
            let g = ConvGrads::at(grads, fp, want.params, Some(&mut next));
            fc.backward(batch, h, &tape.final_in, p.at(fp), dout, &mut s.conv, g)?;
            conv_block_backward(
                &fb,
                p,
                batch,
                h,
                &tape.final_block,
                &mut next,
                want,
                grads,
                &mut s.conv,
                &mut s.a,
                Some(&mut cur),
            )?;
            for (i, lvl) in plan.up.iter().enumerate().rev() {
                let (ct, up) = plan.upsample[i];
                let g = ConvGrads::at(grads, up, want.params, Some(&mut next));
                ct.backward(
                    batch,
                    lvl.len,
                    &tape.up_in[i],
                    p.at(up),
                    &cur,
                    &mut s.conv,
                    g,
                )?;
                std::mem::swap(&mut cur, &mut next);
                for r in lvl.res.iter().rev() {
                    ri -= 1;
                    res_backward(
                        r,
                        p,
                        batch,
                        lvl.len,
                        &tape.m,
                        &tape.res[ri],
                        &cur,
                        want,
                        grads,
                        s,
                        &mut dm,
                        &mut next,
                    )?;
                    std::mem::swap(&mut cur, &mut next);
                }
                // split the cat's gradient: [dx | dskip]
                let skip_level = n - 1 - i;
                let cs = tape.skips[skip_level].len() / (batch * lvl.len);
                let cx = cur.len() / (batch * lvl.len) - cs;
                let mut ds = Vec::with_capacity(batch * lvl.len * cs);
                next.clear();
                for row in cur.chunks_exact(cx + cs) {
                    next.extend_from_slice(&row[..cx]);
                    ds.extend_from_slice(&row[cx..]);
                }
                dskips[skip_level] = Some(ds);
                std::mem::swap(&mut cur, &mut next);
            }
        }
        (None, Some((hp, classes))) => {
            dim_check("unet output gradient", batch * classes, dout.len())?;
            let c = plan.mid[1].c_out;
            let mut dpool = Vec::new();
            let g = ConvGrads::at(grads, hp, want.params, Some(&mut dpool));
            linear(c, classes)?.backward(batch, 1, &tape.pooled, p.at(hp), dout, &mut s.conv, g)?;
            cur.clear();
            let inv = (1.0 / mid_len as f64) as f32;
            for b in 0..batch {
                for _ in 0..mid_len {
                    cur.extend(dpool[b * c..(b + 1) * c].iter().map(|&v| v * inv));
                }
            }
        }
        (None, None) => unreachable!("a plan has a final block or a head"),
    }
    for r in plan.mid.iter().rev() {
        ri -= 1;
        res_backward(
            r,
            p,
            batch,
            mid_len,
            &tape.m,
            &tape.res[ri],
            &cur,
            want,
            grads,
            s,
            &mut dm,
            &mut next,
        )?;
        std::mem::swap(&mut cur, &mut next);
    }
    for (l, lvl) in plan.down.iter().enumerate().rev() {
        if let Some(&(cv, dp)) = plan.downsample.get(l) {
            let g = ConvGrads::at(grads, dp, want.params, Some(&mut next));
            cv.backward(
                batch,
                lvl.len,
                &tape.skips[l],
                p.at(dp),
                &cur,
                &mut s.conv,
                g,
            )?;
            std::mem::swap(&mut cur, &mut next);
        }
        if let Some(ds) = &dskips[l] {
            cur.iter_mut().zip(ds).for_each(|(a, &v)| *a += v);
        }
        for r in lvl.res.iter().rev() {
            ri -= 1;
            res_backward(
                r,
                p,
                batch,
                lvl.len,
                &tape.m,
                &tape.res[ri],
                &cur,
                want,
                grads,
                s,
                &mut dm,
                &mut next,
            )?;
            std::mem::swap(&mut cur, &mut next);
        }
    }
    if want.input {
        dx.clear();
        dx.extend_from_slice(&cur);
    }
    if want.params {
        // Mish(cond) → cond; only the step feature (the first E of each row) has parameters
        // upstream.
        let e = plan.embed;
        mish_backward(&tape.cond, &mut dm)?;
        let mut dfeat = Vec::with_capacity(batch * e);
        for row in dm.chunks_exact(cond_dim) {
            dfeat.extend_from_slice(&row[..e]);
        }
        let sp = plan.step_p;
        let mut dh = Vec::new();
        let g = ConvGrads::at(grads, sp + 2, true, Some(&mut dh));
        linear(4 * e, e)?.backward(
            batch,
            1,
            &tape.step_hm,
            p.at(sp + 2),
            &dfeat,
            &mut s.conv,
            g,
        )?;
        mish_backward(&tape.step_h, &mut dh)?;
        let g = ConvGrads::at(grads, sp, true, None);
        linear(e, 4 * e)?.backward(batch, 1, &tape.emb, p.at(sp), &dh, &mut s.conv, g)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::config::{UnetConfig, UnetHead, unet_plan};
    use super::super::reference;
    use super::*;
    use crate::mlp::{ParamSet, ParamSpec};
    use crate::mlp_backprop::HostParams;
    use candle_core::{Device, Tensor, Var};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::HashMap;

    /// Every parameter random (GroupNorm's γ around 1), so that no gradient is trivially zero.
    fn random_params(specs: &[ParamSpec], rng: &mut ChaCha8Rng) -> ParamSet {
        let map: HashMap<_, _> = specs
            .iter()
            .map(|s| {
                let v: Vec<f32> = (0..s.numel())
                    .map(|_| {
                        let u = rng.random_range(-0.5f32..0.5);
                        if s.constant == Some(1.0) { 1.0 + u } else { u }
                    })
                    .collect();
                (s.name.clone(), (s.shape.clone(), v))
            })
            .collect();
        ParamSet::from_named(specs, map, std::path::Path::new("test")).unwrap()
    }

    struct Case {
        cfg: UnetConfig,
        input_dim: usize,
        horizon: usize,
        global: usize,
        head: UnetHead,
    }

    fn small(head: UnetHead) -> Case {
        Case {
            cfg: UnetConfig {
                down_dims: vec![8, 16],
                kernel_size: 3,
                n_groups: 4,
                step_embed_dim: 8,
                cond_predict_scale: true,
            },
            input_dim: 2,
            horizon: 4,
            global: 5,
            head,
        }
    }

    fn three_levels() -> Case {
        Case {
            cfg: UnetConfig {
                down_dims: vec![8, 16, 16],
                kernel_size: 5,
                n_groups: 2,
                step_embed_dim: 6 + 2,
                cond_predict_scale: false,
            },
            input_dim: 3,
            horizon: 8,
            global: 4,
            head: UnetHead::Denoiser,
        }
    }

    fn flat(t: &Tensor) -> Vec<f32> {
        t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
    }

    fn assert_close(what: &str, got: &[f32], want: &[f32], tol: f32) {
        assert_eq!(got.len(), want.len(), "{what}: length");
        let scale = want.iter().fold(1e-3f32, |m, w| m.max(w.abs()));
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g - w).abs() <= tol * scale,
                "{what}[{i}]: {g} vs {w} (scale {scale})"
            );
        }
    }

    /// Like `crate::mlp::assert_grads_match_autograd`, but each tensor's scale is at least 1e-3
    /// of the largest gradient entry of the whole network: a conv bias right before a GroupNorm
    /// of one channel per group has a gradient that is exactly zero in exact arithmetic (the
    /// norm removes it), and both sides then hold f32 rounding noise of order 1e-8.
    fn assert_param_grads(
        params: &ParamSet,
        want: &candle_core::backprop::GradStore,
        grads: &[Vec<f32>],
        tol: f32,
    ) {
        assert_eq!(
            params.vars().len(),
            grads.len(),
            "one gradient per parameter"
        );
        let autograd: Vec<Vec<f32>> = params
            .vars()
            .iter()
            .map(|v| flat(want.get(v.as_tensor()).expect("an autograd gradient")))
            .collect();
        let global = autograd.iter().flatten().fold(0f32, |m, x| m.max(x.abs()));
        for ((name, w), g) in params.names().iter().zip(&autograd).zip(grads) {
            assert_eq!(w.len(), g.len(), "{name}");
            let scale = w.iter().fold(1e-3 * global, |m, x| m.max(x.abs()));
            for (i, (a, e)) in g.iter().zip(w).enumerate() {
                assert!(
                    (a - e).abs() <= tol * scale,
                    "{name}[{i}]: hand {a} vs autograd {e} (scale {scale})"
                );
            }
        }
    }

    /// Host forward = candle forward; host parameter and input gradients = candle's autograd.
    fn check(case: &Case, batch: usize, seed: u64) {
        let c = case;
        c.cfg.validate("t", c.horizon).unwrap();
        let (specs, plan) =
            unet_plan("t", &c.cfg, c.input_dim, c.horizon, c.global, c.head).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let params = random_params(&specs, &mut rng);
        let x: Vec<f32> = (0..batch * c.horizon * c.input_dim)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let steps: Vec<usize> = (0..batch).map(|_| rng.random_range(0..100)).collect();
        let global: Vec<f32> = (0..batch * c.global)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let host = HostParams::lock(&params).unwrap();
        let p: Vec<&[f32]> = (0..host.len()).map(|i| host.slice(i).unwrap()).collect();
        let (mut tape, mut s, mut out) = (UnetTape::default(), UnetScratch::default(), Vec::new());
        forward(
            &plan,
            &Weights::raw(&p),
            batch,
            &x,
            &steps,
            &global,
            &mut tape,
            &mut s,
            &mut out,
        )
        .unwrap();

        let dev = Device::Cpu;
        let xv = Var::from_vec(x.clone(), (batch, c.horizon, c.input_dim), &dev).unwrap();
        let gt = Tensor::from_vec(global.clone(), (batch, c.global), &dev).unwrap();
        let pt = params.tensors();
        let want = reference::forward(&plan, &pt, xv.as_tensor(), &steps, &gt).unwrap();
        let name = format!("{:?} B{batch}", c.cfg.down_dims);
        assert_close(&format!("{name} forward"), &out, &flat(&want), 1e-5);

        let r: Vec<f32> = (0..out.len())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let rt = Tensor::from_vec(r.clone(), want.shape(), &dev).unwrap();
        let g = (want * rt).unwrap().sum_all().unwrap().backward().unwrap();
        let (mut grads, mut dx) = (Vec::new(), Vec::new());
        let all = Want {
            params: true,
            input: true,
        };
        backward(
            &plan,
            &Weights::raw(&p),
            &tape,
            &r,
            all,
            &mut grads,
            &mut s,
            &mut dx,
        )
        .unwrap();
        drop(host);
        assert_param_grads(&params, &g, &grads, 1e-4);
        let want_dx = flat(g.get(xv.as_tensor()).unwrap());
        assert_close(&format!("{name} input gradient"), &dx, &want_dx, 1e-4);

        // The input gradient alone (guidance) is the same, and so are the bits.
        let host = HostParams::lock(&params).unwrap();
        let p: Vec<&[f32]> = (0..host.len()).map(|i| host.slice(i).unwrap()).collect();
        let mut dx2 = Vec::new();
        let input_only = Want {
            params: false,
            input: true,
        };
        backward(
            &plan,
            &Weights::raw(&p),
            &tape,
            &r,
            input_only,
            &mut grads,
            &mut s,
            &mut dx2,
        )
        .unwrap();
        assert_eq!(dx, dx2);
    }

    #[test]
    fn two_levels_match_candle_forward_and_autograd() {
        check(&small(UnetHead::Denoiser), 3, 1);
        check(&small(UnetHead::Denoiser), 1, 2);
    }

    #[test]
    fn three_levels_bias_only_film_match_candle() {
        check(&three_levels(), 2, 3);
    }

    #[test]
    fn one_level_matches_candle() {
        let mut c = small(UnetHead::Denoiser);
        c.cfg.down_dims = vec![8];
        c.horizon = 3;
        check(&c, 2, 4);
    }

    #[test]
    fn classifier_head_matches_candle() {
        check(&small(UnetHead::Classifier { classes: 3 }), 3, 5);
        let mut c = three_levels();
        c.head = UnetHead::Classifier { classes: 2 };
        check(&c, 2, 6);
    }

    /// One shared conditioning row gives the same bits as that row repeated.
    #[test]
    fn a_shared_conditioning_row_equals_repeated_rows() {
        let c = small(UnetHead::Denoiser);
        let (specs, plan) =
            unet_plan("t", &c.cfg, c.input_dim, c.horizon, c.global, c.head).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let params = random_params(&specs, &mut rng);
        let host = HostParams::lock(&params).unwrap();
        let p: Vec<&[f32]> = (0..host.len()).map(|i| host.slice(i).unwrap()).collect();
        let batch = 4;
        let x: Vec<f32> = (0..batch * 8)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let g1: Vec<f32> = (0..5).map(|_| rng.random_range(-1.0..1.0)).collect();
        let (mut t, mut s) = (UnetTape::default(), UnetScratch::default());
        let (mut a, mut b) = (Vec::new(), Vec::new());
        forward(
            &plan,
            &Weights::raw(&p),
            batch,
            &x,
            &[7],
            &g1,
            &mut t,
            &mut s,
            &mut a,
        )
        .unwrap();
        let g4: Vec<f32> = g1.iter().copied().cycle().take(20).collect();
        forward(
            &plan,
            &Weights::raw(&p),
            batch,
            &x,
            &[7; 4],
            &g4,
            &mut t,
            &mut s,
            &mut b,
        )
        .unwrap();
        assert_eq!(a, b);
        // and a batch of one sample gives that sample's bits
        let mut one = Vec::new();
        forward(
            &plan,
            &Weights::raw(&p),
            1,
            &x[8..16],
            &[7],
            &g1,
            &mut t,
            &mut s,
            &mut one,
        )
        .unwrap();
        assert_eq!(one, b[8..16]);
    }

    /// The weights packed once give the same bits as packing on every call.
    #[test]
    fn packed_weights_give_the_same_bits() {
        for c in [
            small(UnetHead::Denoiser),
            three_levels(),
            small(UnetHead::Classifier { classes: 3 }),
        ] {
            let (specs, plan) =
                unet_plan("t", &c.cfg, c.input_dim, c.horizon, c.global, c.head).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(13);
            let params = random_params(&specs, &mut rng);
            let host = HostParams::lock(&params).unwrap();
            let p: Vec<&[f32]> = (0..host.len()).map(|i| host.slice(i).unwrap()).collect();
            let packed = pack_weights(&plan, &p).unwrap();
            let batch = 3;
            let x: Vec<f32> = (0..batch * c.horizon * c.input_dim)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let g: Vec<f32> = (0..c.global).map(|_| rng.random_range(-1.0..1.0)).collect();
            let (mut t, mut s) = (UnetTape::default(), UnetScratch::default());
            let (mut a, mut b) = (Vec::new(), Vec::new());
            forward(
                &plan,
                &Weights::raw(&p),
                batch,
                &x,
                &[4],
                &g,
                &mut t,
                &mut s,
                &mut a,
            )
            .unwrap();
            let w = Weights::with_packed(&p, &packed);
            forward(&plan, &w, batch, &x, &[4], &g, &mut t, &mut s, &mut b).unwrap();
            assert_eq!(
                a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn wrong_sizes_are_typed_errors() {
        let c = small(UnetHead::Denoiser);
        let (specs, plan) =
            unet_plan("t", &c.cfg, c.input_dim, c.horizon, c.global, c.head).unwrap();
        let params = ParamSet::init(&specs, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        let host = HostParams::lock(&params).unwrap();
        let p: Vec<&[f32]> = (0..host.len()).map(|i| host.slice(i).unwrap()).collect();
        let (mut t, mut s, mut o) = (UnetTape::default(), UnetScratch::default(), Vec::new());
        let x = vec![0.0; 2 * 8];
        for (xs, steps, g, what) in [
            (&x[..15], &[1usize, 2][..], &[0.0; 10][..], "unet input"),
            (
                &x[..],
                &[1, 2, 3][..],
                &[0.0; 15][..],
                "unet conditioning rows",
            ),
            (
                &x[..],
                &[1, 2][..],
                &[0.0; 9][..],
                "unet global conditioning",
            ),
        ] {
            let e = forward(
                &plan,
                &Weights::raw(&p),
                2,
                xs,
                steps,
                g,
                &mut t,
                &mut s,
                &mut o,
            )
            .unwrap_err();
            assert!(format!("{e}").contains(what), "{what}: {e}");
        }
        assert!(
            forward(
                &plan,
                &Weights::raw(&p[1..]),
                2,
                &x,
                &[1, 2],
                &[0.0; 10],
                &mut t,
                &mut s,
                &mut o
            )
            .is_err()
        );
        forward(
            &plan,
            &Weights::raw(&p),
            2,
            &x,
            &[1],
            &[0.0; 5],
            &mut t,
            &mut s,
            &mut o,
        )
        .unwrap();
        let mut g = Vec::new();
        let all = Want {
            params: true,
            input: false,
        };
        let e = backward(
            &plan,
            &Weights::raw(&p),
            &t,
            &o,
            all,
            &mut g,
            &mut s,
            &mut Vec::new(),
        )
        .unwrap_err();
        assert!(
            format!("{e}").contains("one conditioning row per sample"),
            "{e}"
        );
    }
}
