//! f32 ↔ bf16 conversion (round to nearest, ties to even).

/// Rounds an f32 to bf16 (round to nearest, ties to even; NaN stays a quiet NaN).
#[inline]
pub(crate) fn f32_to_bf16(x: f32) -> u16 {
    let b = x.to_bits();
    if x.is_nan() {
        return ((b >> 16) as u16) | 0x0040;
    }
    (b.wrapping_add(0x7fff + ((b >> 16) & 1)) >> 16) as u16
}

/// The f32 value of a bf16.
#[inline]
pub(crate) fn bf16_to_f32(h: u16) -> f32 {
    f32::from_bits((h as u32) << 16)
}

/// `x` rounded to the nearest bf16, as f32.
#[inline]
pub(crate) fn round_bf16(x: f32) -> f32 {
    bf16_to_f32(f32_to_bf16(x))
}
