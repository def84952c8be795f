//! Busch et al. Eq. 1: J = T_robot + T_subject + γ δ_buttons + α Σ|jerk|.
//!
//! Efficiency (both press times, from motion onset), robustness (γ = 20 s for a wrong button)
//! and energy (the sum of absolute jerks at Δt = 0.2 s, of the joint angles for the DMP policy and
//! of the TCP for the viapoint policy, computed by viapoint's `jerk_cost`). α is not a constant of
//! the paper but a calibration: it is chosen so that the jerk term is about 1/20 of the total cost
//! of the initial trajectories ([`CostConfig::calibrate_alpha`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Constants of Eq. 1.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct CostConfig {
    /// γ: cost of pressing a different button from the robot's (s), the paper's 20.
    pub gamma: f64,
    /// Δt at which the jerk is computed (s), the paper's 0.2.
    pub jerk_delta_t: f64,
    /// Share of the total initial cost the jerk term should have, the paper's 1/20.
    pub jerk_share: f64,
}

impl Default for CostConfig {
    fn default() -> Self {
        Self {
            gamma: 20.0,
            jerk_delta_t: 0.2,
            jerk_share: 1.0 / 20.0,
        }
    }
}

impl CostConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if !(self.gamma.is_finite() && self.gamma >= 0.0) {
            return Err(Error::config(
                "cost.gamma",
                self.gamma,
                "must be finite and >= 0",
            ));
        }
        if !(self.jerk_delta_t.is_finite() && self.jerk_delta_t > 0.0) {
            return Err(Error::config(
                "cost.jerk_delta_t",
                self.jerk_delta_t,
                "must be finite and > 0",
            ));
        }
        if !(self.jerk_share.is_finite() && self.jerk_share >= 0.0 && self.jerk_share < 1.0) {
            return Err(Error::config(
                "cost.jerk_share",
                self.jerk_share,
                "must lie in [0, 1)",
            ));
        }
        Ok(())
    }

    /// α such that, on average over the initial trials, α·jerk is `jerk_share` of
    /// T_robot + T_subject + γδ + α·jerk. `initial` holds (T_robot + T_subject + γδ, jerk) pairs.
    /// Returns 0 when there is no jerk to scale.
    pub fn calibrate_alpha(&self, initial: &[(f64, f64)]) -> Result<f64> {
        if initial.is_empty() {
            return Err(Error::config(
                "cost.initial",
                0,
                "alpha needs at least one initial trial",
            ));
        }
        let n = initial.len() as f64;
        let task = initial.iter().map(|p| p.0).sum::<f64>() / n;
        let jerk = initial.iter().map(|p| p.1).sum::<f64>() / n;
        if !(task.is_finite() && jerk.is_finite()) || jerk < 0.0 {
            return Err(Error::config(
                "cost.initial",
                format!("task {task}, jerk {jerk}"),
                "initial costs must be finite, jerk >= 0",
            ));
        }
        if jerk == 0.0 {
            return Ok(0.0);
        }
        Ok(self.jerk_share / (1.0 - self.jerk_share) * task / jerk)
    }

    /// The terms of Eq. 1 for one trial.
    pub fn evaluate(
        &self,
        t_robot: f64,
        t_subject: f64,
        error: bool,
        jerk: f64,
        alpha: f64,
    ) -> TrialCost {
        let robustness = if error { self.gamma } else { 0.0 };
        let energy = alpha * jerk;
        TrialCost {
            efficiency: t_robot + t_subject,
            robustness,
            energy,
            total: t_robot + t_subject + robustness + energy,
        }
    }
}

/// The three terms of Eq. 1 and their sum.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct TrialCost {
    /// T_robot + T_subject (s).
    pub efficiency: f64,
    /// γ δ_buttons.
    pub robustness: f64,
    /// α Σ|jerk|.
    pub energy: f64,
    /// J.
    pub total: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn alpha_gives_the_requested_share() {
        let c = CostConfig::default();
        let initial = [(5.0, 100.0), (7.0, 300.0)];
        let a = c.calibrate_alpha(&initial).unwrap();
        let share = a * 200.0 / (6.0 + a * 200.0);
        assert_relative_eq!(share, 0.05, epsilon = 1e-12);
        let j = c.evaluate(3.0, 2.0, true, 10.0, a);
        assert_relative_eq!(j.total, 3.0 + 2.0 + 20.0 + 10.0 * a, epsilon = 1e-12);
        assert_eq!(c.calibrate_alpha(&[(1.0, 0.0)]).unwrap(), 0.0);
        assert!(c.calibrate_alpha(&[]).is_err());
        assert!(c.calibrate_alpha(&[(f64::NAN, 1.0)]).is_err());
    }
}
