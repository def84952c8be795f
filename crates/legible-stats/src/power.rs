//! Power and sample size of the two-sided one-sample (paired) t test, exactly, through the
//! noncentral t distribution (as G*Power's "t tests – means: difference from constant (one
//! sample case)" and statsmodels' `TTestPower`).
//!
//! With n pairs, effect size d = d_z = (mean difference) / (SD of the differences), the t
//! statistic follows a noncentral t with ν = n − 1 degrees of freedom and noncentrality
//! δ = d √n, and the test rejects at level α when |T| > c = t_{1−α/2, ν}:
//! power = P(T > c) + P(T < −c).
//!
//! The noncentral t is evaluated as T = (Z + δ)/S with Z standard normal and S = √(χ²_ν / ν)
//! independent: P(T > t) = E[Φ̄(t S − δ)] and P(T ≤ t) = E[Φ̄(δ − t S)], integrals over the
//! density of S computed by adaptive Gauss–Kronrod (G7/K15) quadrature. Both tails are computed
//! directly (no 1 − cdf), so a power near 1 or a tiny tail keeps its digits. Against scipy's
//! `stats.nct` the tails agree to ~1e-15 and the power to ~1e-14 for n ≤ 1 000; at n = 60 000
//! the critical value from [`student_t_ppf`] (≈ 5e-11 relative at ν ≈ 10⁵) limits it to ~1e-11.

use super::special::normal_sf;
use crate::confidence::student_t_ppf;
use crate::error::{Error, Result};

/// [`paired_t_sample_size`] searches n ≤ this.
const MAX_N: usize = 100_000;

/// Power of the two-sided one-sample (or paired) t test at level `alpha` with `n` pairs when the
/// true standardised effect is `effect_size` = d_z = mean difference / SD of the differences:
/// P(|T| > t_{1−α/2, n−1}) for T noncentral t with n − 1 degrees of freedom and noncentrality
/// d √n (module docs). The sign of `effect_size` does not matter; 0 gives `alpha`.
///
/// # Errors
/// `n` < 2, `effect_size` not finite, `alpha` outside (0, 1) ([`Error::InvalidValue`]).
///
/// ```
/// // G*Power / statsmodels: d = 0.5, α = 0.05 needs 34 pairs for 80 % power
/// let p = legible_stats::paired_t_power(34, 0.5, 0.05)?;
/// assert!((p - 0.8077775012792738).abs() < 1e-9); // scipy.stats.nct, see the tests
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn paired_t_power(n: usize, effect_size: f64, alpha: f64) -> Result<f64> {
    if n < 2 {
        return Err(Error::InvalidValue {
            field: "n",
            value: n.to_string(),
            reason: "the t test needs at least 2 pairs",
        });
    }
    check_effect_size(effect_size)?;
    check_probability("alpha", alpha)?;
    power(n, effect_size, alpha)
}

/// The smallest n ≥ 2 pairs whose [`paired_t_power`] at `effect_size` and `alpha` reaches
/// `power`: doubling from 2, then bisection (the power grows with n). A target power at or below
/// the power of 2 pairs (e.g. below `alpha`) gives 2.
///
/// # Errors
/// `effect_size` zero or not finite, `alpha` or `power` outside (0, 1)
/// ([`Error::InvalidValue`]); no n ≤ 100 000 reaching `power` ([`Error::SampleSizeTooLarge`],
/// with the power at 100 000).
///
/// ```
/// // G*Power / statsmodels `TTestPower().solve_power(0.5, alpha=0.05, power=0.8)` = 33.37 → 34
/// assert_eq!(legible_stats::paired_t_sample_size(0.5, 0.05, 0.8)?, 34);
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn paired_t_sample_size(effect_size: f64, alpha: f64, power: f64) -> Result<usize> {
    check_effect_size(effect_size)?;
    if effect_size == 0.0 {
        return Err(Error::InvalidValue {
            field: "effect_size",
            value: effect_size.to_string(),
            reason: "a zero effect is rejected with probability alpha whatever n",
        });
    }
    check_probability("alpha", alpha)?;
    check_probability("power", power)?;
    let target = power;
    let power_at = |n| self::power(n, effect_size, alpha);
    // invariant: power_at(lo) < target ≤ power_at(hi)
    let mut lo = 2;
    if power_at(lo)? >= target {
        return Ok(lo);
    }
    let mut hi = 4;
    loop {
        if hi >= MAX_N {
            hi = MAX_N;
            let at_max = power_at(hi)?;
            if at_max < target {
                return Err(Error::SampleSizeTooLarge {
                    effect_size,
                    alpha,
                    power,
                    max_n: MAX_N,
                    power_at_max_n: at_max,
                });
            }
            break;
        }
        if power_at(hi)? >= target {
            break;
        }
        lo = hi;
        hi *= 2;
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if power_at(mid)? >= target {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

fn check_effect_size(d: f64) -> Result<()> {
    if d.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidValue {
            field: "effect_size",
            value: d.to_string(),
            reason: "must be finite",
        })
    }
}

fn check_probability(field: &'static str, p: f64) -> Result<()> {
    if p > 0.0 && p < 1.0 {
        Ok(())
    } else {
        Err(Error::InvalidValue {
            field,
            value: p.to_string(),
            reason: "must lie strictly between 0 and 1",
        })
    }
}

/// The power for checked arguments.
fn power(n: usize, d: f64, alpha: f64) -> Result<f64> {
    let df = (n - 1) as f64;
    // c from the lower quantile: 1 − α/2 would round to 1 for a tiny α
    let c = -student_t_ppf(0.5 * alpha, df)?;
    let nc = d.abs() * (n as f64).sqrt();
    Ok((nct_sf(c, df, nc) + nct_cdf(-c, df, nc)).clamp(0.0, 1.0))
}

/// P(T > t) for T noncentral t with `df` ≥ 1 degrees of freedom and noncentrality `nc`.
fn nct_sf(t: f64, df: f64, nc: f64) -> f64 {
    chi_mean(df, |s| normal_sf(t * s - nc), nc / t)
}

/// P(T ≤ t) for T noncentral t with `df` ≥ 1 degrees of freedom and noncentrality `nc`.
fn nct_cdf(t: f64, df: f64, nc: f64) -> f64 {
    chi_mean(df, |s| normal_sf(nc - t * s), nc / t)
}

/// E[f(S)] for S = √(χ²_df / df), df ≥ 1: ∫ g f / ∫ g over S's bulk, g its density up to a
/// constant factor (1 at the mode, so nothing overflows and no ln Γ enters), both integrals on the
/// same nodes. `split` is where f changes fastest (Φ̄'s midpoint); the interval is cut there.
fn chi_mean(df: f64, f: impl Fn(f64) -> f64, split: f64) -> f64 {
    // mode √((ν − 1)/ν) and the width 1/√(2ν) of the bulk; ±14 widths leave < 1e-22 of the mass
    let mode = ((df - 1.0) / df).sqrt();
    let width = (2.0 * df).sqrt().recip();
    let (a, b) = ((mode - 14.0 * width).max(0.0), mode + 14.0 * width);
    // ln g(s) − ln g(mode) = (ν − 1) ln(s/mode) − ν (s² − mode²)/2, in a form that keeps its
    // digits for large ν (two terms ~ν·|s − mode| cancel to ~ν·(s − mode)²)
    let density = |s: f64| {
        let ln_ratio = if df > 1.0 {
            ((s - mode) / mode).ln_1p()
        } else {
            0.0
        };
        ((df - 1.0) * ln_ratio - 0.5 * df * ((s - mode) * (s + mode))).exp()
    };
    let integrand = |s: f64| {
        let g = density(s);
        [g, g * f(s)]
    };
    // panels of one width, plus a cut at `split`
    let n_panels = ((b - a) / width).ceil().max(1.0) as usize;
    let mut cuts: Vec<f64> = (0..=n_panels)
        .map(|i| a + (b - a) * i as f64 / n_panels as f64)
        .collect();
    if split.is_finite() && split > a && split < b {
        let at = cuts.partition_point(|&x| x < split);
        if cuts[at] != split {
            cuts.insert(at, split);
        }
    }
    let [norm, mean] = adaptive_gk15(&integrand, &cuts);
    mean / norm
}

/// Gauss–Kronrod abscissae on [−1, 1] (the non-negative half; QUADPACK's `qk15`): the Kronrod
/// nodes, of which those with odd index are the 7-point Gauss nodes; the last is 0.
const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
/// Weights of the 15-point Kronrod rule at [`XGK`].
const WGK: [f64; 8] = [
    0.022_935_322_010_529_225,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_18,
    0.140_653_259_715_525_92,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_83,
];
/// Weights of the 7-point Gauss rule at `XGK[1]`, `XGK[3]`, `XGK[5]`, `XGK[7]`.
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// K15 and |K15 − G7| of both components of `f` on [a, b].
fn gk15(f: &impl Fn(f64) -> [f64; 2], a: f64, b: f64) -> ([f64; 2], [f64; 2]) {
    let (c, h) = (0.5 * (a + b), 0.5 * (b - a));
    let fc = f(c);
    let mut k = [WGK[7] * fc[0], WGK[7] * fc[1]];
    let mut g = [WG[3] * fc[0], WG[3] * fc[1]];
    for j in 0..7 {
        let (lo, hi) = (f(c - h * XGK[j]), f(c + h * XGK[j]));
        for m in 0..2 {
            let s = lo[m] + hi[m];
            k[m] += WGK[j] * s;
            if j % 2 == 1 {
                g[m] += WG[j / 2] * s;
            }
        }
    }
    (
        [k[0] * h, k[1] * h],
        [((k[0] - g[0]) * h).abs(), ((k[1] - g[1]) * h).abs()],
    )
}

/// ∫ f over [cuts[0], cuts[last]], each of the panels between cuts refined by bisection, depth
/// first and left to right (a fixed order: the same bits every time), until both components'
/// |K15 − G7| is below 1e-13 of the first component's total, shared out by panel width, or at
/// rounding level (50 ε of the panel's integral, QUADPACK's floor). At most 2 000 further
/// panels, then the estimates stand.
fn adaptive_gk15(f: &impl Fn(f64) -> [f64; 2], cuts: &[f64]) -> [f64; 2] {
    const REL_TOL: f64 = 1e-13;
    const ROUNDING: f64 = 50.0 * f64::EPSILON;
    const MAX_SPLITS: usize = 2000;
    let panels: Vec<_> = cuts
        .windows(2)
        .map(|w| (w[0], w[1], gk15(f, w[0], w[1])))
        .collect();
    let total: f64 = panels.iter().map(|(_, _, (k, _))| k[0]).sum();
    let span = cuts[cuts.len() - 1] - cuts[0];
    let tol_per_width = REL_TOL * total.abs() / span;
    let mut sum = [0.0; 2];
    let mut splits = 0;
    for (a, b, est) in panels {
        let mut stack = vec![(a, b, est)];
        while let Some((a, b, (k, err))) = stack.pop() {
            let tol = tol_per_width * (b - a);
            let settled = (0..2).all(|m| err[m] <= tol || err[m] <= ROUNDING * k[m].abs());
            if settled || splits >= MAX_SPLITS {
                sum[0] += k[0];
                sum[1] += k[1];
                continue;
            }
            splits += 1;
            let mid = 0.5 * (a + b);
            // right half first on the stack so the left one is summed first
            stack.push((mid, b, gk15(f, mid, b)));
            stack.push((a, mid, gk15(f, a, mid)));
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// reference: scipy 1.17.1 (numpy 2.4.6),
    ///
    /// ```python
    /// from scipy import stats
    /// for t, df, nc in [(2.0, 9, 1.5), (-1.0, 4, 0.5), (0.5, 1, -1.0), (3.0, 30, 3.0), (50.0, 999, 47.4),
    ///                   (1.96, 100000, 2.8), (-2.5, 12, -3.0), (0.0, 7, 1.2), (10.0, 2, 8.0), (2.0, 999, 63.2)]:
    ///     print(t, df, nc, repr(float(stats.nct.cdf(t, df, nc))), repr(float(stats.nct.sf(t, df, nc))))
    /// ```
    #[test]
    fn noncentral_t_matches_scipy_nct() {
        let cases = [
            (2.0, 9.0, 1.5, 0.6558759139985497, 0.34412408600145034),
            (-1.0, 4.0, 0.5, 0.08614956903656282, 0.9138504309634372),
            (0.5, 1.0, -1.0, 0.9103675991354028, 0.0896324008645972),
            (3.0, 30.0, 3.0, 0.49032743823233965, 0.5096725617676603),
            (50.0, 999.0, 47.4, 0.9579795066954391, 0.042020493304560966),
            (1.96, 100000.0, 2.8, 0.20045508118548935, 0.7995449188145106),
            (-2.5, 12.0, -3.0, 0.6896266998178744, 0.31037330018212567),
            (0.0, 7.0, 1.2, 0.11506967022170833, 0.8849303297782917),
            (10.0, 2.0, 8.0, 0.528690389220401, 0.471309610779599),
            (2.0, 999.0, 63.2, 0.0, 1.0),
        ];
        for (t, df, nc, cdf, sf) in cases {
            let (c, s) = (nct_cdf(t, df, nc), nct_sf(t, df, nc));
            assert_abs_diff_eq!(c, cdf, epsilon = 1e-12);
            assert_abs_diff_eq!(s, sf, epsilon = 1e-12);
            assert_abs_diff_eq!(c + s, 1.0, epsilon = 1e-13);
        }
    }

    /// reference: scipy 1.17.1 (numpy 2.4.6) and statsmodels 0.15.0, which agree to ~1e-16:
    ///
    /// ```python
    /// import numpy as np
    /// from scipy import stats
    /// from statsmodels.stats.power import TTestPower
    /// def power(n, d, alpha):
    ///     df, nc = n - 1, d * np.sqrt(n)
    ///     crit = stats.t.isf(alpha / 2, df)
    ///     return stats.nct.sf(crit, df, nc) + stats.nct.cdf(-crit, df, nc)
    /// for n, d, a in cases:
    ///     print(n, d, a, repr(float(power(n, d, a))), repr(float(TTestPower().power(d, n, a))))
    /// ```
    #[test]
    fn power_matches_scipy_nct_and_statsmodels() {
        let cases = [
            (34, 0.5, 0.05, 0.8077775012792738), // G*Power: n = 34 for d = 0.5, 80 %
            (33, 0.5, 0.05, 0.7953658414875039),
            (10, 0.8, 0.05, 0.6162327634744058),
            (20, 0.3, 0.01, 0.08898120601027103),
            (5, 1.2, 0.05, 0.5302212511402787),
            (2, 2.0, 0.05, 0.17570741109776006),
            (50, 0.2, 0.1, 0.4024050748806838),
            (100, 0.35, 0.001, 0.5453515857418676),
            (200, -0.25, 0.05, 0.9404374720438807),
            (1000, 0.1, 0.05, 0.8847890988907138),
            (15, 0.0, 0.05, 0.04999999999999998),
            (3, 5.0, 0.2, 0.9999989032327309),
            (12, 1.5, 1e-6, 0.024573693435345798),
            (9, 0.9, 0.05, 0.6586652472971702),
            (60000, 0.01, 0.05, 0.6877565455457142),
            (400, 0.4, 0.05, 0.9999999991315781),
        ];
        for (n, d, alpha, want) in cases {
            let got = paired_t_power(n, d, alpha).unwrap();
            assert_abs_diff_eq!(got, want, epsilon = 1e-10);
        }
    }

    /// reference: scipy 1.17.1 (the smallest n by brute force over `power` above) and
    /// statsmodels 0.15.0 `TTestPower().solve_power(d, alpha=a, power=p)` (continuous n):
    ///
    /// ```python
    /// def smallest_n(d, alpha, target):
    ///     n = 2
    ///     while power(n, d, alpha) < target:
    ///         n += 1
    ///     return n
    /// ```
    #[test]
    fn sample_size_matches_brute_force_and_statsmodels() {
        // (d, α, power, n, power(n − 1), power(n)); statsmodels' solve_power in the comment
        let cases = [
            (0.5, 0.05, 0.8, 34, 0.7953658414875039, 0.8077775012792738), // 33.367
            (0.8, 0.05, 0.9, 19, 0.8919738009214688, 0.9092070366754808), // 18.446
            (0.2, 0.05, 0.8, 199, 0.7996983729002213, 0.8016910240370655), // 198.151
            (1.0, 0.01, 0.95, 22, 0.946874800793017, 0.9584173260962993), // 21.250
            (-0.35, 0.05, 0.8, 67, 0.7998847643027484, 0.8059297348335932), // 66.019
            (2.5, 0.05, 0.8, 4, 0.6191523278334763, 0.8986059384676107),  // 3.533
            (
                0.3,
                0.001,
                0.95,
                277,
                0.9499393836384676,
                0.9508728187287203,
            ), // 276.064
            (
                0.05,
                0.05,
                0.8,
                3142,
                0.7999418500794451,
                0.8000667584554337,
            ), // 3141.465
        ];
        for (d, alpha, target, n, below, at) in cases {
            assert_eq!(
                paired_t_sample_size(d, alpha, target).unwrap(),
                n,
                "{d} {alpha} {target}"
            );
            assert_abs_diff_eq!(
                paired_t_power(n - 1, d, alpha).unwrap(),
                below,
                epsilon = 1e-10
            );
            assert_abs_diff_eq!(paired_t_power(n, d, alpha).unwrap(), at, epsilon = 1e-10);
        }
        // a target the smallest design already reaches
        assert_eq!(paired_t_sample_size(0.5, 0.05, 0.01).unwrap(), 2);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        for n in [0, 1] {
            assert!(matches!(
                paired_t_power(n, 0.5, 0.05),
                Err(Error::InvalidValue { field: "n", .. })
            ));
        }
        for d in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                paired_t_power(10, d, 0.05),
                Err(Error::InvalidValue {
                    field: "effect_size",
                    ..
                })
            ));
            assert!(matches!(
                paired_t_sample_size(d, 0.05, 0.8),
                Err(Error::InvalidValue {
                    field: "effect_size",
                    ..
                })
            ));
        }
        assert!(matches!(
            paired_t_sample_size(0.0, 0.05, 0.8),
            Err(Error::InvalidValue {
                field: "effect_size",
                ..
            })
        ));
        for a in [0.0, 1.0, -0.1, 1.5, f64::NAN] {
            assert!(matches!(
                paired_t_power(10, 0.5, a),
                Err(Error::InvalidValue { field: "alpha", .. })
            ));
            assert!(matches!(
                paired_t_sample_size(0.5, a, 0.8),
                Err(Error::InvalidValue { field: "alpha", .. })
            ));
            assert!(matches!(
                paired_t_sample_size(0.5, 0.05, a),
                Err(Error::InvalidValue { field: "power", .. })
            ));
        }
        // d = 0.005 needs ≈ 314 000 pairs for 80 %
        assert!(matches!(
            paired_t_sample_size(0.005, 0.05, 0.8),
            Err(Error::SampleSizeTooLarge { max_n: 100_000, power_at_max_n, .. })
                if power_at_max_n > 0.05 && power_at_max_n < 0.8
        ));
    }
}
