//! Mann–Whitney U test, two-sided, with scipy's defaults
//! (`scipy.stats.mannwhitneyu(x, y)`: `use_continuity=True`, `method='auto'`, scipy 1.17).
//!
//! Ranks of the pooled sample (average for ties), U₁ = R₁ − n₁(n₁+1)/2, U₂ = n₁n₂ − U₁, U = max(U₁, U₂).
//! scipy's `'auto'`: the **exact** null distribution when either sample has at most 8 values and there are
//! no ties, else the **normal approximation** with tie correction and continuity correction:
//! z = (U − n₁n₂/2 − ½) / sqrt(n₁n₂/12 · ((n+1) − Σ(t³ − t)/(n(n−1)))). p = 2 P(U′ ≥ U), clipped to 1.
//! The reported statistic is U₁ (the `x` sample's U), as scipy's.

use super::rank::{average_ranks, tie_term};
use super::{PMethod, TestResult, special::normal_sf};
use crate::error::{Error, Result, check_finite};

/// Two-sided Mann–Whitney U test of `x` against `y` (module docs: scipy's default rules).
///
/// # Errors
/// An empty sample; non-finite values.
pub fn mann_whitney_u(x: &[f64], y: &[f64]) -> Result<TestResult> {
    for (what, v) in [("x", x), ("y", y)] {
        if v.is_empty() {
            return Err(Error::Empty { what });
        }
        check_finite(what, v)?;
    }
    let (n1, n2) = (x.len(), y.len());
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let (ranks, groups) = average_ranks(&pooled);
    let r1: f64 = ranks[..n1].iter().sum();
    let (f1, f2) = (n1 as f64, n2 as f64);
    let u1 = r1 - f1 * (f1 + 1.0) / 2.0;
    let u2 = f1 * f2 - u1;
    let u = u1.max(u2);
    let has_ties = groups.iter().any(|&t| t > 1);
    if (n1 <= 8 || n2 <= 8) && !has_ties {
        // without ties U is an integer ≥ n1 n2 / 2; P(U′ ≥ U) = P(U′ ≤ n1 n2 − U) by symmetry
        let kc = n1 * n2 - u.round() as usize;
        let p = (2.0 * exact_cdf(n1.min(n2), n1.max(n2), kc)).min(1.0);
        return Ok(TestResult {
            statistic: u1,
            p_value: p,
            method: PMethod::Exact,
            df: None,
            z: None,
        });
    }
    let n = f1 + f2;
    let s = (f1 * f2 / 12.0 * ((n + 1.0) - tie_term(&groups) / (n * (n - 1.0)))).sqrt();
    // s = 0 (every value tied): z = −∞ ⇒ p = 1, as scipy
    let z = (u - f1 * f2 / 2.0 - 0.5) / s;
    let p = (2.0 * normal_sf(z)).min(1.0);
    Ok(TestResult {
        statistic: u1,
        p_value: p,
        method: PMethod::Normal,
        df: None,
        z: Some(z),
    })
}

/// P(U ≤ k) under the null for sample sizes m ≤ n. The frequencies of U are the coefficients of the
/// Gaussian binomial [m+n choose m]_q = Π_{i=1..m} (1 − q^{n+i}) / (1 − q^i), truncated at degree k
/// (truncation is exact for power series). Exact in i128 when the counts fit, f64 otherwise.
fn exact_cdf(m: usize, n: usize, k: usize) -> f64 {
    if let Some(p) = exact_cdf_int(m, n, k) {
        return p;
    }
    let mut c = vec![0.0f64; k + 1];
    c[0] = 1.0;
    for i in 1..=m {
        for d in (n + i..=k).rev() {
            c[d] -= c[d - n - i];
        }
        for d in i..=k {
            c[d] += c[d - i];
        }
    }
    // total = C(m+n, m) in floating point via ln Γ-free product
    let mut total = 1.0f64;
    for i in 1..=m {
        total = total * (n + i) as f64 / i as f64;
    }
    (c.iter().sum::<f64>() / total).min(1.0)
}

fn exact_cdf_int(m: usize, n: usize, k: usize) -> Option<f64> {
    let mut c = vec![0i128; k + 1];
    c[0] = 1;
    for i in 1..=m {
        for d in (n + i..=k).rev() {
            c[d] = c[d].checked_sub(c[d - n - i])?;
        }
        for d in i..=k {
            c[d] = c[d].checked_add(c[d - i])?;
        }
    }
    let mut total: i128 = 1;
    for i in 1..=m {
        // C(n+i, i) = C(n+i−1, i−1) · (n+i) / i, exact at every step
        total = total.checked_mul((n + i) as i128)? / i as i128;
    }
    let mut cum: i128 = 0;
    for v in &c {
        cum = cum.checked_add(*v)?;
    }
    Some(cum as f64 / total as f64)
}
