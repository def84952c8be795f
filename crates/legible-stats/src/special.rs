//! Special functions for the tests' p-values: log-gamma, regularised incomplete gamma and beta, the
//! normal and Student-t tails. Implemented here (no dependency); checked against scipy in the tests.

use std::f64::consts::PI;

const LANCZOS_G: f64 = 7.0;
const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// ln Γ(x) for x > 0 (Lanczos, g = 7, ~1e-15 relative).
pub fn ln_gamma(x: f64) -> f64 {
    if x < 0.5 {
        // reflection
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = LANCZOS[0];
    let t = x + LANCZOS_G + 0.5;
    for (i, c) in LANCZOS.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

const EPS: f64 = 1e-16;
const TINY: f64 = 1e-300;
const MAX_ITER: usize = 100_000;

/// Regularised upper incomplete gamma Q(a, x), a > 0, x ≥ 0.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let ln_pre = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        // series for P
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..MAX_ITER {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * EPS {
                break;
            }
        }
        1.0 - sum * ln_pre.exp()
    } else {
        // continued fraction for Q (modified Lentz)
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..MAX_ITER {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < EPS {
                break;
            }
        }
        ln_pre.exp() * h
    }
}

/// erfc(x).
pub fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        2.0 - gamma_q(0.5, x * x)
    } else {
        gamma_q(0.5, x * x)
    }
}

/// Standard normal upper tail P(Z > z).
pub fn normal_sf(z: f64) -> f64 {
    if z.is_nan() {
        return f64::NAN;
    }
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// Continued fraction of the incomplete beta (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..MAX_ITER {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// Regularised incomplete beta I_x(a, b), a, b > 0, 0 ≤ x ≤ 1.
pub fn beta_inc(a: f64, b: f64, x: f64) -> f64 {
    beta_inc_xy(a, b, x, 1.0 - x)
}

/// I_x(a, b) given both x and y = 1 − x, so that a caller who knows y more precisely than `1.0 - x`
/// (e.g. y = t²/(df + t²) with t² ≪ df) keeps its digits.
fn beta_inc_xy(a: f64, b: f64, x: f64, y: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if y <= 0.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * y.ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_cf(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_cf(b, a, y) / b
    }
}

/// Student-t upper tail P(T > t) with `df` > 0 degrees of freedom.
pub fn student_t_sf(t: f64, df: f64) -> f64 {
    if t.is_nan() || df.is_nan() {
        return f64::NAN;
    }
    if t.is_infinite() {
        return if t > 0.0 { 0.0 } else { 1.0 };
    }
    // P(|T| > |t|) = I_{df/(df+t²)}(df/2, 1/2). `beta_inc` already evaluates the continued fraction on
    // whichever side converges; evaluating this form directly keeps tiny tails (p ~ 1e-17) instead of
    // cancelling them away in 1 − (1 − ε).
    let t2 = t * t;
    let tail = beta_inc_xy(0.5 * df, 0.5, df / (df + t2), t2 / (df + t2));
    if t > 0.0 {
        0.5 * tail
    } else {
        1.0 - 0.5 * tail
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn ln_gamma_known_values() {
        assert_relative_eq!(ln_gamma(1.0), 0.0, epsilon = 1e-14);
        assert_relative_eq!(ln_gamma(0.5), PI.sqrt().ln(), epsilon = 1e-14);
        assert_relative_eq!(ln_gamma(10.0), 362_880f64.ln(), max_relative = 1e-14);
        // python3 -c "from scipy.special import gammaln; print(repr(gammaln(123.4)), repr(gammaln(0.01)))"
        // 469.3360974421906 4.599479878042022
        assert_relative_eq!(ln_gamma(123.4), 469.3360974421906, max_relative = 1e-14);
        assert_relative_eq!(ln_gamma(0.01), 4.599479878042022, max_relative = 1e-13);
    }

    #[test]
    fn student_t_tiny_tail_does_not_cancel() {
        // Regression: Welch's test in the Busch study (t = -9.31, df = 185) returned p = 0.
        // python3 -c "from scipy.stats import t; print(repr(t.sf(9.31,185)), repr(t.sf(0.3,185)), repr(t.sf(-2.0,7.5)))"
        // 1.8776564584311434e-17 0.3822569872399444 0.9585515023509168
        assert_relative_eq!(
            student_t_sf(9.31, 185.0),
            1.8776564584311434e-17,
            max_relative = 1e-9
        );
        assert_relative_eq!(
            student_t_sf(0.3, 185.0),
            0.3822569872399444,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            student_t_sf(-2.0, 7.5),
            0.9585515023509168,
            max_relative = 1e-12
        );
    }

    #[test]
    fn tails_against_scipy() {
        // python3 -c "from scipy.stats import norm; print([repr(norm.sf(z)) for z in (0.0, 1.0, 2.5, 6.0, -1.3, 10.0)])"
        // ['np.float64(0.5)', 'np.float64(0.15865525393145707)', 'np.float64(0.006209665325776132)',
        //  'np.float64(9.865876450376946e-10)', 'np.float64(0.9031995154143897)', 'np.float64(7.61985302416047e-24)']
        let cases = [
            (0.0, 0.5),
            (1.0, 0.15865525393145707),
            (2.5, 0.006209665325776132),
            (6.0, 9.865876450376946e-10),
            (-1.3, 0.9031995154143897),
            (10.0, 7.61985302416047e-24),
        ];
        for (z, p) in cases {
            assert_relative_eq!(normal_sf(z), p, max_relative = 1e-12);
        }
        // python3 -c "from scipy.stats import t; print([repr(t.sf(a, d)) for a, d in ((0.5, 3), (2.2, 7.3), (-1.0, 12.5), (4.0, 1), (8.0, 40.2), (0.01, 1e6))])"
        // ['np.float64(0.3257239824240755)', 'np.float64(0.0310845827000118)', 'np.float64(0.8318619725179627)',
        //  'np.float64(0.07797913037736932)', 'np.float64(3.8149798684162416e-10)', 'np.float64(0.4960106446827738)']
        let cases = [
            (0.5, 3.0, 0.3257239824240755),
            (2.2, 7.3, 0.0310845827000118),
            (-1.0, 12.5, 0.8318619725179627),
            (4.0, 1.0, 0.07797913037736932),
            (8.0, 40.2, 3.8149798684162416e-10),
            (0.01, 1e6, 0.4960106446827738),
        ];
        for (t, df, p) in cases {
            assert_relative_eq!(student_t_sf(t, df), p, max_relative = 1e-11);
        }
    }
}
