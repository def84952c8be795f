//! The pre-registered comparisons `a − b` of two algorithms, on the human score and on accuracy,
//! with participants and rollouts both random: a sign-flip test over participants (F1), a
//! label-permutation test over rollouts (F2), the larger p of the two, Holm-adjusted over the
//! family.

use legible_stats::{MeanCi, holm_adjust, mean_ci, sign_flip_test};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

use super::config::AnalysisConfig;
use super::scores::{ParticipantScore, RolloutScore};

/// The resampling streams of the analysis' master seed (`study_kit::seeds::derive`).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Stream {
    /// Sign flips of comparison `sub`, measure `index`.
    SignFlip = 1,
    /// Label permutations of comparison `sub`, measure `index`.
    LabelPermutation = 2,
    /// Bootstrap of the agreement with metric `sub`.
    Bootstrap = 3,
}

impl study_kit::seeds::Stream for Stream {
    fn id(self) -> u64 {
        self as u64
    }
}

/// The generator of stream `stream`, `sub`, `index` of the master `seed`.
pub(crate) fn rng(seed: u64, stream: Stream, sub: u64, index: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(study_kit::seeds::derive(seed, stream, sub, index))
}

/// What a comparison compares.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Measure {
    /// The trial score `correct · (1 − τ)`, averaged.
    HumanScore,
    /// The fraction of trials answered correctly.
    Accuracy,
}

impl Measure {
    /// Both measures, in the family's order.
    pub const ALL: [Measure; 2] = [Measure::HumanScore, Measure::Accuracy];

    /// The measure's name in the tables.
    pub fn label(self) -> &'static str {
        match self {
            Measure::HumanScore => "human score",
            Measure::Accuracy => "accuracy",
        }
    }

    fn of_participant(self, p: &ParticipantScore) -> f64 {
        match self {
            Measure::HumanScore => p.human_score,
            Measure::Accuracy => p.accuracy,
        }
    }

    fn of_rollout(self, r: &RolloutScore) -> f64 {
        match self {
            Measure::HumanScore => r.human_score,
            Measure::Accuracy => r.accuracy,
        }
    }
}

/// One comparison `a − b` on one measure.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Comparison {
    /// The first algorithm.
    pub a: String,
    /// The second algorithm.
    pub b: String,
    /// The measure.
    pub measure: Measure,
    /// The participants who saw both algorithms, in id order.
    pub participants: Vec<String>,
    /// Each one's mean of `a` minus mean of `b`, in the order of `participants`.
    pub differences: Vec<f64>,
    /// The mean of `differences` with its t interval.
    pub difference: MeanCi,
    /// p of the two-sided sign-flip test of `differences` (by participant, F1).
    pub p_participant: f64,
    /// Whether that test enumerated every sign pattern.
    pub p_participant_exact: bool,
    /// Shown rollouts of `a`.
    pub rollouts_a: usize,
    /// Shown rollouts of `b`.
    pub rollouts_b: usize,
    /// Mean over `a`'s rollouts of each one's mean, minus the same of `b`.
    pub rollout_difference: f64,
    /// p of the two-sided label-permutation test of the per-rollout means (by rollout, F2).
    pub p_rollout: f64,
    /// Whether that test enumerated every labelling.
    pub p_rollout_exact: bool,
    /// The comparison's p: `max(p_participant, p_rollout)`.
    pub p: f64,
    /// `p` Holm-adjusted over every comparison and measure of the analysis.
    pub p_holm: f64,
}

/// A configured comparison that could not be made.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SkippedComparison {
    /// The first algorithm.
    pub a: String,
    /// The second algorithm.
    pub b: String,
    /// Why.
    pub reason: String,
}

/// Result of [`label_permutation_test`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PermutationResult {
    /// The observed `mean(x) − mean(y)`.
    pub difference: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// `true` when every labelling was enumerated.
    pub exact: bool,
    /// Labellings the p-value is over: all `C(n_x + n_y, n_x)` when `exact`, else the random
    /// ones drawn.
    pub n_permutations: usize,
}

/// Relative tolerance of "at least as extreme", in units of the largest |value|.
const TIE_TOLERANCE: f64 = 1e-12;

/// Up to this many labellings the test enumerates them all.
const MAX_EXACT: u64 = 65_536;

/// `C(n, k)`, or `None` above `MAX_EXACT`.
fn binomial_up_to_max(n: usize, k: usize) -> Option<u64> {
    let k = k.min(n - k);
    let mut c: u64 = 1;
    for i in 0..k as u64 {
        // c · (n − i) / (i + 1) is C(n, i + 1), an integer
        c = c.checked_mul(n as u64 - i)? / (i + 1);
        if c > MAX_EXACT {
            return None;
        }
    }
    Some(c)
}

/// Two-sample permutation test of `mean(x) − mean(y)`, two-sided: under the null hypothesis the
/// labels are exchangeable, so every split of the pooled values into `n_x` and `n_y` is equally
/// likely.
///
/// * At most 65 536 splits, `C(n_x + n_y, n_x)`: all are enumerated (the observed one included)
///   and p = #{|d*| ≥ |d|} / C, exactly; `rng` is not used.
/// * More: `n_permutations` random splits, each the first `n_x` of a partial Fisher–Yates
///   shuffle of the pooled indices (`rng.random_range(i..n)` as u64 for slot `i`, in order), and
///   p = (1 + #{|d*| ≥ |d|}) / (1 + n_permutations) (Phipson & Smyth 2010), never 0.
///
/// A split counts as at least as extreme when |d*| ≥ |d| − 1e-12 · max |value| (ties in exact
/// arithmetic that round differently stay ties).
///
/// # Errors
/// [`Error::Analysis`]: an empty sample, a non-finite value, fewer than 100 `n_permutations`.
pub fn label_permutation_test<R: Rng + ?Sized>(
    x: &[f64],
    y: &[f64],
    n_permutations: usize,
    rng: &mut R,
) -> Result<PermutationResult> {
    if x.is_empty() || y.is_empty() {
        return Err(Error::Analysis(format!(
            "label permutation test: samples of {} and {} values (each needs one)",
            x.len(),
            y.len()
        )));
    }
    if let Some(v) = x.iter().chain(y).find(|v| !v.is_finite()) {
        return Err(Error::Analysis(format!(
            "label permutation test: the value {v} is not finite"
        )));
    }
    if n_permutations < 100 {
        return Err(Error::Analysis(format!(
            "label permutation test: {n_permutations} permutations (at least 100)"
        )));
    }
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let (nx, n) = (x.len(), pooled.len());
    let total: f64 = pooled.iter().sum();
    let diff_of = |sum_x: f64| sum_x / nx as f64 - (total - sum_x) / (n - nx) as f64;
    let difference = diff_of(x.iter().sum());
    let scale = pooled.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let threshold = difference.abs() - TIE_TOLERANCE * scale;
    let extreme = |sum_x: f64| diff_of(sum_x).abs() >= threshold;
    if let Some(c) = binomial_up_to_max(n, nx) {
        // every nx-subset of 0..n, in lexicographic order
        let mut idx: Vec<usize> = (0..nx).collect();
        let mut count = 0u64;
        loop {
            count += u64::from(extreme(idx.iter().map(|&i| pooled[i]).sum()));
            let Some(i) = (0..nx).rev().find(|&i| idx[i] < n - nx + i) else {
                break;
            };
            idx[i] += 1;
            for j in i + 1..nx {
                idx[j] = idx[j - 1] + 1;
            }
        }
        return Ok(PermutationResult {
            difference,
            p_value: count as f64 / c as f64,
            exact: true,
            n_permutations: c as usize,
        });
    }
    let mut idx: Vec<usize> = (0..n).collect();
    let mut count = 0usize;
    for _ in 0..n_permutations {
        for i in 0..nx {
            let j = rng.random_range(i as u64..n as u64) as usize;
            idx.swap(i, j);
        }
        count += usize::from(extreme(idx[..nx].iter().map(|&i| pooled[i]).sum()));
    }
    Ok(PermutationResult {
        difference,
        p_value: (1 + count) as f64 / (1 + n_permutations) as f64,
        exact: false,
        n_permutations,
    })
}

/// Every configured comparison on both measures (Holm-adjusted together), and the ones skipped.
pub(crate) fn compare(
    per_participant: &[ParticipantScore],
    rollouts: &[RolloutScore],
    cfg: &AnalysisConfig,
) -> Result<(Vec<Comparison>, Vec<SkippedComparison>)> {
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    let shown = |alg: &str| per_participant.iter().any(|p| p.algorithm == alg);
    for (c, [a, b]) in cfg.comparisons.iter().enumerate() {
        let not_shown: Vec<&str> = [a, b]
            .into_iter()
            .filter(|x| !shown(x))
            .map(String::as_str)
            .collect();
        if !not_shown.is_empty() {
            skipped.push(SkippedComparison {
                a: a.clone(),
                b: b.clone(),
                reason: format!(
                    "not shown to an analysed participant: {}",
                    not_shown.join(", ")
                ),
            });
            continue;
        }
        // per_participant is in participant order, algorithms within
        let mut pairs: Vec<(&ParticipantScore, &ParticipantScore)> = Vec::new();
        for pa in per_participant.iter().filter(|p| &p.algorithm == a) {
            if let Some(pb) = per_participant
                .iter()
                .find(|p| &p.algorithm == b && p.participant == pa.participant)
            {
                pairs.push((pa, pb));
            }
        }
        if pairs.len() < 2 {
            skipped.push(SkippedComparison {
                a: a.clone(),
                b: b.clone(),
                reason: format!(
                    "{} analysed participants saw both (an interval needs two)",
                    pairs.len()
                ),
            });
            continue;
        }
        for (m, measure) in Measure::ALL.into_iter().enumerate() {
            let differences: Vec<f64> = pairs
                .iter()
                .map(|(pa, pb)| measure.of_participant(pa) - measure.of_participant(pb))
                .collect();
            let difference = mean_ci(&differences, cfg.level)?;
            let sf = sign_flip_test(
                &differences,
                cfg.n_permutations,
                &mut rng(cfg.seed, Stream::SignFlip, c as u64, m as u64),
            )?;
            let of = |alg: &str| -> Vec<f64> {
                rollouts
                    .iter()
                    .filter(|r| r.id.algorithm == alg)
                    .map(|r| measure.of_rollout(r))
                    .collect()
            };
            let (xa, xb) = (of(a), of(b));
            let lp = label_permutation_test(
                &xa,
                &xb,
                cfg.n_permutations,
                &mut rng(cfg.seed, Stream::LabelPermutation, c as u64, m as u64),
            )?;
            out.push(Comparison {
                a: a.clone(),
                b: b.clone(),
                measure,
                participants: pairs.iter().map(|(pa, _)| pa.participant.clone()).collect(),
                differences,
                difference,
                p_participant: sf.p_value,
                p_participant_exact: sf.exact,
                rollouts_a: xa.len(),
                rollouts_b: xb.len(),
                rollout_difference: lp.difference,
                p_rollout: lp.p_value,
                p_rollout_exact: lp.exact,
                p: sf.p_value.max(lp.p_value),
                p_holm: f64::NAN, // set below, over the whole family
            });
        }
    }
    if !out.is_empty() {
        let p: Vec<f64> = out.iter().map(|c| c.p).collect();
        for (c, h) in out.iter_mut().zip(holm_adjust(&p)?) {
            c.p_holm = h;
        }
    }
    Ok((out, skipped))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test's p by brute force: every `nx`-subset of the pooled values as a bitmask.
    fn brute(x: &[f64], y: &[f64]) -> (usize, usize) {
        let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
        let n = pooled.len();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let obs = (mean(x) - mean(y)).abs();
        let (mut count, mut total) = (0, 0);
        for mask in 0u32..1 << n {
            if mask.count_ones() as usize != x.len() {
                continue;
            }
            total += 1;
            let (a, b): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|i| (mask >> i & 1 == 1, pooled[i]))
                .fold((vec![], vec![]), |(mut a, mut b), (in_a, v)| {
                    if in_a {
                        a.push(v)
                    } else {
                        b.push(v)
                    }
                    (a, b)
                });
            count += usize::from((mean(&a) - mean(&b)).abs() >= obs - 1e-12);
        }
        (count, total)
    }

    #[test]
    fn the_exact_test_matches_a_brute_force_enumeration() {
        let cases: [(&[f64], &[f64]); 5] = [
            (&[0.9, 0.7, 0.8], &[0.1, 0.3, 0.2, 0.4]),
            (&[0.5, 0.25, 0.75, 0.5], &[0.5, 0.0, 0.25, 0.125, 0.625]),
            (&[0.3], &[0.1, 0.2]),
            (&[0.4, 0.4], &[0.4, 0.4, 0.4]),
            (
                &[0.1, 0.6, 0.35, 0.8, 0.05, 0.5],
                &[0.2, 0.45, 0.3, 0.15, 0.7, 0.25],
            ),
        ];
        for (x, y) in cases {
            let t = label_permutation_test(x, y, 100, &mut rng(0, Stream::LabelPermutation, 0, 0))
                .unwrap();
            let (count, total) = brute(x, y);
            assert!(t.exact);
            assert_eq!(t.n_permutations, total, "{x:?} {y:?}");
            assert_eq!(t.p_value, count as f64 / total as f64, "{x:?} {y:?}");
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            assert!((t.difference - (mean(x) - mean(y))).abs() < 1e-15);
        }
        // three of one sample, four of the other, fully separated: only the observed split and
        // its mirror (impossible here, sizes differ) are as extreme, so p = 1 / C(7, 3)
        let t = label_permutation_test(
            &[0.9, 0.7, 0.8],
            &[0.1, 0.3, 0.2, 0.4],
            100,
            &mut rng(0, Stream::LabelPermutation, 0, 0),
        )
        .unwrap();
        assert_eq!(t.p_value, 1.0 / 35.0);
        // identical values: every split ties, p = 1
        let t = label_permutation_test(
            &[0.4, 0.4],
            &[0.4, 0.4, 0.4],
            100,
            &mut rng(0, Stream::LabelPermutation, 0, 0),
        )
        .unwrap();
        assert_eq!(t.p_value, 1.0);
    }

    /// Above 65 536 splits the test samples; its p must lie within 4 binomial standard errors of
    /// the enumerated one (computed here by forcing the enumeration on the same data).
    #[test]
    fn the_monte_carlo_test_agrees_with_the_enumeration_and_repeats_its_bits() {
        // 10 + 10 values: C(20, 10) = 184 756 splits
        let x: Vec<f64> = (0..10).map(|i| 0.5 + 0.03 * f64::from(i % 7)).collect();
        let y: Vec<f64> = (0..10).map(|i| 0.45 + 0.04 * f64::from(i % 5)).collect();
        assert!(binomial_up_to_max(20, 10).is_none());
        let n = 20_000;
        let t =
            label_permutation_test(&x, &y, n, &mut rng(7, Stream::LabelPermutation, 0, 0)).unwrap();
        assert!(!t.exact);
        assert_eq!(t.n_permutations, n);
        // the exact p by the bitmask enumeration (2^20 masks)
        let (count, total) = brute(&x, &y);
        assert_eq!(total, 184_756);
        let exact = count as f64 / total as f64;
        let se = (exact * (1.0 - exact) / n as f64).sqrt();
        assert!(
            (t.p_value - exact).abs() <= 4.0 * se + 1.0 / n as f64,
            "{} vs {exact} (se {se})",
            t.p_value
        );
        assert!(
            exact > 0.01 && exact < 0.99,
            "{exact}: a case with a p worth estimating"
        );
        let again =
            label_permutation_test(&x, &y, n, &mut rng(7, Stream::LabelPermutation, 0, 0)).unwrap();
        assert_eq!(t.p_value.to_bits(), again.p_value.to_bits());
    }

    #[test]
    fn bad_samples_are_errors() {
        let mut r = rng(0, Stream::LabelPermutation, 0, 0);
        assert!(label_permutation_test(&[], &[1.0], 100, &mut r).is_err());
        assert!(label_permutation_test(&[1.0], &[f64::NAN], 100, &mut r).is_err());
        assert!(label_permutation_test(&[1.0], &[2.0], 99, &mut r).is_err());
    }

    #[test]
    fn binomials() {
        assert_eq!(binomial_up_to_max(7, 3), Some(35));
        assert_eq!(binomial_up_to_max(16, 8), Some(12_870));
        assert_eq!(binomial_up_to_max(5, 0), Some(1));
        assert_eq!(binomial_up_to_max(5, 5), Some(1));
        assert_eq!(binomial_up_to_max(18, 9), Some(48_620));
        assert_eq!(binomial_up_to_max(20, 10), None);
        assert_eq!(binomial_up_to_max(200, 100), None);
    }
}
