//! Adam (Kingma & Ba), with PyTorch's `torch.optim.Adam` update (no weight decay, no amsgrad),
//! fused into one pass over each parameter. The moments live on the host as plain f32 vectors so
//! they can be checkpointed exactly.

use std::cell::RefCell;

use candle_core::{CpuStorage, InplaceOp2, Layout, Var};
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config};

/// Adam hyper-parameters (robomimic BC-VAE: lr 1e-4 constant, torch defaults otherwise).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct AdamConfig {
    /// Learning rate (1e-4).
    pub lr: f64,
    /// First-moment decay (0.9).
    pub beta1: f64,
    /// Second-moment decay (0.999).
    pub beta2: f64,
    /// Denominator epsilon (1e-8).
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

impl AdamConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(invalid_config(
                "adam.lr",
                format!("must be finite > 0, got {}", self.lr),
            ));
        }
        for (f, b) in [("adam.beta1", self.beta1), ("adam.beta2", self.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(invalid_config(f, format!("must be in [0, 1), got {b}")));
            }
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(invalid_config(
                "adam.eps",
                format!("must be finite > 0, got {}", self.eps),
            ));
        }
        Ok(())
    }
}

/// Adam state: step count and per-parameter moments.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    cfg: AdamConfig,
    step: u64,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
}

struct Kernel<'a> {
    m: RefCell<&'a mut [f32]>,
    v: RefCell<&'a mut [f32]>,
    lr_t: f32,
    b1: f32,
    b2: f32,
    eps: f32,
    sqrt_bc2: f32,
}

#[derive(Clone, Copy)]
struct Hyper {
    lr_t: f32,
    b1: f32,
    b2: f32,
    eps: f32,
    sqrt_bc2: f32,
}

#[inline(always)]
fn adam_body(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], h: Hyper) {
    let (c1, c2) = (1.0 - h.b1, 1.0 - h.b2);
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        let mi = h.b1 * *m + c1 * g;
        let vi = h.b2 * *v + c2 * g * g;
        *m = mi;
        *v = vi;
        *p -= h.lr_t * mi / (vi.sqrt() / h.sqrt_bc2 + h.eps);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn adam_avx512(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], h: Hyper) {
    adam_body(p, g, m, v, h)
}

/// The fused update; the same IEEE operations in the same order on every path (no FMA
/// contraction: Rust never fuses `a * b + c`), so results do not depend on the CPU.
fn adam_kernel(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], h: Hyper) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the feature was detected at run time.
        unsafe { adam_avx512(p, g, m, v, h) };
        return;
    }
    adam_body(p, g, m, v, h)
}

impl InplaceOp2 for Kernel<'_> {
    fn name(&self) -> &'static str {
        "adam-step"
    }

    fn cpu_fwd(
        &self,
        dst: &mut CpuStorage,
        dst_l: &Layout,
        g: &CpuStorage,
        g_l: &Layout,
    ) -> candle_core::Result<()> {
        let (CpuStorage::F32(p), CpuStorage::F32(g)) = (dst, g) else {
            return Err(candle_core::Error::Msg(
                "adam: parameters must be f32".into(),
            ));
        };
        let (Some((p0, p1)), Some((g0, g1))) =
            (dst_l.contiguous_offsets(), g_l.contiguous_offsets())
        else {
            return Err(candle_core::Error::Msg(
                "adam: non-contiguous tensor".into(),
            ));
        };
        let p = &mut p[p0..p1];
        let g = &g[g0..g1];
        let mut m = self.m.borrow_mut();
        let mut v = self.v.borrow_mut();
        if p.len() != g.len() || m.len() != p.len() || v.len() != p.len() {
            return Err(candle_core::Error::Msg("adam: length mismatch".into()));
        }
        let h = Hyper {
            lr_t: self.lr_t,
            b1: self.b1,
            b2: self.b2,
            eps: self.eps,
            sqrt_bc2: self.sqrt_bc2,
        };
        adam_kernel(p, g, &mut m, &mut v, h);
        Ok(())
    }
}

impl Adam {
    /// Zero moments for parameters of the given sizes.
    pub fn new(cfg: AdamConfig, sizes: &[usize]) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            step: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        })
    }

    /// Restores a saved state.
    pub(crate) fn from_parts(
        cfg: AdamConfig,
        step: u64,
        m: Vec<Vec<f32>>,
        v: Vec<Vec<f32>>,
    ) -> Result<Self> {
        cfg.validate()?;
        Ok(Self { cfg, step, m, v })
    }

    /// Completed update steps.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// First moments, one vector per parameter.
    pub fn first_moments(&self) -> &[Vec<f32>] {
        &self.m
    }

    /// Second moments, one vector per parameter.
    pub fn second_moments(&self) -> &[Vec<f32>] {
        &self.v
    }

    /// One update: `grads[i]` is the gradient of `vars[i]`; a parameter without gradient (None)
    /// is skipped entirely, as PyTorch does.
    pub fn update(&mut self, vars: &[Var], grads: &[Option<candle_core::Tensor>]) -> Result<()> {
        self.step += 1;
        let t = self.step as i32;
        let bc1 = 1.0 - self.cfg.beta1.powi(t);
        let bc2 = 1.0 - self.cfg.beta2.powi(t);
        for (i, (var, g)) in vars.iter().zip(grads).enumerate() {
            let Some(g) = g else { continue };
            let g = g.contiguous()?;
            let k = Kernel {
                m: RefCell::new(&mut self.m[i]),
                v: RefCell::new(&mut self.v[i]),
                lr_t: (self.cfg.lr / bc1) as f32,
                b1: self.cfg.beta1 as f32,
                b2: self.cfg.beta2 as f32,
                eps: self.cfg.eps as f32,
                sqrt_bc2: bc2.sqrt() as f32,
            };
            var.as_tensor().inplace_op2(&g, &k)?;
        }
        Ok(())
    }
}

struct HostKernel<'a> {
    g: &'a [f32],
    inner: Kernel<'a>,
}

impl candle_core::InplaceOp1 for HostKernel<'_> {
    fn name(&self) -> &'static str {
        "adam-step-host-grad"
    }

    fn cpu_fwd(&self, dst: &mut CpuStorage, dst_l: &Layout) -> candle_core::Result<()> {
        let CpuStorage::F32(p) = dst else {
            return Err(candle_core::Error::Msg(
                "adam: parameters must be f32".into(),
            ));
        };
        let Some((p0, p1)) = dst_l.contiguous_offsets() else {
            return Err(candle_core::Error::Msg(
                "adam: non-contiguous tensor".into(),
            ));
        };
        let p = &mut p[p0..p1];
        let mut m = self.inner.m.borrow_mut();
        let mut v = self.inner.v.borrow_mut();
        if p.len() != self.g.len() || m.len() != p.len() || v.len() != p.len() {
            return Err(candle_core::Error::Msg("adam: length mismatch".into()));
        }
        let k = &self.inner;
        let h = Hyper {
            lr_t: k.lr_t,
            b1: k.b1,
            b2: k.b2,
            eps: k.eps,
            sqrt_bc2: k.sqrt_bc2,
        };
        adam_kernel(p, self.g, &mut m, &mut v, h);
        Ok(())
    }
}

impl Adam {
    /// Like [`Adam::update`] with gradients given as host buffers (parameter order and sizes).
    pub fn update_host(&mut self, vars: &[Var], grads: &[Vec<f32>]) -> Result<()> {
        if grads.len() != vars.len() {
            return Err(crate::error::invalid_input(
                "adam",
                "one gradient per parameter expected",
            ));
        }
        self.step += 1;
        let t = self.step as i32;
        let bc1 = 1.0 - self.cfg.beta1.powi(t);
        let bc2 = 1.0 - self.cfg.beta2.powi(t);
        for (i, (var, g)) in vars.iter().zip(grads).enumerate() {
            let k = HostKernel {
                g,
                inner: Kernel {
                    m: RefCell::new(&mut self.m[i]),
                    v: RefCell::new(&mut self.v[i]),
                    lr_t: (self.cfg.lr / bc1) as f32,
                    b1: self.cfg.beta1 as f32,
                    b2: self.cfg.beta2 as f32,
                    eps: self.cfg.eps as f32,
                    sqrt_bc2: bc2.sqrt() as f32,
                },
            };
            var.as_tensor().inplace_op1(&k)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Tensor};

    // Reference: the update of `torch.optim.Adam` (its documented algorithm, re-computed in f64
    // below) on f(p) = Σ p² from (1, −2) with lr 0.1. Adam's first steps are ≈ lr each, so after
    // three steps p₀ ≈ 0.7.
    #[test]
    fn adam_matches_closed_form_on_quadratic() {
        let var = Var::from_tensor(&Tensor::new(&[1.0f32, -2.0], &Device::Cpu).unwrap()).unwrap();
        let cfg = AdamConfig {
            lr: 0.1,
            ..Default::default()
        };
        let mut adam = Adam::new(cfg.clone(), &[2]).unwrap();
        let mut p = [1.0f64, -2.0];
        let (mut m, mut v) = ([0.0f64; 2], [0.0f64; 2]);
        for t in 1..=3 {
            let loss = var.as_tensor().sqr().unwrap().sum_all().unwrap();
            let grads = loss.backward().unwrap();
            let g = grads.get(var.as_tensor()).cloned();
            adam.update(std::slice::from_ref(&var), &[g]).unwrap();
            for i in 0..2 {
                let gi = 2.0 * p[i];
                m[i] = 0.9 * m[i] + 0.1 * gi;
                v[i] = 0.999 * v[i] + 0.001 * gi * gi;
                let bc1 = 1.0 - 0.9f64.powi(t);
                let bc2 = 1.0 - 0.999f64.powi(t);
                p[i] -= 0.1 / bc1 * m[i] / (v[i].sqrt() / bc2.sqrt() + 1e-8);
            }
        }
        let got = var.as_tensor().to_vec1::<f32>().unwrap();
        approx::assert_abs_diff_eq!(got[0] as f64, p[0], epsilon = 1e-5);
        approx::assert_abs_diff_eq!(got[1] as f64, p[1], epsilon = 1e-5);
        approx::assert_abs_diff_eq!(p[0], 0.7, epsilon = 3e-3);
        assert_eq!(adam.step_count(), 3);
    }
}
