//! Student-t quantiles and the t confidence interval of a mean (scipy's `stats.t.ppf` and
//! `stats.t.interval(level, n - 1, loc=mean, scale=sem)`), for tables of mean ± 95 % CI over seeds.

use serde::{Deserialize, Serialize};

use super::special::{ln_gamma, student_t_sf};
use crate::error::{Error, Result, check_finite};

/// Quantile (inverse CDF) of Student's t distribution with `df` > 0 degrees of freedom at
/// probability `p` ∈ (0, 1): the t with P(T ≤ t) = p (scipy's `stats.t.ppf(p, df)`).
///
/// Bisection on the upper tail [`student_t_sf`] (which keeps its digits far out), polished by
/// Newton steps on the density; accurate to a few ulps of t.
///
/// # Errors
/// `p` outside (0, 1) or not finite (`InvalidValue { field: "p" }`), `df` ≤ 0 or not finite
/// (`InvalidValue { field: "df" }`).
pub fn student_t_ppf(p: f64, df: f64) -> Result<f64> {
    if !(p > 0.0 && p < 1.0) {
        return Err(Error::InvalidValue {
            field: "p",
            value: p.to_string(),
            reason: "must lie strictly between 0 and 1",
        });
    }
    if !(df > 0.0 && df.is_finite()) {
        return Err(Error::InvalidValue {
            field: "df",
            value: df.to_string(),
            reason: "must be positive and finite",
        });
    }
    if p == 0.5 {
        return Ok(0.0);
    }
    // Solve sf(t) = q for t > 0, q = the smaller tail; the lower half by symmetry.
    let (q, sign) = if p > 0.5 { (1.0 - p, 1.0) } else { (p, -1.0) };
    let mut hi = 1.0f64;
    // sf falls like t^(−df); 2^1100 overflows, so this loop is bounded for every q ≥ 2^-1074.
    for _ in 0..1100 {
        if student_t_sf(hi, df) < q {
            break;
        }
        hi *= 2.0;
    }
    let mut lo = 0.0f64;
    for _ in 0..1200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if student_t_sf(mid, df) > q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let mut t = 0.5 * (lo + hi);
    // Newton on sf(t) − q = 0 (sf' = −pdf), kept inside the bracket.
    let ln_c =
        ln_gamma(0.5 * (df + 1.0)) - ln_gamma(0.5 * df) - 0.5 * (df * std::f64::consts::PI).ln();
    for _ in 0..3 {
        let pdf = (ln_c - 0.5 * (df + 1.0) * (1.0 + t * t / df).ln()).exp();
        if pdf.is_nan() || pdf <= 0.0 {
            break;
        }
        let next = t + (student_t_sf(t, df) - q) / pdf;
        if next.is_finite() && next > 0.0 {
            t = next;
        }
    }
    Ok(sign * t)
}

/// A mean with its two-sided t confidence interval.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct MeanCi {
    /// Number of values.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (ddof = 1).
    pub std: f64,
    /// Half width of the interval: t_{(1+level)/2, n−1} · std / √n.
    pub half_width: f64,
    /// mean − half_width.
    pub low: f64,
    /// mean + half_width.
    pub high: f64,
    /// The confidence level (0.95 for a 95 % interval).
    pub level: f64,
}

/// Mean of `x` with its `level` (e.g. 0.95) two-sided Student-t confidence interval over n − 1
/// degrees of freedom, as scipy's `stats.t.interval(level, n - 1, loc=mean, scale=stats.sem(x))`.
///
/// # Errors
/// Empty, fewer than 2 or non-finite values; `level` outside (0, 1).
pub fn mean_ci(x: &[f64], level: f64) -> Result<MeanCi> {
    if !(level > 0.0 && level < 1.0) {
        return Err(Error::InvalidValue {
            field: "level",
            value: level.to_string(),
            reason: "must lie strictly between 0 and 1",
        });
    }
    let ms = super::mean_std(x, 1)?;
    let t = student_t_ppf(0.5 * (1.0 + level), (ms.n - 1) as f64)?;
    let half_width = t * ms.std / (ms.n as f64).sqrt();
    check_finite("half_width", &[half_width])?;
    Ok(MeanCi {
        n: ms.n,
        mean: ms.mean,
        std: ms.std,
        half_width,
        low: ms.mean - half_width,
        high: ms.mean + half_width,
        level,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn t_quantiles_match_scipy() {
        // python3 -c "from scipy import stats
        // for p,df in [(0.975,1),(0.975,2),(0.975,4),(0.975,9),(0.975,29),(0.995,3),(0.9,7.5),(0.025,4),(0.5,3),(1-1e-10,5)]:
        //     print(p,df,repr(stats.t.ppf(p,df)))"   (scipy 1.17)
        let cases = [
            (0.975, 1.0, 12.706204736174694),
            (0.975, 2.0, 4.302652729749462),
            (0.975, 4.0, 2.7764451051977934),
            (0.975, 9.0, 2.262157162798205),
            (0.975, 29.0, 2.045229642132703),
            (0.995, 3.0, 5.840909309733355),
            (0.9, 7.5, 1.4052118464159533),
            (0.025, 4.0, -2.7764451051977943),
            (0.5, 3.0, 0.0),
            (1.0 - 1e-10, 5.0, 156.8255901132807),
        ];
        for (p, df, want) in cases {
            let got = student_t_ppf(p, df).unwrap();
            assert_relative_eq!(got, want, max_relative = 1e-12, epsilon = 1e-15);
        }
    }

    #[test]
    fn mean_ci_matches_scipy_interval() {
        // x = np.array([0.31, 0.42, 0.28, 0.51, 0.37])
        // stats.t.interval(0.95, len(x)-1, loc=x.mean(), scale=stats.sem(x))
        // -> (0.26440301155081647, 0.49159698844918354); x.std(ddof=1) = 0.09148770409186144
        let ci = mean_ci(&[0.31, 0.42, 0.28, 0.51, 0.37], 0.95).unwrap();
        assert_eq!(ci.n, 5);
        assert_relative_eq!(ci.mean, 0.378, max_relative = 1e-14);
        assert_relative_eq!(ci.std, 0.09148770409186144, max_relative = 1e-13);
        assert_relative_eq!(ci.half_width, 0.11359698844918353, max_relative = 1e-12);
        assert_relative_eq!(ci.low, 0.26440301155081647, max_relative = 1e-12);
        assert_relative_eq!(ci.high, 0.49159698844918354, max_relative = 1e-12);
        // two values: stats.t.interval(0.95, 1, loc=2.0, scale=stats.sem([1.5, 2.5]))
        // -> (-4.353102368087347, 8.353102368087347)
        let ci = mean_ci(&[1.5, 2.5], 0.95).unwrap();
        assert_relative_eq!(ci.low, -4.353102368087347, max_relative = 1e-12);
        assert_relative_eq!(ci.high, 8.353102368087347, max_relative = 1e-12);
        // constant values: a zero-width interval
        let ci = mean_ci(&[3.0, 3.0, 3.0], 0.95).unwrap();
        assert_eq!((ci.low, ci.high, ci.half_width), (3.0, 3.0, 0.0));
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        for p in [0.0, 1.0, -0.1, f64::NAN] {
            assert!(matches!(
                student_t_ppf(p, 3.0),
                Err(Error::InvalidValue { field: "p", .. })
            ));
        }
        for df in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            assert!(matches!(
                student_t_ppf(0.9, df),
                Err(Error::InvalidValue { field: "df", .. })
            ));
        }
        assert_eq!(
            mean_ci(&[1.0], 0.95),
            Err(Error::TooFew {
                what: "x",
                needed: 2,
                found: 1
            })
        );
        assert_eq!(mean_ci(&[], 0.95), Err(Error::Empty { what: "x" }));
        assert!(matches!(
            mean_ci(&[1.0, 2.0], 1.0),
            Err(Error::InvalidValue { field: "level", .. })
        ));
        assert!(matches!(
            mean_ci(&[1.0, f64::NAN], 0.95),
            Err(Error::NonFinite { index: 1, .. })
        ));
    }
}
