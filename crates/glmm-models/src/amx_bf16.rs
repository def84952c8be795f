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
//!   are unstable in Rust 1.95; `asm!` is stable). Used when CPUID reports AMX-TILE and AMX-BF16,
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

use std::sync::OnceLock;

use crate::mlp::gemm_acc;

/// Which implementation the bf16 kernels use in this process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Bf16Backend {
    /// Intel AMX tiles (`TDPBF16PS`), via inline assembly.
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

/// Rounds an f32 to bf16 (round to nearest, ties to even; NaN stays a quiet NaN).
#[inline]
pub fn f32_to_bf16(x: f32) -> u16 {
    let b = x.to_bits();
    if x.is_nan() {
        return ((b >> 16) as u16) | 0x0040;
    }
    (b.wrapping_add(0x7fff + ((b >> 16) & 1)) >> 16) as u16
}

/// The f32 value of a bf16.
#[inline]
pub fn bf16_to_f32(h: u16) -> f32 {
    f32::from_bits((h as u32) << 16)
}

/// `x` rounded to the nearest bf16, as f32.
#[inline]
pub fn round_bf16(x: f32) -> f32 {
    bf16_to_f32(f32_to_bf16(x))
}

/// tanh without a libm call, used for the decoder output of the bf16 path: |error| ≤ 2e-7
/// absolute and ≤ 5e-7 relative vs f64 tanh (measured 8.9e-8 / 1.5e-7, `fast_tanh_is_accurate`). Odd Taylor series to x⁹
/// for |x| < 0.25, else (1 − e)/(1 + e) with e = exp(−2|x|) (Cephes' expf polynomial, |x| clamped to
/// 9 where tanh rounds to ±1); NaN stays NaN. Branch-free, so [`tanh_in_place`] vectorizes it
/// without changing a bit.
#[inline(always)]
pub fn fast_tanh(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2^23: adding and subtracting rounds to an integer
    let ax = x.abs().min(9.0);
    let y = -2.0 * ax;
    let n = (y * LOG2E + ROUND) - ROUND;
    let r = (y - n * LN2_HI) - n * LN2_LO;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 0.166_666_65)
        * r
        + 0.5;
    let e = (p * r * r + r + 1.0) * f32::from_bits(((n as i32 + 127) as u32) << 23);
    let big = (1.0 - e) / (1.0 + e);
    let x2 = ax * ax;
    let small = ax
        * (1.0
            + x2 * (-1.0 / 3.0 + x2 * (2.0 / 15.0 + x2 * (-17.0 / 315.0 + x2 * (62.0 / 2835.0)))));
    let t = if ax < 0.25 { small } else { big };
    if x.is_nan() { x } else { t.copysign(x) }
}

/// `x ← fast_tanh(x)` elementwise (AVX-512 where available, same bits either way).
pub fn tanh_in_place(x: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: AVX512F is present (checked just above).
        unsafe { tanh_avx512(x) };
        return;
    }
    x.iter_mut().for_each(|v| *v = fast_tanh(*v));
}

/// # Safety
/// The CPU must support AVX512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tanh_avx512(x: &mut [f32]) {
    // The same scalar code, vectorized by the compiler (elementwise IEEE operations, no
    // reassociation and no FMA contraction, so the results are bit-identical to `fast_tanh`).
    x.iter_mut().for_each(|v| *v = fast_tanh(*v));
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

/// A zero-initialised buffer whose first element is 64-byte aligned (AMX tile rows are 64 bytes:
/// unaligned rows would straddle two cache lines). Its length is fixed at creation.
struct Aligned64<T> {
    buf: Vec<T>,
    off: usize,
    len: usize,
}

impl<T: Copy + Default> Aligned64<T> {
    fn zeroed(len: usize) -> Self {
        let pad = 64 / std::mem::size_of::<T>();
        let buf = vec![T::default(); len + pad];
        let off = buf.as_ptr().align_offset(64);
        assert!(off < pad, "cannot align the buffer");
        Self { buf, off, len }
    }

    /// Makes the length `len` (reallocating, zeroed, if it differs; otherwise keeping contents).
    fn set_len(&mut self, len: usize) {
        if self.len != len {
            *self = Self::zeroed(len);
        }
    }
}

/// `buf = bias` zero-padded to `n_pad` (the kernel loads the bias as a stride-0 tile row).
fn stage_bias(buf: &mut Aligned64<f32>, bias: &[f32], n_pad: usize) {
    buf.set_len(n_pad);
    buf[..bias.len()].copy_from_slice(bias);
    buf[bias.len()..].fill(0.0);
}

impl<T: Copy + Default> Default for Aligned64<T> {
    fn default() -> Self {
        Self::zeroed(0)
    }
}

impl<T> std::ops::Deref for Aligned64<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.buf[self.off..self.off + self.len]
    }
}

impl<T> std::ops::DerefMut for Aligned64<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.buf[self.off..self.off + self.len]
    }
}

impl<T: Copy + Default> Clone for Aligned64<T> {
    /// A new aligned buffer with the same elements (a plain `Vec` clone could change the
    /// alignment offset).
    fn clone(&self) -> Self {
        let mut c = Self::zeroed(self.len);
        c.copy_from_slice(self);
        c
    }
}

impl<T: PartialEq> PartialEq for Aligned64<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T> std::fmt::Debug for Aligned64<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Aligned64 {{ len: {} }}", self.len)
    }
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
pub struct PackedBf16 {
    k: usize,
    n: usize,
    k_pad: usize,
    n_pad: usize,
    repr: Repr,
}

/// Reusable buffers of [`PackedBf16::matmul`] (grown on demand, never shrunk).
#[derive(Clone, Debug, Default)]
pub struct Bf16Scratch {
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
    pub fn pack(w: &[f32], k: usize, n: usize) -> Self {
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
    pub fn k(&self) -> usize {
        self.k
    }

    /// Output width n.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The backend this matrix was packed for.
    pub fn backend(&self) -> Bf16Backend {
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
    #[allow(clippy::too_many_arguments)]
    pub fn matmul(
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
                gemm_acc(c, &scratch.a32, k, w, rows, k, n, true);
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

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
mod amx {
    use std::arch::x86_64::{
        __cpuid, __cpuid_count, __m256bh, __m256i, _mm256_storeu_si256, _mm512_cvtneps_pbh,
        _mm512_loadu_ps, _mm512_maskz_loadu_ps, _mm512_max_ps, _mm512_setzero_ps, _xgetbv,
    };

    use super::{BLOCK, TILE, TILE_K};

    /// `ARCH_REQ_XCOMP_PERM` (arch/x86/include/uapi/asm/prctl.h).
    const ARCH_REQ_XCOMP_PERM: libc::c_ulong = 0x1023;
    /// `XFEATURE_XTILEDATA` (the AMX tile data state component).
    const XFEATURE_XTILEDATA: libc::c_ulong = 18;

    /// The 64-byte `LDTILECFG` operand (palette 1).
    #[repr(C, align(64))]
    struct TileConfig {
        palette: u8,
        start_row: u8,
        reserved: [u8; 14],
        colsb: [u16; 16],
        rows: [u8; 16],
    }

    /// Reads XCR0.
    ///
    /// # Safety
    /// The CPU must support XSAVE and the OS must have enabled it (CPUID.1:ECX.OSXSAVE).
    #[target_feature(enable = "xsave")]
    unsafe fn xcr0() -> u64 {
        // SAFETY: the caller checked OSXSAVE, which makes XGETBV(0) a valid instruction.
        unsafe { _xgetbv(0) }
    }

    /// Whether AMX-TILE + AMX-BF16 are present, enabled by the OS (XCR0 bits 17, 18), palette 1
    /// has the geometry the kernel assumes (8 tiles of 16 rows × 64 bytes) and Linux granted this
    /// process the tile data permission.
    pub(super) fn usable() -> bool {
        // CPUID exists on every x86_64 CPU; leaves above the maximum are not queried.
        let max_leaf = __cpuid(0).eax;
        if max_leaf < 0x1d {
            return false;
        }
        let l7 = __cpuid_count(7, 0);
        let (amx_bf16, amx_tile) = ((l7.edx >> 22) & 1 == 1, (l7.edx >> 24) & 1 == 1);
        let osxsave = (__cpuid(1).ecx >> 27) & 1 == 1;
        // The activations are converted with AVX512-BF16 (every AMX-BF16 CPU has it).
        let avx512_bf16 =
            is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512bf16");
        if !(amx_bf16 && amx_tile && osxsave && avx512_bf16) {
            return false;
        }
        // SAFETY: OSXSAVE is set, so XGETBV with ECX = 0 is a valid instruction.
        let xcr0 = unsafe { xcr0() };
        if (xcr0 >> 17) & 3 != 3 {
            return false;
        }
        // Palette 1: EAX = total bytes | bytes per tile << 16, EBX = bytes per row | max names
        // << 16, ECX = max rows.
        let p = __cpuid_count(0x1d, 1);
        if p.eax >> 16 < 1024 || (p.ebx & 0xffff) < 64 || p.ebx >> 16 < 8 || (p.ecx & 0xffff) < 16 {
            return false;
        }
        // SAFETY: arch_prctl with an integer code and an integer argument reads no user memory;
        // an unsupported request returns -1 (EINVAL), it does not fault.
        let rc = unsafe {
            libc::syscall(
                libc::SYS_arch_prctl,
                ARCH_REQ_XCOMP_PERM,
                XFEATURE_XTILEDATA,
            )
        };
        rc == 0
    }

    /// `dst[..src.len()] = bf16(act(src))` (`VCVTNEPS2BF16`: round to nearest even regardless of
    /// MXCSR; `act` = ReLU if `relu`), `dst[src.len()..] = 0`.
    ///
    /// # Panics
    /// If `dst` is shorter than `src`.
    pub(super) fn to_bf16(src: &[f32], dst: &mut [u16], relu: bool) {
        assert!(dst.len() >= src.len());
        // `Vnni` weights, the only callers' precondition, exist only after `usable()` checked
        // AVX512F and AVX512-BF16.
        // A cached atomic load: cheap enough to keep in release, so a safe fn cannot reach the
        // instructions on a CPU without them.
        assert!(is_x86_feature_detected!("avx512bf16"));
        // SAFETY: AVX512F + AVX512-BF16 are present (checked in `usable()`, a precondition of
        // every `Vnni` matrix, the only callers).
        unsafe { to_bf16_avx512(src, dst, relu) }
    }

    /// # Safety
    /// The CPU must support AVX512F and AVX512-BF16; `dst.len() >= src.len()`.
    #[target_feature(enable = "avx512f,avx512bf16")]
    unsafe fn to_bf16_avx512(src: &[f32], dst: &mut [u16], relu: bool) {
        let n = src.len();
        let zero = _mm512_setzero_ps();
        let mut i = 0;
        while i < n {
            let m = n - i;
            let mask: u16 = if m >= 16 { u16::MAX } else { (1u16 << m) - 1 };
            // SAFETY: the masked load reads only lanes i..i+min(16, m) < n of `src`.
            let mut v = unsafe { _mm512_maskz_loadu_ps(mask, src.as_ptr().add(i)) };
            if relu {
                v = _mm512_max_ps(v, zero);
            }
            let h = _mm512_cvtneps_pbh(v);
            if i + 16 <= dst.len() {
                // SAFETY: 16 u16 lanes at i..i+16 ≤ dst.len(); masked-off lanes are zeros, i.e.
                // padding. `__m256bh` and `__m256i` are both 32-byte vectors.
                unsafe {
                    _mm256_storeu_si256(
                        dst.as_mut_ptr().add(i) as *mut __m256i,
                        std::mem::transmute::<__m256bh, __m256i>(h),
                    )
                };
            } else {
                // SAFETY: as above; the vector is spilled and only dst.len() − i lanes copied.
                let lanes = unsafe { std::mem::transmute::<__m256bh, [u16; 16]>(h) };
                let rest = dst.len() - i;
                dst[i..].copy_from_slice(&lanes[..rest]);
            }
            i += 16;
        }
        if i < dst.len() {
            dst[i..].fill(0);
        }
    }

    /// Destination of [`gemm`].
    pub(super) enum Out<'a> {
        /// f32 results, rows_pad × n_pad.
        F32(&'a mut [f32]),
        /// bf16(act(results)), rows_pad × n_pad (the next layer's padded input).
        Bf16 { dst: &'a mut [u16], relu: bool },
    }

    /// One 32 × 32 f32 accumulator block, 64-byte aligned.
    #[repr(C, align(64))]
    struct Block([f32; BLOCK * BLOCK]);

    /// Converts a 32 × 32 block to bf16 rows `stride` apart in `dst` (ReLU first if `relu`).
    ///
    /// # Safety
    /// The CPU must support AVX512F and AVX512-BF16.
    #[target_feature(enable = "avx512f,avx512bf16")]
    unsafe fn block_to_bf16(blk: &Block, dst: &mut [u16], stride: usize, relu: bool) {
        assert!(dst.len() >= (BLOCK - 1) * stride + BLOCK);
        let zero = _mm512_setzero_ps();
        for r in 0..BLOCK {
            for h in 0..2 {
                let src = &blk.0[r * BLOCK + h * TILE..r * BLOCK + (h + 1) * TILE];
                // SAFETY: `src` holds 16 f32; the 16 u16 written at r·stride + 16h.. lie inside
                // `dst` by the assert above; `__m256bh` and `__m256i` are both 32-byte vectors.
                unsafe {
                    let mut v = _mm512_loadu_ps(src.as_ptr());
                    if relu {
                        v = _mm512_max_ps(v, zero);
                    }
                    let b = _mm512_cvtneps_pbh(v);
                    _mm256_storeu_si256(
                        dst.as_mut_ptr().add(r * stride + h * TILE) as *mut __m256i,
                        std::mem::transmute::<__m256bh, __m256i>(b),
                    );
                }
            }
        }
    }

    /// `out[rows_pad × n_pad] = bias (broadcast over rows) + a[rows_pad × k_pad] · W` with `w` in
    /// the VNNI tile layout of [`super::PackedBf16::pack_for`]; `out` is f32 or, for a hidden
    /// layer, the next layer's bf16 input (ReLU'd if asked), converted per 32 × 32 block while the
    /// block is in L1.
    pub(super) fn gemm(
        w: &[u16],
        k_pad: usize,
        n_pad: usize,
        a: &[u16],
        rows_pad: usize,
        bias: &[f32],
        out: Out<'_>,
    ) {
        let out_len = match &out {
            Out::F32(c) => c.len(),
            Out::Bf16 { dst, .. } => dst.len(),
        };
        assert!(k_pad > 0 && k_pad.is_multiple_of(TILE_K));
        assert!(n_pad.is_multiple_of(BLOCK) && rows_pad.is_multiple_of(BLOCK));
        assert!(w.len() >= k_pad * n_pad && a.len() >= rows_pad * k_pad);
        assert!(bias.len() >= n_pad && out_len >= rows_pad * n_pad);
        // `Vnni` weights exist only after `usable()` returned true (see `pack_for`).
        // One `OnceLock` read; kept in release so this safe fn never runs AMX code unchecked.
        assert_eq!(super::bf16_backend(), super::Bf16Backend::Amx);
        let mut cfg = TileConfig {
            palette: 1,
            start_row: 0,
            reserved: [0; 14],
            colsb: [0; 16],
            rows: [0; 16],
        };
        cfg.colsb[..8].fill(64);
        cfg.rows[..8].fill(TILE as u8);
        let nkb = k_pad / TILE_K;
        let a_stride = k_pad * 2; // bytes per activation row
        let tile_bytes = 1024usize; // one packed B tile
        // Where a block's accumulators go: straight into the f32 output, or into a 32 × 32 block
        // buffer converted to bf16 afterwards.
        let mut blk = Block([0.0; BLOCK * BLOCK]);
        let mut out = out;
        let c_stride = match out {
            Out::F32(_) => n_pad * 4,
            Out::Bf16 { .. } => BLOCK * 4,
        };
        // SAFETY: AMX is usable (the process holds the tile permission, XCR0 enables the state)
        // because `Vnni` weights are only packed after `usable()` succeeded; `cfg` is a valid
        // 64-byte palette-1 configuration (8 tiles of 16 rows × 64 bytes). Every tile load and
        // store below stays inside the buffers checked by the asserts above: A tiles read rows
        // r0..r0+32 (< rows_pad) and K bytes kb·64..kb·64+64 of rows a_stride apart; B tiles read
        // 1 KiB at (jb·nkb + kb)·1024 < k_pad·n_pad·2 bytes; the bias tiles read 64 bytes at
        // (j0 + 16·t)·4 < n_pad·4 with stride 0; C tiles write rows r0..r0+32, columns j0..j0+32
        // of the f32 output (row stride n_pad·4 bytes), or all of `blk` (stride 128 bytes).
        unsafe {
            core::arch::asm!("ldtilecfg [{}]", in(reg) &cfg, options(nostack, readonly));
            for r0 in (0..rows_pad).step_by(BLOCK) {
                for j0 in (0..n_pad).step_by(BLOCK) {
                    let a0 = a.as_ptr().add(r0 * k_pad);
                    let a1 = a0.add(TILE * k_pad);
                    let b0 = w.as_ptr().add((j0 / TILE) * nkb * 512);
                    let b1 = b0.add(nkb * 512);
                    let bias0 = bias.as_ptr().add(j0);
                    let (c0, row) = match &mut out {
                        Out::F32(c) => (c.as_mut_ptr().add(r0 * n_pad + j0), n_pad),
                        Out::Bf16 { .. } => (blk.0.as_mut_ptr(), BLOCK),
                    };
                    let c1 = c0.add(TILE * row);
                    core::arch::asm!(
                        "tileloadd tmm0, [{bias} + {zero}*1]",
                        "tileloadd tmm1, [{bias} + {zero}*1 + 64]",
                        "tileloadd tmm2, [{bias} + {zero}*1]",
                        "tileloadd tmm3, [{bias} + {zero}*1 + 64]",
                        "2:",
                        "tileloadd tmm4, [{a0} + {sa}*1]",
                        "tileloadd tmm5, [{a1} + {sa}*1]",
                        "tileloadd tmm6, [{b0} + {sb}*1]",
                        "tileloadd tmm7, [{b1} + {sb}*1]",
                        "tdpbf16ps tmm0, tmm4, tmm6",
                        "tdpbf16ps tmm1, tmm4, tmm7",
                        "tdpbf16ps tmm2, tmm5, tmm6",
                        "tdpbf16ps tmm3, tmm5, tmm7",
                        "add {a0}, 64",
                        "add {a1}, 64",
                        "add {b0}, {tb}",
                        "add {b1}, {tb}",
                        "dec {nk}",
                        "jnz 2b",
                        "tilestored [{c0} + {sc}*1], tmm0",
                        "tilestored [{c0} + {sc}*1 + 64], tmm1",
                        "tilestored [{c1} + {sc}*1], tmm2",
                        "tilestored [{c1} + {sc}*1 + 64], tmm3",
                        bias = in(reg) bias0,
                        zero = in(reg) 0usize,
                        a0 = inout(reg) a0 => _,
                        a1 = inout(reg) a1 => _,
                        b0 = inout(reg) b0 => _,
                        b1 = inout(reg) b1 => _,
                        nk = inout(reg) nkb => _,
                        sa = in(reg) a_stride,
                        sb = in(reg) 64usize,
                        tb = in(reg) tile_bytes,
                        c0 = in(reg) c0,
                        c1 = in(reg) c1,
                        sc = in(reg) c_stride,
                        options(nostack),
                    );
                    if let Out::Bf16 { dst, relu } = &mut out {
                        // AVX512F + AVX512-BF16 were checked in `usable()`; the block's rows
                        // r0..r0+32, columns j0..j0+32 lie inside `dst` (rows_pad × n_pad).
                        block_to_bf16(&blk, &mut dst[r0 * n_pad + j0..], n_pad, *relu);
                    }
                }
            }
            core::arch::asm!("tilerelease", options(nostack, nomem));
        }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
mod amx {
    pub(super) fn usable() -> bool {
        false
    }

    pub(super) fn to_bf16(_src: &[f32], _dst: &mut [u16], _relu: bool) {
        unreachable!("AMX weights are never packed off x86_64 Linux")
    }

    pub(super) enum Out<'a> {
        F32(&'a mut [f32]),
        Bf16 { dst: &'a mut [u16], relu: bool },
    }

    pub(super) fn gemm(
        _w: &[u16],
        _k_pad: usize,
        _n_pad: usize,
        _a: &[u16],
        _rows_pad: usize,
        _bias: &[f32],
        _out: Out<'_>,
    ) {
        unreachable!("AMX weights are never packed off x86_64 Linux")
    }
}

#[cfg(test)]
mod tests {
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

    fn backends() -> Vec<Bf16Backend> {
        let mut v = vec![Bf16Backend::F32Gemm];
        if bf16_backend() == Bf16Backend::Amx {
            v.push(Bf16Backend::Amx);
        } else {
            println!("AMX is not usable on this machine: only the f32-gemm fallback is tested");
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
    fn vector_conversion_matches_scalar_rounding() {
        if bf16_backend() != Bf16Backend::Amx {
            println!("AMX is not usable on this machine: skipping the AVX512-BF16 conversion test");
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
        if has {
            assert_eq!(bf16_backend(), Bf16Backend::Amx, "cpuinfo lists AMX");
        }
    }

    #[test]
    fn bf16_matmul_matches_f64_reference_on_odd_shapes() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut scratch = Bf16Scratch::default();
        let mut out = Vec::new();
        for backend in backends() {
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
        for backend in backends() {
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
        for backend in backends() {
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
    fn amx_and_fallback_agree() {
        if bf16_backend() != Bf16Backend::Amx {
            println!("AMX is not usable on this machine: skipping the AMX vs fallback comparison");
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
