//! Hand-written forward + backward pass of the VAE loss (the training hot path).
//!
//! candle's autograd allocates a zero-filled gradient buffer per graph node and runs one
//! allocation-heavy pass per element-wise op; for these small MLPs that overhead is larger than
//! the matrix products themselves. This module computes exactly the loss of
//! [`crate::vae::Vae::losses`] and its gradient with direct gemm calls on the weights held in the
//! model's candle `Var`s (no copies), fused bias/ReLU/tanh loops and reusable buffers. The test
//! `backprop_matches_candle_autograd` checks loss and every gradient against candle's autograd.
//!
//! With the subnormal flush on, mixture components whose responsibility or weight is below
//! [`crate::subnormal::TINY`] (2⁻¹⁰⁰) count as 0 and gradient entries of the prior head below it
//! are zeroed, so no subnormal reaches the backward gemm (`subnormal.rs`); the loss is
//! unchanged bit for bit.

use crate::error::{Result, invalid_input};
use crate::gmm_prior::LN_2PI;
use crate::mlp::ParamSet;
use crate::mlp_backprop::{HostParams, Tape, mlp_backward, mlp_dims, mlp_forward, split_wb};
use crate::subnormal::{TINY, exp_or_zero, flush_below};
use crate::vae::{Reconstruction, VaeConfig};

/// Reusable buffers of the hand-written VAE step.
#[derive(Default, Clone, Debug)]
pub struct VaeScratch {
    enc: Tape,
    dec: Tape,
    pri: Tape,
    /// Gradients in parameter order (same shapes as the parameters).
    pub(crate) grads: Vec<Vec<f32>>,
}

/// Loss terms `[total, reconstruction, kl]` of one batch and their gradient (in
/// `scratch.grads`, parameter order). Inputs are row-major host buffers: `obs` (B × obs_dim),
/// `actions` (B × window), `goal` (B × goal_dim, empty for the plain VAE), `eps` (B × latent).
/// With `flush_subnormals`, mixture responsibilities and weights and prior-head gradient
/// entries below [`TINY`] count as 0 (module docs); without, plain IEEE.
#[allow(clippy::too_many_arguments)]
pub(crate) fn loss_and_grads(
    cfg: &VaeConfig,
    params: &ParamSet,
    obs: &[f32],
    actions: &[f32],
    goal: &[f32],
    eps: &[f32],
    rows: usize,
    flush_subnormals: bool,
    scratch: &mut VaeScratch,
) -> Result<[f64; 3]> {
    let ex = |x: f32| {
        if flush_subnormals {
            exp_or_zero(x)
        } else {
            x.exp()
        }
    };
    let (od, gd, l, w) = (cfg.obs_dim, cfg.goal_dim, cfg.latent_dim, cfg.window_dim());
    let k = cfg.prior.n_modes;
    let (lmin, lmax) = (cfg.prior.logvar_min as f32, cfg.prior.logvar_max as f32);
    let c = od + gd;
    if obs.len() != rows * od
        || actions.len() != rows * w
        || goal.len() != rows * gd
        || eps.len() != rows * l
    {
        return Err(invalid_input(
            "vae batch",
            "buffer sizes do not match the config",
        ));
    }
    let host = HostParams::lock(params)?;
    // Parameter order follows VaeConfig::specs: encoder, decoder, prior; each (weight, bias).
    let n_enc = cfg.encoder_hidden.len() + 1;
    let n_dec = cfg.decoder_hidden.len() + 1;
    let enc = host.mlp(0, &mlp_dims(w + c, &cfg.encoder_hidden, 2 * l))?;
    let dec = host.mlp(2 * n_enc, &mlp_dims(l + c, &cfg.decoder_hidden, w))?;
    let pri = host.mlp(
        2 * (n_enc + n_dec),
        &mlp_dims(c, &cfg.prior.hidden, cfg.prior.head_dim(l)),
    )?;

    // ---- forward ----
    let row_cat = |dst: &mut Vec<f32>, parts: &[(&[f32], usize)]| {
        dst.clear();
        for r in 0..rows {
            for (p, d) in parts {
                dst.extend_from_slice(&p[r * d..(r + 1) * d]);
            }
        }
    };
    let VaeScratch {
        enc: te,
        dec: td,
        pri: tp,
        grads,
    } = scratch;
    te.inputs.resize_with(enc.len(), Vec::new);
    row_cat(&mut te.inputs[0], &[(actions, w), (obs, od), (goal, gd)]);
    mlp_forward(&enc, rows, te);
    let h = &te.out; // rows × 2L
    let mut z = vec![0f32; rows * l];
    for r in 0..rows {
        for j in 0..l {
            let mu = h[r * 2 * l + j];
            let lv = h[r * 2 * l + l + j];
            z[r * l + j] = mu + (0.5 * lv).exp() * eps[r * l + j];
        }
    }
    td.inputs.resize_with(dec.len(), Vec::new);
    row_cat(&mut td.inputs[0], &[(&z, l), (obs, od), (goal, gd)]);
    mlp_forward(&dec, rows, td);
    tp.inputs.resize_with(pri.len(), Vec::new);
    let no_obs;
    let prior_obs: &[f32] = match cfg.prior.conditioning {
        crate::gmm_prior::PriorConditioning::Observation => obs,
        crate::gmm_prior::PriorConditioning::None => {
            no_obs = vec![0f32; rows * od];
            &no_obs
        }
    };
    row_cat(&mut tp.inputs[0], &[(prior_obs, od), (goal, gd)]);
    mlp_forward(&pri, rows, tp);

    // reconstruction
    let recon_scale = match cfg.reconstruction {
        Reconstruction::MeanOverElements => 1.0 / (rows * w) as f32,
        Reconstruction::SumOverElements => 1.0 / rows as f32,
    };
    let mut recon = 0f64;
    let mut d_dec = vec![0f32; rows * w];
    for ((dd, &y), &a) in d_dec.iter_mut().zip(&td.out).zip(actions) {
        let r = y.tanh();
        let e = r - a;
        recon += (e * e) as f64;
        *dd = 2.0 * recon_scale * e * (1.0 - r * r);
    }
    recon *= recon_scale as f64;

    // KL = mean_b [log q(z|x) − log p(z|s)]
    let beta = cfg.kl_weight as f32;
    let cb = beta / rows as f32;
    let hd = cfg.prior.head_dim(l);
    let mut kl = 0f64;
    let mut dz_kl = vec![0f32; rows * l];
    let mut d_enc = vec![0f32; rows * 2 * l];
    let mut d_pri = vec![0f32; rows * hd];
    let mut comp = vec![0f32; k];
    for r in 0..rows {
        let hr = &h[r * 2 * l..(r + 1) * 2 * l];
        let zr = &z[r * l..(r + 1) * l];
        let mut log_q = 0f32;
        for j in 0..l {
            let lv_raw = hr[l + j];
            let lvc = lv_raw.clamp(lmin, lmax);
            let inv = (-lvc).exp();
            let dzm = zr[j] - hr[j];
            log_q += LN_2PI as f32 + lvc + dzm * dzm * inv;
            // ∂(cb · log_q)/∂z, ∂/∂mu, ∂/∂lv (through the clamp)
            dz_kl[r * l + j] += -cb * dzm * inv;
            d_enc[r * 2 * l + j] += cb * dzm * inv;
            if lv_raw > lmin && lv_raw < lmax {
                d_enc[r * 2 * l + l + j] += -0.5 * cb * (1.0 - dzm * dzm * inv);
            }
        }
        log_q *= -0.5;
        let hp = &tp.out[r * hd..(r + 1) * hd];
        let logits = &hp[2 * k * l..];
        let lmx = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let lse_logits = lmx + logits.iter().map(|x| ex(x - lmx)).sum::<f32>().ln();
        for (m, cm) in comp.iter_mut().enumerate() {
            let mut s = 0f32;
            for j in 0..l {
                let pl = hp[k * l + m * l + j].clamp(lmin, lmax);
                let d = zr[j] - hp[m * l + j];
                s += LN_2PI as f32 + pl + d * d * (-pl).exp();
            }
            *cm = -0.5 * s + (logits[m] - lse_logits);
        }
        let cmx = comp.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = comp.iter().map(|x| ex(x - cmx)).sum();
        let log_p = cmx + sum.ln();
        kl += (log_q - log_p) as f64;
        let dp = &mut d_pri[r * hd..(r + 1) * hd];
        for m in 0..k {
            // A component's responsibility and weight below 2⁻¹⁰⁰ count as 0 (crate::subnormal).
            let gamma = ex(comp[m] - log_p);
            let pi = ex(logits[m] - lse_logits);
            dp[2 * k * l + m] = -cb * (gamma - pi);
            for j in 0..l {
                let pl_raw = hp[k * l + m * l + j];
                let pl = pl_raw.clamp(lmin, lmax);
                let inv = (-pl).exp();
                let d = zr[j] - hp[m * l + j];
                // −cb · γ · ∂comp/∂(·)
                dz_kl[r * l + j] += cb * gamma * d * inv;
                dp[m * l + j] = -cb * gamma * d * inv;
                if pl_raw > lmin && pl_raw < lmax {
                    dp[k * l + m * l + j] = cb * gamma * 0.5 * (1.0 - d * d * inv);
                }
            }
        }
    }
    kl /= rows as f64;
    let total = recon + cfg.kl_weight * kl;
    // Far components' gradient entries would accumulate in the subnormal range in the prior's
    // backward gemm: zero those below 2⁻¹⁰⁰ (crate::subnormal).
    if flush_subnormals {
        d_pri.iter_mut().for_each(|d| *d = flush_below(*d, TINY));
    }

    // ---- backward ----
    grads.resize_with(host.len(), Vec::new);
    let (g_enc, rest) = grads.split_at_mut(2 * n_enc);
    let (g_dec, g_pri) = rest.split_at_mut(2 * n_dec);
    let (mut dw, mut db) = split_wb(g_dec);
    let dx_dec = mlp_backward(&dec, td, rows, d_dec, &mut dw, &mut db, true).unwrap_or_default();
    let (mut pw, mut pb) = split_wb(g_pri);
    mlp_backward(&pri, tp, rows, d_pri, &mut pw, &mut pb, false);
    // dz = decoder part + KL part; reparameterisation z = mu + exp(lv/2)·eps.
    for r in 0..rows {
        for j in 0..l {
            let dz = dx_dec[r * (l + c) + j] + dz_kl[r * l + j];
            let lv = h[r * 2 * l + l + j];
            d_enc[r * 2 * l + j] += dz;
            d_enc[r * 2 * l + l + j] += dz * eps[r * l + j] * 0.5 * (0.5 * lv).exp();
        }
    }
    let (mut ew, mut eb) = split_wb(g_enc);
    mlp_backward(&enc, te, rows, d_enc, &mut ew, &mut eb, false);
    Ok([total, recon, kl])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gmm_prior::GmmPriorConfig;
    use crate::vae::Vae;
    use candle_core::{Device, Tensor};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn check(cfg: VaeConfig, flush: bool) {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let vae = Vae::new(cfg.clone(), &mut rng).unwrap();
        let b = 7;
        let mut draw =
            |n: usize, s: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let obs = draw(b * cfg.obs_dim, 1.0);
        let act = draw(b * cfg.window_dim(), 0.9);
        let eps = draw(b * cfg.latent_dim, 1.5);
        let goal: Vec<f32> = (0..b)
            .flat_map(|r| (0..cfg.goal_dim).map(move |g| ((r % cfg.goal_dim) == g) as u8 as f32))
            .collect();
        let dev = Device::Cpu;
        let t = |v: &Vec<f32>, c: usize| Tensor::from_vec(v.clone(), (b, c), &dev).unwrap();
        let gt = (cfg.goal_dim > 0).then(|| t(&goal, cfg.goal_dim));
        let ls = vae
            .losses(
                &t(&obs, cfg.obs_dim),
                &t(&act, cfg.window_dim()),
                gt.as_ref(),
                &t(&eps, cfg.latent_dim),
            )
            .unwrap();
        let want_grads = ls.total.backward().unwrap();
        let mut scratch = VaeScratch::default();
        let got = loss_and_grads(
            &cfg,
            vae.params(),
            &obs,
            &act,
            &goal,
            &eps,
            b,
            flush,
            &mut scratch,
        )
        .unwrap();
        let want =
            [&ls.total, &ls.reconstruction, &ls.kl].map(|x| x.to_scalar::<f32>().unwrap() as f64);
        for (g, w) in got.iter().zip(&want) {
            approx::assert_relative_eq!(g, w, epsilon = 1e-4, max_relative = 1e-4);
        }
        crate::mlp::assert_grads_match_autograd(vae.params(), &want_grads, &scratch.grads, 2e-4);
    }

    /// Mixture components far from the sampled z (the prior head scaled up): with the flush no
    /// gradient entry is subnormal; in plain IEEE some are (else the test would prove nothing).
    #[test]
    fn far_mixture_components_leave_no_subnormal_in_the_gradient() {
        let cfg = VaeConfig {
            obs_dim: 3,
            action_dim: 2,
            horizon: 2,
            latent_dim: 2,
            encoder_hidden: vec![8],
            decoder_hidden: vec![8],
            prior: GmmPriorConfig {
                n_modes: 6,
                hidden: vec![8],
                ..Default::default()
            },
            kl_weight: 1e-3,
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let vae = Vae::new(cfg.clone(), &mut rng).unwrap();
        let b = 16;
        let mut draw =
            |n: usize, s: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let (obs, act, eps) = (draw(b * 3, 1.0), draw(b * 4, 0.9), draw(b * 2, 1.0));
        let head = vae.params().get("prior.out.weight").unwrap().clone();
        let w0 = head.as_tensor().copy().unwrap();
        let mut scratch = VaeScratch::default();
        let count = |g: &[Vec<f32>]| g.iter().flatten().filter(|x| x.is_subnormal()).count();
        let mut ieee = 0;
        for k in 0..60 {
            head.set(&(&w0 * 1.1f64.powi(k)).unwrap()).unwrap();
            for flush in [true, false] {
                loss_and_grads(
                    &cfg,
                    vae.params(),
                    &obs,
                    &act,
                    &[],
                    &eps,
                    b,
                    flush,
                    &mut scratch,
                )
                .unwrap();
                if flush {
                    assert_eq!(count(&scratch.grads), 0, "scale 1.1^{k}");
                } else {
                    ieee += count(&scratch.grads);
                }
            }
        }
        assert!(ieee > 0, "no subnormal in IEEE either: test too weak");
    }

    fn small(goal_dim: usize, reconstruction: Reconstruction, logvar_min: f64) -> VaeConfig {
        VaeConfig {
            obs_dim: 5,
            action_dim: 2,
            horizon: 3,
            goal_dim,
            latent_dim: 3,
            encoder_hidden: vec![9, 7],
            decoder_hidden: vec![8],
            prior: GmmPriorConfig {
                n_modes: 4,
                hidden: vec![6, 5],
                logvar_min,
                logvar_max: 30.0,
                ..GmmPriorConfig::default()
            },
            kl_weight: 0.7,
            reconstruction,
        }
    }

    #[test]
    fn backprop_matches_candle_autograd() {
        check(small(0, Reconstruction::MeanOverElements, -8.0), true);
        // The observation-independent prior, plain and goal-conditioned.
        for goal_dim in [0, 2] {
            let mut cfg = small(goal_dim, Reconstruction::SumOverElements, -8.0);
            cfg.prior.conditioning = crate::gmm_prior::PriorConditioning::None;
            check(cfg, true);
        }
        check(small(0, Reconstruction::MeanOverElements, -8.0), false);
        check(small(2, Reconstruction::SumOverElements, -8.0), true);
        // A clamp that binds for many log-variances exercises the clamp's zero gradient.
        check(small(0, Reconstruction::MeanOverElements, -0.05), true);
    }

    /// The G-VAE with a goal one-hot of five (every goal present in the batch of 7), glmm-sim's
    /// width 9 + 10·5 observation, both priors.
    #[test]
    fn backprop_matches_candle_autograd_with_a_goal_one_hot_of_five() {
        for conditioning in [
            crate::gmm_prior::PriorConditioning::Observation,
            crate::gmm_prior::PriorConditioning::None,
        ] {
            let mut cfg = small(5, Reconstruction::SumOverElements, -8.0);
            cfg.obs_dim = 9 + 10 * 5;
            cfg.prior.conditioning = conditioning;
            check(cfg.clone(), true);
            check(cfg, false);
        }
    }
}
