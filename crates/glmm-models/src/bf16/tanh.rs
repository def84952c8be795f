//! A libm-free, vectorizable tanh for the bf16 policy's decoder output.

/// tanh without a libm call, used for the decoder output of the bf16 path: |error| ≤ 2e-7
/// absolute and ≤ 5e-7 relative vs f64 tanh (measured 8.9e-8 / 1.5e-7, `fast_tanh_is_accurate`). Odd Taylor series to x⁹
/// for |x| < 0.25, else (1 − e)/(1 + e) with e = exp(−2|x|) (Cephes' expf polynomial, |x| clamped to
/// 9 where tanh rounds to ±1); NaN stays NaN. Branch-free, so [`tanh_in_place`] vectorizes it
/// without changing a bit.
#[inline(always)]
pub(crate) fn fast_tanh(x: f32) -> f32 {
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
pub(crate) fn tanh_in_place(x: &mut [f32]) {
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
