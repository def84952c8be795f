//! Table 1 (success rate) and Table 2 (Eq. 8 legibility, mean ± std) in the paper's layout, plus
//! what the paper leaves out: goal accuracy, the number of rollouts that entered the legibility
//! mean, box-plot statistics, the GLMM variants, and Welch's t-test of GLMM (and its variants)
//! against each baseline.
//!
//! Legibility is evaluated only for successful rollouts, with g* = the block actually lifted, and
//! normalised by the Eq. 8 normaliser fitted on the demonstrations (0 = least legible demo,
//! 1 = most legible; not clipped, so a rollout may score outside [0, 1]).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use glmm_metrics::{self as eq8, Eq8Normaliser, Eq8Summary};
use legible_stats::{self as stats, BoxStats};
use serde::{Deserialize, Serialize};

use super::policies::Algorithm;
use super::rollouts::{Failure, Rollout, Runs};
use crate::error::Result;

/// The results of one algorithm, built on the workspace's one rollout summary
/// ([`eq8::summarise_rollouts`] over [`Rollout::as_eq8`]); the field names are the study's
/// (`goal_accuracy` is `glmm-metrics`' `commanded_success_rate`, `goal_accuracy_of_successes` its
/// `goal_accuracy`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct AlgorithmResult {
    /// The algorithm (serialised as its display name: "VAE", "G-VAE", "GLMM", variants).
    pub name: Algorithm,
    /// Rollouts run.
    pub n_rollouts: usize,
    /// Rollouts that lifted a block.
    pub n_successes: usize,
    /// Table 1: n_successes / n_rollouts.
    pub success_rate: f64,
    /// Rollouts that lifted the commanded block.
    pub n_goal_correct: usize,
    /// n_goal_correct / n_rollouts (chance is about success_rate / 2 for the unconditioned VAE).
    pub goal_accuracy: f64,
    /// n_goal_correct / n_successes (None without successes).
    pub goal_accuracy_of_successes: Option<f64>,
    /// With more than two goals (issue 30): per commanded cube (`cube0` = red, `cube1` = green,
    /// `cube2` …), the fraction of its rollouts that lifted it. Empty, and omitted from the JSON,
    /// with two goals (whose summaries are unchanged).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub goal_accuracy_by_goal: BTreeMap<String, f64>,
    /// Table 2: mean normalised legibility over the successful rollouts (None without successes).
    pub legibility_mean: Option<f64>,
    /// Population standard deviation (ddof = 0, numpy's `np.std`) of the same.
    pub legibility_std: Option<f64>,
    /// Mean raw Eq. 8 score over the successful rollouts.
    pub legibility_raw_mean: Option<f64>,
    /// Box-plot statistics of the normalised legibility (Fig. 4; matplotlib's convention).
    pub legibility_box: Option<BoxStats>,
    /// Mean episode length of the successful rollouts (control steps).
    pub mean_steps_success: Option<f64>,
    /// Normalised legibility of each successful rollout, in rollout order.
    pub legibility: Vec<f64>,
    /// Failed rollouts by reason ("timeout", "table_penetration"; every reason listed, zeros
    /// included).
    pub failures: BTreeMap<String, usize>,
    /// The second legibility measure beside Eq. 8 ([`crate::posterior_legibility`]): mean Dragan
    /// legibility of the successful rollouts (None without successes, or before it is measured).
    #[serde(default)]
    pub posterior_legibility_mean: Option<f64>,
    /// Its population std (ddof 0).
    #[serde(default)]
    pub posterior_legibility_std: Option<f64>,
    /// Dragan legibility of each successful rollout, in rollout order.
    #[serde(default)]
    pub posterior_legibility: Vec<f64>,
}

/// Welch's t-test of `a` against `b` on the normalised legibility.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Comparison {
    /// First algorithm (GLMM or a variant, or a diffusion algorithm).
    pub a: Algorithm,
    /// Second algorithm (a baseline, or GLMM for a diffusion algorithm).
    pub b: Algorithm,
    /// Mean legibility of a minus that of b.
    pub mean_difference: f64,
    /// Welch's t statistic.
    pub t: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

/// Tables 1 and 2 with the extras.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Tables {
    /// One entry per algorithm, in display order.
    pub algorithms: Vec<AlgorithmResult>,
    /// GLMM and its variants against each baseline, and the diffusion actor's algorithms
    /// against each baseline and GLMM (none where a side has < 2 successes).
    pub comparisons: Vec<Comparison>,
}

/// The baselines the comparisons are made against.
pub const BASELINES: [Algorithm; 2] = [Algorithm::Vae, Algorithm::GVae];

/// The summary of no rollout (what [`eq8::summarise_rollouts`] refuses): rates 0, nothing scored.
fn empty_summary() -> Eq8Summary {
    Eq8Summary {
        n_rollouts: 0,
        n_successful: 0,
        success_rate: 0.0,
        scored: Vec::new(),
        raw: Vec::new(),
        legibility: Vec::new(),
        n_commanded_successful: 0,
        n_commanded: 0,
        n_goal_correct: 0,
        goal_accuracy: None,
        commanded_success_rate: None,
    }
}

/// Score one algorithm's rollouts: [`eq8::summarise_rollouts`] (success rate, goal accuracy,
/// Eq. 8 of the successes with g* = the lifted cube, normalised) plus the study's statistics of
/// it (mean ± std, box, mean episode length). No rollout gives rates of 0.
pub(crate) fn algorithm_result(
    algorithm: Algorithm,
    rollouts: &[Rollout],
    normaliser: &Eq8Normaliser,
) -> Result<AlgorithmResult> {
    let s = if rollouts.is_empty() {
        empty_summary()
    } else {
        let views: Vec<eq8::Rollout<'_>> = rollouts.iter().map(Rollout::as_eq8).collect();
        eq8::summarise_rollouts(&views, normaliser)?
    };
    let (legibility_mean, legibility_std) = if s.legibility.is_empty() {
        (None, None)
    } else {
        let ms = stats::mean_std(&s.legibility, 0)?;
        (Some(ms.mean), Some(ms.std))
    };
    let legibility_raw_mean = if s.raw.is_empty() {
        None
    } else {
        Some(s.raw.iter().sum::<f64>() / s.raw.len() as f64)
    };
    let legibility_box = if s.legibility.is_empty() {
        None
    } else {
        Some(stats::box_stats(&s.legibility)?)
    };
    let mean_steps_success = if s.scored.is_empty() {
        None
    } else {
        Some(
            s.scored
                .iter()
                .map(|&k| rollouts[k].steps as f64)
                .sum::<f64>()
                / s.n_successful as f64,
        )
    };
    let n_goals = rollouts.first().map_or(2, |r| r.goals.len());
    let goal_accuracy_by_goal = if n_goals == 2 {
        BTreeMap::new()
    } else {
        (0..n_goals)
            .filter_map(|g| {
                let commanded: Vec<&Rollout> =
                    rollouts.iter().filter(|r| r.commanded == g).collect();
                (!commanded.is_empty()).then(|| {
                    let correct = commanded.iter().filter(|r| r.goal_correct()).count();
                    (format!("cube{g}"), correct as f64 / commanded.len() as f64)
                })
            })
            .collect()
    };
    Ok(AlgorithmResult {
        name: algorithm,
        n_rollouts: s.n_rollouts,
        n_successes: s.n_successful,
        success_rate: s.success_rate,
        n_goal_correct: s.n_goal_correct,
        goal_accuracy: s.commanded_success_rate.unwrap_or(0.0),
        goal_accuracy_of_successes: s.goal_accuracy,
        goal_accuracy_by_goal,
        legibility_mean,
        legibility_std,
        legibility_raw_mean,
        legibility_box,
        mean_steps_success,
        legibility: s.legibility,
        failures: Failure::ALL
            .iter()
            .map(|&f| {
                let n = rollouts.iter().filter(|r| r.failure == Some(f)).count();
                (f.name().to_string(), n)
            })
            .collect(),
        posterior_legibility_mean: None,
        posterior_legibility_std: None,
        posterior_legibility: Vec::new(),
    })
}

/// Score every algorithm and compare GLMM and its variants against the baselines, and the
/// diffusion actor's algorithms against the baselines and GLMM.
pub(crate) fn build(runs: &Runs, normaliser: &Eq8Normaliser) -> Result<Tables> {
    let algorithms = runs
        .iter()
        .map(|(&alg, r)| algorithm_result(alg, r, normaliser))
        .collect::<Result<Vec<_>>>()?;
    let mut comparisons = Vec::new();
    for a in algorithms
        .iter()
        .filter(|a| a.name.is_glmm() || a.name.is_diffusion())
    {
        let against = |b: &&AlgorithmResult| {
            BASELINES.contains(&b.name) || (a.name.is_diffusion() && b.name == Algorithm::GLMM)
        };
        for b in algorithms.iter().filter(against) {
            if a.legibility.len() < 2 || b.legibility.len() < 2 {
                continue;
            }
            let test = stats::welch_t_test(&a.legibility, &b.legibility)?;
            comparisons.push(Comparison {
                a: a.name,
                b: b.name,
                mean_difference: a.legibility_mean.unwrap_or(f64::NAN)
                    - b.legibility_mean.unwrap_or(f64::NAN),
                t: test.statistic,
                p_value: test.p_value,
            });
        }
    }
    Ok(Tables {
        algorithms,
        comparisons,
    })
}

/// The paper's number style: two decimals, no leading zero (".97", "-.05").
pub(crate) fn paper_number(x: f64) -> String {
    let s = format!("{x:.2}");
    if let Some(rest) = s.strip_prefix("0.") {
        format!(".{rest}")
    } else if let Some(rest) = s.strip_prefix("-0.") {
        format!("-.{rest}")
    } else {
        s
    }
}

fn opt(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map(f).unwrap_or_else(|| "—".to_string())
}

impl Tables {
    /// The result of an algorithm.
    pub fn get(&self, algorithm: &Algorithm) -> Option<&AlgorithmResult> {
        self.algorithms.iter().find(|a| a.name == *algorithm)
    }

    /// The Welch test of `a` against `b`.
    pub fn comparison(&self, a: &Algorithm, b: &Algorithm) -> Option<&Comparison> {
        self.comparisons.iter().find(|c| c.a == *a && c.b == *b)
    }

    /// Table 1 in the paper's layout.
    pub fn table1(&self) -> String {
        let n = self.get(&Algorithm::Vae).map(|a| a.n_rollouts).unwrap_or(0);
        let mut s = format!(
            "Table 1. Success rate of generative algorithms taken after {n} task rollouts.\n\n"
        );
        let _ = writeln!(s, "{:<30}SUCCESS RATE", "ALGORITHM");
        for a in &self.algorithms {
            let _ = writeln!(s, "{:<30}{}", a.name, paper_number(a.success_rate));
        }
        s
    }

    /// Table 2 in the paper's layout.
    pub fn table2(&self) -> String {
        let mut s = String::from(
            "Table 2. Average legibility of generative algorithm as measured by Equation 8. \
             Legibility of 1 corresponds to maximum legibility in training data, legibility of 0 \
             corresponds to minimum.\n\n",
        );
        let _ = writeln!(s, "{:<30}AVERAGE LEGIBILITY", "ALGORITHM");
        for a in &self.algorithms {
            let cell = match (a.legibility_mean, a.legibility_std) {
                (Some(m), Some(sd)) => format!("{} ± {sd:.2}", paper_number(m)),
                _ => "— (no successful rollout)".to_string(),
            };
            let _ = writeln!(s, "{:<30}{}", a.name, cell);
        }
        s
    }

    /// Goal accuracy, legibility sample sizes, medians and the Welch tests.
    pub fn extras(&self) -> String {
        let mut s = String::from("Beyond the paper: goal accuracy and sample sizes.\n\n");
        let _ = writeln!(
            s,
            "{:<30}{:>10}{:>12}{:>14}{:>10}{:>10}{:>12}",
            "ALGORITHM", "SUCCESS", "GOAL ACC.", "ACC.|SUCCESS", "N(LEG.)", "MEDIAN", "MEAN STEPS"
        );
        for a in &self.algorithms {
            let _ = writeln!(
                s,
                "{:<30}{:>10}{:>12}{:>14}{:>10}{:>10}{:>12}",
                a.name,
                format!("{}/{}", a.n_successes, a.n_rollouts),
                paper_number(a.goal_accuracy),
                opt(a.goal_accuracy_of_successes, paper_number),
                a.legibility.len(),
                opt(a.legibility_box.as_ref().map(|b| b.median), paper_number),
                opt(a.mean_steps_success, |x| format!("{x:.1}")),
            );
        }
        if let Some(first) = self
            .algorithms
            .iter()
            .find(|a| !a.goal_accuracy_by_goal.is_empty())
        {
            let _ = writeln!(s, "\nGoal accuracy by commanded cube:\n");
            let _ = write!(s, "{:<30}", "ALGORITHM");
            for k in first.goal_accuracy_by_goal.keys() {
                let _ = write!(s, "{:>8}", k.to_uppercase());
            }
            let _ = writeln!(s);
            for a in &self.algorithms {
                let _ = write!(s, "{:<30}", a.name);
                for v in a.goal_accuracy_by_goal.values() {
                    let _ = write!(s, "{:>8}", paper_number(*v));
                }
                let _ = writeln!(s);
            }
        }
        let _ = writeln!(s, "\nFailed rollouts by reason:\n");
        let _ = write!(s, "{:<30}", "ALGORITHM");
        for f in Failure::ALL {
            let _ = write!(s, "{:>20}", f.name().to_uppercase());
        }
        let _ = writeln!(s);
        for a in &self.algorithms {
            let _ = write!(s, "{:<30}", a.name);
            for f in Failure::ALL {
                let _ = write!(s, "{:>20}", a.failures.get(f.name()).copied().unwrap_or(0));
            }
            let _ = writeln!(s);
        }
        if !self.comparisons.is_empty() {
            let _ = writeln!(s, "\nWelch's t-test on legibility (two-sided):\n");
            for c in &self.comparisons {
                let _ = writeln!(
                    s,
                    "{:<30} vs {:<8} Δmean = {:+.3}   t = {:+.3}   p = {:.3e}",
                    c.a, c.b, c.mean_difference, c.t, c.p_value
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policies::GlmmVariant;
    use approx::assert_relative_eq;

    /// A rollout whose Eq. 8 score is exactly `raw`: its path is one point `raw` metres from the
    /// cube it did not lift (Eq. 8 of a one-point path is that distance).
    fn rollout(index: usize, commanded: usize, lifted: Option<usize>, raw: Option<f64>) -> Rollout {
        let goals = vec![[0.5, -0.1, 0.82], [0.5, 0.1, 0.82]];
        let tcp = match (lifted, raw) {
            (Some(t), Some(d)) => {
                let g = goals[1 - t];
                vec![[g[0] + d, g[1], g[2]]]
            }
            _ => vec![[0.0; 3]; 10 + index],
        };
        let r = Rollout {
            index,
            env_seed: index as u64,
            commanded,
            success: lifted.is_some(),
            lifted,
            steps: 10 + index,
            tcp,
            goals,
            legibility_raw: raw,
            failure: lifted.is_none().then_some(Failure::Timeout),
            frames: Vec::new(),
        };
        if let (Some(t), Some(d)) = (lifted, raw) {
            let l = glmm_metrics::distance_legibility(&r.tcp, &r.goals, t).unwrap();
            assert!((l - d).abs() <= 1e-15 * d.max(1.0), "{l} vs {d}");
        }
        r
    }

    #[test]
    fn failures_are_dropped_and_goal_accuracy_counts_the_commanded_block() {
        // Normaliser: raw 1 → 0, raw 3 → 1.
        let norm = Eq8Normaliser::fit_global(&[1.0, 3.0, 2.0]).unwrap();
        let rs = vec![
            rollout(0, 0, Some(0), Some(2.0)), // 0.5, correct
            rollout(1, 1, Some(0), Some(3.0)), // 1.0, wrong block
            rollout(2, 0, None, None),         // failure: not scored
            rollout(3, 1, Some(1), Some(1.0)), // 0.0, correct
        ];
        let a = algorithm_result(Algorithm::Vae, &rs, &norm).unwrap();
        assert_eq!(a.n_rollouts, 4);
        assert_eq!(a.n_successes, 3);
        assert_relative_eq!(a.success_rate, 0.75);
        assert_eq!(a.n_goal_correct, 2);
        assert_relative_eq!(a.goal_accuracy, 0.5);
        assert_relative_eq!(a.goal_accuracy_of_successes.unwrap(), 2.0 / 3.0);
        assert_eq!(a.legibility, vec![0.5, 1.0, 0.0]);
        assert_relative_eq!(a.legibility_mean.unwrap(), 0.5, epsilon = 1e-12);
        // population std of {0.5, 1, 0} = sqrt(1/6)
        assert_relative_eq!(
            a.legibility_std.unwrap(),
            (1.0f64 / 6.0).sqrt(),
            epsilon = 1e-12
        );
        assert_relative_eq!(a.mean_steps_success.unwrap(), (10.0 + 11.0 + 13.0) / 3.0);
        assert_eq!(a.failures["timeout"], 1);
        assert_eq!(a.failures["table_penetration"], 0);
        // Two goals: no per-goal accuracy (the summary stays the two-cube one).
        assert!(a.goal_accuracy_by_goal.is_empty());
        assert!(
            !serde_json::to_string(&a)
                .unwrap()
                .contains("goal_accuracy_by_goal")
        );
    }

    #[test]
    fn with_three_goals_accuracy_is_reported_per_commanded_cube() {
        let norm = Eq8Normaliser::fit_global(&[1.0, 3.0, 2.0]).unwrap();
        let three = |mut r: Rollout| {
            r.goals.push([0.5, 0.3, 0.82]);
            r
        };
        let rs: Vec<Rollout> = [
            rollout(0, 0, Some(0), Some(2.0)), // cube 0: correct
            rollout(1, 1, Some(0), Some(3.0)), // cube 1: wrong cube
            rollout(2, 2, None, None),         // cube 2: failed
            rollout(3, 0, Some(1), Some(1.0)), // cube 0: wrong cube
            rollout(4, 1, Some(1), Some(1.0)), // cube 1: correct
            rollout(5, 2, Some(2), None),      // cube 2: correct
        ]
        .into_iter()
        .map(three)
        .collect();
        let a = algorithm_result(Algorithm::Vae, &rs, &norm).unwrap();
        let by: Vec<(&str, f64)> = a
            .goal_accuracy_by_goal
            .iter()
            .map(|(k, v)| (k.as_str(), *v))
            .collect();
        assert_eq!(by, [("cube0", 0.5), ("cube1", 0.5), ("cube2", 0.5)]);
        let t = Tables {
            algorithms: vec![a],
            comparisons: Vec::new(),
        };
        let text = t.extras();
        assert!(text.contains("Goal accuracy by commanded cube"), "{text}");
        assert!(text.contains("CUBE2"), "{text}");
    }

    #[test]
    fn failure_reasons_are_counted_per_algorithm_and_printed() {
        let norm = Eq8Normaliser::fit_global(&[1.0, 3.0]).unwrap();
        let mut table = rollout(1, 1, None, None);
        table.failure = Some(Failure::TablePenetration);
        let rs = vec![
            rollout(0, 0, Some(0), Some(2.0)),
            table,
            rollout(2, 0, None, None),
            rollout(3, 1, None, None),
        ];
        let runs = Runs::from([(Algorithm::Vae, rs)]);
        let t = build(&runs, &norm).unwrap();
        let a = t.get(&Algorithm::Vae).unwrap();
        assert_eq!(a.failures["timeout"], 2);
        assert_eq!(a.failures["table_penetration"], 1);
        let text = t.extras();
        assert!(text.contains("TABLE_PENETRATION"), "{text}");
        let row = text.lines().rev().find(|l| l.starts_with("VAE ")).unwrap();
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(&cells[1..], ["2", "1"], "{row}");
    }

    #[test]
    fn comparisons_pair_glmm_variants_with_baselines_and_tables_print() {
        let norm = Eq8Normaliser::fit_global(&[0.0, 10.0]).unwrap();
        let mk = |base: f64| -> Vec<Rollout> {
            (0..6)
                .map(|i| rollout(i, i % 2, Some(i % 2), Some(base + i as f64 * 0.1)))
                .collect()
        };
        let runs = Runs::from([
            (Algorithm::Vae, mk(2.0)),
            (Algorithm::GVae, mk(2.5)),
            (Algorithm::GLMM, mk(4.45)),
            (Algorithm::Glmm(GlmmVariant::NthBest(2)), mk(3.0)),
        ]);
        let t = build(&runs, &norm).unwrap();
        assert_eq!(t.comparisons.len(), 4);
        let c = t
            .comparisons
            .iter()
            .find(|c| c.a == Algorithm::GLMM && c.b == Algorithm::Vae)
            .unwrap();
        assert_relative_eq!(c.mean_difference, 0.245, epsilon = 1e-12);
        assert!(c.p_value < 1e-6, "{}", c.p_value);
        let t1 = t.table1();
        assert!(t1.contains("SUCCESS RATE") && t1.contains("GLMM") && t1.contains("1.00"));
        let t2 = t.table2();
        assert!(
            t2.contains("AVERAGE LEGIBILITY") && t2.contains(".47 ± 0.02"),
            "{t2}"
        );
        assert!(t.extras().contains("Welch"));
    }

    #[test]
    fn paper_numbers() {
        assert_eq!(paper_number(0.97), ".97");
        assert_eq!(paper_number(0.044), ".04");
        assert_eq!(paper_number(-0.05), "-.05");
        assert_eq!(paper_number(1.0), "1.00");
    }
}
