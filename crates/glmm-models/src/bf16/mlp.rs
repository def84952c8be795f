//! [`Bf16Mlp`]: a [`HostMlp`] with every layer packed once for the bf16 kernels.

use super::{Bf16Backend, Bf16Scratch, PackedBf16};
use crate::mlp::HostMlp;

/// A bf16 inference copy of a [`HostMlp`]: every layer's weights rounded to bf16 and packed once
/// for the process's [`crate::Bf16Backend`], f32 biases, each layer's input rounded to bf16, f32
/// accumulation, fused bias and ReLU (the crate docs' "Precision" for the arithmetic and the
/// backends).
///
/// The first layer may cover only a range of the host's input columns (the per-row part of a split
/// first layer); its bias is then supplied per call (bias + the shared part, computed in f32).
#[derive(Clone, Debug, PartialEq)]
pub struct Bf16Mlp {
    layers: Vec<(PackedBf16, Vec<f32>)>,
}

/// Reusable buffers of [`Bf16Mlp`].
#[derive(Clone, Debug, Default)]
pub struct Bf16MlpScratch {
    kernel: Bf16Scratch,
}

impl Bf16Mlp {
    /// Packs all layers of `host` for the process's [`crate::bf16::bf16_backend`].
    pub fn new(host: &HostMlp) -> Self {
        Self::with_first_cols(host, 0..host.n_in())
    }

    /// Packs `host` with its first layer restricted to input columns `cols`.
    pub(crate) fn with_first_cols(host: &HostMlp, cols: std::ops::Range<usize>) -> Self {
        Self::with_first_cols_for(crate::bf16::bf16_backend(), host, cols)
    }

    /// [`Self::with_first_cols`] for a given backend (tests of the fallback on AMX machines).
    pub(crate) fn with_first_cols_for(
        backend: Bf16Backend,
        host: &HostMlp,
        cols: std::ops::Range<usize>,
    ) -> Self {
        let layers = host
            .layers
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let w = if i == 0 {
                    PackedBf16::pack_for(
                        backend,
                        &l.w_t[cols.start * l.n_out..cols.end * l.n_out],
                        cols.len(),
                        l.n_out,
                    )
                } else {
                    PackedBf16::pack_for(backend, &l.w_t, l.n_in, l.n_out)
                };
                (w, l.b.clone())
            })
            .collect();
        Self { layers }
    }

    /// The backend the packed weights run on.
    pub fn backend(&self) -> Bf16Backend {
        self.layers[0].0.backend()
    }

    /// Input width (of the first layer's covered columns).
    pub fn n_in(&self) -> usize {
        self.layers[0].0.k()
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        self.layers[self.layers.len() - 1].0.n()
    }

    /// Forward pass of `rows` rows of `x` (row-major, [`Self::n_in`] wide) into `out`
    /// (rows × n_out). `first_bias` replaces the first layer's bias (hidden0 wide) if given.
    pub fn forward_into(
        &self,
        x: &[f32],
        rows: usize,
        first_bias: Option<&[f32]>,
        scratch: &mut Bf16MlpScratch,
        out: &mut Vec<f32>,
    ) {
        let n_layers = self.layers.len();
        let k = &mut scratch.kernel;
        self.layers[0].0.load_input(x, self.n_in(), rows, k);
        for (i, (w, bias)) in self.layers.iter().enumerate() {
            let bias = match (i, first_bias) {
                (0, Some(fb)) => fb,
                _ => bias.as_slice(),
            };
            if i + 1 < n_layers {
                // Hidden layer: ReLU and the bf16 rounding of the next layer's input, fused.
                w.run_into_next(&self.layers[i + 1].0, rows, bias, true, k);
            } else {
                w.run(rows, bias, k);
                w.write_result(rows, false, k, out);
            }
        }
    }

    /// Convenience forward pass (allocates).
    pub fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut out = Vec::new();
        self.forward_into(x, rows, None, &mut Bf16MlpScratch::default(), &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::{ParamSet, mlp_specs};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn bf16_mlp_matches_host_mlp_to_bf16_precision() {
        let specs = mlp_specs("m", 40, &[300, 400], 40);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let params = ParamSet::init(&specs, &mut rng).unwrap();
        let host = HostMlp::from_params(&params, "m", 2).unwrap();
        let fallback = Bf16Mlp::with_first_cols_for(Bf16Backend::F32Gemm, &host, 0..40);
        let bf = Bf16Mlp::new(&host);
        println!("bf16 backend: {}", bf.backend());
        assert_eq!((bf.n_in(), bf.n_out()), (40, 40));
        let rows = 64;
        let x: Vec<f32> = (0..rows * 40).map(|i| ((i as f32) * 0.37).sin()).collect();
        let want = host.forward(&x, rows);
        let got = bf.forward(&x, rows);
        let scale = want.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(scale > 0.05, "degenerate test: outputs ≈ 0");
        let worst = got
            .iter()
            .zip(&want)
            .fold(0f32, |m, (g, w)| m.max((g - w).abs()));
        // Three layers of bf16-rounded inputs (2^-9 relative each): ~1 % of the output scale.
        assert!(worst <= 0.02 * scale, "worst {worst} vs scale {scale}");
        assert!(
            worst > 0.0,
            "bf16 path gave f32-identical output: not rounding?"
        );
        // The fallback computes the same bf16 math (up to f32 summation order).
        for (p, q) in got.iter().zip(&fallback.forward(&x, rows)) {
            approx::assert_abs_diff_eq!(p, q, epsilon = 1e-5 * scale.max(1.0));
        }
        // Split first layer: the per-row columns 30..40 with the shared part folded into the bias
        // (here the shared columns' inputs are zero) equals the full network on rows whose columns
        // 0..30 are zero, up to f32 summation order.
        let zx: Vec<f32> = (0..rows)
            .flat_map(|r| {
                let mut v = vec![0.0; 30];
                v.extend_from_slice(&x[r * 40 + 30..r * 40 + 40]);
                v
            })
            .collect();
        let part = Bf16Mlp::with_first_cols(&host, 30..40);
        let per_row: Vec<f32> = (0..rows)
            .flat_map(|r| x[r * 40 + 30..r * 40 + 40].to_vec())
            .collect();
        let mut out = Vec::new();
        part.forward_into(
            &per_row,
            rows,
            Some(host.first_bias()),
            &mut Bf16MlpScratch::default(),
            &mut out,
        );
        let full = bf.forward(&zx, rows);
        assert_eq!(out.len(), full.len());
        for (p, q) in out.iter().zip(&full) {
            approx::assert_abs_diff_eq!(p, q, epsilon = 1e-5);
        }
    }
}
