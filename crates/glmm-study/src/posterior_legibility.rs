//! The second legibility measure, reported beside the paper's Eq. 8 and never instead of it:
//! Dragan's legibility (GLMM Eq. 1–3; `glmm_metrics::GoalPosterior`), the f(t) = T − t weighted
//! time integral of P(g* | ξ_{S→ξ(t)}) along a rollout's TCP path, g* = the lifted cube, a uniform
//! prior over the two cubes and V_g(X) = ½‖g − X‖² (a 1 s optimal path). Unlike Eq. 8 it is a
//! probability, bounded in [0, 1], and it does not grow with episode length.
//!
//! **Calibration rule (fixed before any rollout is scored, from the demonstrations only):** β is
//! the value at which the median demonstration, at its last TCP point (at the cube it lifts), gives
//! its target P(g*) = 0.95. With this V the log-odds of g* against another cube o at a point Q are
//! linear in β, β·L_o with L_o = V_o(Q) − V_o(S) + V_g*(S) − V_g*(Q), and the posterior at Q is
//! increasing in each L_o, so with two cubes β = logit(0.95) / median(L) in closed form.
//!
//! With N goals (issue 30; the rule in docs/GLMM_STUDY.md, amended before any N > 2 run) each
//! demo's margin is its mean over the other cubes, m = mean_{o ≠ g*} L_o, and
//! β = ln((N − 1) · 0.95 / 0.05) / median(m): a demo whose rivals all sat at its mean margin would
//! end with P(g*) = 1 / (1 + (N − 1) e^{−β m}) = 0.95. At N = 2 this is the two-cube rule bit for
//! bit: the mean of one margin (0 + L, divided by 1), and ln(1 · 0.95 / 0.05).
//!
//! Why the mean and not the smallest margin (the rule as first written): with V = ½‖g − X‖²,
//! L_o = (Q − S) · (g* − o), the net displacement projected on the direction from o to g*. In a
//! row of cubes a demo to a cube with a neighbour beyond it along its motion has L_o < 0 for that
//! neighbour whatever its path (Dragan's posterior with this V favours goals farther along), and
//! one to the middle cube of an odd row has margins ≈ ±y_S · spacing against its neighbours. At
//! N = 5 those are 3/5 of the demos, so the median smallest margin is ≤ 0 and no β exists. The mean
//! margin, (Q − S) · (g* − ō) with ō the rivals' centroid, is positive for every cube but a row's
//! middle one.
//!
//! The times of a path are its control steps at the simulator's control period.

use glmm_metrics::{GoalPosterior, GoalPosteriorConfig};
use legible_stats as stats;
use serde::{Deserialize, Serialize};

use super::policies::Algorithm;
use super::rollouts::Runs;
use super::tables::{BASELINES, Comparison};
use crate::error::{Error, Result};

/// The target probability of the calibration rule.
pub const CALIBRATION_P: f64 = 0.95;

/// β and what it was calibrated from.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PosteriorCalibration {
    /// Rationality β of Eq. 2 (1 / cost units: 1 / (m²/s)).
    pub beta: f64,
    /// Median over the demos of the margin m = mean_o L_o (see the module docs), m²/s.
    pub median_final_log_odds_per_beta: f64,
    /// Goals of the demos (omitted at 2, so two-cube summaries are unchanged).
    #[serde(default = "two", skip_serializing_if = "is_two")]
    pub n_goals: usize,
    /// Demonstrations used.
    pub n_demos: usize,
    /// Seconds between path samples (the control period).
    pub dt: f64,
}

fn two() -> usize {
    2
}

fn is_two(n: &usize) -> bool {
    *n == 2
}

fn half_d2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    0.5 * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
}

/// β by the calibration rule from the demos' TCP paths, their goals (cube starts) and targets.
///
/// # Errors
/// No demos, mismatched lengths, an empty path, fewer than two goals or demos of different goal
/// counts, a target that is not a goal index; a median margin ≤ 0 (the demos do not end nearer
/// their target than they start: no β makes them confident).
pub fn calibrate(
    paths: &[Vec<[f64; 3]>],
    goals: &[Vec<[f64; 3]>],
    targets: &[usize],
    dt: f64,
) -> Result<PosteriorCalibration> {
    let bad = |reason: String| Error::InvalidConfig {
        field: "demos (posterior calibration)".into(),
        reason,
    };
    if paths.is_empty() || paths.len() != goals.len() || paths.len() != targets.len() {
        return Err(bad(format!(
            "{} paths, {} goal pairs and {} targets",
            paths.len(),
            goals.len(),
            targets.len()
        )));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(bad(format!("control period {dt} s")));
    }
    let n_goals = goals[0].len();
    if n_goals < 2 {
        return Err(bad(format!("demo 0 has {n_goals} goals")));
    }
    let mut l = Vec::with_capacity(paths.len());
    for (i, ((path, g), &t)) in paths.iter().zip(goals).zip(targets).enumerate() {
        let (Some(s), Some(q)) = (path.first(), path.last()) else {
            return Err(bad(format!("demo {i} has an empty path")));
        };
        if g.len() != n_goals {
            return Err(bad(format!(
                "demo {i} has {} goals, demo 0 {n_goals}",
                g.len()
            )));
        }
        if t >= n_goals {
            return Err(bad(format!("demo {i} has target {t} of {n_goals} goals")));
        }
        let gs = &g[t];
        // The mean margin over the other cubes: summed from 0 and divided by their number, so
        // that with two cubes it is the one margin exactly.
        let mut sum = 0.0;
        for (o, go) in g.iter().enumerate() {
            if o != t {
                sum += half_d2(q, go) - half_d2(s, go) + half_d2(s, gs) - half_d2(q, gs);
            }
        }
        l.push(sum / (n_goals - 1) as f64);
    }
    l.sort_by(f64::total_cmp);
    let n = l.len();
    let median = if n % 2 == 1 {
        l[n / 2]
    } else {
        0.5 * (l[n / 2 - 1] + l[n / 2])
    };
    if !(median.is_finite() && median > 0.0) {
        return Err(bad(format!(
            "median final log-odds per unit β is {median}: the demos do not end nearer their target"
        )));
    }
    // ln((N − 1) · p / (1 − p)): at N = 2 the factor is 1.0, an exact multiplication.
    let logit = ((n_goals - 1) as f64 * (CALIBRATION_P / (1.0 - CALIBRATION_P))).ln();
    Ok(PosteriorCalibration {
        beta: logit / median,
        median_final_log_odds_per_beta: median,
        n_goals,
        n_demos: n,
        dt,
    })
}

/// The measure over one algorithm's successful rollouts.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PosteriorAlgorithm {
    /// The algorithm.
    pub name: Algorithm,
    /// Dragan legibility of each successful rollout (g* = the lifted cube), in rollout order
    /// (written to `summary.json` once, as `algorithms.<name>.posterior_legibility`).
    #[serde(skip)]
    pub values: Vec<f64>,
    /// Mean (None without successes).
    pub mean: Option<f64>,
    /// Population std (ddof 0, as Table 2).
    pub std: Option<f64>,
}

/// The second measure for every algorithm, with Welch's tests of GLMM and its variants against
/// the baselines.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PosteriorLegibility {
    /// β and its source.
    pub calibration: PosteriorCalibration,
    /// Per algorithm, in display order.
    pub algorithms: Vec<PosteriorAlgorithm>,
    /// Welch's t-tests (None-free: pairs with < 2 successes on a side are left out).
    pub comparisons: Vec<Comparison>,
}

/// Dragan legibility of every successful rollout of `runs`.
///
/// # Errors
/// A successful rollout with fewer than 2 path points or non-finite positions
/// (`glmm_metrics` errors).
pub fn measure(runs: &Runs, calibration: &PosteriorCalibration) -> Result<PosteriorLegibility> {
    let cfg = GoalPosteriorConfig {
        beta: calibration.beta,
        ..GoalPosteriorConfig::default()
    };
    let mut algorithms = Vec::new();
    for (&name, rollouts) in runs {
        let mut values = Vec::new();
        for r in rollouts {
            let (true, Some(target)) = (r.success, r.lifted) else {
                continue;
            };
            let posterior = GoalPosterior::uniform(r.goals.to_vec(), cfg.clone())?;
            let times: Vec<f64> = (0..r.tcp.len())
                .map(|k| k as f64 * calibration.dt)
                .collect();
            values.push(posterior.legibility(&times, &r.tcp, target)?);
        }
        let (mean, std) = if values.is_empty() {
            (None, None)
        } else {
            let ms = stats::mean_std(&values, 0)?;
            (Some(ms.mean), Some(ms.std))
        };
        algorithms.push(PosteriorAlgorithm {
            name,
            values,
            mean,
            std,
        });
    }
    let mut comparisons = Vec::new();
    for a in algorithms.iter().filter(|a| a.name.is_glmm()) {
        for b in algorithms.iter().filter(|b| BASELINES.contains(&b.name)) {
            if a.values.len() < 2 || b.values.len() < 2 {
                continue;
            }
            let Ok(test) = stats::welch_t_test(&a.values, &b.values) else {
                continue;
            };
            comparisons.push(Comparison {
                a: a.name,
                b: b.name,
                mean_difference: a.mean.unwrap_or(f64::NAN) - b.mean.unwrap_or(f64::NAN),
                t: test.statistic,
                p_value: test.p_value,
            });
        }
    }
    Ok(PosteriorLegibility {
        calibration: calibration.clone(),
        algorithms,
        comparisons,
    })
}

impl PosteriorLegibility {
    /// Copy each algorithm's values, mean and std into its row of `tables`, where the sweep's
    /// `aggregate` finds them (`algorithms.<name>.posterior_legibility_mean`).
    pub fn fill(&self, tables: &mut super::tables::Tables) {
        for row in &mut tables.algorithms {
            if let Some(p) = self.algorithms.iter().find(|p| p.name == row.name) {
                row.posterior_legibility_mean = p.mean;
                row.posterior_legibility_std = p.std;
                row.posterior_legibility = p.values.clone();
            }
        }
    }

    /// The table printed beside Table 2.
    pub fn text(&self) -> String {
        let c = &self.calibration;
        let mut s = format!(
            "Beside Table 2: Dragan legibility (Eq. 1, ∫ P(g*|ξ) (T − t) dt / ∫ (T − t) dt; β = {:.1} \
             calibrated so the median demo ends with P(g*) = {CALIBRATION_P}, from {} demos).\n\n",
            c.beta, c.n_demos
        );
        s.push_str(&format!(
            "{:<30}{:>10}{:>8}{:>8}\n",
            "ALGORITHM", "N", "MEAN", "STD"
        ));
        for a in &self.algorithms {
            let f = |x: Option<f64>| x.map(super::tables::paper_number).unwrap_or("—".into());
            s.push_str(&format!(
                "{:<30}{:>10}{:>8}{:>8}\n",
                a.name,
                a.values.len(),
                f(a.mean),
                f(a.std)
            ));
        }
        for cmp in &self.comparisons {
            s.push_str(&format!(
                "{:<30} vs {:<8} Δmean = {:+.3}   t = {:+.3}   p = {:.3e}\n",
                cmp.a, cmp.b, cmp.mean_difference, cmp.t, cmp.p_value
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollouts::Rollout;
    use approx::assert_relative_eq;

    const GOALS: [[f64; 3]; 2] = [[0.5, -0.1, 0.82], [0.5, 0.1, 0.82]];

    fn straight(from: [f64; 3], to: [f64; 3], n: usize) -> Vec<[f64; 3]> {
        (0..n)
            .map(|k| {
                let a = k as f64 / (n - 1) as f64;
                [0, 1, 2].map(|i| from[i] + a * (to[i] - from[i]))
            })
            .collect()
    }

    #[test]
    fn calibrated_beta_gives_the_median_demo_the_target_probability() {
        let start = [0.4, 0.0, 1.0];
        let paths = vec![
            straight(start, GOALS[0], 30),
            straight(start, GOALS[1], 30),
            straight([0.4, 0.05, 1.0], GOALS[0], 30),
        ];
        let c = calibrate(&paths, &vec![GOALS.to_vec(); 3], &[0, 1, 0], 0.05).unwrap();
        // The symmetric demos have the median L; at their end P(g*) must be 0.95.
        let post = GoalPosterior::uniform(
            GOALS.to_vec(),
            GoalPosteriorConfig {
                beta: c.beta,
                ..Default::default()
            },
        )
        .unwrap();
        let p = post.posterior(start, GOALS[1]).unwrap();
        assert_relative_eq!(p[1], CALIBRATION_P, epsilon = 1e-12);
        assert!(c.beta > 0.0 && c.n_demos == 3 && c.n_goals == 2);
        // Two goals: the summary's JSON is the two-cube one (no `n_goals`).
        assert!(!serde_json::to_string(&c).unwrap().contains("n_goals"));
    }

    #[test]
    fn with_more_goals_a_median_demo_with_tied_rivals_ends_at_the_target_probability() {
        // Target cube 0 on the x axis, two rivals mirrored about it: a demo that starts and ends
        // on the axis has equal margins against both, so the median demo's P(g*) is
        // 1 / (1 + 2 e^{−β m}) = 0.95 exactly.
        let goals = vec![[0.0, 0.0, 0.82], [-0.1, 0.2, 0.82], [-0.1, -0.2, 0.82]];
        let start = [-0.1, 0.0, 1.0];
        let ends = [
            [0.0, 0.0, 0.82],
            [0.02, 0.0, 0.82],
            [-0.02, 0.0, 0.82],
            [0.01, 0.0, 0.85],
            [-0.01, 0.0, 0.83],
        ];
        let paths: Vec<_> = ends.iter().map(|&e| straight(start, e, 20)).collect();
        let c = calibrate(&paths, &vec![goals.clone(); 5], &[0; 5], 0.05).unwrap();
        assert_eq!(c.n_goals, 3);
        // β = ln(2 · 19) / median margin
        assert_relative_eq!(
            c.beta * c.median_final_log_odds_per_beta,
            (2.0f64 * 19.0).ln(),
            epsilon = 1e-12
        );
        let post = GoalPosterior::uniform(
            goals.clone(),
            GoalPosteriorConfig {
                beta: c.beta,
                ..Default::default()
            },
        )
        .unwrap();
        let p_end: Vec<f64> = ends
            .iter()
            .map(|&e| post.posterior(start, e).unwrap()[0])
            .collect();
        let mut sorted = p_end.clone();
        sorted.sort_by(f64::total_cmp);
        assert_relative_eq!(sorted[2], CALIBRATION_P, epsilon = 1e-12);
        assert!(serde_json::to_string(&c).unwrap().contains("\"n_goals\":3"));
        // Targets must index a goal; goal counts must agree.
        assert!(calibrate(&paths, &vec![goals.clone(); 5], &[0, 1, 3, 1, 1], 0.05).is_err());
        let mut uneven = vec![goals.clone(); 5];
        uneven[2].pop();
        assert!(calibrate(&paths, &uneven, &[0; 5], 0.05).is_err());
    }

    #[test]
    fn a_row_of_five_calibrates_on_the_mean_margin_where_the_smallest_has_no_beta() {
        // Straight demos from above the row's middle to each of five cubes 0.2 m apart, the
        // start a little off the middle (as the robot's is): the smallest margin is ≤ 0 for the
        // middle cube and the two inner ones (3 of 5), the mean margin only ≈ 0 for the middle.
        let goals: Vec<[f64; 3]> = (0..5).map(|k| [0.0, 0.4 - 0.2 * k as f64, 0.82]).collect();
        let start = [-0.1, 0.003, 1.0];
        let paths: Vec<_> = goals.iter().map(|&g| straight(start, g, 20)).collect();
        let targets = [0, 1, 2, 3, 4];
        let l = |i: usize, o: usize| {
            let (s, q, t) = (start, goals[i], goals[targets[i]]);
            half_d2(&q, &goals[o]) - half_d2(&s, &goals[o]) + half_d2(&s, &t) - half_d2(&q, &t)
        };
        let smallest: Vec<f64> = (0..5)
            .map(|i| {
                (0..5)
                    .filter(|&o| o != i)
                    .map(|o| l(i, o))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        assert_eq!(
            smallest.iter().filter(|m| **m <= 0.0).count(),
            3,
            "{smallest:?}"
        );
        let c = calibrate(&paths, &vec![goals.clone(); 5], &targets, 0.05).unwrap();
        assert!(c.beta > 0.0 && c.median_final_log_odds_per_beta > 0.0);
    }

    #[test]
    fn demos_that_never_approach_their_target_cannot_be_calibrated() {
        let p = vec![vec![[0.5, 0.0, 1.0], [0.5, -0.2, 1.0]]];
        let g = [GOALS.to_vec()];
        assert!(calibrate(&p, &g, &[1], 0.05).is_err());
        assert!(calibrate(&[], &[], &[], 0.05).is_err());
        assert!(calibrate(&[vec![]], &g, &[0], 0.05).is_err());
        assert!(calibrate(&p, &g, &[0], 0.0).is_err());
        assert!(calibrate(&p, &g, &[2], 0.05).is_err());
    }

    #[test]
    fn a_path_that_heads_for_its_cube_early_scores_higher_and_within_0_1() {
        let c = PosteriorCalibration {
            beta: 150.0,
            median_final_log_odds_per_beta: 0.02,
            n_goals: 2,
            n_demos: 1,
            dt: 0.05,
        };
        let start = [0.4, 0.0, 1.0];
        let direct = straight(start, GOALS[1], 40);
        // Straight down first (ambiguous), then across.
        let mut late = straight(start, [0.5, 0.0, 0.85], 20);
        late.extend(straight([0.5, 0.0, 0.85], GOALS[1], 20));
        let rollout = |index: usize, tcp: Vec<[f64; 3]>| Rollout {
            index,
            env_seed: 0,
            commanded: 1,
            success: true,
            lifted: Some(1),
            steps: tcp.len(),
            tcp,
            goals: GOALS.to_vec(),
            legibility_raw: Some(0.0),
            failure: None,
            frames: Vec::new(),
        };
        let mut runs = Runs::new();
        runs.insert(Algorithm::GLMM, vec![rollout(0, direct)]);
        runs.insert(Algorithm::Vae, vec![rollout(0, late)]);
        let m = measure(&runs, &c).unwrap();
        let get = |a: Algorithm| m.algorithms.iter().find(|x| x.name == a).unwrap().values[0];
        let (d, l) = (get(Algorithm::GLMM), get(Algorithm::Vae));
        assert!((0.0..=1.0).contains(&d) && (0.0..=1.0).contains(&l));
        assert!(d > l + 0.05, "direct {d} vs late {l}");
        // One success per side: no Welch test.
        assert!(m.comparisons.is_empty());
        assert!(m.text().contains("Dragan legibility"));
    }
}
