//! Wilcoxon signed-rank test, paired and two-sided, with scipy's defaults
//! (`scipy.stats.wilcoxon(x, y)`: `zero_method='wilcox'`, `correction=False`, `method='auto'`, scipy 1.17).
//!
//! d = x − y; zero differences are dropped (`'wilcox'`); the remaining |d| are ranked (ties share the
//! average rank) and r⁺ = Σ ranks of positive d. scipy's `'auto'` then picks:
//! * n ≤ 50 (n = all pairs, zeros included) with no ties and no zeros → the exact null distribution of r⁺,
//!   p = 2 min(P(R ≤ r⁺), P(R ≥ r⁺)), clipped to 1;
//! * n ≤ 13 with ties or zeros → an exact permutation test over all 2ⁿ sign flips of d
//!   (scipy's `PermutationMethod`, deterministic at this size);
//! * otherwise the normal approximation z = (r⁺ − n′(n′+1)/4) / σ, n′ = non-zero pairs,
//!   σ² = (n′(n′+1)(2n′+1) − Σ(t³ − t)/2) / 24, without continuity correction.
//!
//! The reported statistic is min(r⁺, r⁻), as scipy's two-sided result.

use super::rank::{average_ranks, tie_term};
use super::{PMethod, TestResult, special::normal_sf};
use crate::error::{Error, Result, check_finite};

/// Paired, two-sided Wilcoxon signed-rank test of `x` against `y` (module docs: scipy's default rules).
///
/// # Errors
/// Empty input; length mismatch; non-finite values; all differences zero with n > 13 (scipy returns NaN).
pub fn wilcoxon_signed_rank(x: &[f64], y: &[f64]) -> Result<TestResult> {
    if x.is_empty() {
        return Err(Error::Empty { what: "x" });
    }
    if y.len() != x.len() {
        return Err(Error::LengthMismatch {
            what: "y",
            expected: x.len(),
            found: y.len(),
        });
    }
    check_finite("x", x)?;
    check_finite("y", y)?;
    let n = x.len();
    let d: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    let nz: Vec<f64> = d.iter().copied().filter(|v| *v != 0.0).collect();
    let n_zero = n - nz.len();
    let abs: Vec<f64> = nz.iter().map(|v| v.abs()).collect();
    let (ranks, groups) = average_ranks(&abs);
    let has_ties = groups.iter().any(|&t| t > 1);
    let r_plus: f64 = nz
        .iter()
        .zip(&ranks)
        .filter(|(v, _)| **v > 0.0)
        .map(|(_, r)| r)
        .sum();
    let r_minus: f64 = nz
        .iter()
        .zip(&ranks)
        .filter(|(v, _)| **v < 0.0)
        .map(|(_, r)| r)
        .sum();
    let statistic = r_plus.min(r_minus);

    if n <= 50 && !has_ties && n_zero == 0 {
        let p = exact_p(n, r_plus.round() as usize);
        return Ok(TestResult {
            statistic,
            p_value: p,
            method: PMethod::Exact,
            df: None,
            z: None,
        });
    }
    if n <= 13 {
        // ranks are multiples of ½: work in half-rank integers so the comparisons are exact
        let h: Vec<u64> = ranks.iter().map(|r| (2.0 * r).round() as u64).collect();
        let obs: u64 = nz
            .iter()
            .zip(&h)
            .filter(|(v, _)| **v > 0.0)
            .map(|(_, r)| *r)
            .sum();
        let m = h.len();
        let (mut le, mut ge) = (0u64, 0u64);
        for mask in 0u32..(1u32 << m) {
            let s: u64 = (0..m).filter(|i| mask >> i & 1 == 1).map(|i| h[i]).sum();
            le += u64::from(s <= obs);
            ge += u64::from(s >= obs);
        }
        let total = (1u64 << m) as f64;
        let p = (2.0 * (le as f64 / total).min(ge as f64 / total)).min(1.0);
        return Ok(TestResult {
            statistic,
            p_value: p,
            method: PMethod::Permutation,
            df: None,
            z: None,
        });
    }
    let c = nz.len() as f64;
    let var = (c * (c + 1.0) * (2.0 * c + 1.0) - tie_term(&groups) / 2.0) / 24.0;
    if var.is_nan() || var <= 0.0 {
        return Err(Error::Degenerate {
            what: "Wilcoxon signed-rank test",
            reason: format!("all {n} differences are zero"),
        });
    }
    let z = (r_plus - c * (c + 1.0) / 4.0) / var.sqrt();
    let p = (2.0 * normal_sf(z.abs())).min(1.0);
    Ok(TestResult {
        statistic,
        p_value: p,
        method: PMethod::Normal,
        df: None,
        z: Some(-z.abs()),
    })
}

/// Two-sided exact p-value of r⁺ = `r` for n pairs without ties: the number of subsets of {1..n} with each
/// rank sum, by dynamic programming (counts ≤ 2⁵⁰, exact in u64).
fn exact_p(n: usize, r: usize) -> f64 {
    let max = n * (n + 1) / 2;
    let mut counts = vec![0u64; max + 1];
    counts[0] = 1;
    for k in 1..=n {
        for s in (k..=k * (k + 1) / 2).rev() {
            counts[s] += counts[s - k];
        }
    }
    let total = (1u64 << n) as f64;
    let cdf: u64 = counts[..=r].iter().sum();
    let sf: u64 = counts[r..].iter().sum();
    (2.0 * (cdf as f64 / total).min(sf as f64 / total)).min(1.0)
}
