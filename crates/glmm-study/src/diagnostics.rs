//! Why the orderings hold or not: how diverse GLMM's proposals are at the start states, how
//! sure the classifier is of them, and how far each algorithm's rollouts stray from the
//! demonstrations (the paper's §7 explanation of GLMM's failures: out-of-distribution states).

use glmm_models::{GlmmConfig, GlmmPolicy, LegibilityClassifier, Trained, Vae};
use glmm_sim::TwoBlockEnv;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use glmm_metrics::{Eq8Normaliser, distance, start_term};
use legible_stats::pearson;

use super::policies::Algorithm;
use super::rollouts::{Rollout, Runs};
use super::seeds::{self, Stream};
use crate::error::Result;

/// Proposal statistics of GLMM's first planning step, averaged over start states and goals.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ProposalDiversity {
    /// Start states × goals examined.
    pub n_states: usize,
    /// Proposals per state.
    pub n_proposals: usize,
    /// Std across proposals of the commanded 10-step displacement (0.05 m per unit action), x, y,
    /// z, in metres: how different the VAE's proposals are.
    pub displacement_std_m: [f64; 3],
    /// Mean P(g* | s, τ) over proposals.
    pub p_target_mean: f64,
    /// Mean P(g* | s, τ) of the chosen (best) proposal.
    pub p_target_best: f64,
    /// Mean over states of the std of P(g* | s, τ) across proposals.
    pub p_target_std: f64,
    /// Mean sideways (y) displacement of the chosen proposal minus the proposals' mean, signed
    /// so that positive = away from the non-target cube (with more cubes: from the other cubes'
    /// centroid; the middle cube of an odd row counts 0).
    pub chosen_lateral_shift_m: f64,
    /// Mean over pairs of proposals of the mean distance between their commanded TCP paths (the
    /// running sum of the window's position actions, 0.05 m per unit), metres: 0 when the VAE's
    /// latent has collapsed and every proposal is the same motion.
    #[serde(default)]
    pub mean_pairwise_path_distance_m: f64,
}

/// Mean over pairs k < l of the mean over steps of ‖path_k(t) − path_l(t)‖ (0 for < 2 paths).
pub fn mean_pairwise_path_distance(paths: &[Vec<[f64; 3]>]) -> f64 {
    let (mut sum, mut pairs) = (0.0, 0usize);
    for (k, a) in paths.iter().enumerate() {
        for b in &paths[k + 1..] {
            let n = a.len().min(b.len());
            if n == 0 {
                continue;
            }
            let d: f64 = a
                .iter()
                .zip(b)
                .map(|(p, q)| {
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
                })
                .sum();
            sum += d / n as f64;
            pairs += 1;
        }
    }
    if pairs == 0 { 0.0 } else { sum / pairs as f64 }
}

/// Proposal diversity of GLMM at the first `n_states` test start states, every goal.
pub fn proposal_diversity(
    env: &mut TwoBlockEnv,
    vae: &Trained<Vae>,
    classifier: &Trained<LegibilityClassifier>,
    cfg: GlmmConfig,
    master_seed: u64,
    n_states: usize,
) -> Result<ProposalDiversity> {
    let n = cfg.n_proposals;
    let mut policy = GlmmPolicy::new(vae, classifier, cfg)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seeds::derive(master_seed, Stream::EvalPolicy, 99, 0));
    let (mut std_acc, mut p_mean, mut p_best, mut p_std, mut shift, mut pairwise) =
        ([0.0; 3], 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut count = 0usize;
    for i in 0..n_states {
        let obs = env.reset(seeds::derive(master_seed, Stream::TestReset, 0, i as u64));
        let flat = obs.to_flat();
        let n_goals = env.n_cubes();
        for goal in 0..n_goals {
            let plan = policy.plan(&flat, goal, &mut rng)?;
            let w = plan.proposals.len() / n;
            // Each proposal's commanded TCP path relative to the start (running sum).
            let paths: Vec<Vec<[f64; 3]>> = (0..n)
                .map(|k| {
                    let mut d = [0.0; 3];
                    (0..w / 4)
                        .map(|t| {
                            for (j, dj) in d.iter_mut().enumerate() {
                                *dj += 0.05 * plan.proposals[k * w + t * 4 + j] as f64;
                            }
                            d
                        })
                        .collect()
                })
                .collect();
            pairwise += mean_pairwise_path_distance(&paths);
            let disp: Vec<[f64; 3]> = paths
                .iter()
                .map(|p| p.last().copied().unwrap_or([0.0; 3]))
                .collect();
            let mut mean = [0.0; 3];
            for d in &disp {
                for j in 0..3 {
                    mean[j] += d[j] / n as f64;
                }
            }
            for (j, acc) in std_acc.iter_mut().enumerate() {
                let var = disp.iter().map(|d| (d[j] - mean[j]).powi(2)).sum::<f64>() / n as f64;
                *acc += var.sqrt();
            }
            let p: Vec<f64> = plan.scores.iter().map(|&s| (s as f64).exp()).collect();
            let pm = p.iter().sum::<f64>() / n as f64;
            p_mean += pm;
            p_best += p[plan.chosen];
            p_std += (p.iter().map(|x| (x - pm).powi(2)).sum::<f64>() / n as f64).sqrt();
            // Sideways direction pointing from the other cubes' centroid towards the target
            // (with two cubes: from the other cube). The middle cube of an odd row has no side
            // (`TwoBlockConfig::cube_has_side`, on the nominal layout): it adds 0.
            let (mut others_y, mut k) = (0.0, 0usize);
            for (c, cube) in obs.cubes.iter().enumerate() {
                if c != goal {
                    others_y += cube.pos[1];
                    k += 1;
                }
            }
            let dy = obs.cubes[goal].pos[1] - others_y / k as f64;
            let away = if n_goals > 2 && !env.config().cube_has_side(goal) {
                0.0
            } else {
                dy.signum()
            };
            shift += away * (disp[plan.chosen][1] - mean[1]);
            count += 1;
        }
    }
    let c = count.max(1) as f64;
    Ok(ProposalDiversity {
        n_states: count,
        n_proposals: n,
        displacement_std_m: std_acc.map(|s| s / c),
        p_target_mean: p_mean / c,
        p_target_best: p_best / c,
        p_target_std: p_std / c,
        chosen_lateral_shift_m: shift / c,
        mean_pairwise_path_distance_m: pairwise / c,
    })
}

/// How far an algorithm's rollouts stray from the demonstrations.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DemoDistance {
    /// Algorithm.
    pub name: Algorithm,
    /// Mean over successful rollouts of the mean distance (m) from each TCP point to the nearest
    /// demonstration TCP point.
    pub successful_mean_m: Option<f64>,
    /// The same over failed rollouts.
    pub failed_mean_m: Option<f64>,
    /// Mean over all rollouts of the largest such distance.
    pub max_mean_m: f64,
}

fn nearest(p: &[f64; 3], demo_points: &[[f64; 3]]) -> f64 {
    demo_points
        .iter()
        .map(|q| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// Distance of each algorithm's rollouts to the demonstrations' TCP points (every 2nd demo point,
/// every 2nd rollout point, to keep it cheap).
pub fn demo_distance(runs: &Runs, demo_paths: &[Vec<[f64; 3]>]) -> Vec<DemoDistance> {
    let demo_points: Vec<[f64; 3]> = demo_paths
        .iter()
        .flat_map(|p| p.iter().step_by(2).copied())
        .collect();
    runs.iter()
        .map(|(&name, rs)| {
            let (mut s, mut ns, mut f, mut nf, mut mx) = (0.0, 0usize, 0.0, 0usize, 0.0);
            for r in rs {
                let d: Vec<f64> = r
                    .tcp
                    .iter()
                    .step_by(2)
                    .map(|p| nearest(p, &demo_points))
                    .collect();
                if d.is_empty() {
                    continue;
                }
                let m = d.iter().sum::<f64>() / d.len() as f64;
                mx += d.iter().copied().fold(0.0, f64::max);
                if r.success {
                    s += m;
                    ns += 1;
                } else {
                    f += m;
                    nf += 1;
                }
            }
            DemoDistance {
                name,
                successful_mean_m: (ns > 0).then(|| s / ns as f64),
                failed_mean_m: (nf > 0).then(|| f / nf as f64),
                max_mean_m: if rs.is_empty() {
                    0.0
                } else {
                    mx / rs.len() as f64
                },
            }
        })
        .collect()
}

/// Eq. 8 sums over every state of the path, so a slower episode scores higher: the Pearson
/// correlation between episode length and normalised legibility over an algorithm's successful
/// rollouts shows how much of Table 2 is episode length.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct LengthConfound {
    /// Algorithm.
    pub name: Algorithm,
    /// Pearson r(steps, legibility) over the successful rollouts (None with < 3 or no spread).
    pub r_steps_legibility: Option<f64>,
}

/// Length confound of every algorithm (`legibility[k]` belongs to the k-th successful rollout).
pub fn length_confound(runs: &Runs, legibility: &[Vec<f64>]) -> Vec<LengthConfound> {
    runs.iter()
        .zip(legibility)
        .map(|((&name, rs), leg)| {
            let steps: Vec<f64> = rs
                .iter()
                .filter(|r| r.success && r.legibility_raw.is_some())
                .map(|r| r.steps as f64)
                .collect();
            LengthConfound {
                name,
                // `legible_stats::pearson` refuses unequal lengths; the study's copy used
                // the common prefix (the lengths are equal: one legibility per scored success).
                r_steps_legibility: {
                    let n = steps.len().min(leg.len());
                    pearson(&steps[..n], &leg[..n]).ok()
                },
            }
        })
        .collect()
}

/// Which cube an algorithm lifts, and how much of its Eq. 8 score the start state already fixes.
///
/// Eq. 8 weights state i by 1/i, so the first states — where every policy is still at the start —
/// carry most of the weight, and d(s_1, g≠g*) · H_n (H_n = Σ_{i≤n} 1/i) is most of the score. An
/// algorithm free to choose its cube (the unconditioned VAE) can raise that term by lifting the cube
/// nearer to the start, which leaves the other cube farther away, without moving more legibly.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TargetChoice {
    /// Algorithm.
    pub name: Algorithm,
    /// Successful rollouts examined.
    pub n_successes: usize,
    /// Fraction of them that lifted the cube nearest to the start TCP position.
    pub nearer_cube_fraction: Option<f64>,
    /// Mean d(s_1, nearest non-target cube) − d(s_1, lifted cube) over them (m).
    pub start_distance_margin_m: Option<f64>,
    /// Mean of the start term d(s_1, g≠g*) · H_n, normalised like Eq. 8 (the score a path that
    /// never left the start would get for the same length).
    pub start_term_normalised: Option<f64>,
    /// Mean normalised Eq. 8 minus the normalised start term: what the paths' shape and speed add.
    #[serde(default)]
    pub path_term_normalised: Option<f64>,
}

/// Target choice of every algorithm (successful rollouts only; `normaliser` is the demos' Eq. 8 range).
pub fn target_choice(runs: &Runs, normaliser: &Eq8Normaliser) -> Result<Vec<TargetChoice>> {
    runs.iter()
        .map(|(&name, rs)| {
            let (mut n, mut nearer, mut margin, mut start, mut path) =
                (0usize, 0usize, 0.0, 0.0, 0.0);
            for r in rs {
                let (Some(t), true, Some(s1)) = (r.lifted, r.success, r.tcp.first()) else {
                    continue;
                };
                // The nearest other cube (with two cubes: the other cube).
                let d_o = (0..r.goals.len())
                    .filter(|&o| o != t)
                    .map(|o| distance(s1, &r.goals[o]))
                    .fold(f64::INFINITY, f64::min);
                let d_t = distance(s1, &r.goals[t]);
                n += 1;
                nearer += usize::from(d_t < d_o);
                margin += d_o - d_t;
                let st = normaliser.normalise(start_term(&r.tcp, &r.goals, t), t)?;
                start += st;
                if let Some(raw) = r.legibility_raw {
                    path += normaliser.normalise(raw, t)? - st;
                }
            }
            let mean = |v: f64| (n > 0).then(|| v / n as f64);
            Ok(TargetChoice {
                name,
                n_successes: n,
                nearer_cube_fraction: mean(nearer as f64),
                start_distance_margin_m: mean(margin),
                start_term_normalised: mean(start),
                path_term_normalised: mean(path),
            })
        })
        .collect()
}

/// GLMM against a baseline on the same start states: the episodes both succeeded in and lifted the
/// same cube, compared pairwise (the test rollouts are a paired design — episode i of every
/// algorithm starts from the same reset). This removes the start-state variance and the cube
/// choice from the comparison; Table 2's Welch test keeps both.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PairedComparison {
    /// The algorithm tested (GLMM or a variant).
    pub name: Algorithm,
    /// The baseline.
    pub baseline: Algorithm,
    /// Pairs used.
    pub n_pairs: usize,
    /// Mean of (algorithm − baseline) normalised legibility over the pairs.
    pub mean_difference: Option<f64>,
    /// Two-sided Wilcoxon signed-rank p-value (None with fewer than 2 pairs or all differences 0).
    pub wilcoxon_p: Option<f64>,
    /// The paired difference regressed on the pair's difference in episode length (steps):
    /// its intercept is the legibility difference at equal length, with its t-test
    /// (None with fewer than 3 pairs or no spread in the length differences).
    #[serde(default)]
    pub length_adjusted: Option<legible_stats::LinearFit>,
}

/// Paired comparisons of `name` against each of `baselines` (those missing from `runs` are
/// skipped).
pub fn paired_comparisons(
    runs: &Runs,
    normaliser: &Eq8Normaliser,
    name: Algorithm,
    baselines: &[Algorithm],
) -> Result<Vec<PairedComparison>> {
    let Some(test) = runs.get(&name) else {
        return Ok(Vec::new());
    };
    let score = |r: &Rollout| -> Result<Option<f64>> {
        match (r.success, r.lifted, r.legibility_raw) {
            (true, Some(t), Some(raw)) => Ok(Some(normaliser.normalise(raw, t)?)),
            _ => Ok(None),
        }
    };
    let mut out = Vec::new();
    for &b in baselines {
        let Some(base) = runs.get(&b) else { continue };
        let (mut x, mut y, mut dlen) = (Vec::new(), Vec::new(), Vec::new());
        for (r, q) in test.iter().zip(base) {
            if r.env_seed != q.env_seed || r.lifted != q.lifted {
                continue;
            }
            if let (Some(a), Some(c)) = (score(r)?, score(q)?) {
                x.push(a);
                y.push(c);
                dlen.push(r.steps as f64 - q.steps as f64);
            }
        }
        let diff: Vec<f64> = x.iter().zip(&y).map(|(a, c)| a - c).collect();
        let length_adjusted = legible_stats::linear_fit(&dlen, &diff).ok();
        let n = x.len();
        let wilcoxon_p = if n >= 2 {
            legible_stats::wilcoxon_signed_rank(&x, &y)
                .ok()
                .map(|t| t.p_value)
        } else {
            None
        };
        out.push(PairedComparison {
            name,
            baseline: b,
            n_pairs: n,
            mean_difference: (n > 0)
                .then(|| x.iter().zip(&y).map(|(a, c)| a - c).sum::<f64>() / n as f64),
            wilcoxon_p,
            length_adjusted,
        });
    }
    Ok(out)
}

/// Everything above.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Diagnostics {
    /// GLMM's proposals at the start states.
    pub proposals: ProposalDiversity,
    /// Distance of every algorithm's rollouts to the demos.
    pub demo_distance: Vec<DemoDistance>,
    /// Correlation of episode length and legibility.
    pub length_confound: Vec<LengthConfound>,
    /// Which cube each algorithm lifts and the start term of its Eq. 8 score.
    #[serde(default)]
    pub target_choice: Vec<TargetChoice>,
    /// GLMM against VAE and G-VAE on the same start states and the same lifted cube.
    #[serde(default)]
    pub paired: Vec<PairedComparison>,
    /// The second legibility measure (Dragan's P(g*|ξ) integral), beside Eq. 8.
    #[serde(default)]
    pub posterior_legibility: Option<crate::posterior_legibility::PosteriorLegibility>,
}

impl Diagnostics {
    /// A few printable lines.
    pub fn text(&self) -> String {
        let p = &self.proposals;
        let mut s = format!(
            "Diagnostics: GLMM proposals at {} start states × goals (N = {}): 10-step displacement \
             std x/y/z = {:.3}/{:.3}/{:.3} m; P(g*|τ) mean {:.3}, chosen {:.3}, spread {:.3}; \
             chosen proposal shifts {:+.3} m sideways away from the other cube; mean pairwise \
             distance of the proposals' paths {:.4} m.\n",
            p.n_states,
            p.n_proposals,
            p.displacement_std_m[0],
            p.displacement_std_m[1],
            p.displacement_std_m[2],
            p.p_target_mean,
            p.p_target_best,
            p.p_target_std,
            p.chosen_lateral_shift_m,
            p.mean_pairwise_path_distance_m
        );
        s.push_str(
            "Distance to the nearest demo TCP point (m): successful / failed rollouts, mean max\n",
        );
        for d in &self.demo_distance {
            let f = |x: Option<f64>| x.map(|v| format!("{v:.4}")).unwrap_or_else(|| "—".into());
            s.push_str(&format!(
                "  {:<32} {:>8} / {:>8}   {:.4}\n",
                d.name,
                f(d.successful_mean_m),
                f(d.failed_mean_m),
                d.max_mean_m
            ));
        }
        s.push_str("Pearson r(episode length, legibility) over successful rollouts (Eq. 8 grows with length):\n");
        for c in &self.length_confound {
            s.push_str(&format!(
                "  {:<32} {}\n",
                c.name,
                c.r_steps_legibility
                    .map(|r| format!("{r:+.2}"))
                    .unwrap_or_else(|| "—".into())
            ));
        }
        s.push_str(
            "Cube choice and Eq. 8 decomposition (successes): fraction lifting the cube nearer the \
             start, mean start-distance margin to the other cube, the start term d(s_1, other)·H_n \
             normalised like Eq. 8, and the path term (legibility − start term):\n",
        );
        let f2 =
            |x: Option<f64>, p: usize| x.map(|v| format!("{v:.p$}")).unwrap_or_else(|| "—".into());
        for c in &self.target_choice {
            s.push_str(&format!(
                "  {:<32} {:>3} successes  nearer {:>5}  margin {:>7} m  start term {:>5}  path term {:>6}\n",
                c.name,
                c.n_successes,
                f2(c.nearer_cube_fraction, 2),
                f2(c.start_distance_margin_m, 4),
                f2(c.start_term_normalised, 2),
                c.path_term_normalised
                    .map(|v| format!("{v:+.3}"))
                    .unwrap_or_else(|| "—".into())
            ));
        }
        s.push_str("Paired on the same start state and lifted cube (Wilcoxon signed-rank):\n");
        for p in &self.paired {
            s.push_str(&format!(
                "  {:<28} vs {:<6} pairs {:>3}  Δmean {:>7}  p = {}\n",
                p.name,
                p.baseline,
                p.n_pairs,
                p.mean_difference
                    .map(|v| format!("{v:+.3}"))
                    .unwrap_or_else(|| "—".into()),
                p.wilcoxon_p
                    .map(|v| format!("{v:.3e}"))
                    .unwrap_or_else(|| "—".into())
            ));
            if let Some(f) = &p.length_adjusted {
                s.push_str(&format!(
                    "  {:<28}    at equal episode length: Δ {:+.3} ± {:.3} (se), p = {:.3e}; \
                     {:+.4} per extra step (p = {:.3e})\n",
                    "", f.intercept, f.intercept_stderr, f.intercept_p, f.slope, f.slope_p
                ));
            }
        }
        if let Some(p) = &self.posterior_legibility {
            s.push_str(&p.text());
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn pairwise_path_distance_is_zero_for_identical_paths_and_averages_pairs() {
        let a = vec![[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]];
        assert_eq!(mean_pairwise_path_distance(&[a.clone(), a.clone()]), 0.0);
        assert_eq!(mean_pairwise_path_distance(std::slice::from_ref(&a)), 0.0);
        let b = vec![[0.0, 0.0, 0.0], [0.0, 0.3, 0.0]];
        let c = vec![[0.0, 0.0, 0.4], [0.0, 0.1, 0.4]];
        // pairs: a-b (0 + 0.2)/2 = 0.1, a-c 0.4, b-c (0.4 + sqrt(0.2² + 0.4²))/2
        let bc = (0.4 + (0.04f64 + 0.16).sqrt()) / 2.0;
        assert_relative_eq!(
            mean_pairwise_path_distance(&[a, b, c]),
            (0.1 + 0.4 + bc) / 3.0,
            epsilon = 1e-12
        );
    }

    fn rollout(seed: u64, lifted: Option<usize>, tcp: Vec<[f64; 3]>) -> Rollout {
        let goals = [[0.0, 0.1, 0.8], [0.0, -0.1, 0.8]];
        let legibility_raw =
            lifted.map(|t| glmm_metrics::distance_legibility(&tcp, &goals, t).unwrap());
        Rollout {
            index: 0,
            env_seed: seed,
            commanded: lifted.unwrap_or(0),
            success: lifted.is_some(),
            lifted,
            steps: tcp.len(),
            tcp,
            goals: goals.to_vec(),
            legibility_raw,
            failure: lifted
                .is_none()
                .then_some(crate::rollouts::Failure::Timeout),
            frames: Vec::new(),
        }
    }

    #[test]
    fn target_choice_counts_the_nearer_cube_and_the_start_term() {
        // Start 2 cm towards cube 0: lifting cube 0 is the nearer choice.
        let tcp = vec![[0.0, 0.02, 1.0]; 3];
        let (d0, d1) = (
            distance(&tcp[0], &[0.0, 0.1, 0.8]),
            distance(&tcp[0], &[0.0, -0.1, 0.8]),
        );
        let h3 = 1.0 + 0.5 + 1.0 / 3.0;
        let norm = Eq8Normaliser::fit_global(&[0.0, 2.0]).unwrap();
        let runs = Runs::from([(
            Algorithm::Vae,
            vec![
                rollout(1, Some(0), tcp.clone()),
                rollout(2, Some(1), tcp.clone()),
                rollout(3, None, tcp.clone()),
            ],
        )]);
        let c = &target_choice(&runs, &norm).unwrap()[0];
        assert_eq!(c.n_successes, 2);
        assert_relative_eq!(c.nearer_cube_fraction.unwrap(), 0.5);
        assert_relative_eq!(c.start_distance_margin_m.unwrap(), 0.0, epsilon = 1e-15);
        assert_relative_eq!(
            c.start_term_normalised.unwrap(),
            ((d1 + d0) * h3 / 2.0) / 2.0,
            epsilon = 1e-12
        );
        // The path never moves, so Eq. 8 is exactly its start term.
        assert_relative_eq!(c.path_term_normalised.unwrap(), 0.0, epsilon = 1e-12);
        let moving = vec![[0.0, 0.02, 1.0], [0.0, 0.05, 1.0], [0.0, 0.08, 1.0]];
        assert_relative_eq!(
            start_term(&moving, &[[0.0, 0.1, 0.8], [0.0, -0.1, 0.8]], 0),
            d1 * h3,
            epsilon = 1e-12
        );
    }

    #[test]
    fn paired_comparison_uses_only_matching_successes() {
        let near = |y: f64| vec![[0.0, y, 1.0]; 4];
        let norm = Eq8Normaliser::fit_global(&[0.0, 2.0]).unwrap();
        // GLMM is farther from cube 1 (higher y) on every matched episode.
        let glmm: Vec<Rollout> = (0..6)
            .map(|i| rollout(i, Some(0), near(0.05 + 0.01 * i as f64)))
            .collect();
        let mut base: Vec<Rollout> = (0..6).map(|i| rollout(i, Some(0), near(0.0))).collect();
        base[4] = rollout(4, Some(1), near(0.0)); // different cube: dropped
        base[5] = rollout(5, None, near(0.0)); // failure: dropped
        let runs = Runs::from([(Algorithm::GLMM, glmm), (Algorithm::Vae, base)]);
        // G-VAE is missing from the runs: skipped.
        let p = paired_comparisons(
            &runs,
            &norm,
            Algorithm::GLMM,
            &[Algorithm::Vae, Algorithm::GVae],
        )
        .unwrap();
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].n_pairs, 4);
        assert!(p[0].mean_difference.unwrap() > 0.0);
        // scipy.stats.wilcoxon with 4 positive differences, no ties: exact p = 2/16 = 0.125.
        assert_relative_eq!(p[0].wilcoxon_p.unwrap(), 0.125, epsilon = 1e-12);
    }

    #[test]
    fn pearson_matches_hand_values() {
        // numpy.corrcoef([1, 2, 3, 4], [2, 4, 5, 9])[0, 1] = 0.9647638212377321
        let r = pearson(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.0, 5.0, 9.0]).unwrap();
        assert_relative_eq!(r, 0.964_763_821_237_732_1, epsilon = 1e-12);
        assert_relative_eq!(pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap(), -1.0);
        assert!(pearson(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_err());
        assert!(pearson(&[1.0, 2.0], &[1.0, 2.0]).is_err());
    }
}
