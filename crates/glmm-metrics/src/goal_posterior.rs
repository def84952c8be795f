//! Dragan's goal inference and legibility (Dragan, Lee & Srinivasa 2013; GLMM Eq. 1–3, cited by both papers).
//!
//! * Eq. 2: P(g | ξ_{S→Q}) ∝ exp(−β(C[ξ_{S→Q}] + V_g(Q))) / exp(−β V_g(S)) · P(g)
//! * Eq. 3: C\[ξ\] = ½ ∫ ‖ξ'(t)‖² dt, evaluated exactly for the piecewise-linear interpolation of the timed
//!   samples: Σ_k ½ ‖x_{k+1} − x_k‖² / (t_{k+1} − t_k).
//! * V_g(X) = the cost of the cheapest path from X to g. Under C the cheapest path is the straight line at
//!   constant speed, but its cost depends on how long it may take (with a free duration it tends to 0), so
//!   the duration is an explicit assumption, [`OptimalPathModel`]:
//!   `FixedDuration { duration: D }` gives V_g(X) = ½ ‖g − X‖² / D (the default, D = 1 s: Dragan's
//!   quadratic V), `ConstantSpeed { speed: v }` gives V_g(X) = ½ v ‖g − X‖.
//! * Eq. 1: legibility(ξ) = ∫ P(g* | ξ_{S→ξ(t)}) f(t) dt / ∫ f(t) dt, trapezoidal over the sample times,
//!   f from [`Weighting`] (default f(t) = T − t).
//!
//! After normalising over goals C[ξ_{S→Q}] cancels; it is kept in the exponent (and reported) so the
//! unnormalised terms are Eq. 2 as written. Normalisation uses log-sum-exp, so large β or costs cannot
//! overflow; a zero prior entry gives that goal probability exactly 0.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_finite, check_finite_points};

/// The duration/speed assumption behind V_g (see the module docs).
#[non_exhaustive]
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum OptimalPathModel {
    /// The optimal remaining path takes `duration` seconds: V_g(X) = ½‖g − X‖² / duration.
    FixedDuration {
        /// Seconds, > 0.
        duration: f64,
    },
    /// The optimal remaining path moves at `speed` m/s: V_g(X) = ½ · speed · ‖g − X‖.
    ConstantSpeed {
        /// m/s, > 0.
        speed: f64,
    },
}

impl Default for OptimalPathModel {
    fn default() -> Self {
        Self::FixedDuration { duration: 1.0 }
    }
}

/// The weighting f(t) of Eq. 1 (t measured on the path's own clock; T = its last time, t₀ = its first).
#[non_exhaustive]
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub enum Weighting {
    /// f(t) = T − t (Dragan's choice): early confidence counts most, the end not at all.
    #[default]
    TMinusT,
    /// f(t) = 1: the time-average of P(g*).
    Uniform,
    /// f(t) = exp(−rate · (t − t₀)), `rate` ≥ 0 (1/s).
    Exponential {
        /// Decay rate, ≥ 0.
        rate: f64,
    },
}

impl Weighting {
    /// f(t) for a path running from `t0` to `t_end`.
    pub fn weight(&self, t: f64, t0: f64, t_end: f64) -> f64 {
        match *self {
            Weighting::TMinusT => t_end - t,
            Weighting::Uniform => 1.0,
            Weighting::Exponential { rate } => (-rate * (t - t0)).exp(),
        }
    }

    fn validate(&self) -> Result<()> {
        if let Weighting::Exponential { rate } = *self
            && !(rate.is_finite() && rate >= 0.0)
        {
            return Err(Error::InvalidValue {
                field: "weighting.rate",
                value: rate.to_string(),
                reason: "must be finite and >= 0",
            });
        }
        Ok(())
    }
}

/// Configuration of [`GoalPosterior`]. Defaults: β = 1 (Eq. 2 as printed), V_g with a 1 s optimal path,
/// f(t) = T − t. β has units of 1/cost: with positions in metres and a 1 s optimal path the costs are
/// ~0.01–0.1, so a posterior that is to be confident needs β in the tens to hundreds.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct GoalPosteriorConfig {
    /// Rationality β ≥ 0 (0: the posterior stays at the prior).
    pub beta: f64,
    /// The duration/speed assumption of V_g.
    pub optimal_path: OptimalPathModel,
    /// f(t) of Eq. 1.
    pub weighting: Weighting,
}

impl Default for GoalPosteriorConfig {
    fn default() -> Self {
        Self {
            beta: 1.0,
            optimal_path: OptimalPathModel::default(),
            weighting: Weighting::default(),
        }
    }
}

impl GoalPosteriorConfig {
    /// Checks every field, naming the bad one.
    ///
    /// # Errors
    /// β negative or non-finite; duration/speed not > 0 and finite; exponential rate < 0.
    pub fn validate(&self) -> Result<()> {
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(Error::InvalidValue {
                field: "beta",
                value: self.beta.to_string(),
                reason: "must be finite and >= 0",
            });
        }
        let (field, v) = match self.optimal_path {
            OptimalPathModel::FixedDuration { duration } => ("optimal_path.duration", duration),
            OptimalPathModel::ConstantSpeed { speed } => ("optimal_path.speed", speed),
        };
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::InvalidValue {
                field,
                value: v.to_string(),
                reason: "must be finite and > 0",
            });
        }
        self.weighting.validate()
    }
}

/// An observer that infers the goal from an ongoing path (Eq. 2) and scores legibility (Eq. 1).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct GoalPosterior {
    goals: Vec<[f64; 3]>,
    prior: Vec<f64>,
    log_prior: Vec<f64>,
    cfg: GoalPosteriorConfig,
}

/// Posterior curves of one timed path: `probabilities[k][g]` = P(g | ξ_{S→x_k}).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PosteriorCurves {
    /// Sample times (as given).
    pub times: Vec<f64>,
    /// `probabilities[k]` sums to 1 over goals; `probabilities[0]` is the prior (Q = S).
    pub probabilities: Vec<Vec<f64>>,
    /// C[ξ_{S→x_k}] (Eq. 3) of each prefix; `path_cost[0]` = 0.
    pub path_cost: Vec<f64>,
}

impl PosteriorCurves {
    /// P(goal | ξ_{S→x_k}) over k.
    ///
    /// # Errors
    /// `goal` out of range.
    pub fn goal_curve(&self, goal: usize) -> Result<Vec<f64>> {
        let n_goals = self.probabilities.first().map_or(0, Vec::len);
        if goal >= n_goals {
            return Err(Error::TargetOutOfRange {
                what: "goal",
                index: goal,
                n_goals,
            });
        }
        Ok(self.probabilities.iter().map(|p| p[goal]).collect())
    }

    /// Eq. 1 with weighting `weighting`: ∫ P(target | ξ_{S→ξ(t)}) f(t) dt / ∫ f(t) dt (trapezoidal).
    ///
    /// # Errors
    /// `target` out of range; invalid weighting; ∫ f dt = 0.
    pub fn legibility(&self, target: usize, weighting: Weighting) -> Result<f64> {
        weighting.validate()?;
        let p = self.goal_curve(target)?;
        let t = &self.times;
        let (t0, t_end) = (t[0], t[t.len() - 1]);
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..t.len() - 1 {
            let dt = t[k + 1] - t[k];
            let (f0, f1) = (
                weighting.weight(t[k], t0, t_end),
                weighting.weight(t[k + 1], t0, t_end),
            );
            num += 0.5 * (f0 * p[k] + f1 * p[k + 1]) * dt;
            den += 0.5 * (f0 + f1) * dt;
        }
        if den.is_nan() || den <= 0.0 {
            return Err(Error::Degenerate {
                what: "Eq. 1 legibility",
                reason: format!("integral of f(t) is {den}"),
            });
        }
        Ok(num / den)
    }
}

impl GoalPosterior {
    /// An observer with goal positions `goals`, prior `prior` (non-negative weights, normalised here,
    /// one per goal) and `cfg`.
    ///
    /// # Errors
    /// No goals; non-finite goal coordinates; prior of the wrong length, negative, non-finite or summing
    /// to 0; invalid `cfg`.
    pub fn new(goals: Vec<[f64; 3]>, prior: Vec<f64>, cfg: GoalPosteriorConfig) -> Result<Self> {
        if goals.is_empty() {
            return Err(Error::Empty { what: "goals" });
        }
        check_finite_points("goals", &goals)?;
        if prior.len() != goals.len() {
            return Err(Error::LengthMismatch {
                what: "prior",
                expected: goals.len(),
                found: prior.len(),
            });
        }
        check_finite("prior", &prior)?;
        if let Some(i) = prior.iter().position(|&p| p < 0.0) {
            return Err(Error::InvalidValue {
                field: "prior",
                value: prior[i].to_string(),
                reason: "must be >= 0",
            });
        }
        let total: f64 = prior.iter().sum();
        if !total.is_finite() || total <= 0.0 {
            return Err(Error::InvalidValue {
                field: "prior",
                value: format!("{prior:?}"),
                reason: "must sum to a finite value > 0",
            });
        }
        cfg.validate()?;
        let prior: Vec<f64> = prior.iter().map(|p| p / total).collect();
        let log_prior = prior.iter().map(|p| p.ln()).collect();
        Ok(Self {
            goals,
            prior,
            log_prior,
            cfg,
        })
    }

    /// [`GoalPosterior::new`] with a uniform prior.
    ///
    /// # Errors
    /// As [`GoalPosterior::new`].
    pub fn uniform(goals: Vec<[f64; 3]>, cfg: GoalPosteriorConfig) -> Result<Self> {
        let n = goals.len();
        Self::new(goals, vec![1.0; n], cfg)
    }

    /// The goals.
    pub fn goals(&self) -> &[[f64; 3]] {
        &self.goals
    }

    /// The normalised prior.
    pub fn prior(&self) -> &[f64] {
        &self.prior
    }

    /// The configuration.
    pub fn config(&self) -> &GoalPosteriorConfig {
        &self.cfg
    }

    /// V_goal(x): the cost of the optimal (straight, constant-speed) path from `x` to goal `goal`.
    ///
    /// # Errors
    /// `goal` out of range.
    pub fn optimal_cost(&self, x: [f64; 3], goal: usize) -> Result<f64> {
        let g = self.goals.get(goal).ok_or(Error::TargetOutOfRange {
            what: "goal",
            index: goal,
            n_goals: self.goals.len(),
        })?;
        Ok(self.v(&x, g))
    }

    fn v(&self, x: &[f64; 3], g: &[f64; 3]) -> f64 {
        let d2 = (g[0] - x[0]).powi(2) + (g[1] - x[1]).powi(2) + (g[2] - x[2]).powi(2);
        match self.cfg.optimal_path {
            OptimalPathModel::FixedDuration { duration } => 0.5 * d2 / duration,
            OptimalPathModel::ConstantSpeed { speed } => 0.5 * speed * d2.sqrt(),
        }
    }

    /// Writes P(g | ξ_{S→Q}) into `out` given the prefix cost `c` = C[ξ_{S→Q}] and `v_start[g]` = V_g(S)
    /// (Eq. 2, normalised with log-sum-exp).
    fn posterior_into(&self, v_start: &[f64], q: &[f64; 3], c: f64, out: &mut [f64]) {
        let beta = self.cfg.beta;
        let mut max = f64::NEG_INFINITY;
        for (g, goal) in self.goals.iter().enumerate() {
            let l = -beta * (c + self.v(q, goal)) + beta * v_start[g] + self.log_prior[g];
            out[g] = l;
            max = max.max(l);
        }
        let mut sum = 0.0;
        for l in out.iter_mut() {
            *l = (*l - max).exp();
            sum += *l;
        }
        let inv = 1.0 / sum;
        for p in out.iter_mut() {
            *p *= inv;
        }
    }

    /// Walks the timed path once, calling `f(k, C[ξ_{S→x_k}], P(· | ξ_{S→x_k}))` at every sample.
    fn walk(
        &self,
        times: &[f64],
        positions: &[[f64; 3]],
        mut f: impl FnMut(usize, f64, &[f64]),
    ) -> Result<()> {
        check_timed_path(times, positions)?;
        let start = positions[0];
        let v_start: Vec<f64> = self.goals.iter().map(|g| self.v(&start, g)).collect();
        let mut p = vec![0.0; self.goals.len()];
        let mut c = 0.0;
        for k in 0..times.len() {
            if k > 0 {
                let (a, b) = (&positions[k - 1], &positions[k]);
                let d2 = (b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2);
                c += 0.5 * d2 / (times[k] - times[k - 1]);
            }
            self.posterior_into(&v_start, &positions[k], c, &mut p);
            f(k, c, &p);
        }
        Ok(())
    }

    /// P(g | ξ_{S→Q}) for a path from `start` whose current point is `q` (C cancels, so only S and Q matter).
    ///
    /// # Errors
    /// Non-finite coordinates.
    pub fn posterior(&self, start: [f64; 3], q: [f64; 3]) -> Result<Vec<f64>> {
        check_finite_points("start", &[start])?;
        check_finite_points("q", &[q])?;
        let v_start: Vec<f64> = self.goals.iter().map(|g| self.v(&start, g)).collect();
        let mut out = vec![0.0; self.goals.len()];
        self.posterior_into(&v_start, &q, 0.0, &mut out);
        Ok(out)
    }

    /// The posterior at every sample of the timed path (`times[k]`, `positions[k]`), start S = `positions[0]`.
    ///
    /// # Errors
    /// Fewer than 2 samples; length mismatch; non-finite values; times not strictly increasing.
    pub fn curves(&self, times: &[f64], positions: &[[f64; 3]]) -> Result<PosteriorCurves> {
        let mut probabilities = Vec::with_capacity(times.len());
        let mut path_cost = Vec::with_capacity(times.len());
        self.walk(times, positions, |_, c, p| {
            probabilities.push(p.to_vec());
            path_cost.push(c);
        })?;
        Ok(PosteriorCurves {
            times: times.to_vec(),
            probabilities,
            path_cost,
        })
    }

    /// Eq. 1 for `target` with the configured weighting.
    ///
    /// # Errors
    /// As [`GoalPosterior::curves`]; `target` out of range.
    pub fn legibility(&self, times: &[f64], positions: &[[f64; 3]], target: usize) -> Result<f64> {
        if target >= self.goals.len() {
            return Err(Error::TargetOutOfRange {
                what: "target",
                index: target,
                n_goals: self.goals.len(),
            });
        }
        // streaming form of PosteriorCurves::legibility (same arithmetic, no per-sample allocation)
        let w = self.cfg.weighting;
        let (t0, t_end) = (
            times.first().copied().unwrap_or(0.0),
            times.last().copied().unwrap_or(0.0),
        );
        let (mut num, mut den) = (0.0, 0.0);
        let (mut prev_f, mut prev_p) = (0.0, 0.0);
        self.walk(times, positions, |k, _, p| {
            let f1 = w.weight(times[k], t0, t_end);
            if k > 0 {
                let dt = times[k] - times[k - 1];
                num += 0.5 * (prev_f * prev_p + f1 * p[target]) * dt;
                den += 0.5 * (prev_f + f1) * dt;
            }
            (prev_f, prev_p) = (f1, p[target]);
        })?;
        if den.is_nan() || den <= 0.0 {
            return Err(Error::Degenerate {
                what: "Eq. 1 legibility",
                reason: format!("integral of f(t) is {den}"),
            });
        }
        Ok(num / den)
    }
}

fn check_timed_path(times: &[f64], positions: &[[f64; 3]]) -> Result<()> {
    if positions.len() != times.len() {
        return Err(Error::LengthMismatch {
            what: "positions",
            expected: times.len(),
            found: positions.len(),
        });
    }
    if times.len() < 2 {
        return Err(Error::TooFew {
            what: "times",
            needed: 2,
            found: times.len(),
        });
    }
    check_finite("times", times)?;
    check_finite_points("positions", positions)?;
    for k in 1..times.len() {
        if times[k] <= times[k - 1] {
            return Err(Error::NonIncreasingTimes {
                index: k,
                previous: times[k - 1],
                value: times[k],
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn two_goals() -> Vec<[f64; 3]> {
        vec![[0.5, 0.2, 0.0], [0.5, -0.2, 0.0]]
    }

    /// A straight 1 s path from (0,0,0) to goal 0, 101 samples.
    fn approach_goal0() -> (Vec<f64>, Vec<[f64; 3]>) {
        let times: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
        let pos = times.iter().map(|&t| [0.5 * t, 0.2 * t, 0.0]).collect();
        (times, pos)
    }

    #[test]
    fn posterior_sums_to_one_and_rises_for_the_approached_goal() {
        let obs = GoalPosterior::uniform(
            two_goals(),
            GoalPosteriorConfig {
                beta: 50.0,
                ..Default::default()
            },
        )
        .unwrap();
        let (t, x) = approach_goal0();
        let c = obs.curves(&t, &x).unwrap();
        for p in &c.probabilities {
            assert_relative_eq!(p.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        }
        let p0 = c.goal_curve(0).unwrap();
        assert_relative_eq!(p0[0], 0.5, epsilon = 1e-15); // Q = S: the prior
        for w in p0.windows(2) {
            assert!(
                w[1] > w[0],
                "P(g0) must rise monotonically along a straight approach"
            );
        }
        assert!(p0[100] > 0.9);
        // Eq. 2 by hand at the end point: logit = −β(V0(Q) − V0(S)) + β(V1(Q) − V1(S)), D = 1
        let v = |a: [f64; 3], b: [f64; 3]| {
            0.5 * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
        };
        let (g, s, q) = (two_goals(), [0.0; 3], [0.5, 0.2, 0.0]);
        let logit = -50.0 * (v(q, g[0]) - v(s, g[0])) + 50.0 * (v(q, g[1]) - v(s, g[1]));
        assert_relative_eq!(p0[100], 1.0 / (1.0 + (-logit).exp()), epsilon = 1e-12);
        // the prefix cost C of a constant-speed path is ½ v² t
        let speed2 = 0.5f64.powi(2) + 0.2f64.powi(2);
        assert_relative_eq!(c.path_cost[100], 0.5 * speed2, epsilon = 1e-12);
        assert_relative_eq!(c.path_cost[50], 0.25 * speed2, epsilon = 1e-12);
    }

    #[test]
    fn legibility_integral_weightings() {
        let obs = GoalPosterior::uniform(
            two_goals(),
            GoalPosteriorConfig {
                beta: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        let (t, x) = approach_goal0();
        // β = 0: P stays at the prior 0.5, so every weighting gives 0.5
        for w in [
            Weighting::TMinusT,
            Weighting::Uniform,
            Weighting::Exponential { rate: 3.0 },
        ] {
            assert_relative_eq!(
                obs.curves(&t, &x).unwrap().legibility(0, w).unwrap(),
                0.5,
                epsilon = 1e-12
            );
        }
        // a legible approach beats the observer's chance level, and T − t weights the early (less sure) part
        let obs = GoalPosterior::uniform(
            two_goals(),
            GoalPosteriorConfig {
                beta: 50.0,
                ..Default::default()
            },
        )
        .unwrap();
        let c = obs.curves(&t, &x).unwrap();
        let l_tt = c.legibility(0, Weighting::TMinusT).unwrap();
        let l_u = c.legibility(0, Weighting::Uniform).unwrap();
        assert!(l_tt > 0.5 && l_u > l_tt && l_u < 1.0);
        assert_relative_eq!(obs.legibility(&t, &x, 0).unwrap(), l_tt, epsilon = 0.0);
        assert_relative_eq!(
            c.legibility(1, Weighting::TMinusT).unwrap(),
            1.0 - l_tt,
            epsilon = 1e-12
        );
    }

    #[test]
    fn hand_computed_uniform_legibility_on_three_samples() {
        // Uniform weighting, times 0, 1, 3: trapezoid (p0+p1)/2·1 + (p1+p2)/2·2 over 3.
        let obs = GoalPosterior::uniform(
            two_goals(),
            GoalPosteriorConfig {
                beta: 10.0,
                ..Default::default()
            },
        )
        .unwrap();
        let t = [0.0, 1.0, 3.0];
        let x = [[0.0; 3], [0.25, 0.1, 0.0], [0.5, 0.2, 0.0]];
        let p = obs.curves(&t, &x).unwrap().goal_curve(0).unwrap();
        let expect = (0.5 * (p[0] + p[1]) + (p[1] + p[2])) / 3.0;
        let got = obs
            .curves(&t, &x)
            .unwrap()
            .legibility(0, Weighting::Uniform)
            .unwrap();
        assert_relative_eq!(got, expect, epsilon = 1e-14);
        // T − t: f = 3, 2, 0 → num = (3 p0 + 2 p1)/2 + (2 p1)/2·2, den = 2.5 + 2 = 4.5
        let got = obs
            .curves(&t, &x)
            .unwrap()
            .legibility(0, Weighting::TMinusT)
            .unwrap();
        assert_relative_eq!(
            got,
            (0.5 * (3.0 * p[0] + 2.0 * p[1]) + 2.0 * p[1]) / 4.5,
            epsilon = 1e-14
        );
    }

    #[test]
    fn large_beta_is_stable_and_prior_respected() {
        let cfg = GoalPosteriorConfig {
            beta: 1e6,
            optimal_path: OptimalPathModel::ConstantSpeed { speed: 0.3 },
            ..Default::default()
        };
        let obs = GoalPosterior::new(two_goals(), vec![1.0, 3.0], cfg.clone()).unwrap();
        assert_eq!(obs.prior(), &[0.25, 0.75]);
        let p = obs.posterior([0.0; 3], [0.4, 0.15, 0.0]).unwrap();
        assert!(p.iter().all(|v| v.is_finite()));
        assert_relative_eq!(p[0], 1.0, epsilon = 1e-12);
        // zero prior ⇒ probability exactly 0 whatever the path
        let obs = GoalPosterior::new(two_goals(), vec![0.0, 1.0], GoalPosteriorConfig::default())
            .unwrap();
        assert_eq!(
            obs.posterior([0.0; 3], [0.5, 0.2, 0.0]).unwrap(),
            vec![0.0, 1.0]
        );
        // ConstantSpeed V = ½ v d
        let obs = GoalPosterior::uniform(two_goals(), cfg).unwrap();
        assert_relative_eq!(
            obs.optimal_cost([0.5, 0.2, 1.0], 0).unwrap(),
            0.15,
            epsilon = 1e-15
        );
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let cfg = GoalPosteriorConfig::default();
        assert_eq!(
            GoalPosterior::uniform(vec![], cfg.clone()),
            Err(Error::Empty { what: "goals" })
        );
        assert!(matches!(
            GoalPosterior::new(two_goals(), vec![1.0], cfg.clone()),
            Err(Error::LengthMismatch {
                what: "prior",
                expected: 2,
                found: 1
            })
        ));
        assert!(matches!(
            GoalPosterior::new(two_goals(), vec![-1.0, 2.0], cfg.clone()),
            Err(Error::InvalidValue { field: "prior", .. })
        ));
        assert!(matches!(
            GoalPosterior::new(two_goals(), vec![0.0, 0.0], cfg.clone()),
            Err(Error::InvalidValue { field: "prior", .. })
        ));
        for (bad, field) in [
            (
                GoalPosteriorConfig {
                    beta: -1.0,
                    ..Default::default()
                },
                "beta",
            ),
            (
                GoalPosteriorConfig {
                    beta: f64::NAN,
                    ..Default::default()
                },
                "beta",
            ),
            (
                GoalPosteriorConfig {
                    optimal_path: OptimalPathModel::FixedDuration { duration: 0.0 },
                    ..Default::default()
                },
                "optimal_path.duration",
            ),
            (
                GoalPosteriorConfig {
                    optimal_path: OptimalPathModel::ConstantSpeed { speed: -2.0 },
                    ..Default::default()
                },
                "optimal_path.speed",
            ),
            (
                GoalPosteriorConfig {
                    weighting: Weighting::Exponential { rate: -1.0 },
                    ..Default::default()
                },
                "weighting.rate",
            ),
        ] {
            assert!(
                matches!(bad.validate(), Err(Error::InvalidValue { field: f, .. }) if f == field)
            );
        }
        let obs = GoalPosterior::uniform(two_goals(), cfg).unwrap();
        assert!(matches!(
            obs.curves(&[0.0], &[[0.0; 3]]),
            Err(Error::TooFew { what: "times", .. })
        ));
        assert!(matches!(
            obs.curves(&[0.0, 1.0], &[[0.0; 3]]),
            Err(Error::LengthMismatch { .. })
        ));
        assert!(matches!(
            obs.curves(&[0.0, 0.0], &[[0.0; 3]; 2]),
            Err(Error::NonIncreasingTimes { index: 1, .. })
        ));
        assert!(matches!(
            obs.curves(&[0.0, f64::NAN], &[[0.0; 3]; 2]),
            Err(Error::NonFinite { what: "times", .. })
        ));
        assert!(matches!(
            obs.curves(&[0.0, 1.0], &[[0.0; 3], [0.0, 0.0, f64::INFINITY]]),
            Err(Error::NonFinite {
                what: "positions",
                index: 5,
                ..
            })
        ));
        assert!(matches!(
            obs.legibility(&[0.0, 1.0], &[[0.0; 3]; 2], 2),
            Err(Error::TargetOutOfRange { index: 2, .. })
        ));
        assert!(matches!(
            obs.optimal_cost([0.0; 3], 9),
            Err(Error::TargetOutOfRange { index: 9, .. })
        ));
    }

    #[test]
    fn config_serde_defaults_and_unknown_fields() {
        let cfg: GoalPosteriorConfig = serde_json::from_str(r#"{"beta": 20.0}"#).unwrap();
        assert_eq!(
            cfg,
            GoalPosteriorConfig {
                beta: 20.0,
                ..Default::default()
            }
        );
        assert!(serde_json::from_str::<GoalPosteriorConfig>(r#"{"betta": 20.0}"#).is_err());
    }

    proptest! {
        #[test]
        fn posterior_is_a_distribution(
            beta in 0.0f64..1e4,
            q in prop::array::uniform3(-2.0f64..2.0),
            g in prop::collection::vec(prop::array::uniform3(-2.0f64..2.0), 1..6),
        ) {
            let obs = GoalPosterior::uniform(g, GoalPosteriorConfig { beta, ..Default::default() }).unwrap();
            let p = obs.posterior([0.0; 3], q).unwrap();
            prop_assert!(p.iter().all(|v| v.is_finite() && *v >= 0.0 && *v <= 1.0));
            prop_assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }
}
