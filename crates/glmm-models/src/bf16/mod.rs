//! bf16 GEMM with f32 accumulation for inference: `C = act(bias + bf16(A) · bf16(W))`.
//!
//! The weights `W` (k × n, row-major, the transposed PyTorch weight of a host layer) are rounded to
//! bf16 (round to nearest even) and packed **once**; at every call the activations `A`
//! (rows × k, f32) are rounded to bf16, multiplied in exact bf16 × bf16 products and summed in f32,
//! the (f32) bias is added and an optional ReLU applied.
//!
//! Two backends compute this same math ([`bf16_backend`] says which one runs, decided once per
//! process):
//!
//! * [`Bf16Backend::Amx`] — Intel AMX (`TDPBF16PS`, a 16 × 32 · 32 × 16 bf16 tile product with f32
//!   accumulation) through inline assembly (the AMX intrinsics and the `amx-tile` target feature
//!   are unstable in Rust 1.95; `asm!` is stable). Compiled with the cargo feature `amx` (on by
//!   default; x86-64 Linux only) and used when CPUID reports AMX-TILE and AMX-BF16,
//!   the OS enables the tile state in XCR0 and Linux grants the process the tile data permission
//!   (`arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`). Weights are stored in the VNNI tile
//!   layout, K padded to a multiple of 32 and N and the rows to multiples of 32 (a 2 × 2 block of
//!   16 × 16 accumulator tiles) with zeros.
//! * [`Bf16Backend::F32Gemm`] — everywhere else: the bf16-rounded weights are kept as f32 and the
//!   bf16-rounded activations are multiplied with the single-threaded f32 `gemm` (a bf16 × bf16
//!   product is exact in f32, so this is the same computation up to the f32 summation order and
//!   AMX's flushing of denormal inputs). It runs at f32 speed.
//!
//! [`fast_tanh`] / [`tanh_in_place`] (a libm-free, vectorizable tanh) serve the bf16 policy's
//! decoder output.
//!
//! Both are deterministic (one thread, fixed blocking): the same input gives the same output bits
//! on the same backend; the two backends agree to f32 rounding, not bit for bit.
//!
//! Layout: [`convert`] (f32 ↔ bf16), [`tanh`] ([`fast_tanh`]), `aligned` (64-byte aligned
//! buffers), `amx_x86_64` (the AMX `asm!` kernel; `amx_dummy` without the `amx` feature or off
//! x86-64 Linux) and `mlp.rs` ([`Bf16Mlp`]). The crate's only `asm!` is in `amx_x86_64`; its
//! `unsafe` blocks are listed in the crate README ("Unsafe code").

use std::sync::OnceLock;

use crate::mlp::matmul_rows;

mod aligned;
#[cfg(all(feature = "amx", target_arch = "x86_64", target_os = "linux"))]
#[path = "amx_x86_64.rs"]
mod amx;
#[cfg(not(all(feature = "amx", target_arch = "x86_64", target_os = "linux")))]
#[path = "amx_dummy.rs"]
mod amx;
pub(crate) mod convert;
pub(crate) mod mlp;
pub(crate) mod tanh;

use aligned::Aligned64;
pub(crate) use convert::{f32_to_bf16, round_bf16};
pub use mlp::{Bf16Mlp, Bf16MlpScratch};
pub(crate) use tanh::tanh_in_place;

/// Which implementation the bf16 kernels use in this process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Bf16Backend {
    /// Intel AMX tiles (`TDPBF16PS`), via inline assembly (only with the `amx` feature).
    Amx,
    /// Single-threaded f32 gemm on bf16-rounded operands (same math, f32 speed).
    F32Gemm,
}

impl Bf16Backend {
    /// A short name for reports (`"amx"`, `"f32-gemm"`).
    pub fn name(self) -> &'static str {
        match self {
            Bf16Backend::Amx => "amx",
            Bf16Backend::F32Gemm => "f32-gemm",
        }
    }
}

impl std::fmt::Display for Bf16Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

static BACKEND: OnceLock<Bf16Backend> = OnceLock::new();

/// The backend the bf16 kernels use (detected on first call, then fixed for the process).
pub fn bf16_backend() -> Bf16Backend {
    *BACKEND.get_or_init(|| {
        if amx::usable() {
            Bf16Backend::Amx
        } else {
            Bf16Backend::F32Gemm
        }
    })
}

const fn round_up(x: usize, m: usize) -> usize {
    x.div_ceil(m) * m
}

/// Rows and columns of one AMX accumulator tile (16 × 16 f32).
const TILE: usize = 16;
/// bf16 elements of K per tile product.
const TILE_K: usize = 32;
/// Rows / columns of the 2 × 2 block of accumulator tiles the AMX kernel computes at once.
const BLOCK: usize = 2 * TILE;

/// `buf = bias` zero-padded to `n_pad` (the kernel loads the bias as a stride-0 tile row).
fn stage_bias(buf: &mut Aligned64<f32>, bias: &[f32], n_pad: usize) {
    buf.set_len(n_pad);
    buf[..bias.len()].copy_from_slice(bias);
    buf[bias.len()..].fill(0.0);
}

#[derive(Clone, Debug, PartialEq)]
enum Repr {
    /// VNNI tile layout (see [`PackedBf16::pack`]); `k_pad` × `n_pad` with zero padding.
    Vnni(Aligned64<u16>),
    /// bf16-rounded weights as f32, k × n row-major.
    Rounded(Vec<f32>),
}

/// A weight matrix (k × n) rounded to bf16 and packed once for [`PackedBf16::matmul`].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PackedBf16 {
    k: usize,
    n: usize,
    k_pad: usize,
    n_pad: usize,
    repr: Repr,
}

/// Reusable buffers of [`PackedBf16::matmul`] (grown on demand, never shrunk).
#[derive(Clone, Debug, Default)]
pub(crate) struct Bf16Scratch {
    /// Activations rounded to bf16: rows_pad × k_pad (AMX).
    a16: Aligned64<u16>,
    /// The next layer's input being written (AMX, swapped with `a16`).
    a16_next: Aligned64<u16>,
    /// Activations rounded to bf16, as f32: rows × k (fallback).
    a32: Vec<f32>,
    /// Results: rows_pad × n_pad (AMX).
    ca: Aligned64<f32>,
    /// Results: rows × n (fallback).
    c: Vec<f32>,
    /// Bias padded to n_pad (AMX).
    bias: Aligned64<f32>,
}

impl PackedBf16 {
    /// Packs `w` (k × n, row-major: `y = x · w`) for the process's [`bf16_backend`].
    ///
    /// # Panics
    /// If `w.len() != k * n`.
    #[cfg(test)]
    fn pack(w: &[f32], k: usize, n: usize) -> Self {
        Self::pack_for(bf16_backend(), w, k, n)
    }

    /// Packs for `backend`; asking for [`Bf16Backend::Amx`] where it is not usable gives the
    /// fallback (so a `Vnni` matrix only ever exists where AMX instructions may run).
    pub(crate) fn pack_for(backend: Bf16Backend, w: &[f32], k: usize, n: usize) -> Self {
        assert_eq!(w.len(), k * n, "weight is not k × n");
        let k_pad = round_up(k.max(1), TILE_K);
        let n_pad = round_up(n.max(1), BLOCK);
        let repr = if backend == Bf16Backend::Amx && bf16_backend() == Bf16Backend::Amx {
            // Tile (jb, kb) covers columns jb·16.. and K rows kb·32..; it is 16 "rows" of K pairs ×
            // 16 columns × 2 bf16 (VNNI): element (kp, j, e) = W[kb·32 + 2kp + e][jb·16 + j].
            // Tiles of one column block are consecutive in kb (1 KiB each).
            let nkb = k_pad / TILE_K;
            let mut p = Aligned64::<u16>::zeroed(k_pad * n_pad);
            for jb in 0..n_pad / TILE {
                for kb in 0..nkb {
                    let tile = &mut p[(jb * nkb + kb) * 512..][..512];
                    for kp in 0..TILE {
                        for j in 0..TILE {
                            for e in 0..2 {
                                let (kk, jj) = (kb * TILE_K + 2 * kp + e, jb * TILE + j);
                                if kk < k && jj < n {
                                    tile[kp * 32 + j * 2 + e] = f32_to_bf16(w[kk * n + jj]);
                                }
                            }
                        }
                    }
                }
            }
            Repr::Vnni(p)
        } else {
            Repr::Rounded(w.iter().map(|&v| round_bf16(v)).collect())
        };
        Self {
            k,
            n,
            k_pad,
            n_pad,
            repr,
        }
    }

    /// Input width k.
    pub(crate) fn k(&self) -> usize {
        self.k
    }

    /// Output width n.
    pub(crate) fn n(&self) -> usize {
        self.n
    }

    /// The backend this matrix was packed for.
    pub(crate) fn backend(&self) -> Bf16Backend {
        match self.repr {
            Repr::Vnni(_) => Bf16Backend::Amx,
            Repr::Rounded(_) => Bf16Backend::F32Gemm,
        }
    }

    /// `out[rows × n] = act(bias + bf16(a) · W)`, `a` rows `a_stride` apart (≥ k), `bias` n wide,
    /// `act` = ReLU if `relu`. `out` is cleared and filled (row-major, n wide).
    ///
    /// # Panics
    /// If `bias.len() != n`, `a_stride < k` or `a` is too short for `rows` rows.
    #[cfg(test)]
    #[allow(clippy::too_many_arguments)]
    fn matmul(
        &self,
        a: &[f32],
        a_stride: usize,
        rows: usize,
        bias: &[f32],
        relu: bool,
        scratch: &mut Bf16Scratch,
        out: &mut Vec<f32>,
    ) {
        self.load_input(a, a_stride, rows, scratch);
        self.run(rows, bias, scratch);
        self.write_result(rows, relu, scratch, out);
    }

    /// Stage 1 of [`Self::matmul`]: rounds `rows` rows of `a` to bf16 into `scratch`'s input.
    pub(crate) fn load_input(
        &self,
        a: &[f32],
        a_stride: usize,
        rows: usize,
        scratch: &mut Bf16Scratch,
    ) {
        let k = self.k;
        assert!(a_stride >= k, "a_stride < k");
        assert!(
            rows == 0 || a.len() >= (rows - 1) * a_stride + k,
            "a too short"
        );
        match &self.repr {
            Repr::Rounded(_) => {
                let a32 = &mut scratch.a32;
                a32.clear();
                for r in 0..rows {
                    a32.extend(
                        a[r * a_stride..r * a_stride + k]
                            .iter()
                            .map(|&v| round_bf16(v)),
                    );
                }
            }
            Repr::Vnni(_) => {
                let k_pad = self.k_pad;
                let rows_pad = round_up(rows, BLOCK);
                let a16 = &mut scratch.a16;
                a16.set_len(rows_pad * k_pad);
                // Rows rows..rows_pad keep whatever they hold: AMX output row r depends on input
                // row r only, and padded output rows are never read.
                for r in 0..rows {
                    amx::to_bf16(
                        &a[r * a_stride..r * a_stride + k],
                        &mut a16[r * k_pad..(r + 1) * k_pad],
                        false,
                    );
                }
            }
        }
    }

    /// Stage 2: `result = bias + input · W` (f32, in `scratch`).
    pub(crate) fn run(&self, rows: usize, bias: &[f32], scratch: &mut Bf16Scratch) {
        let (k, n) = (self.k, self.n);
        assert_eq!(bias.len(), n, "bias is not n wide");
        if rows == 0 {
            return;
        }
        match &self.repr {
            Repr::Rounded(w) => {
                let c = &mut scratch.c;
                c.clear();
                for _ in 0..rows {
                    c.extend_from_slice(bias);
                }
                assert_eq!(scratch.a32.len(), rows * k, "input not loaded");
                matmul_rows(c, &scratch.a32, k, w, rows, k, n, true);
            }
            Repr::Vnni(w) => {
                let (k_pad, n_pad) = (self.k_pad, self.n_pad);
                let rows_pad = round_up(rows, BLOCK);
                assert_eq!(scratch.a16.len(), rows_pad * k_pad, "input not loaded");
                stage_bias(&mut scratch.bias, bias, n_pad);
                scratch.ca.set_len(rows_pad * n_pad);
                amx::gemm(
                    w,
                    k_pad,
                    n_pad,
                    &scratch.a16,
                    rows_pad,
                    &scratch.bias,
                    amx::Out::F32(&mut scratch.ca),
                );
            }
        }
    }

    /// Stage 3a: `out[rows × n] = act(result)`.
    pub(crate) fn write_result(
        &self,
        rows: usize,
        relu: bool,
        scratch: &Bf16Scratch,
        out: &mut Vec<f32>,
    ) {
        let n = self.n;
        out.clear();
        if rows == 0 {
            return;
        }
        let (c, stride) = match self.repr {
            Repr::Rounded(_) => (&scratch.c[..], n),
            Repr::Vnni(_) => (&scratch.ca[..], self.n_pad),
        };
        out.reserve(rows * n);
        for r in 0..rows {
            let c = &c[r * stride..r * stride + n];
            if relu {
                out.extend(c.iter().map(|v| v.max(0.0)));
            } else {
                out.extend_from_slice(c);
            }
        }
    }

    /// Stages 2 + 3 for a hidden layer: `act(bias + input · W)`, rounded to bf16, becomes the
    /// input of `next` (whose k must be this layer's n) without an f32 round trip through the
    /// caller. On AMX each 32 × 32 result block is converted while it is in L1.
    pub(crate) fn run_into_next(
        &self,
        next: &PackedBf16,
        rows: usize,
        bias: &[f32],
        relu: bool,
        scratch: &mut Bf16Scratch,
    ) {
        assert_eq!(next.k, self.n, "next layer's k ≠ this layer's n");
        assert_eq!(
            next.backend(),
            self.backend(),
            "layers packed for different backends"
        );
        assert_eq!(bias.len(), self.n, "bias is not n wide");
        if rows == 0 {
            scratch.a32.clear();
            return;
        }
        match &self.repr {
            Repr::Rounded(_) => {
                self.run(rows, bias, scratch);
                let a32 = &mut scratch.a32;
                a32.clear();
                a32.extend(
                    scratch.c[..rows * self.n]
                        .iter()
                        .map(|&v| round_bf16(if relu { v.max(0.0) } else { v })),
                );
            }
            Repr::Vnni(w) => {
                // n_pad = round_up(n, 32) = next.k_pad: the padded result is the padded input
                // (padded columns are exactly 0: zero weights and zero bias).
                assert_eq!(self.n_pad, next.k_pad);
                let (k_pad, n_pad) = (self.k_pad, self.n_pad);
                let rows_pad = round_up(rows, BLOCK);
                assert_eq!(scratch.a16.len(), rows_pad * k_pad, "input not loaded");
                stage_bias(&mut scratch.bias, bias, n_pad);
                scratch.a16_next.set_len(rows_pad * n_pad);
                amx::gemm(
                    w,
                    k_pad,
                    n_pad,
                    &scratch.a16,
                    rows_pad,
                    &scratch.bias,
                    amx::Out::Bf16 {
                        dst: &mut scratch.a16_next,
                        relu,
                    },
                );
                std::mem::swap(&mut scratch.a16, &mut scratch.a16_next);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::convert::bf16_to_f32;
    use super::tanh::fast_tanh;
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    #[allow(clippy::too_many_arguments)]
    /// f64 reference of the bf16-rounded operands: (value, Σ|terms| + |bias|) per output.
    fn reference(
        a: &[f32],
        w: &[f32],
        bias: &[f32],
        rows: usize,
        k: usize,
        n: usize,
        round: bool,
        relu: bool,
    ) -> Vec<(f64, f64)> {
        let q = |v: f32| {
            if round {
                round_bf16(v) as f64
            } else {
                v as f64
            }
        };
        let mut out = Vec::with_capacity(rows * n);
        for r in 0..rows {
            for j in 0..n {
                let (mut s, mut scale) = (bias[j] as f64, (bias[j] as f64).abs());
                for kk in 0..k {
                    let t = q(a[r * k + kk]) * q(w[kk * n + j]);
                    s += t;
                    scale += t.abs();
                }
                out.push((if relu { s.max(0.0) } else { s }, scale));
            }
        }
        out
    }

    /// Says on the test output that `test` did not check `what`, and why. Written to stderr
    /// directly: libtest captures `println!` / `eprintln!` of a passing test, so a skip
    /// announced with them would look like a plain pass.
    fn skipped(test: &str, what: &str) {
        use std::io::Write;
        let why = if cfg!(not(feature = "amx")) {
            "built without the `amx` feature"
        } else if cfg!(not(all(target_arch = "x86_64", target_os = "linux"))) {
            "AMX needs x86-64 Linux"
        } else {
            "AMX is not usable on this machine (CPU, OS or arch_prctl permission)"
        };
        let _ = writeln!(std::io::stderr(), "SKIPPED {test}: {what}: {why}");
    }

    fn backends(test: &str) -> Vec<Bf16Backend> {
        let mut v = vec![Bf16Backend::F32Gemm];
        if bf16_backend() == Bf16Backend::Amx {
            v.push(Bf16Backend::Amx);
        } else {
            skipped(
                test,
                "the AMX backend (only the f32-gemm fallback is tested)",
            );
        }
        v
    }

    #[test]
    fn bf16_rounding_is_nearest_even() {
        assert_eq!(f32_to_bf16(1.0), 0x3f80);
        // 1 + 2^-8 is a tie between 1 and 1 + 2^-7: rounds to the even mantissa (1.0).
        assert_eq!(f32_to_bf16(1.0 + 1.0 / 256.0), 0x3f80);
        // 1 + 3·2^-8 is a tie between 1 + 2^-7 (odd) and 1 + 2^-6: rounds up.
        assert_eq!(f32_to_bf16(1.0 + 3.0 / 256.0), 0x3f82);
        assert_eq!(f32_to_bf16(-2.0), 0xc000);
        assert!(bf16_to_f32(f32_to_bf16(f32::NAN)).is_nan());
        assert_eq!(bf16_to_f32(f32_to_bf16(f32::INFINITY)), f32::INFINITY);
        assert_eq!(f32_to_bf16(f32::MAX), 0x7f80); // rounds to +inf
        let x = 0.123_456_79f32;
        assert!((round_bf16(x) - x).abs() <= x * 2f32.powi(-8));
    }

    #[test]
    #[cfg_attr(not(feature = "amx"), ignore = "needs the `amx` feature")]
    fn vector_conversion_matches_scalar_rounding() {
        if bf16_backend() != Bf16Backend::Amx {
            skipped(
                "vector_conversion_matches_scalar_rounding",
                "the AVX512-BF16 conversion of the AMX path",
            );
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut src: Vec<f32> = (0..37)
            .map(|i| rng.random_range(-1.0f32..1.0) * 10f32.powi(i % 7 - 3))
            .collect();
        src.extend([1.0 + 1.0 / 256.0, 1.0 + 3.0 / 256.0, -0.0, 65504.0]);
        let mut dst = vec![7u16; 64];
        amx::to_bf16(&src, &mut dst, false);
        for (i, &x) in src.iter().enumerate() {
            assert_eq!(dst[i], f32_to_bf16(x), "{x}");
        }
        assert!(
            dst[src.len()..].iter().all(|&h| h == 0),
            "padding not zeroed"
        );
        amx::to_bf16(&src, &mut dst, true);
        for (i, &x) in src.iter().enumerate() {
            assert_eq!(dst[i], f32_to_bf16(x.max(0.0)), "relu {x}");
        }
    }

    #[test]
    fn fast_tanh_is_accurate() {
        let mut xs: Vec<f32> = (-24_000..=24_000).map(|i| i as f32 * 5e-4).collect();
        xs.extend([
            1e-30,
            -1e-8,
            0.249_999_98,
            0.25,
            20.0,
            -100.0,
            f32::INFINITY,
        ]);
        let (mut worst_abs, mut worst_rel) = (0f64, 0f64);
        for &x in &xs {
            let (got, want) = (fast_tanh(x) as f64, (x as f64).tanh());
            worst_abs = worst_abs.max((got - want).abs());
            worst_rel = worst_rel.max((got - want).abs() / want.abs().max(1e-30));
        }
        println!("fast_tanh vs f64 tanh: max abs {worst_abs:e}, max rel {worst_rel:e}");
        assert!(worst_abs <= 2e-7, "abs {worst_abs:e}");
        assert!(worst_rel <= 5e-7, "rel {worst_rel:e}");
        assert_eq!(fast_tanh(0.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(fast_tanh(-0.0).to_bits(), (-0.0f32).to_bits());
        assert!(fast_tanh(f32::NAN).is_nan());
        assert_eq!(fast_tanh(f32::NEG_INFINITY), -1.0);
        // The vectorized loop gives the scalar function's bits.
        let mut v = xs.clone();
        tanh_in_place(&mut v);
        for (x, t) in xs.iter().zip(&v) {
            assert_eq!(t.to_bits(), fast_tanh(*x).to_bits(), "{x}");
        }
    }

    #[test]
    fn amx_is_detected_on_amx_machines() {
        let cpu = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let has = cpu.contains(" amx_bf16") && cpu.contains(" amx_tile");
        println!("bf16 backend: {}", bf16_backend());
        if !cfg!(feature = "amx") {
            assert_eq!(
                bf16_backend(),
                Bf16Backend::F32Gemm,
                "no AMX without the feature"
            );
            if has {
                skipped(
                    "amx_is_detected_on_amx_machines",
                    "AMX detection (cpuinfo lists AMX)",
                );
            }
        } else if has {
            assert_eq!(bf16_backend(), Bf16Backend::Amx, "cpuinfo lists AMX");
        }
    }

    #[test]
    fn bf16_matmul_matches_f64_reference_on_odd_shapes() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut scratch = Bf16Scratch::default();
        let mut out = Vec::new();
        for backend in backends("bf16_matmul_matches_f64_reference_on_odd_shapes") {
            for &k in &[14usize, 29, 40, 300] {
                for &n in &[2usize, 40, 300, 400] {
                    for &rows in &[1usize, 17, 64] {
                        let relu = (k + n + rows) % 2 == 0;
                        let a = random(rows * k, &mut rng);
                        let w = random(k * n, &mut rng);
                        let bias = random(n, &mut rng);
                        let p = PackedBf16::pack_for(backend, &w, k, n);
                        assert_eq!(p.backend(), backend);
                        p.matmul(&a, k, rows, &bias, relu, &mut scratch, &mut out);
                        assert_eq!(out.len(), rows * n);
                        let exact = reference(&a, &w, &bias, rows, k, n, true, relu);
                        let f32ref = reference(&a, &w, &bias, rows, k, n, false, relu);
                        let (mut worst, mut worst_f32) = (0f64, 0f64);
                        for ((&g, &(e, scale)), &(f, _)) in out.iter().zip(&exact).zip(&f32ref) {
                            worst = worst.max((g as f64 - e).abs() / scale.max(1e-30));
                            worst_f32 = worst_f32.max((g as f64 - f).abs() / scale.max(1e-30));
                        }
                        assert!(
                            worst <= 1e-5,
                            "{backend} k={k} n={n} rows={rows}: {worst:e} vs the bf16 reference"
                        );
                        assert!(
                            worst_f32 <= 1e-2,
                            "{backend} k={k} n={n} rows={rows}: {worst_f32:e} vs the f32 product"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn bf16_matmul_is_deterministic_and_strided() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (rows, k, n, stride) = (33, 45, 70, 50);
        let a = random(rows * stride, &mut rng);
        let w = random(k * n, &mut rng);
        let bias = random(n, &mut rng);
        let dense: Vec<f32> = (0..rows)
            .flat_map(|r| a[r * stride..r * stride + k].to_vec())
            .collect();
        for backend in backends("bf16_matmul_is_deterministic_and_strided") {
            let p = PackedBf16::pack_for(backend, &w, k, n);
            let mut s = Bf16Scratch::default();
            let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
            p.matmul(&a, stride, rows, &bias, true, &mut s, &mut x);
            p.matmul(&a, stride, rows, &bias, true, &mut s, &mut y);
            p.matmul(
                &dense,
                k,
                rows,
                &bias,
                true,
                &mut Bf16Scratch::default(),
                &mut z,
            );
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&x), bits(&y), "{backend}: two calls differ");
            assert_eq!(bits(&x), bits(&z), "{backend}: stride changes the result");
            assert!(x.iter().all(|&v| v >= 0.0));
        }
    }

    #[test]
    fn fused_hand_off_equals_two_separate_matmuls() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for backend in backends("fused_hand_off_equals_two_separate_matmuls") {
            for &(rows, k, n, m) in &[(17usize, 29usize, 40usize, 2usize), (64, 300, 400, 40)] {
                let a = random(rows * k, &mut rng);
                let w1 = random(k * n, &mut rng);
                let w2 = random(n * m, &mut rng);
                let (b1, b2) = (random(n, &mut rng), random(m, &mut rng));
                let p1 = PackedBf16::pack_for(backend, &w1, k, n);
                let p2 = PackedBf16::pack_for(backend, &w2, n, m);
                let mut s = Bf16Scratch::default();
                let (mut h, mut want, mut got) = (Vec::new(), Vec::new(), Vec::new());
                p1.matmul(&a, k, rows, &b1, true, &mut s, &mut h);
                p2.matmul(&h, n, rows, &b2, false, &mut s, &mut want);
                p1.load_input(&a, k, rows, &mut s);
                p1.run_into_next(&p2, rows, &b1, true, &mut s);
                p2.run(rows, &b2, &mut s);
                p2.write_result(rows, false, &s, &mut got);
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{backend} rows={rows} k={k} n={n}");
            }
        }
    }

    #[test]
    #[cfg_attr(not(feature = "amx"), ignore = "needs the `amx` feature")]
    fn amx_and_fallback_agree() {
        if bf16_backend() != Bf16Backend::Amx {
            skipped("amx_and_fallback_agree", "the AMX vs fallback comparison");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (rows, k, n) = (64, 300, 400);
        let a = random(rows * k, &mut rng);
        let w = random(k * n, &mut rng);
        let bias = random(n, &mut rng);
        let mut s = Bf16Scratch::default();
        let (mut x, mut y) = (Vec::new(), Vec::new());
        PackedBf16::pack_for(Bf16Backend::Amx, &w, k, n)
            .matmul(&a, k, rows, &bias, false, &mut s, &mut x);
        PackedBf16::pack_for(Bf16Backend::F32Gemm, &w, k, n)
            .matmul(&a, k, rows, &bias, false, &mut s, &mut y);
        for (p, q) in x.iter().zip(&y) {
            approx::assert_abs_diff_eq!(p, q, epsilon = 1e-4);
        }
    }

    #[test]
    fn zero_rows_give_empty_output() {
        let p = PackedBf16::pack(&[1.0, 2.0], 1, 2);
        let mut out = vec![1.0];
        p.matmul(
            &[],
            1,
            0,
            &[0.0, 0.0],
            false,
            &mut Bf16Scratch::default(),
            &mut out,
        );
        assert!(out.is_empty());
    }
}
