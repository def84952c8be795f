//! Subnormal floats in training, and how the crate keeps them out in software.
//!
//! Arithmetic that reads or produces a subnormal f32 (0 < |x| < `f32::MIN_POSITIVE` ≈ 1.18e-38)
//! takes a microcode assist on x86-64: on this project's machine a vector multiply with a
//! subnormal operand or result costs ≈ 4.7 ns per element against 0.06 ns (≈ 80×); an underflow
//! straight to zero, or a tiny product added to a normal accumulator, costs nothing extra. The
//! usual cure, the FPU's flush-to-zero / denormals-are-zero modes (MXCSR FTZ + DAZ, PyTorch's
//! `set_flush_denormal`), means writing a control register that Rust's floating-point semantics
//! assume untouched — undefined behaviour — so this crate instead keeps subnormals from being
//! computed at all, where they arise. Measured late in the two-block study's training (default
//! profile and paper settings), they arise in four places:
//!
//! 1. **Adam's first moments of dead units.** A parameter of a dead ReLU unit has gradient
//!    exactly 0; its first moment decays by β₁ = 0.9 per step into the subnormal range and stays
//!    there (0.9 · k · 2⁻¹⁴⁹ rounds back to k · 2⁻¹⁴⁹ for k ≤ 4), about 120 000 of 548 000
//!    moments after 3000 default-profile VAE steps.
//! 2. **The second-moment term (1 − β₂) g²** of gradients below ≈ 3.4e-18 (e.g. those of a far
//!    mixture component) is subnormal at every step.
//! 3. **The VAE prior head's KL gradient.** A mixture component far from the sampled z has a
//!    responsibility γ = exp(log γ) below 1e-38; with `kl_weight` 1e-3 even moderate ones give
//!    gradient entries of 1e-36 and less, whose products then accumulate in the subnormal range
//!    inside the backward gemm (≈ 1500 subnormal entries of 29 000 per step).
//! 4. **The classifier's softmax.** Once it is confident, the wrong goal's probability (and so
//!    its logit gradient) is far below 1e-38.
//!
//! Remedies, each a handful of compare-and-select instructions per element:
//!
//! * Adam (`adam.rs`, on with [`crate::TrainConfig::flush_denormals`]) emulates FTZ + DAZ
//!   exactly: the gradient and parameters are read through [`flush_subnormal`], every
//!   multiplication whose result would be subnormal gets a zero operand instead (the bound is
//!   precomputed from its constant factor, so the subnormal is never formed), and sums, the
//!   quotient and the stored values are flushed. The parameters are bit for bit those an FPU in
//!   FTZ + DAZ mode computes; the moments too, except that moments below ≈ 1.3e-38 are stored
//!   as 0 (FTZ zeroes their product with β at the next update anyway). Measured cost: ≈ 10 %
//!   more time in the Adam kernel, ≈ 1 % of a VAE step.
//! * The hand-written VAE and classifier gradients treat probabilities and responsibilities
//!   below [`TINY`] = 2⁻¹⁰⁰ ≈ 7.9e-31 as 0 ([`exp_or_zero`]) and zero gradient entries of the
//!   prior head and the logits below [`TINY`] ([`flush_below`]); with activations and weights
//!   above 2⁻²⁶ ≈ 1.5e-8 no product of the backward gemm is then subnormal. In a sum with the
//!   term exp(0) = 1 of the log-sum-exp, a value below 2⁻¹⁰⁰ changes nothing (ulp(1) = 2⁻²³),
//!   so the losses are bit-identical; a dropped gradient entry would move its weight by at most
//!   `lr` · 2⁻¹⁰⁰ / `eps` per step, below any weight's half-ulp for |w| > 1e-13.

/// Values whose magnitude is below this, 2⁻¹⁰⁰ ≈ 7.9e-31, are treated as 0 in the hand-written
/// gradients (probabilities, responsibilities and their gradient entries).
pub(crate) const TINY: f32 = 7.888_609e-31;

/// ln([`TINY`]) = −100 ln 2: [`exp_or_zero`] returns 0 below it.
pub(crate) const LN_TINY: f32 = -69.314_72;

const ABS: u32 = 0x7fff_ffff;
const SIGN: u32 = 0x8000_0000;

/// `x`, or a zero of `x`'s sign if `x` is subnormal: what an FPU in flush-to-zero mode makes of a
/// subnormal result, in software. It works on the bits with integer operations (zero exponent
/// field ⇔ zero or subnormal), so a subnormal input costs no assist, and it vectorises; NaN,
/// ±∞, ±0 and normal numbers pass unchanged, bit for bit.
#[inline(always)]
pub(crate) fn flush_subnormal(x: f32) -> f32 {
    flush_below(x, f32::MIN_POSITIVE)
}

/// `x`, or a zero of `x`'s sign if `|x| < threshold` (`threshold` ≥ 0; NaN passes unchanged).
/// Integer operations on the bits, like [`flush_subnormal`] (which is `flush_below(x,
/// f32::MIN_POSITIVE)`).
#[inline(always)]
pub(crate) fn flush_below(x: f32, threshold: f32) -> f32 {
    let b = x.to_bits();
    f32::from_bits(if b & ABS < threshold.to_bits() {
        b & SIGN
    } else {
        b
    })
}

/// `exp(x)`, or 0 when `x < LN_TINY` (the result would be below about [`TINY`]), without
/// computing the tiny or subnormal power.
#[inline(always)]
pub(crate) fn exp_or_zero(x: f32) -> f32 {
    if x < LN_TINY { 0.0 } else { x.exp() }
}

/// The smallest positive `t ≥ f32::MIN_POSITIVE` with `f(t) ≥ f32::MIN_POSITIVE`, for `f`
/// non-decreasing on the positive floats, searched from `guess` (which should be within a few
/// ulps). `f32::INFINITY` if there is none.
pub(crate) fn min_normal_input(f: impl Fn(f32) -> f32, guess: f32) -> f32 {
    let min = f32::MIN_POSITIVE;
    let mut t = if guess.is_finite() {
        guess.max(min)
    } else {
        f32::MAX
    };
    let mut steps = 0;
    while f(t) < min {
        if t == f32::MAX || steps > 64 {
            return f32::INFINITY;
        }
        t = t.next_up();
        steps += 1;
    }
    while t > min && f(t.next_down()) >= min && steps < 128 {
        t = t.next_down();
        steps += 1;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flush_subnormal_zeroes_exactly_the_subnormals() {
        let dmin = f32::from_bits(1);
        let below = f32::MIN_POSITIVE.next_down(); // the largest subnormal
        for x in [dmin, below, 5.0 * dmin, -dmin, -below] {
            assert!(x.is_subnormal());
            let y = flush_subnormal(x);
            assert_eq!(y, 0.0);
            assert_eq!(y.is_sign_negative(), x.is_sign_negative(), "{x:e}");
        }
        let nan = f32::from_bits(0x7fc0_1234);
        for x in [
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
            0.0,
            -0.0,
            1.0,
            f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
            nan,
        ] {
            assert_eq!(flush_subnormal(x).to_bits(), x.to_bits(), "{x:e}");
        }
    }

    #[test]
    fn tiny_constants_are_two_to_the_minus_100() {
        assert_eq!(TINY, 2f32.powi(-100));
        assert_eq!(TINY.to_bits(), (127 - 100) << 23);
        approx::assert_relative_eq!(
            LN_TINY as f64,
            -100.0 * std::f64::consts::LN_2,
            max_relative = 1e-7
        );
        assert_eq!(exp_or_zero(LN_TINY.next_down()), 0.0);
        assert!((exp_or_zero(LN_TINY) / TINY - 1.0).abs() < 1e-5);
        assert_eq!(exp_or_zero(0.0), 1.0);
        assert_eq!(
            flush_below(-TINY.next_down(), TINY).to_bits(),
            (-0.0f32).to_bits()
        );
        assert_eq!(flush_below(TINY, TINY), TINY);
        assert!(flush_below(f32::NAN, TINY).is_nan());
    }

    #[test]
    fn min_normal_input_is_the_ftz_boundary() {
        for c in [0.1f32, 0.9, 0.001, 0.999, 1e-4, 3.7e-3, 1.0, 2.5] {
            let mul = |t: f32| c * t;
            let t = min_normal_input(mul, f32::MIN_POSITIVE / c);
            assert!(mul(t) >= f32::MIN_POSITIVE, "c {c}");
            if t > f32::MIN_POSITIVE {
                assert!(mul(t.next_down()) < f32::MIN_POSITIVE, "c {c}");
            }
            let sq = |t: f32| c * t * t;
            let t = min_normal_input(sq, (f32::MIN_POSITIVE / c).sqrt());
            assert!(sq(t) >= f32::MIN_POSITIVE && sq(t.next_down()) < f32::MIN_POSITIVE);
        }
    }

    proptest::proptest! {
        #[test]
        fn flush_subnormal_is_identity_except_on_subnormals(bits in proptest::prelude::any::<u32>()) {
            let x = f32::from_bits(bits);
            let y = flush_subnormal(x);
            if x.is_subnormal() {
                proptest::prop_assert_eq!(y.to_bits(), bits & SIGN);
            } else {
                proptest::prop_assert_eq!(y.to_bits(), bits);
            }
        }

        #[test]
        fn flush_below_is_identity_at_or_above_the_threshold(
            bits in proptest::prelude::any::<u32>(),
            t in 0f32..1e-20,
        ) {
            let x = f32::from_bits(bits);
            let y = flush_below(x, t);
            if x.abs() < t {
                proptest::prop_assert_eq!(y.to_bits(), bits & SIGN);
            } else {
                proptest::prop_assert_eq!(y.to_bits(), bits);
            }
        }
    }
}
