//! Seeded percentile bootstrap over units (Efron & Tibshirani 1993, ch. 13): resample the units
//! with replacement, recompute the statistic, and take the interval between the (1 − level)/2 and
//! (1 + level)/2 quantiles of the recomputed values.
//!
//! The units are whatever the caller resamples: single observations, or whole participants or
//! rollouts for a cluster bootstrap (the statistic receives unit indices and gathers the
//! observations of each drawn unit itself), so that the interval reflects the dependence inside a
//! cluster.

use rand::Rng;
use rand::distr::{Distribution, Uniform};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The fewest resamples [`bootstrap_ci`] accepts: with fewer, the tail quantiles of a 95 %
/// interval rest on two or three values.
const MIN_RESAMPLES: usize = 100;

/// A statistic with its percentile bootstrap interval.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct BootstrapCi {
    /// The statistic on the sample itself (the identity resample `0..n_units`).
    pub estimate: f64,
    /// The (1 − level)/2 quantile of the resampled statistics.
    pub lo: f64,
    /// The (1 + level)/2 quantile of the resampled statistics.
    pub hi: f64,
    /// The confidence level (0.95 for a 95 % interval).
    pub level: f64,
    /// Resamples drawn, degenerate ones included.
    pub n_resamples: usize,
    /// Resamples on which the statistic was undefined (returned `None`) and that were skipped: the
    /// quantiles are over `n_resamples − n_degenerate` values.
    pub n_degenerate: usize,
}

/// Percentile bootstrap interval of `statistic` at confidence `level` over `n_units` units.
///
/// `statistic` maps a multiset of unit indices (each in `0..n_units`, with repeats) to its value,
/// or to `None` where the statistic is undefined on that resample (e.g. a correlation of a
/// constant vector); such resamples are skipped and counted in [`BootstrapCi::n_degenerate`].
///
/// Order of operations, fixed so that the same seed gives the same bits: `statistic` is called
/// once on `0..n_units` (the estimate), then once per resample; resample `b` is `n_units` draws
/// of `Uniform::new(0, n_units)` from `rng`, in slot order, made whatever the statistic returns
/// (a degenerate resample consumes its draws like any other). The kept values are sorted and the
/// two quantiles taken by numpy's default linear rule, as
/// `np.quantile(values, [(1 - level) / 2, (1 + level) / 2])`.
///
/// # Errors
/// `n_units` = 0, `level` outside (0, 1), or fewer than 100 `n_resamples`
/// ([`Error::InvalidValue`]); the statistic undefined on the sample itself or on every resample
/// ([`Error::Degenerate`]); a NaN or infinite statistic ([`Error::NonFinite`] with `what` =
/// `"statistic (identity sample)"`, or `"statistic (resample)"` and the resample's number as
/// `index`): return `None` for an undefined value.
///
/// ```
/// use legible_stats::{bootstrap_ci, spearman};
/// use rand::SeedableRng;
///
/// // A cluster bootstrap: resample participants, keep each one's rollouts together.
/// let participants: [&[(f64, f64)]; 4] = [
///     &[(1.0, 2.1), (2.0, 2.9)],
///     &[(1.5, 2.0), (3.0, 4.2), (2.2, 2.5)],
///     &[(0.5, 1.1)],
///     &[(2.5, 3.8), (1.2, 1.0)],
/// ];
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
/// let ci = bootstrap_ci(
///     participants.len(),
///     |units| {
///         let (x, y): (Vec<f64>, Vec<f64>) =
///             units.iter().flat_map(|&u| participants[u].iter().copied()).unzip();
///         spearman(&x, &y).ok() // too few pairs, or a constant vector: a degenerate resample
///     },
///     1000,
///     0.95,
///     &mut rng,
/// )?;
/// assert!(ci.lo <= ci.estimate && ci.estimate <= ci.hi);
/// assert!(ci.n_degenerate > 0); // e.g. participant 2 drawn four times
/// # Ok::<(), legible_stats::Error>(())
/// ```
pub fn bootstrap_ci<R: Rng + ?Sized>(
    n_units: usize,
    mut statistic: impl FnMut(&[usize]) -> Option<f64>,
    n_resamples: usize,
    level: f64,
    rng: &mut R,
) -> Result<BootstrapCi> {
    if !(level > 0.0 && level < 1.0) {
        return Err(Error::InvalidValue {
            field: "level",
            value: level.to_string(),
            reason: "must lie strictly between 0 and 1",
        });
    }
    if n_resamples < MIN_RESAMPLES {
        return Err(Error::InvalidValue {
            field: "n_resamples",
            value: n_resamples.to_string(),
            reason: "a percentile interval needs at least 100 resamples",
        });
    }
    let Ok(unit) = Uniform::new(0, n_units) else {
        return Err(Error::InvalidValue {
            field: "n_units",
            value: n_units.to_string(),
            reason: "there must be at least one unit to resample",
        });
    };
    let mut indices: Vec<usize> = (0..n_units).collect();
    let estimate = match statistic(&indices) {
        None => {
            return Err(Error::Degenerate {
                what: "bootstrap estimate",
                reason: "the statistic is undefined on the sample itself".into(),
            });
        }
        Some(v) if !v.is_finite() => {
            return Err(Error::NonFinite {
                what: "statistic (identity sample)",
                index: 0,
                value: v,
            });
        }
        Some(v) => v,
    };
    let mut values = Vec::with_capacity(n_resamples);
    let mut n_degenerate = 0;
    for b in 0..n_resamples {
        for slot in indices.iter_mut() {
            *slot = unit.sample(rng);
        }
        match statistic(&indices) {
            None => n_degenerate += 1,
            Some(v) if !v.is_finite() => {
                return Err(Error::NonFinite {
                    what: "statistic (resample)",
                    index: b,
                    value: v,
                });
            }
            Some(v) => values.push(v),
        }
    }
    if values.is_empty() {
        return Err(Error::Degenerate {
            what: "bootstrap interval",
            reason: format!("the statistic is undefined on all {n_resamples} resamples"),
        });
    }
    values.sort_by(f64::total_cmp);
    Ok(BootstrapCi {
        estimate,
        lo: quantile_sorted(&values, (1.0 - level) / 2.0),
        hi: quantile_sorted(&values, (1.0 + level) / 2.0),
        level,
        n_resamples,
        n_degenerate,
    })
}

/// numpy's `quantile(s, q)` (default method 'linear') of the ascending, non-empty `s`, q ∈ [0, 1]:
/// the virtual index (n − 1)·q, interpolated by numpy's `_lerp` (from the nearer end).
fn quantile_sorted(s: &[f64], q: f64) -> f64 {
    let last = s.len() - 1;
    let h = last as f64 * q;
    if h >= last as f64 {
        return s[last];
    }
    let lo = h.floor() as usize;
    let t = h - lo as f64;
    let (a, b) = (s[lo], s[lo + 1]);
    if t >= 0.5 {
        b - (b - a) * (1.0 - t)
    } else {
        a + (b - a) * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mean_ci;
    use approx::assert_relative_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn mean_of(x: &[f64]) -> impl FnMut(&[usize]) -> Option<f64> + '_ {
        |idx| Some(idx.iter().map(|&i| x[i]).sum::<f64>() / idx.len() as f64)
    }

    /// N(0, 1) by Box–Muller from a seeded ChaCha8.
    fn normal_sample(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
        (0..n)
            .map(|_| {
                let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
                let u2 = rng.random::<f64>();
                (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            })
            .collect()
    }

    /// reference: numpy 2.4.6,
    /// ```python
    /// import numpy as np
    /// v = [0.31, -1.2, 0.05, 2.4, 0.77, -0.33, 1.1, 0.05, -0.9, 0.6, 1.75]
    /// for level in (0.95, 0.9, 0.5, 0.99):
    ///     print(level, [float(q) for q in np.quantile(v, [(1 - level) / 2, (1 + level) / 2])])
    /// # 0.95 [-1.125, 2.2375]
    /// # 0.9 [-1.05, 2.075]
    /// # 0.5 [-0.14, 0.935]
    /// # 0.99 [-1.185, 2.3674999999999993]
    /// print([float(q) for q in np.quantile([4.0], [0.025, 0.975])],
    ///       [float(q) for q in np.quantile([1.0, 3.0], [0.025, 0.975])])
    /// # [4.0, 4.0] [1.05, 2.95]
    /// ```
    #[test]
    fn quantiles_are_numpys() {
        let mut v = [
            0.31, -1.2, 0.05, 2.4, 0.77, -0.33, 1.1, 0.05, -0.9, 0.6, 1.75,
        ];
        v.sort_by(f64::total_cmp);
        for (level, lo, hi) in [
            (0.95, -1.125, 2.2375),
            (0.9, -1.05, 2.075),
            (0.5, -0.14, 0.935),
            (0.99, -1.185, 2.3674999999999993),
        ] {
            assert_eq!(quantile_sorted(&v, (1.0 - level) / 2.0), lo, "{level}");
            assert_eq!(quantile_sorted(&v, (1.0 + level) / 2.0), hi, "{level}");
        }
        assert_eq!(quantile_sorted(&[4.0], 0.025), 4.0);
        assert_eq!(quantile_sorted(&[4.0], 0.975), 4.0);
        assert_eq!(quantile_sorted(&[1.0, 3.0], 0.025), 1.05);
        assert_eq!(quantile_sorted(&[1.0, 3.0], 0.975), 2.95);
        assert_eq!(quantile_sorted(&[1.0, 3.0], 0.0), 1.0);
        assert_eq!(quantile_sorted(&[1.0, 3.0], 1.0), 3.0);
    }

    /// The mean of N(0, 1) samples: the 95 % percentile interval is close to the t interval
    /// (whose half width at n = 50 is ≈ 2.01/√50 ≈ 0.28) and covers the true mean 0 in roughly
    /// 95 % of samples (percentile intervals run a little short at n = 30: expected ≈ 0.93–0.94).
    #[test]
    fn mean_of_normal_sample_is_covered() {
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let x = normal_sample(50, &mut rng);
        let ci = bootstrap_ci(x.len(), mean_of(&x), 4000, 0.95, &mut rng).unwrap();
        let t = mean_ci(&x, 0.95).unwrap();
        assert_relative_eq!(ci.estimate, t.mean, max_relative = 1e-14);
        assert!(ci.lo < 0.0 && 0.0 < ci.hi, "{ci:?}");
        // bootstrap SE uses ddof = 0 and a normal quantile: a few percent narrower than the t one
        assert!((ci.lo - t.low).abs() < 0.05, "{} vs {}", ci.lo, t.low);
        assert!((ci.hi - t.high).abs() < 0.05, "{} vs {}", ci.hi, t.high);
        assert_eq!((ci.n_resamples, ci.n_degenerate, ci.level), (4000, 0, 0.95));

        let (trials, mut covered) = (200, 0);
        for _ in 0..trials {
            let x = normal_sample(30, &mut rng);
            let ci = bootstrap_ci(x.len(), mean_of(&x), 1000, 0.95, &mut rng).unwrap();
            covered += usize::from(ci.lo <= 0.0 && 0.0 <= ci.hi);
        }
        // binomial sd at 200 trials ≈ 0.017: accept 0.88 ..= 0.99
        let rate = covered as f64 / trials as f64;
        assert!((0.88..=0.99).contains(&rate), "coverage {rate}");
    }

    /// With 3 units a resample is constant (all three draws equal) with probability 3/27 = 1/9;
    /// the count is the one a replay of the documented draw order finds.
    #[test]
    fn degenerate_resamples_are_skipped_and_counted() {
        let x: [f64; 3] = [1.0, 2.0, 4.0];
        let var = |idx: &[usize]| {
            let (a, b, c) = (x[idx[0]], x[idx[1]], x[idx[2]]);
            (a != b || b != c).then(|| {
                let m = (a + b + c) / 3.0;
                ((a - m).powi(2) + (b - m).powi(2) + (c - m).powi(2)) / 2.0
            })
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut replay = rng.clone();
        let ci = bootstrap_ci(3, var, 9000, 0.9, &mut rng).unwrap();
        let unit = Uniform::new(0, 3).unwrap();
        let expected = (0..9000)
            .filter(|_| {
                let d = [0; 3].map(|_: usize| unit.sample(&mut replay));
                d[0] == d[1] && d[1] == d[2]
            })
            .count();
        assert_eq!(ci.n_degenerate, expected);
        // 1000 expected, binomial sd ≈ 29.8
        assert!(
            (850..=1150).contains(&ci.n_degenerate),
            "{}",
            ci.n_degenerate
        );
        assert_eq!(ci.n_resamples, 9000);
        // the stream goes on from the same place whatever the statistic returned
        assert_eq!(rng.random::<u64>(), replay.random::<u64>());
        // every kept value is a sample variance of three of {1, 2, 4}, at least 1/3
        assert!(ci.lo >= 1.0 / 3.0 - 1e-15 && ci.hi <= 3.0 + 1e-15, "{ci:?}");
    }

    /// Same seed, same bits; another seed, another interval. The pinned values guard the order of
    /// operations (and rand's `Uniform` and ChaCha8 streams) across refactors.
    #[test]
    fn same_seed_same_bits() {
        let x = [
            0.31, -1.2, 0.05, 2.4, 0.77, -0.33, 1.1, 0.05, -0.9, 0.6, 1.75,
        ];
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            bootstrap_ci(x.len(), mean_of(&x), 2000, 0.95, &mut rng).unwrap()
        };
        let (a, b, c) = (run(11), run(11), run(12));
        assert_eq!(a, b);
        assert_eq!(
            (a.lo.to_bits(), a.hi.to_bits()),
            (b.lo.to_bits(), b.hi.to_bits())
        );
        assert_ne!((a.lo, a.hi), (c.lo, c.hi));
        assert_eq!(a.estimate, c.estimate);
        assert_eq!((a.lo, a.hi), (PINNED_LO, PINNED_HI));
    }
    const PINNED_LO: f64 = -0.16011363636363615;
    const PINNED_HI: f64 = 1.0337045454545448;

    #[test]
    fn bad_inputs_are_typed_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let x = [1.0, 2.0, 3.0];
        assert!(matches!(
            bootstrap_ci(0, |_| Some(0.0), 1000, 0.95, &mut rng),
            Err(Error::InvalidValue {
                field: "n_units",
                ..
            })
        ));
        for level in [0.0, 1.0, -0.5, 1.5, f64::NAN] {
            assert!(matches!(
                bootstrap_ci(3, mean_of(&x), 1000, level, &mut rng),
                Err(Error::InvalidValue { field: "level", .. })
            ));
        }
        assert!(matches!(
            bootstrap_ci(3, mean_of(&x), 99, 0.95, &mut rng),
            Err(Error::InvalidValue {
                field: "n_resamples",
                ..
            })
        ));
        assert!(bootstrap_ci(3, mean_of(&x), 100, 0.95, &mut rng).is_ok());
        assert!(matches!(
            bootstrap_ci(3, |_| None, 1000, 0.95, &mut rng),
            Err(Error::Degenerate {
                what: "bootstrap estimate",
                ..
            })
        ));
        // defined on the sample itself (the first call), never on a resample
        let mut first = true;
        let only_first = |_: &[usize]| std::mem::replace(&mut first, false).then_some(1.0);
        assert!(matches!(
            bootstrap_ci(3, only_first, 100, 0.95, &mut rng),
            Err(Error::Degenerate {
                what: "bootstrap interval",
                ..
            })
        ));
        assert!(matches!(
            bootstrap_ci(3, |_| Some(f64::NAN), 1000, 0.95, &mut rng),
            Err(Error::NonFinite {
                what: "statistic (identity sample)",
                ..
            })
        ));
        let mut calls = 0;
        let late_nan = |_: &[usize]| {
            calls += 1;
            Some(if calls == 6 { f64::INFINITY } else { 1.0 })
        };
        assert!(matches!(
            bootstrap_ci(3, late_nan, 1000, 0.95, &mut rng),
            Err(Error::NonFinite {
                what: "statistic (resample)",
                index: 4,
                ..
            })
        ));
    }
}
