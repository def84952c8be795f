//! GLMM Eq. 8 (§5.3): the hand-designed distance legibility of a complete end-effector path,
//! its dataset normaliser and the per-study summary (legibility of successful rollouts, goal accuracy).
//!
//! L(ξ_{S→G*}) = Σ_{i=1..n} Σ_{g ∈ G, g ≠ g*} ‖g − s_i‖₂ / i
//!
//! over the 3-D end-effector states s_1 … s_n of the path (i counts from 1, so the first state has weight 1).
//! A high score means the path stays far from every non-target goal, early on.
//!
//! [`start_term`] splits a score into what the start state fixes and what the path adds.
//! [`Rollout`], [`Eq8Summary`] and [`summarise_rollouts`] are the one rollout summary (success rate,
//! goal accuracy, Eq. 8 of the successes) the studies build their tables on.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_finite, check_finite_points};

/// The Euclidean distance ‖a − b‖₂ that Eq. 8 sums (the one definition in the workspace; the
/// studies' diagnostics use it for start-state distances too).
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// The start term of Eq. 8: d(s_1, g) summed over the non-target goals g ≠ g*, times
/// H_n = Σ_{i≤n} 1/i, where n = `path.len()`.
///
/// This is the Eq. 8 score of a path of the same length that never left its start s_1. Because
/// Eq. 8 weights state i by 1/i, it is most of a path's score; [`distance_legibility`] minus this
/// term is what the path's shape (and speed) adds.
///
/// Unlike [`distance_legibility`] it does not check its input: an empty path gives 0 (an empty
/// sum), a `target` outside `0..goals.len()` sums over every goal, and non-finite coordinates
/// propagate.
///
/// ```
/// use glmm_metrics::{distance_legibility, start_term};
/// let goals = [[0.0, 0.1, 0.8], [0.0, -0.1, 0.8]];
/// let still = vec![[0.0, 0.0, 1.0]; 4]; // never moves: Eq. 8 is all start term
/// let l = distance_legibility(&still, &goals, 0)?;
/// assert!((start_term(&still, &goals, 0) - l).abs() < 1e-12);
/// # Ok::<(), glmm_metrics::Error>(())
/// ```
pub fn start_term(path: &[[f64; 3]], goals: &[[f64; 3]], target: usize) -> f64 {
    let Some(s1) = path.first() else {
        return 0.0;
    };
    let h_n: f64 = (1..=path.len()).map(|i| 1.0 / i as f64).sum();
    let d: f64 = goals
        .iter()
        .enumerate()
        .filter(|&(g, _)| g != target)
        .map(|(_, goal)| distance(s1, goal))
        .sum();
    d * h_n
}

/// GLMM Eq. 8: Σ_i Σ_{g≠g*} ‖g − s_i‖₂ / i for the path `path` (states s_1…s_n, i from 1), the goal
/// positions `goals` and the target index `target` (g* = `goals[target]`).
///
/// The path is used as given: the paper's path ends at g* (`s_len(ξ) = g*`); truncating a rollout at the
/// grasp (or not) is the caller's choice and changes the score. With a single goal the sum is empty and the
/// score is 0.
///
/// # Errors
/// Empty `path` or `goals`, `target` out of range, non-finite coordinates.
pub fn distance_legibility(path: &[[f64; 3]], goals: &[[f64; 3]], target: usize) -> Result<f64> {
    if path.is_empty() {
        return Err(Error::Empty { what: "path" });
    }
    if goals.is_empty() {
        return Err(Error::Empty { what: "goals" });
    }
    if target >= goals.len() {
        return Err(Error::TargetOutOfRange {
            what: "target",
            index: target,
            n_goals: goals.len(),
        });
    }
    check_finite_points("path", path)?;
    check_finite_points("goals", goals)?;
    let mut total = 0.0;
    for (g, goal) in goals.iter().enumerate() {
        if g != target {
            total += weighted_distance_sum(path, goal);
        }
    }
    Ok(total)
}

/// Σ_i ‖g − s_i‖ / i, in 4 independent lanes so the square roots and divisions pipeline (and vectorise).
fn weighted_distance_sum(path: &[[f64; 3]], g: &[f64; 3]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = path.chunks_exact(4);
    let rest = chunks.remainder();
    for (c, chunk) in chunks.enumerate() {
        let base = (4 * c + 1) as f64;
        for l in 0..4 {
            acc[l] += distance(g, &chunk[l]) / (base + l as f64);
        }
    }
    let done = path.len() - rest.len();
    let mut tail = 0.0;
    for (j, s) in rest.iter().enumerate() {
        tail += distance(g, s) / (done + j + 1) as f64;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// How an [`Eq8Normaliser`] takes its range from the dataset.
#[non_exhaustive]
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NormaliserMode {
    /// One min/max over all demonstrations (the paper: "max_{ξ∈D} L(ξ)", "min_{ξ∈D} L(ξ)").
    #[default]
    Global,
    /// A separate min/max per target goal (useful when the goals are not placed symmetrically).
    PerTarget,
}

/// Maps Eq. 8 scores linearly so that the fitting dataset's least legible path scores 0 and its most legible
/// scores 1: `(L − min) / (max − min)`.
///
/// The result is **not clipped**: a rollout more (less) legible than every demonstration scores above 1
/// (below 0), which is information the paper's box plots would otherwise hide.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Eq8Normaliser {
    mode: NormaliserMode,
    /// `(min, max)`: one entry for `Global`, one per target for `PerTarget`.
    ranges: Vec<(f64, f64)>,
}

impl Eq8Normaliser {
    /// Fits one global min/max over `scores` (the paper's normalisation).
    ///
    /// # Errors
    /// Empty or non-finite scores; all scores equal (the range would be 0).
    pub fn fit_global(scores: &[f64]) -> Result<Self> {
        let range = min_max("scores", scores)?;
        Ok(Self {
            mode: NormaliserMode::Global,
            ranges: vec![range],
        })
    }

    /// Fits a min/max per target: `targets[k]` is the target index of `scores[k]`, in `0..n_targets`.
    ///
    /// # Errors
    /// Length mismatch, empty/non-finite scores, a target out of range, a target with no score or with all
    /// scores equal.
    pub fn fit_per_target(scores: &[f64], targets: &[usize], n_targets: usize) -> Result<Self> {
        if targets.len() != scores.len() {
            return Err(Error::LengthMismatch {
                what: "targets",
                expected: scores.len(),
                found: targets.len(),
            });
        }
        if n_targets == 0 {
            return Err(Error::InvalidValue {
                field: "n_targets",
                value: "0".into(),
                reason: "must be >= 1",
            });
        }
        if scores.is_empty() {
            return Err(Error::Empty { what: "scores" });
        }
        check_finite("scores", scores)?;
        if let Some(&bad) = targets.iter().find(|&&t| t >= n_targets) {
            return Err(Error::TargetOutOfRange {
                what: "targets",
                index: bad,
                n_goals: n_targets,
            });
        }
        let mut ranges = Vec::with_capacity(n_targets);
        for t in 0..n_targets {
            let sub: Vec<f64> = scores
                .iter()
                .zip(targets)
                .filter(|(_, tt)| **tt == t)
                .map(|(s, _)| *s)
                .collect();
            if sub.is_empty() {
                return Err(Error::Degenerate {
                    what: "per-target Eq. 8 normaliser",
                    reason: format!("target {t} has no score in the dataset"),
                });
            }
            ranges.push(min_max("scores", &sub)?);
        }
        Ok(Self {
            mode: NormaliserMode::PerTarget,
            ranges,
        })
    }

    /// Fits in the given `mode` (`targets`/`n_targets` are ignored for `Global`).
    ///
    /// # Errors
    /// As [`Eq8Normaliser::fit_global`] / [`Eq8Normaliser::fit_per_target`].
    pub fn fit(
        scores: &[f64],
        targets: &[usize],
        n_targets: usize,
        mode: NormaliserMode,
    ) -> Result<Self> {
        match mode {
            NormaliserMode::Global => Self::fit_global(scores),
            NormaliserMode::PerTarget => Self::fit_per_target(scores, targets, n_targets),
        }
    }

    /// Fits on a dataset of rollouts/demonstrations: every successful one (`lifted.is_some()`) is scored
    /// with g* = the lifted goal, failures are skipped (as in [`summarise_rollouts`]). In `PerTarget` mode
    /// the number of targets is the episodes' goal count, which must be the same for all.
    ///
    /// # Errors
    /// No successful rollout; inconsistent goal counts (`PerTarget`); any [`distance_legibility`] error;
    /// as [`Eq8Normaliser::fit`].
    pub fn fit_rollouts(rollouts: &[Rollout<'_>], mode: NormaliserMode) -> Result<Self> {
        let mut scores = Vec::with_capacity(rollouts.len());
        let mut targets = Vec::with_capacity(rollouts.len());
        let n_targets = rollouts.first().map_or(0, |r| r.goals.len());
        for r in rollouts {
            let Some(lifted) = r.lifted else { continue };
            if mode == NormaliserMode::PerTarget && r.goals.len() != n_targets {
                return Err(Error::LengthMismatch {
                    what: "goals",
                    expected: n_targets,
                    found: r.goals.len(),
                });
            }
            scores.push(distance_legibility(r.path, r.goals, lifted)?);
            targets.push(lifted);
        }
        if scores.is_empty() {
            return Err(Error::Empty {
                what: "successful rollouts",
            });
        }
        Self::fit(&scores, &targets, n_targets, mode)
    }

    /// The mode this normaliser was fitted in.
    pub fn mode(&self) -> NormaliserMode {
        self.mode
    }

    /// `(min, max)` used for `target` (the global range in `Global` mode, whatever `target` is).
    ///
    /// # Errors
    /// `target` out of range in `PerTarget` mode.
    pub fn range(&self, target: usize) -> Result<(f64, f64)> {
        match self.mode {
            NormaliserMode::Global => Ok(self.ranges[0]),
            NormaliserMode::PerTarget => {
                self.ranges
                    .get(target)
                    .copied()
                    .ok_or(Error::TargetOutOfRange {
                        what: "target",
                        index: target,
                        n_goals: self.ranges.len(),
                    })
            }
        }
    }

    /// `(score − min) / (max − min)`, unclipped.
    ///
    /// # Errors
    /// Non-finite `score`; `target` out of range in `PerTarget` mode.
    pub fn normalise(&self, score: f64, target: usize) -> Result<f64> {
        if !score.is_finite() {
            return Err(Error::NonFinite {
                what: "score",
                index: 0,
                value: score,
            });
        }
        let (lo, hi) = self.range(target)?;
        Ok((score - lo) / (hi - lo))
    }
}

fn min_max(what: &'static str, xs: &[f64]) -> Result<(f64, f64)> {
    if xs.is_empty() {
        return Err(Error::Empty { what });
    }
    check_finite(what, xs)?;
    let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi <= lo {
        return Err(Error::Degenerate {
            what: "Eq. 8 normaliser",
            reason: format!(
                "all {} scores equal {lo}; the range max - min is 0",
                xs.len()
            ),
        });
    }
    Ok((lo, hi))
}

/// One evaluated rollout (or demonstration) as the GLMM study sees it: a borrowed view, so a study
/// can keep its own owned records and summarise them with [`summarise_rollouts`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rollout<'a> {
    /// End-effector positions (the states s_i of Eq. 8).
    pub path: &'a [[f64; 3]],
    /// The goal positions of this episode (e.g. the cubes' start positions; they vary per reset).
    pub goals: &'a [[f64; 3]],
    /// The goal actually reached (block lifted); `None` = the task failed.
    pub lifted: Option<usize>,
    /// The goal the policy was commanded to reach (goal-conditioned policies), `None` otherwise.
    pub commanded: Option<usize>,
}

/// Summary of a set of rollouts under Eq. 8, following the paper's rules: failed rollouts are not scored;
/// a successful rollout is scored with g* = the block actually lifted.
///
/// This is **the** rollout summary of the workspace (success rate, goal accuracy, raw and normalised
/// Eq. 8 of the successes): a study keeps its own owned rollout records and borrows them as
/// [`Rollout`]s to build its tables on [`summarise_rollouts`], rather than re-deriving these ratios.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Eq8Summary {
    /// Number of rollouts.
    pub n_rollouts: usize,
    /// Number with `lifted.is_some()`.
    pub n_successful: usize,
    /// `n_successful / n_rollouts`.
    pub success_rate: f64,
    /// Index (into the input) of each scored rollout.
    pub scored: Vec<usize>,
    /// Raw Eq. 8 score of each scored rollout.
    pub raw: Vec<f64>,
    /// Normalised (unclipped) legibility of each scored rollout.
    pub legibility: Vec<f64>,
    /// Successful rollouts that had a commanded goal.
    pub n_commanded_successful: usize,
    /// Rollouts with a commanded goal (successful or not).
    pub n_commanded: usize,
    /// Rollouts that lifted the commanded block.
    pub n_goal_correct: usize,
    /// `n_goal_correct / n_commanded_successful`: of the successful goal-conditioned rollouts, the fraction
    /// that lifted the commanded block. `None` without such rollouts.
    pub goal_accuracy: Option<f64>,
    /// `n_goal_correct / n_commanded`: the commanded block was lifted, over all goal-conditioned rollouts.
    /// `None` without goal-conditioned rollouts.
    pub commanded_success_rate: Option<f64>,
}

/// Scores and summarises rollouts (see [`Eq8Summary`]).
///
/// # Errors
/// Empty `rollouts`; any error of [`distance_legibility`] / [`Eq8Normaliser::normalise`] for a successful
/// rollout; a `commanded` index out of range.
pub fn summarise_rollouts(
    rollouts: &[Rollout<'_>],
    normaliser: &Eq8Normaliser,
) -> Result<Eq8Summary> {
    if rollouts.is_empty() {
        return Err(Error::Empty { what: "rollouts" });
    }
    let mut s = Eq8Summary {
        n_rollouts: rollouts.len(),
        n_successful: 0,
        success_rate: 0.0,
        scored: vec![],
        raw: vec![],
        legibility: vec![],
        n_commanded_successful: 0,
        n_commanded: 0,
        n_goal_correct: 0,
        goal_accuracy: None,
        commanded_success_rate: None,
    };
    for (k, r) in rollouts.iter().enumerate() {
        if let Some(c) = r.commanded {
            if c >= r.goals.len() {
                return Err(Error::TargetOutOfRange {
                    what: "commanded",
                    index: c,
                    n_goals: r.goals.len(),
                });
            }
            s.n_commanded += 1;
        }
        let Some(lifted) = r.lifted else { continue };
        let raw = distance_legibility(r.path, r.goals, lifted)?;
        s.n_successful += 1;
        s.scored.push(k);
        s.raw.push(raw);
        s.legibility.push(normaliser.normalise(raw, lifted)?);
        if let Some(c) = r.commanded {
            s.n_commanded_successful += 1;
            if c == lifted {
                s.n_goal_correct += 1;
            }
        }
    }
    s.success_rate = s.n_successful as f64 / s.n_rollouts as f64;
    if s.n_commanded_successful > 0 {
        s.goal_accuracy = Some(s.n_goal_correct as f64 / s.n_commanded_successful as f64);
    }
    if s.n_commanded > 0 {
        s.commanded_success_rate = Some(s.n_goal_correct as f64 / s.n_commanded as f64);
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// Eq. 8 written literally: Σ_i Σ_{g≠g*} ‖g − s_i‖ / i.
    fn naive(path: &[[f64; 3]], goals: &[[f64; 3]], target: usize) -> f64 {
        let mut l = 0.0;
        for (i, s) in path.iter().enumerate() {
            for (g, goal) in goals.iter().enumerate() {
                if g != target {
                    l += distance(goal, s) / (i + 1) as f64;
                }
            }
        }
        l
    }

    fn point() -> impl Strategy<Value = [f64; 3]> {
        prop::array::uniform3(-1.0f64..1.0)
    }

    proptest! {
        #[test]
        fn matches_the_literal_formula_and_is_translation_invariant(
            path in prop::collection::vec(point(), 1..45),
            goals in prop::collection::vec(point(), 1..4),
            shift in point(),
            t in 0usize..4,
        ) {
            let target = t % goals.len();
            let l = distance_legibility(&path, &goals, target).unwrap();
            prop_assert!((l - naive(&path, &goals, target)).abs() <= 1e-12 * l.max(1.0));
            let mv = |v: &[[f64; 3]]| -> Vec<[f64; 3]> {
                v.iter().map(|p| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]]).collect()
            };
            let l2 = distance_legibility(&mv(&path), &mv(&goals), target).unwrap();
            prop_assert!((l - l2).abs() <= 1e-9 * l.max(1.0));
        }

        #[test]
        fn normaliser_sends_dataset_min_to_0_and_max_to_1(
            scores in prop::collection::vec(-1e3f64..1e3, 2..40),
        ) {
            let lo = scores.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            prop_assume!(hi > lo);
            let n = Eq8Normaliser::fit_global(&scores).unwrap();
            prop_assert_eq!(n.normalise(lo, 0).unwrap(), 0.0);
            prop_assert_eq!(n.normalise(hi, 0).unwrap(), 1.0);
            for s in &scores {
                let v = n.normalise(*s, 0).unwrap();
                prop_assert!((0.0..=1.0).contains(&v));
            }
        }
    }

    #[test]
    fn hand_computed_two_goals() {
        // goals g0 = origin (target), g1 = (3,4,0). States (3,4,12): ‖g1−s‖ = 12; (0,0,0): 5; (3,0,0): 4.
        // L = 12/1 + 5/2 + 4/3 = 15.8333…
        let goals = [[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]];
        let path = [[3.0, 4.0, 12.0], [0.0, 0.0, 0.0], [3.0, 0.0, 0.0]];
        let l = distance_legibility(&path, &goals, 0).unwrap();
        assert_relative_eq!(l, 12.0 + 2.5 + 4.0 / 3.0, epsilon = 1e-12);
        // target 1: distances to g0 are 13, 0, 3 → 13 + 0 + 1 = 14
        let l1 = distance_legibility(&path, &goals, 1).unwrap();
        assert_relative_eq!(l1, 14.0, epsilon = 1e-12);
    }

    #[test]
    fn hand_computed_three_goals_sums_non_targets() {
        let goals = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0]];
        let path = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        // target 2: each state contributes 1 + 2 = 3, weights 1 and 1/2 → 4.5
        assert_relative_eq!(
            distance_legibility(&path, &goals, 2).unwrap(),
            4.5,
            epsilon = 1e-12
        );
    }

    /// The copy this replaced (`glmm_study::diagnostics::{dist3, eq8_start_term}`), literally.
    fn start_term_original(path: &[[f64; 3]], goals: &[[f64; 3]], target: usize) -> f64 {
        let dist3 = |a: &[f64; 3], b: &[f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let Some(s1) = path.first() else {
            return 0.0;
        };
        let h_n: f64 = (1..=path.len()).map(|i| 1.0 / i as f64).sum();
        let d: f64 = goals
            .iter()
            .enumerate()
            .filter(|&(g, _)| g != target)
            .map(|(_, goal)| dist3(s1, goal))
            .sum();
        d * h_n
    }

    #[test]
    fn start_term_by_hand() {
        let goals = [[0.0, 0.1, 0.8], [0.0, -0.1, 0.8]];
        // s_1 is 0.5 from goal 1 (a 3-4-5 triangle scaled by 0.1); H_3 = 11/6
        let path = [[0.0, 0.2, 0.4], [9.0, 9.0, 9.0], [-9.0, 0.0, 1.0]];
        assert_relative_eq!(
            start_term(&path, &goals, 0),
            0.5 * 11.0 / 6.0,
            epsilon = 1e-15
        );
        assert_eq!(start_term(&[], &goals, 0), 0.0);
        // a path that never moves scores its start term
        let still = vec![[0.3, 0.0, 1.0]; 7];
        assert_relative_eq!(
            start_term(&still, &goals, 1),
            distance_legibility(&still, &goals, 1).unwrap(),
            max_relative = 1e-14
        );
    }

    proptest! {
        #[test]
        fn start_term_is_bit_identical_to_the_study_copy_it_replaced(
            path in prop::collection::vec(point(), 0..45),
            goals in prop::collection::vec(point(), 1..4),
            t in 0usize..5,
        ) {
            let (a, b) = (start_term(&path, &goals, t), start_term_original(&path, &goals, t));
            prop_assert_eq!(a.to_bits(), b.to_bits());
        }
    }

    #[test]
    fn single_goal_scores_zero() {
        assert_eq!(
            distance_legibility(&[[1.0, 2.0, 3.0]], &[[0.0; 3]], 0).unwrap(),
            0.0
        );
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let g = [[0.0; 3], [1.0, 0.0, 0.0]];
        assert_eq!(
            distance_legibility(&[], &g, 0),
            Err(Error::Empty { what: "path" })
        );
        assert_eq!(
            distance_legibility(&[[0.0; 3]], &[], 0),
            Err(Error::Empty { what: "goals" })
        );
        assert_eq!(
            distance_legibility(&[[0.0; 3]], &g, 2),
            Err(Error::TargetOutOfRange {
                what: "target",
                index: 2,
                n_goals: 2
            })
        );
        assert!(matches!(
            distance_legibility(&[[0.0; 3], [0.0, f64::NAN, 0.0]], &g, 0),
            Err(Error::NonFinite {
                what: "path",
                index: 4,
                ..
            })
        ));
        assert!(matches!(
            distance_legibility(&[[0.0; 3]], &[[0.0; 3], [f64::INFINITY, 0.0, 0.0]], 0),
            Err(Error::NonFinite {
                what: "goals",
                index: 3,
                ..
            })
        ));
    }

    #[test]
    fn normaliser_maps_dataset_extremes_to_0_and_1_unclipped() {
        let scores = [3.0, 7.0, 5.0, 11.0];
        let n = Eq8Normaliser::fit_global(&scores).unwrap();
        assert_eq!(n.normalise(3.0, 0).unwrap(), 0.0);
        assert_eq!(n.normalise(11.0, 1).unwrap(), 1.0);
        assert_relative_eq!(n.normalise(5.0, 0).unwrap(), 0.25, epsilon = 1e-15);
        assert_relative_eq!(n.normalise(15.0, 0).unwrap(), 1.5, epsilon = 1e-15); // not clipped
        assert_relative_eq!(n.normalise(1.0, 0).unwrap(), -0.25, epsilon = 1e-15);
    }

    #[test]
    fn per_target_normaliser() {
        let scores = [3.0, 7.0, 10.0, 20.0, 15.0];
        let targets = [0, 0, 1, 1, 1];
        let n = Eq8Normaliser::fit_per_target(&scores, &targets, 2).unwrap();
        assert_eq!(n.normalise(3.0, 0).unwrap(), 0.0);
        assert_eq!(n.normalise(7.0, 0).unwrap(), 1.0);
        assert_eq!(n.normalise(10.0, 1).unwrap(), 0.0);
        assert_eq!(n.normalise(20.0, 1).unwrap(), 1.0);
        assert_relative_eq!(n.normalise(15.0, 1).unwrap(), 0.5, epsilon = 1e-15);
        assert_eq!(
            n.normalise(1.0, 2),
            Err(Error::TargetOutOfRange {
                what: "target",
                index: 2,
                n_goals: 2
            })
        );
        let json = serde_json::to_string(&n).unwrap();
        assert_eq!(serde_json::from_str::<Eq8Normaliser>(&json).unwrap(), n);
    }

    #[test]
    fn normaliser_bad_inputs() {
        assert_eq!(
            Eq8Normaliser::fit_global(&[]),
            Err(Error::Empty { what: "scores" })
        );
        assert!(matches!(
            Eq8Normaliser::fit_global(&[2.0, 2.0]),
            Err(Error::Degenerate { .. })
        ));
        assert!(matches!(
            Eq8Normaliser::fit_global(&[2.0, f64::NAN]),
            Err(Error::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            Eq8Normaliser::fit_per_target(&[1.0, 2.0], &[0], 2),
            Err(Error::LengthMismatch {
                what: "targets",
                expected: 2,
                found: 1
            })
        ));
        assert!(matches!(
            Eq8Normaliser::fit_per_target(&[1.0, 2.0], &[0, 5], 2),
            Err(Error::TargetOutOfRange { index: 5, .. })
        ));
        // target 1 has no demonstration
        assert!(matches!(
            Eq8Normaliser::fit_per_target(&[1.0, 2.0], &[0, 0], 2),
            Err(Error::Degenerate { .. })
        ));
        let n = Eq8Normaliser::fit_global(&[0.0, 1.0]).unwrap();
        assert!(matches!(
            n.normalise(f64::NAN, 0),
            Err(Error::NonFinite { what: "score", .. })
        ));
    }

    #[test]
    fn fit_rollouts_uses_successes_and_lifted_goal() {
        let goals = [[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]];
        let path = [[3.0, 4.0, 12.0], [0.0, 0.0, 0.0], [3.0, 0.0, 0.0]];
        let short = [[0.0, 0.0, 0.0]];
        let demos = [
            Rollout {
                path: &path,
                goals: &goals,
                lifted: Some(0),
                commanded: None,
            }, // 15.8333…
            Rollout {
                path: &path,
                goals: &goals,
                lifted: Some(1),
                commanded: None,
            }, // 14
            Rollout {
                path: &short,
                goals: &goals,
                lifted: Some(0),
                commanded: None,
            }, // 5
            Rollout {
                path: &short,
                goals: &goals,
                lifted: None,
                commanded: None,
            }, // skipped
        ];
        let n = Eq8Normaliser::fit_rollouts(&demos, NormaliserMode::Global).unwrap();
        let (lo, hi) = n.range(0).unwrap();
        assert_relative_eq!(lo, 5.0, epsilon = 1e-12);
        assert_relative_eq!(hi, 12.0 + 2.5 + 4.0 / 3.0, epsilon = 1e-12);
        // per target: target 1 has a single score, so its range is empty → typed error
        assert!(matches!(
            Eq8Normaliser::fit_rollouts(&demos, NormaliserMode::PerTarget),
            Err(Error::Degenerate { .. })
        ));
        assert_eq!(
            Eq8Normaliser::fit_rollouts(&demos[3..], NormaliserMode::Global),
            Err(Error::Empty {
                what: "successful rollouts"
            })
        );
    }

    #[test]
    fn summary_scores_only_successes_with_lifted_goal() {
        let goals = [[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]];
        let path = [[3.0, 4.0, 12.0], [0.0, 0.0, 0.0], [3.0, 0.0, 0.0]];
        let norm = Eq8Normaliser::fit_global(&[10.0, 20.0]).unwrap();
        let rollouts = [
            Rollout {
                path: &path,
                goals: &goals,
                lifted: Some(0),
                commanded: Some(0),
            }, // correct, L = 15.8333
            Rollout {
                path: &path,
                goals: &goals,
                lifted: None,
                commanded: Some(1),
            }, // failed: not scored
            Rollout {
                path: &path,
                goals: &goals,
                lifted: Some(1),
                commanded: Some(0),
            }, // wrong block, L = 14
        ];
        let s = summarise_rollouts(&rollouts, &norm).unwrap();
        assert_eq!(
            (
                s.n_rollouts,
                s.n_successful,
                s.n_commanded,
                s.n_commanded_successful
            ),
            (3, 2, 3, 2)
        );
        assert_eq!(s.scored, vec![0, 2]);
        assert_relative_eq!(s.raw[0], 12.0 + 2.5 + 4.0 / 3.0, epsilon = 1e-12);
        assert_relative_eq!(s.raw[1], 14.0, epsilon = 1e-12); // g* = lifted block 1, not the commanded 0
        assert_relative_eq!(s.legibility[1], 0.4, epsilon = 1e-12);
        assert_relative_eq!(s.success_rate, 2.0 / 3.0, epsilon = 1e-15);
        assert_eq!(s.n_goal_correct, 1);
        assert_eq!(s.goal_accuracy, Some(0.5));
        assert_relative_eq!(
            s.commanded_success_rate.unwrap(),
            1.0 / 3.0,
            epsilon = 1e-15
        );
        // unconditioned rollouts: no goal accuracy
        let unc = [Rollout {
            path: &path,
            goals: &goals,
            lifted: Some(0),
            commanded: None,
        }];
        let s = summarise_rollouts(&unc, &norm).unwrap();
        assert_eq!((s.goal_accuracy, s.commanded_success_rate), (None, None));
        let bad = [Rollout {
            path: &path,
            goals: &goals,
            lifted: Some(2),
            commanded: None,
        }];
        assert!(matches!(
            summarise_rollouts(&bad, &norm),
            Err(Error::TargetOutOfRange { index: 2, .. })
        ));
        let bad = [Rollout {
            path: &path,
            goals: &goals,
            lifted: None,
            commanded: Some(7),
        }];
        assert!(matches!(
            summarise_rollouts(&bad, &norm),
            Err(Error::TargetOutOfRange {
                what: "commanded",
                index: 7,
                ..
            })
        ));
        assert_eq!(
            summarise_rollouts(&[], &norm),
            Err(Error::Empty { what: "rollouts" })
        );
    }
}
