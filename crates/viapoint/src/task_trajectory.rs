//! [`TaskTrajectory`]: a sampled 3-D task-space trajectory with analytic derivatives.

use nalgebra::Vector3;
use serde::Serialize;

use crate::error::Result;
use crate::jerk_cost::{JerkCostConfig, jerk_cost_rows};

/// Times and 3-D positions, velocities, accelerations and jerks (all analytic, not differenced).
#[derive(Serialize, Clone, Debug, PartialEq, Default)]
pub struct TaskTrajectory {
    /// Sample times t_i = i·dt.
    pub times: Vec<f64>,
    /// Positions p(t_i).
    pub positions: Vec<Vector3<f64>>,
    /// Velocities ṗ(t_i).
    pub velocities: Vec<Vector3<f64>>,
    /// Accelerations p̈(t_i).
    pub accelerations: Vec<Vector3<f64>>,
    /// Jerks p⃛(t_i).
    pub jerks: Vec<Vector3<f64>>,
}

impl TaskTrajectory {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True if there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Positions as `[x, y, z]` arrays (e.g. for an IK that takes `&[[f64; 3]]`).
    pub fn position_arrays(&self) -> Vec<[f64; 3]> {
        self.positions.iter().map(|p| [p.x, p.y, p.z]).collect()
    }

    /// The sample spacing (`times[1] − times[0]`), or `None` with fewer than 2 samples.
    pub fn dt(&self) -> Option<f64> {
        (self.times.len() >= 2).then(|| self.times[1] - self.times[0])
    }

    /// The task-space jerk cost of this trajectory (Busch §4.1: Eq. 1's energy term in task space).
    pub fn jerk_cost(&self, cfg: &JerkCostConfig) -> Result<f64> {
        let dt = self.dt().unwrap_or(f64::NAN);
        jerk_cost_rows(&self.position_arrays(), dt, cfg)
    }
}
