//! The x86-64 vector paths of [`super::matmul`]: AVX2 + FMA (8 lanes) and AVX-512F (16 lanes).
//!
//! Both are one body (the `body!` macro) over a handful of per-width primitives. The lanes of a
//! register hold neighbouring output *columns*; a block of `MR` rows × `NV` registers keeps its
//! accumulators in registers and walks `k` once, in order, with one FMA per term and element.
//! The columns left over after the full registers go through the same body with a lane mask
//! (masked lanes are neither read nor written). So each output element is the chain of the
//! module docs, whatever the block it falls in.
//!
//! # Safety (every function here)
//! Callers guarantee, and [`super::matmul_with`] checks before the call: the CPU has the
//! module's features; `a` (strides `a.rs`, `a.cs`) covers `m × k`; `b` is row-major with row
//! stride `ldb` and covers `k × n` (`(k - 1) · ldb + n ≤ b.len()`); `c` covers `m × n` with row
//! stride `ldc ≥ n`. Addresses are formed with `wrapping_add` and dereferenced only inside those
//! extents (a block at rows `i..i + MR`, columns `j..j + NV · LANES` is called only when it lies
//! inside `m × n`; a masked block touches only its unmasked lanes).

#![allow(unused_unsafe)]

use super::MatRef;

/// Terms of the sum per pass over C (see `matmul`): a 16- or 32-column panel of B is then 4 or
/// 8 KiB, which with a block of A stays in a 32 KiB L1. Measured on the GLMM shapes (AMD EPYC,
/// AVX2; `cargo bench -p kernels`): 64 beat 32, 128, 256 and no blocking (by 3–10 %).
const KC: usize = 64;

/// The shared body: expects `LANES`, `MR`, `V`, `Mask`, `zero`, `load`, `store`, `splat`, `fma`,
/// `mask`, `load_masked`, `store_masked` and `FEATURES` in scope (as `#[target_feature]` string).
macro_rules! body {
    ($features:literal) => {
        /// One `R × NV·LANES` block of C; `c`, `a`, `b` point at its first row / column.
        #[target_feature(enable = $features)]
        #[inline]
        #[allow(clippy::too_many_arguments)]
        unsafe fn block<const R: usize, const NV: usize>(
            c: *mut f32,
            ldc: usize,
            a: *const f32,
            a_rs: usize,
            a_cs: usize,
            b: *const f32,
            ldb: usize,
            k: usize,
            accumulate: bool,
        ) {
            unsafe {
                let mut acc = [[zero(); NV]; R];
                if accumulate {
                    for (r, row) in acc.iter_mut().enumerate() {
                        for (v, x) in row.iter_mut().enumerate() {
                            *x = load(c.wrapping_add(r * ldc + v * LANES));
                        }
                    }
                }
                for p in 0..k {
                    let bp = b.wrapping_add(p * ldb);
                    let mut bv = [zero(); NV];
                    for (v, x) in bv.iter_mut().enumerate() {
                        *x = load(bp.wrapping_add(v * LANES));
                    }
                    let ap = a.wrapping_add(p * a_cs);
                    for (r, row) in acc.iter_mut().enumerate() {
                        let x = splat(ap.wrapping_add(r * a_rs).read());
                        for (v, y) in row.iter_mut().enumerate() {
                            *y = fma(x, bv[v], *y);
                        }
                    }
                }
                for (r, row) in acc.iter().enumerate() {
                    for (v, x) in row.iter().enumerate() {
                        store(c.wrapping_add(r * ldc + v * LANES), *x);
                    }
                }
            }
        }

        /// One `R × (lanes set in m)` block of C, the columns after the full registers.
        #[target_feature(enable = $features)]
        #[inline]
        #[allow(clippy::too_many_arguments)]
        unsafe fn block_masked<const R: usize>(
            c: *mut f32,
            ldc: usize,
            a: *const f32,
            a_rs: usize,
            a_cs: usize,
            b: *const f32,
            ldb: usize,
            k: usize,
            accumulate: bool,
            m: Mask,
        ) {
            unsafe {
                let mut acc = [zero(); R];
                if accumulate {
                    for (r, x) in acc.iter_mut().enumerate() {
                        *x = load_masked(c.wrapping_add(r * ldc), m);
                    }
                }
                for p in 0..k {
                    let bv = load_masked(b.wrapping_add(p * ldb), m);
                    let ap = a.wrapping_add(p * a_cs);
                    for (r, y) in acc.iter_mut().enumerate() {
                        *y = fma(splat(ap.wrapping_add(r * a_rs).read()), bv, *y);
                    }
                }
                for (r, x) in acc.iter().enumerate() {
                    store_masked(c.wrapping_add(r * ldc), m, *x);
                }
            }
        }

        /// Every row of the column block starting at `j`: `NV` full registers, or one masked
        /// register when `mask_rem > 0` (`NV` is then ignored).
        #[target_feature(enable = $features)]
        #[inline]
        #[allow(clippy::too_many_arguments)]
        unsafe fn columns<const NV: usize>(
            c: *mut f32,
            ldc: usize,
            a: MatRef<'_>,
            b: *const f32,
            ldb: usize,
            m: usize,
            k: usize,
            j: usize,
            accumulate: bool,
            mask_rem: usize,
        ) {
            unsafe {
                let ap = a.data.as_ptr();
                let one = |i: usize, r: usize| {
                    let cp = c.wrapping_add(i * ldc + j);
                    let ai = ap.wrapping_add(i * a.rs);
                    let bj = b.wrapping_add(j);
                    if mask_rem > 0 {
                        let mk = mask(mask_rem);
                        match r {
                            MR => block_masked::<MR>(
                                cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate, mk,
                            ),
                            4 => block_masked::<4>(
                                cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate, mk,
                            ),
                            2 => block_masked::<2>(
                                cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate, mk,
                            ),
                            _ => block_masked::<1>(
                                cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate, mk,
                            ),
                        }
                    } else {
                        match r {
                            MR => block::<MR, NV>(cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate),
                            4 => block::<4, NV>(cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate),
                            2 => block::<2, NV>(cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate),
                            _ => block::<1, NV>(cp, ldc, ai, a.rs, a.cs, bj, ldb, k, accumulate),
                        }
                    }
                };
                let mut i = 0;
                while i + MR <= m {
                    one(i, MR);
                    i += MR;
                }
                // The rows left (< MR ≤ 8) as blocks of 4, 2 and 1.
                for r in [4, 2, 1] {
                    if i + r <= m {
                        one(i, r);
                        i += r;
                    }
                }
                debug_assert_eq!(i, m);
            }
        }

        /// `C (+)= A · B` with `B` row-major (`ldb` apart); see the module's safety section.
        #[target_feature(enable = $features)]
        #[allow(clippy::too_many_arguments)]
        pub(in crate::matmul) unsafe fn matmul(
            c: &mut [f32],
            ldc: usize,
            a: MatRef<'_>,
            b: &[f32],
            ldb: usize,
            m: usize,
            k: usize,
            n: usize,
            accumulate: bool,
        ) {
            // Blocks of KC terms of the sum: each term still enters its element's chain in order
            // (the f32 accumulator is stored to C and loaded back between blocks, which rounds
            // nothing), and a block's panel of B stays in L1 while the rows of A pass over it.
            let mut p0 = 0;
            loop {
                let kc = KC.min(k - p0);
                let a_blk = MatRef {
                    data: a.data.get(p0 * a.cs..).unwrap_or(&[]),
                    ..a
                };
                let b_blk = b.get(p0 * ldb..).unwrap_or(&[]);
                unsafe { matmul_block(c, ldc, a_blk, b_blk, ldb, m, kc, n, accumulate || p0 > 0) };
                p0 += kc;
                if p0 >= k {
                    break;
                }
            }
        }

        /// `matmul.rs` for `k ≤ KC` terms.
        #[target_feature(enable = $features)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn matmul_block(
            c: &mut [f32],
            ldc: usize,
            a: MatRef<'_>,
            b: &[f32],
            ldb: usize,
            m: usize,
            k: usize,
            n: usize,
            accumulate: bool,
        ) {
            unsafe {
                let cp = c.as_mut_ptr();
                let bp = b.as_ptr();
                let mut j = 0;
                // Few rows give few accumulators per block: make the blocks wider so enough
                // independent FMA chains hide the FMA latency (the order per element is the
                // same in every block).
                if m == 1 {
                    while j + 8 * LANES <= n {
                        columns::<8>(cp, ldc, a, bp, ldb, m, k, j, accumulate, 0);
                        j += 8 * LANES;
                    }
                }
                if m < 4 {
                    while j + 4 * LANES <= n {
                        columns::<4>(cp, ldc, a, bp, ldb, m, k, j, accumulate, 0);
                        j += 4 * LANES;
                    }
                }
                while j + 2 * LANES <= n {
                    columns::<2>(cp, ldc, a, bp, ldb, m, k, j, accumulate, 0);
                    j += 2 * LANES;
                }
                if j + LANES <= n {
                    columns::<1>(cp, ldc, a, bp, ldb, m, k, j, accumulate, 0);
                    j += LANES;
                }
                if j < n {
                    columns::<1>(cp, ldc, a, bp, ldb, m, k, j, accumulate, n - j);
                }
            }
        }
    };
}

pub(super) mod avx2 {
    use super::{KC, MatRef};
    use std::arch::x86_64::*;

    const LANES: usize = 8;
    /// Rows per block: 6 × 2 accumulators + 2 loads of B + 1 broadcast fit 16 ymm registers.
    const MR: usize = 6;
    type Mask = __m256i;

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn zero() -> __m256 {
        _mm256_setzero_ps()
    }
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load(p: *const f32) -> __m256 {
        unsafe { _mm256_loadu_ps(p) }
    }
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn store(p: *mut f32, v: __m256) {
        unsafe { _mm256_storeu_ps(p, v) }
    }
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn splat(x: f32) -> __m256 {
        _mm256_set1_ps(x)
    }
    /// `a · b + c`, one rounding.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn fma(a: __m256, b: __m256, c: __m256) -> __m256 {
        _mm256_fmadd_ps(a, b, c)
    }
    /// Lanes `0..rem` set (`0 < rem < 8`).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn mask(rem: usize) -> Mask {
        _mm256_cmpgt_epi32(
            _mm256_set1_epi32(rem as i32),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        )
    }
    /// Masked-off lanes read as 0 and are not accessed (no fault).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load_masked(p: *const f32, m: Mask) -> __m256 {
        unsafe { _mm256_maskload_ps(p, m) }
    }
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn store_masked(p: *mut f32, m: Mask, v: __m256) {
        unsafe { _mm256_maskstore_ps(p, m, v) }
    }

    body!("avx2,fma");
}

pub(super) mod avx512 {
    use super::{KC, MatRef};
    use std::arch::x86_64::*;

    const LANES: usize = 16;
    /// Rows per block: 8 × 2 accumulators + 2 loads of B + 1 broadcast, of 32 zmm registers.
    const MR: usize = 8;
    type Mask = __mmask16;

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn zero() -> __m512 {
        _mm512_setzero_ps()
    }
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn load(p: *const f32) -> __m512 {
        unsafe { _mm512_loadu_ps(p) }
    }
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn store(p: *mut f32, v: __m512) {
        unsafe { _mm512_storeu_ps(p, v) }
    }
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn splat(x: f32) -> __m512 {
        _mm512_set1_ps(x)
    }
    /// `a · b + c`, one rounding.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn fma(a: __m512, b: __m512, c: __m512) -> __m512 {
        _mm512_fmadd_ps(a, b, c)
    }
    /// Lanes `0..rem` set (`0 < rem < 16`).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn mask(rem: usize) -> Mask {
        ((1u32 << rem) - 1) as Mask
    }
    /// Masked-off lanes read as 0 and are not accessed (no fault).
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn load_masked(p: *const f32, m: Mask) -> __m512 {
        unsafe { _mm512_maskz_loadu_ps(m, p) }
    }
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn store_masked(p: *mut f32, m: Mask, v: __m512) {
        unsafe { _mm512_mask_storeu_ps(p, m, v) }
    }

    body!("avx512f");
}

/// The transpose of a row-major matrix, copied row-major: `out[p * n + j] = b[j * cs + p]` for
/// `p < k`, `j < n` (the packing of `B = Wᵀ` before a product). It only moves numbers, so it
/// cannot change a result; it is here because the plain copy costs a forward pass ~30 %.
///
/// # Safety
/// The CPU has AVX2; `b.len() ≥ (n - 1) · cs + k` (when `n, k > 0`) and `out.len() ≥ k · n`.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn pack_transposed_avx2(
    out: &mut [f32],
    b: &[f32],
    cs: usize,
    k: usize,
    n: usize,
) {
    use std::arch::x86_64::*;
    let (bp, op) = (b.as_ptr(), out.as_mut_ptr());
    let (k8, n8) = (k / 8 * 8, n / 8 * 8);
    unsafe {
        let mut j0 = 0;
        while j0 < n8 {
            let mut p0 = 0;
            while p0 < k8 {
                // Rows j0..j0+8 of the source, columns p0..p0+8 (in bounds: j0 + 7 < n, p0 + 7 < k).
                let r = |jj: usize| _mm256_loadu_ps(bp.wrapping_add((j0 + jj) * cs + p0));
                let (r0, r1, r2, r3, r4, r5, r6, r7) =
                    (r(0), r(1), r(2), r(3), r(4), r(5), r(6), r(7));
                let t0 = _mm256_unpacklo_ps(r0, r1);
                let t1 = _mm256_unpackhi_ps(r0, r1);
                let t2 = _mm256_unpacklo_ps(r2, r3);
                let t3 = _mm256_unpackhi_ps(r2, r3);
                let t4 = _mm256_unpacklo_ps(r4, r5);
                let t5 = _mm256_unpackhi_ps(r4, r5);
                let t6 = _mm256_unpacklo_ps(r6, r7);
                let t7 = _mm256_unpackhi_ps(r6, r7);
                let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
                let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
                let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
                let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
                let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
                let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
                let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
                let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
                let cols = [
                    _mm256_permute2f128_ps::<0x20>(u0, u4),
                    _mm256_permute2f128_ps::<0x20>(u1, u5),
                    _mm256_permute2f128_ps::<0x20>(u2, u6),
                    _mm256_permute2f128_ps::<0x20>(u3, u7),
                    _mm256_permute2f128_ps::<0x31>(u0, u4),
                    _mm256_permute2f128_ps::<0x31>(u1, u5),
                    _mm256_permute2f128_ps::<0x31>(u2, u6),
                    _mm256_permute2f128_ps::<0x31>(u3, u7),
                ];
                for (pp, v) in cols.iter().enumerate() {
                    _mm256_storeu_ps(op.wrapping_add((p0 + pp) * n + j0), *v);
                }
                p0 += 8;
            }
            for p in k8..k {
                for jj in 0..8 {
                    *op.wrapping_add(p * n + j0 + jj) = *bp.wrapping_add((j0 + jj) * cs + p);
                }
            }
            j0 += 8;
        }
        for j in n8..n {
            for p in 0..k {
                *op.wrapping_add(p * n + j) = *bp.wrapping_add(j * cs + p);
            }
        }
    }
}
