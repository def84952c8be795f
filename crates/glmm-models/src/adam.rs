//! Adam (Kingma & Ba), with PyTorch's `torch.optim.Adam` update (no weight decay, no amsgrad),
//! fused into one pass over each parameter. The moments live on the host as plain f32 vectors so
//! they can be checkpointed exactly.

use std::cell::RefCell;

use candle_core::{CpuStorage, InplaceOp2, Layout, Var};
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config};
use crate::subnormal::{flush_below, flush_subnormal, min_normal_input};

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
    flush: bool,
}

struct Kernel<'a> {
    m: RefCell<&'a mut [f32]>,
    v: RefCell<&'a mut [f32]>,
    h: Hyper,
}

#[derive(Clone, Copy)]
struct Hyper {
    lr_t: f32,
    b1: f32,
    b2: f32,
    c1: f32,
    c2: f32,
    eps: f32,
    sqrt_bc2: f32,
    flush: bool,
    /// With `flush`: the smallest magnitudes for which `b1 · m`, `c1 · g`, `c2 · g · g`,
    /// `b2 · v` and `lr_t · m` are normal ([`min_normal_input`]); a smaller operand is replaced
    /// by a zero of its sign (`m`, `v`: when stored), which is what FTZ makes of the product.
    m_min: f32,
    gm_min: f32,
    gv_min: f32,
    v_min: f32,
    u_min: f32,
}

/// One fused Adam update of a parameter slice: with `FLUSH`, software FTZ + DAZ (see
/// `subnormal.rs`); otherwise plain IEEE. The same IEEE operations in the same order
/// either way.
///
/// With `FLUSH` the update is what an FPU in DAZ + FTZ mode computes — every input read with
/// subnormals as zeros, every operation's subnormal result replaced by a zero of its sign —
/// without a subnormal being formed where it would be systematic: a product with a constant
/// factor gets a zero operand when the operand is below the precomputed bound (so `c2 · g · g`
/// of a tiny gradient is never computed), sums that cancel and the quotient are flushed. The
/// moments are stored as 0 when below `m_min` / `v_min` (FTZ would zero `b1 · m`, `b2 · v` at
/// the next update anyway), so they are read without a check; [`Adam::from_parts`] and
/// [`Adam::set_flush_subnormals`] bring restored state there. The parameters and stored
/// moments then equal `adam_reference` of the tests (the moments up to that floor).
#[inline(always)]
fn adam_body<const FLUSH: bool>(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], h: Hyper) {
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        if FLUSH {
            // The stored moments are 0 or at least m_min / v_min (written so below; restored
            // states are brought there by `from_parts`), so `b1 · m` and `b2 · v` are normal.
            let z = flush_subnormal;
            let gm = flush_below(g, h.gm_min);
            let gv = flush_below(g, h.gv_min);
            let mi = h.b1 * *m + h.c1 * gm;
            let vi = h.b2 * *v + h.c2 * gv * gv;
            let u = h.lr_t * flush_below(mi, h.u_min);
            let d = vi.sqrt() / h.sqrt_bc2 + h.eps;
            *p = z(z(*p) - z(u / d));
            *m = flush_below(mi, h.m_min);
            *v = flush_below(vi, h.v_min);
        } else {
            let mi = h.b1 * *m + h.c1 * g;
            let vi = h.b2 * *v + h.c2 * g * g;
            *p -= h.lr_t * mi / (vi.sqrt() / h.sqrt_bc2 + h.eps);
            *m = mi;
            *v = vi;
        }
    }
}

#[inline(always)]
fn adam_dispatch(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], h: Hyper) {
    if h.flush {
        adam_body::<true>(p, g, m, v, h)
    } else {
        adam_body::<false>(p, g, m, v, h)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn adam_avx512(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], h: Hyper) {
    adam_dispatch(p, g, m, v, h)
}

/// The fused update; the same IEEE operations in the same order on every path (no FMA
/// contraction: Rust never fuses `a * b + c`; every element is updated on its own), so results
/// do not depend on the CPU. The AVX-512 copy runs when [`kernels::isa::active`] says so (the
/// `LEGIBLE_ISA` switch lowers it like every other kernel).
fn adam_kernel(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], h: Hyper) {
    #[cfg(target_arch = "x86_64")]
    if kernels::isa::active() == kernels::isa::Isa::Avx512 {
        // SAFETY: `active` returns Avx512 only when the CPU has AVX-512F (`Isa::is_available`).
        unsafe { adam_avx512(p, g, m, v, h) };
        return;
    }
    adam_dispatch(p, g, m, v, h)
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
        adam_kernel(p, g, &mut m, &mut v, self.h);
        Ok(())
    }
}

impl Adam {
    /// Zero moments for parameters of the given sizes; subnormals are flushed
    /// ([`Adam::set_flush_subnormals`]).
    pub fn new(cfg: AdamConfig, sizes: &[usize]) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            step: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            flush: true,
        })
    }

    /// Restores a saved state (with `flush`, moments below the floors of the flushed update
    /// are stored as 0, see [`Adam::set_flush_subnormals`]).
    pub(crate) fn from_parts(
        cfg: AdamConfig,
        step: u64,
        m: Vec<Vec<f32>>,
        v: Vec<Vec<f32>>,
        flush: bool,
    ) -> Result<Self> {
        cfg.validate()?;
        let mut adam = Self {
            cfg,
            step,
            m,
            v,
            flush: false,
        };
        adam.set_flush_subnormals(flush);
        Ok(adam)
    }

    /// The magnitudes below which `beta1 · m` and `beta2 · v` are subnormal (the moment floors
    /// of the flushed update).
    fn moment_floors(&self) -> (f32, f32) {
        let bound = |c: f32| min_normal_input(|x| c * x, f32::MIN_POSITIVE / c);
        (bound(self.cfg.beta1 as f32), bound(self.cfg.beta2 as f32))
    }

    /// Whether updates flush subnormals to zero (on by default): the update is computed as an
    /// FPU in flush-to-zero + denormals-are-zero mode computes it, emulated in software without
    /// ever forming a subnormal (the crate docs' "Subnormals"), so the optimiser state never holds
    /// one. Off: plain IEEE arithmetic, which slows down late in training, when the first
    /// moments of dead units sit in the subnormal range and tiny gradients make (1 − β₂)g²
    /// subnormal ([`crate::TrainConfig::flush_denormals`]). Turning it on stores moments
    /// below 1.3e-38 (the products of which with β₁, β₂ would be subnormal) as 0.
    pub fn set_flush_subnormals(&mut self, on: bool) {
        self.flush = on;
        if on {
            let (m_min, v_min) = self.moment_floors();
            let floor = |vs: &mut Vec<Vec<f32>>, min: f32| {
                vs.iter_mut()
                    .flatten()
                    .for_each(|x| *x = flush_below(*x, min))
            };
            floor(&mut self.m, m_min);
            floor(&mut self.v, v_min);
        }
    }

    /// See [`Adam::set_flush_subnormals`].
    pub fn flushes_subnormals(&self) -> bool {
        self.flush
    }

    fn hyper(&self) -> Hyper {
        let t = self.step as i32;
        let bc1 = 1.0 - self.cfg.beta1.powi(t);
        let bc2 = 1.0 - self.cfg.beta2.powi(t);
        let (b1, b2) = (self.cfg.beta1 as f32, self.cfg.beta2 as f32);
        let (c1, c2) = (1.0 - b1, 1.0 - b2);
        let lr_t = (self.cfg.lr / bc1) as f32;
        let mut h = Hyper {
            lr_t,
            b1,
            b2,
            c1,
            c2,
            eps: self.cfg.eps as f32,
            sqrt_bc2: bc2.sqrt() as f32,
            flush: self.flush,
            m_min: 0.0,
            gm_min: 0.0,
            gv_min: 0.0,
            v_min: 0.0,
            u_min: 0.0,
        };
        if self.flush {
            let bound = |c: f32| min_normal_input(|x| c * x, f32::MIN_POSITIVE / c);
            (h.m_min, h.v_min) = self.moment_floors();
            h.gm_min = bound(c1);
            h.u_min = bound(lr_t);
            h.gv_min = min_normal_input(|x| c2 * x * x, (f32::MIN_POSITIVE / c2).sqrt());
        }
        h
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
        let h = self.hyper();
        for (i, (var, g)) in vars.iter().zip(grads).enumerate() {
            let Some(g) = g else { continue };
            let g = g.contiguous()?;
            let k = Kernel {
                m: RefCell::new(&mut self.m[i]),
                v: RefCell::new(&mut self.v[i]),
                h,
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
        adam_kernel(p, self.g, &mut m, &mut v, self.inner.h);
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
        let h = self.hyper();
        for (i, (var, g)) in vars.iter().zip(grads).enumerate() {
            let k = HostKernel {
                g,
                inner: Kernel {
                    m: RefCell::new(&mut self.m[i]),
                    v: RefCell::new(&mut self.v[i]),
                    h,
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

    const SIGN: u32 = 0x8000_0000;

    /// The gradient / moment values a late training run produces, and the edge cases around
    /// them: ordinary values, zeros, subnormals (the stuck `k · 2⁻¹⁴⁹` ones among them) and
    /// normals just above `f32::MIN_POSITIVE`, which the update turns subnormal.
    fn value(scale: f32) -> impl proptest::strategy::Strategy<Value = f32> {
        use proptest::prelude::*;
        let signed = |b: u32, neg: bool| f32::from_bits(b | if neg { SIGN } else { 0 });
        prop_oneof![
            -scale..scale,
            Just(0.0f32),
            Just(-0.0f32),
            (1u32..5, any::<bool>()).prop_map(move |(k, n)| signed(k, n)),
            (1u32..0x0080_0000, any::<bool>()).prop_map(move |(b, n)| signed(b, n)),
            (0x0080_0000u32..0x0200_0000, any::<bool>()).prop_map(move |(b, n)| signed(b, n)),
        ]
    }

    proptest::proptest! {
        /// The flushed update (on the dispatched, AVX-512 if available, kernel) is bit for bit
        /// the update of an FPU in FTZ + DAZ mode (the stored moments up to their floors); no
        /// subnormal is left in the moments or the parameters. Without the flush it is plain
        /// IEEE.
        #[test]
        fn flushed_update_is_the_ftz_daz_update(
            rows in proptest::collection::vec((value(1.0), value(10.0), value(1.0), value(1.0)), 0..70),
            lr in 1e-5f64..1e-1,
            step in 1i32..100_000,
        ) {
            let cfg = AdamConfig { lr, ..Default::default() };
            let mut adam = Adam::new(cfg, &[]).unwrap();
            adam.step = step as u64;
            let (p, g, m, v): (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) = rows.iter().fold(
                Default::default(),
                |(mut p, mut g, mut m, mut v), &(a, b, c, d)| {
                    p.push(a);
                    g.push(b);
                    m.push(c);
                    v.push(d.abs());
                    (p, g, m, v)
                },
            );
            let bits = |xs: &[f32]| xs.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
            for flush in [true, false] {
                adam.set_flush_subnormals(flush);
                let h = adam.hyper();
                let (mut p1, mut m1, mut v1) = (p.clone(), m.clone(), v.clone());
                if flush {
                    floor(&mut m1, &mut v1, h);
                }
                adam_kernel(&mut p1, &g, &mut m1, &mut v1, h);
                let mut want = (Vec::new(), Vec::new(), Vec::new());
                for i in 0..p.len() {
                    let (pi, mi, vi) = adam_reference(p[i], g[i], m[i], v[i], h, flush);
                    want.0.push(pi);
                    want.1.push(mi);
                    want.2.push(vi);
                }
                if flush {
                    floor(&mut want.1, &mut want.2, h);
                }
                proptest::prop_assert_eq!(bits(&p1), bits(&want.0), "p, flush {}", flush);
                proptest::prop_assert_eq!(bits(&m1), bits(&want.1), "m, flush {}", flush);
                proptest::prop_assert_eq!(bits(&v1), bits(&want.2), "v, flush {}", flush);
                if flush {
                    for x in p1.iter().chain(&m1).chain(&v1) {
                        proptest::prop_assert!(!x.is_subnormal(), "subnormal {x:e} survived");
                    }
                }
            }
        }
    }

    /// The moment floors of the flushed update, as `Adam::from_parts` applies them.
    fn floor(m: &mut [f32], v: &mut [f32], h: Hyper) {
        m.iter_mut().for_each(|x| *x = flush_below(*x, h.m_min));
        v.iter_mut().for_each(|x| *x = flush_below(*x, h.v_min));
    }

    /// Operands exactly at, and one ulp below, each precomputed FTZ bound.
    #[test]
    fn flushed_update_matches_ftz_at_every_bound() {
        for (lr, step) in [(1e-3, 1u64), (1e-3, 20_000), (1e-5, 7), (0.5, 1)] {
            let mut adam = Adam::new(
                AdamConfig {
                    lr,
                    ..Default::default()
                },
                &[],
            )
            .unwrap();
            adam.step = step;
            let h = adam.hyper();
            let mut cases = Vec::new();
            for b in [h.m_min, h.gm_min, h.gv_min, h.v_min, h.u_min] {
                for x in [b, b.next_down(), -b, -b.next_down()] {
                    cases.push((0.3, x, 0.0, 0.0));
                    cases.push((0.3, 0.0, x, 0.0));
                    cases.push((0.3, 0.0, 0.0, x.abs()));
                    cases.push((-1e-37, x, x, x.abs()));
                }
            }
            let (mut p, g, mut m, mut v): (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) = cases
                .iter()
                .fold(Default::default(), |(mut p, mut g, mut m, mut v), &c| {
                    p.push(c.0);
                    g.push(c.1);
                    m.push(c.2);
                    v.push(c.3);
                    (p, g, m, v)
                });
            let want: Vec<_> = cases
                .iter()
                .map(|&(p, g, m, v)| adam_reference(p, g, m, v, h, true))
                .collect();
            floor(&mut m, &mut v, h);
            adam_kernel(&mut p, &g, &mut m, &mut v, h);
            for (i, w) in want.iter().enumerate() {
                let got = (p[i].to_bits(), m[i].to_bits(), v[i].to_bits());
                let w = (
                    w.0.to_bits(),
                    flush_below(w.1, h.m_min).to_bits(),
                    flush_below(w.2, h.v_min).to_bits(),
                );
                assert_eq!(got, w, "lr {lr} step {step} case {:?}", cases[i]);
            }
        }
    }

    /// One element of the update, scalar: with `ftz`, every input and every operation's result
    /// passed through `flush_subnormal` (an FPU in DAZ + FTZ mode, computing the subnormals it
    /// then discards); otherwise IEEE.
    fn adam_reference(p: f32, g: f32, m: f32, v: f32, h: Hyper, ftz: bool) -> (f32, f32, f32) {
        let z = |x: f32| if ftz { flush_subnormal(x) } else { x };
        let (p, g, m, v) = (z(p), z(g), z(m), z(v));
        let mi = z(z(h.b1 * m) + z(h.c1 * g));
        let vi = z(z(h.b2 * v) + z(z(h.c2 * g) * g));
        let u = z(h.lr_t * mi);
        let d = z(z(z(vi.sqrt()) / h.sqrt_bc2) + h.eps);
        (z(p - z(u / d)), mi, vi)
    }

    /// Late in training, the first moment of a dead unit's parameter (gradient exactly 0)
    /// decays by β₁ per step into the subnormal range and stays there: 0.9 · k · 2⁻¹⁴⁹ rounds
    /// back to k · 2⁻¹⁴⁹ for k ≤ 4. IEEE keeps it forever; the flush clears it in one step.
    #[test]
    fn no_subnormal_survives_in_the_moments_after_a_step() {
        let dmin = f32::from_bits(1);
        let m0: Vec<f32> = (1..=4)
            .flat_map(|k| [k as f32 * dmin, -(k as f32) * dmin])
            .collect();
        let v0: Vec<f32> = (1..=8).map(|k| k as f32 * 100.0 * dmin).collect();
        let n = m0.len();
        let run = |flush: bool| {
            let var =
                Var::from_tensor(&Tensor::new(vec![0.5f32; n], &Device::Cpu).unwrap()).unwrap();
            let mut adam = Adam::from_parts(
                AdamConfig::default(),
                2000,
                vec![m0.clone()],
                vec![v0.clone()],
                flush,
            )
            .unwrap();
            adam.update_host(std::slice::from_ref(&var), &[vec![0.0; n]])
                .unwrap();
            let p = var.as_tensor().to_vec1::<f32>().unwrap();
            (adam.m[0].clone(), adam.v[0].clone(), p)
        };
        let (m, v, p) = run(false);
        assert_eq!(m, m0, "IEEE: the stuck first moments stay subnormal");
        assert!(v.iter().all(|x| x.is_subnormal()));
        assert!(p.iter().all(|&x| x == 0.5));
        let (m, v, p) = run(true);
        assert!(m.iter().chain(&v).all(|&x| x == 0.0), "{m:?} {v:?}");
        assert!(p.iter().all(|&x| x == 0.5));
    }
}
