//! Multi-layer perceptrons: named, seeded parameters ([`ParamSet`]), the candle module used for
//! training ([`Mlp`]), an allocation-free f32 inference copy of the same weights ([`HostMlp`]) and
//! its bf16 variant ([`crate::bf16::Bf16Mlp`], weights packed once for `bf16.rs`).
//!
//! Layer `i` of an MLP with prefix `p` owns `p.l{i}.weight` (out × in, PyTorch layout) and
//! `p.l{i}.bias`; the linear head is `p.out.weight` / `p.out.bias`. ReLU follows every hidden
//! layer, the head is linear (robomimic's `MIMO_MLP`).

use candle_core::{DType, Device, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};

/// A parameter copied to the host: (name, shape, row-major data).
pub type HostTensor = (String, Vec<usize>, Vec<f32>);

/// Shape and fan-in of one named parameter tensor.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSpec {
    /// Full name, e.g. `encoder.l0.weight`.
    pub name: String,
    /// Tensor shape.
    pub shape: Vec<usize>,
    /// Fan-in used by the PyTorch-default initialisation bound `1/sqrt(fan_in)`.
    pub fan_in: usize,
    /// `Some(v)`: every entry is `v` and nothing is drawn from the RNG (GroupNorm's γ = 1,
    /// β = 0); `None`: the uniform draw of [`ParamSet::init`].
    pub constant: Option<f32>,
}

impl ParamSpec {
    /// A tensor drawn from U(−1/√fan_in, 1/√fan_in).
    pub fn uniform(name: impl Into<String>, shape: Vec<usize>, fan_in: usize) -> Self {
        Self {
            name: name.into(),
            shape,
            fan_in,
            constant: None,
        }
    }

    /// A tensor of `value` everywhere (draws nothing).
    pub fn constant(name: impl Into<String>, shape: Vec<usize>, value: f32) -> Self {
        Self {
            name: name.into(),
            shape,
            fan_in: 0,
            constant: Some(value),
        }
    }

    /// Number of scalars (the product of the shape).
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }
}

/// Parameter specs of an MLP `in_dim → hidden… → out_dim` named under `prefix`.
pub(crate) fn mlp_specs(
    prefix: &str,
    in_dim: usize,
    hidden: &[usize],
    out_dim: usize,
) -> Vec<ParamSpec> {
    let mut specs = Vec::new();
    let mut d = in_dim;
    let mut push = |name: String, i: usize, o: usize| {
        specs.push(ParamSpec::uniform(format!("{name}.weight"), vec![o, i], i));
        specs.push(ParamSpec::uniform(format!("{name}.bias"), vec![o], i));
    };
    for (l, &h) in hidden.iter().enumerate() {
        push(format!("{prefix}.l{l}"), d, h);
        d = h;
    }
    push(format!("{prefix}.out"), d, out_dim);
    specs
}

/// An ordered set of named trainable tensors (candle [`Var`]s, f32, CPU).
///
/// The order is the order of the model's [`ParamSpec`]s; it fixes the initialisation order, the
/// optimiser's moment layout and the checkpoint's tensor list.
#[derive(Clone, Debug)]
pub struct ParamSet {
    names: Vec<String>,
    vars: Vec<Var>,
}

impl ParamSet {
    /// Draws every parameter from U(−1/√fan_in, 1/√fan_in) (PyTorch's default `nn.Linear` and
    /// `nn.Conv1d` init: `kaiming_uniform_(a=√5)` for weights, the same bound for biases), in
    /// spec order, from `rng`; a [`ParamSpec::constant`] is filled and draws nothing.
    pub fn init(specs: &[ParamSpec], rng: &mut ChaCha8Rng) -> Result<Self> {
        let mut names = Vec::with_capacity(specs.len());
        let mut vars = Vec::with_capacity(specs.len());
        for s in specs {
            let n = s.numel();
            let data: Vec<f32> = match s.constant {
                Some(v) => vec![v; n],
                None => {
                    let bound = 1.0 / (s.fan_in.max(1) as f64).sqrt();
                    (0..n)
                        .map(|_| rng.random_range(-bound..bound) as f32)
                        .collect()
                }
            };
            vars.push(Var::from_vec(data, s.shape.as_slice(), &Device::Cpu)?);
            names.push(s.name.clone());
        }
        Ok(Self { names, vars })
    }

    /// Builds a set from named f32 data, checking names and shapes against `specs` (in order).
    /// `source` names the origin in the error (e.g. the checkpoint path).
    pub fn from_named(
        specs: &[ParamSpec],
        mut tensors: std::collections::HashMap<String, (Vec<usize>, Vec<f32>)>,
        source: &std::path::Path,
    ) -> Result<Self> {
        let mismatch = |reason: String| Error::CheckpointMismatch {
            path: source.to_path_buf(),
            reason,
        };
        let mut names = Vec::with_capacity(specs.len());
        let mut vars = Vec::with_capacity(specs.len());
        for s in specs {
            let (shape, data) = tensors
                .remove(&s.name)
                .ok_or_else(|| mismatch(format!("tensor `{}` is missing", s.name)))?;
            if shape != s.shape {
                return Err(mismatch(format!(
                    "tensor `{}` has shape {:?}, the config implies {:?}",
                    s.name, shape, s.shape
                )));
            }
            vars.push(Var::from_vec(data, shape.as_slice(), &Device::Cpu)?);
            names.push(s.name.clone());
        }
        if let Some(extra) = tensors.keys().min() {
            return Err(mismatch(format!(
                "unexpected tensor `{extra}` (not part of this model's config)"
            )));
        }
        Ok(Self { names, vars })
    }

    /// An independent copy (new storage; later training of `self` does not affect it).
    pub fn deep_clone(&self) -> Result<Self> {
        let vars = self
            .vars
            .iter()
            .map(|v| {
                let t = v.as_tensor();
                Ok(Var::from_vec(
                    t.flatten_all()?.to_vec1::<f32>()?,
                    t.dims(),
                    &Device::Cpu,
                )?)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            names: self.names.clone(),
            vars,
        })
    }

    /// Parameter names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The trainable variables, in order.
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// The parameters as tensors of the same storage (for a differentiable forward).
    pub fn tensors(&self) -> Vec<Tensor> {
        self.vars.iter().map(|v| v.as_tensor().clone()).collect()
    }

    /// Number of scalar parameters.
    pub fn n_scalars(&self) -> usize {
        self.vars.iter().map(|v| v.elem_count()).sum()
    }

    /// The variable called `name`.
    pub fn get(&self, name: &str) -> Result<&Var> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| &self.vars[i])
            .ok_or_else(|| crate::error::invalid_input("params", format!("no parameter `{name}`")))
    }

    /// Copies every parameter out as (name, shape, data).
    pub fn to_host(&self) -> Result<Vec<HostTensor>> {
        self.names
            .iter()
            .zip(&self.vars)
            .map(|(n, v)| {
                let t = v.as_tensor();
                Ok((
                    n.clone(),
                    t.dims().to_vec(),
                    t.flatten_all()?.to_vec1::<f32>()?,
                ))
            })
            .collect()
    }
}

/// One linear layer (weight out × in, bias out).
#[derive(Clone, Debug)]
struct Linear {
    w: Tensor,
    b: Tensor,
}

/// A candle MLP over `Var`s of a [`ParamSet`] (training and batched evaluation).
#[derive(Clone, Debug)]
pub(crate) struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    /// Binds the MLP named `prefix` with `n_hidden` hidden layers to the variables in `params`.
    pub(crate) fn bind(params: &ParamSet, prefix: &str, n_hidden: usize) -> Result<Self> {
        let mut layers = Vec::with_capacity(n_hidden + 1);
        for l in 0..=n_hidden {
            let name = if l < n_hidden {
                format!("{prefix}.l{l}")
            } else {
                format!("{prefix}.out")
            };
            layers.push(Linear {
                w: params.get(&format!("{name}.weight"))?.as_tensor().clone(),
                b: params.get(&format!("{name}.bias"))?.as_tensor().clone(),
            });
        }
        Ok(Self { layers })
    }

    /// Forward pass on a (batch × in) tensor; ReLU after hidden layers, linear head.
    pub(crate) fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            h = h.matmul(&l.w.t()?)?.broadcast_add(&l.b)?;
            if i < last {
                h = h.relu()?;
            }
        }
        Ok(h)
    }
}

/// One host layer: `w_t` is the transposed weight (in × out, row-major) so `y = x · w_t + b`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostLinear {
    pub(crate) w_t: Vec<f32>,
    pub(crate) b: Vec<f32>,
    pub(crate) n_in: usize,
    pub(crate) n_out: usize,
}

/// A snapshot of an MLP's weights for fast single-threaded f32 inference ([`kernels::matmul()`],
/// fused bias + ReLU, reusable scratch buffers). Numerically equivalent to the candle forward pass up to
/// float summation order, and the same bits on every CPU.
#[derive(Clone, Debug, PartialEq)]
pub struct HostMlp {
    pub(crate) layers: Vec<HostLinear>,
}

/// `dst[rows × n] (+)= lhs[rows × k] · rhs[k × n]` (all row-major; `lhs` rows are `lhs_stride`
/// apart), by [`kernels::matmul()`]: the same bits on every CPU.
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul_rows(
    dst: &mut [f32],
    lhs: &[f32],
    lhs_stride: usize,
    rhs: &[f32],
    rows: usize,
    k: usize,
    n: usize,
    accumulate: bool,
) {
    kernels::matmul(
        dst,
        n,
        kernels::MatRef::row_major(lhs, lhs_stride),
        kernels::MatRef::row_major(rhs, n),
        rows,
        k,
        n,
        accumulate,
    );
}

impl HostMlp {
    /// Copies the MLP `prefix` (with `n_hidden` hidden layers) out of `params`.
    pub fn from_params(params: &ParamSet, prefix: &str, n_hidden: usize) -> Result<Self> {
        let mut layers = Vec::with_capacity(n_hidden + 1);
        for l in 0..=n_hidden {
            let name = if l < n_hidden {
                format!("{prefix}.l{l}")
            } else {
                format!("{prefix}.out")
            };
            let w = params.get(&format!("{name}.weight"))?.as_tensor();
            let (n_out, n_in) = w.dims2()?;
            let w_t = w.t()?.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
            let b = params
                .get(&format!("{name}.bias"))?
                .as_tensor()
                .to_dtype(DType::F32)?
                .to_vec1::<f32>()?;
            layers.push(HostLinear {
                w_t,
                b,
                n_in,
                n_out,
            });
        }
        Ok(Self { layers })
    }

    /// Input width.
    pub fn n_in(&self) -> usize {
        self.layers[0].n_in
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        self.layers[self.layers.len() - 1].n_out
    }

    /// Forward pass of `rows` rows of `x` (row-major, `n_in` wide). If `first_pre` is given it
    /// is the already computed first-layer pre-activation (rows × hidden0, bias included) and `x`
    /// is ignored. Returns the output in `out` (rows × n_out).
    pub(crate) fn forward_into(
        &self,
        x: &[f32],
        rows: usize,
        first_pre: Option<&[f32]>,
        scratch: &mut [Vec<f32>; 2],
        out: &mut Vec<f32>,
    ) {
        let n_layers = self.layers.len();
        let [a, b] = scratch;
        for (i, l) in self.layers.iter().enumerate() {
            let last = i + 1 == n_layers;
            let (src, dst): (&[f32], &mut Vec<f32>) = if i == 0 {
                (x, if last { &mut *out } else { &mut *a })
            } else if i % 2 == 1 {
                (a.as_slice(), if last { &mut *out } else { &mut *b })
            } else {
                (b.as_slice(), if last { &mut *out } else { &mut *a })
            };
            dst.clear();
            match (i, first_pre) {
                (0, Some(pre)) => dst.extend_from_slice(&pre[..rows * l.n_out]),
                _ => {
                    for _ in 0..rows {
                        dst.extend_from_slice(&l.b);
                    }
                    matmul_rows(dst, src, l.n_in, &l.w_t, rows, l.n_in, l.n_out, true);
                }
            }
            if !last {
                for v in dst.iter_mut() {
                    *v = v.max(0.0);
                }
            }
        }
    }

    /// Convenience forward pass (allocates).
    pub fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut scratch = [Vec::new(), Vec::new()];
        let mut out = Vec::new();
        self.forward_into(x, rows, None, &mut scratch, &mut out);
        out
    }

    /// First-layer pre-activation restricted to input columns `cols` (rows of `x` are
    /// `cols.len()` wide), accumulated into `dst` (rows × hidden0). Used to split the first layer
    /// into a per-proposal part and a shared (observation) part computed once.
    pub(crate) fn first_layer_partial(
        &self,
        dst: &mut [f32],
        x: &[f32],
        rows: usize,
        cols: std::ops::Range<usize>,
    ) {
        let l = &self.layers[0];
        let k = cols.len();
        let rhs = &l.w_t[cols.start * l.n_out..cols.end * l.n_out];
        matmul_rows(dst, x, k, rhs, rows, k, l.n_out, true);
    }

    /// First layer's bias.
    pub(crate) fn first_bias(&self) -> &[f32] {
        &self.layers[0].b
    }
}

/// Test support: asserts that hand-written gradients `grads` (one flat vector per parameter of
/// `params`, in order) match candle's autograd `want` within `tol` × the largest |entry| of each
/// parameter's autograd gradient (at least 1e-3). The one grad check of the crate's backward passes.
#[cfg(test)]
pub(crate) fn assert_grads_match_autograd(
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
    for ((name, var), g) in params.names().iter().zip(params.vars()).zip(grads) {
        let w = want
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("{name}: no autograd gradient"))
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert_eq!(w.len(), g.len(), "{name}");
        let scale = w.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-3);
        for (i, (a, e)) in g.iter().zip(&w).enumerate() {
            assert!(
                (a - e).abs() <= tol * scale,
                "{name}[{i}]: hand {a} vs autograd {e} (scale {scale})"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn host_mlp_matches_candle_mlp() {
        let specs = mlp_specs("m", 7, &[5, 6], 3);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let params = ParamSet::init(&specs, &mut rng).unwrap();
        let mlp = Mlp::bind(&params, "m", 2).unwrap();
        let host = HostMlp::from_params(&params, "m", 2).unwrap();
        let x: Vec<f32> = (0..4 * 7).map(|i| ((i as f32) * 0.37).sin()).collect();
        let xt = Tensor::from_vec(x.clone(), (4, 7), &Device::Cpu).unwrap();
        let want = mlp
            .forward(&xt)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let got = host.forward(&x, 4);
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            approx::assert_abs_diff_eq!(g, w, epsilon = 1e-5);
        }
        // Split first layer: columns 0..3 per row + 3..7 per row gives the same result.
        let h0 = host.layers[0].n_out;
        let mut pre = Vec::new();
        for _ in 0..4 {
            pre.extend_from_slice(host.first_bias());
        }
        let left: Vec<f32> = (0..4).flat_map(|r| x[r * 7..r * 7 + 3].to_vec()).collect();
        let right: Vec<f32> = (0..4)
            .flat_map(|r| x[r * 7 + 3..r * 7 + 7].to_vec())
            .collect();
        host.first_layer_partial(&mut pre, &left, 4, 0..3);
        host.first_layer_partial(&mut pre, &right, 4, 3..7);
        assert_eq!(pre.len(), 4 * h0);
        let mut scratch = [Vec::new(), Vec::new()];
        let mut out = Vec::new();
        host.forward_into(&[], 4, Some(&pre), &mut scratch, &mut out);
        for (g, w) in out.iter().zip(&want) {
            approx::assert_abs_diff_eq!(g, w, epsilon = 1e-5);
        }
    }

    #[test]
    fn init_is_seeded_and_bounded() {
        let specs = mlp_specs("m", 16, &[8], 2);
        let a = ParamSet::init(&specs, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let b = ParamSet::init(&specs, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let ha = a.to_host().unwrap();
        assert_eq!(ha, b.to_host().unwrap());
        for (_, _, d) in &ha[..2] {
            assert!(d.iter().all(|v| v.abs() <= 0.25));
        }
    }
}
