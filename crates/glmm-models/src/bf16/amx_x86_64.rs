//! The Intel AMX kernel (`TDPBF16PS` tiles, inline assembly) and its run-time detection
//! (x86-64 Linux with the `amx` feature; `amx_dummy.rs` otherwise).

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
    let avx512_bf16 = is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512bf16");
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
