//! Damped-least-squares inverse kinematics for the TCP position with a fixed (downward)
//! orientation, respecting joint limits, with an explicit status.

use nalgebra::{Matrix6, SMatrix, SVector, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::kinematics::{KinematicChain, panda_chain};

/// Settings of [`ik_position`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct IkConfig {
    /// Iteration cap.
    pub max_iterations: usize,
    /// Converged when the position error is below this (m).
    pub position_tolerance: f64,
    /// … and the orientation error below this (rad).
    pub orientation_tolerance: f64,
    /// Damping λ of the least-squares step `Jᵀ(JJᵀ + λ²I)⁻¹e`.
    pub damping: f64,
    /// Weight of the orientation error relative to the position error (m per rad).
    pub orientation_weight: f64,
    /// Largest joint change per iteration (rad).
    pub max_step: f64,
    /// The held TCP orientation, quaternion `[x, y, z, w]` in the robot base frame.
    /// Default `[1, 0, 0, 0]`: gripper pointing down (TCP z = −z), fingers along ∓y.
    pub orientation: [f64; 4],
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            position_tolerance: 1e-4,
            orientation_tolerance: 1e-3,
            damping: 0.02,
            orientation_weight: 0.3,
            max_step: 0.25,
            orientation: [1.0, 0.0, 0.0, 0.0],
        }
    }
}

impl IkConfig {
    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |field, reason: &str| {
            Err(Error::InvalidConfig {
                field,
                reason: reason.to_string(),
            })
        };
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be ≥ 1");
        }
        for (f, v) in [
            ("position_tolerance", self.position_tolerance),
            ("orientation_tolerance", self.orientation_tolerance),
            ("orientation_weight", self.orientation_weight),
            ("max_step", self.max_step),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(f, &format!("must be finite and > 0, got {v}"));
            }
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return bad("damping", "must be finite and ≥ 0");
        }
        let n: f64 = self.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(n.is_finite() && (n - 1.0).abs() < 1e-6) {
            return bad("orientation", "must be a unit quaternion [x, y, z, w]");
        }
        Ok(())
    }

    fn target_rotation(&self) -> UnitQuaternion<f64> {
        let [x, y, z, w] = self.orientation;
        UnitQuaternion::new_normalize(nalgebra::Quaternion::new(w, x, y, z))
    }
}

/// Outcome of an IK solve.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum IkStatus {
    /// Both tolerances met.
    Converged {
        /// Iterations used.
        iterations: usize,
        /// Final position error (m).
        residual: f64,
    },
    /// Stopped at the iteration cap (or stalled) with this error.
    NotConverged {
        /// Iterations used.
        iterations: usize,
        /// Final position error (m).
        residual: f64,
    },
}

impl IkStatus {
    /// `true` for [`IkStatus::Converged`].
    pub fn converged(&self) -> bool {
        matches!(self, IkStatus::Converged { .. })
    }

    /// The final position error (m).
    pub fn residual(&self) -> f64 {
        match *self {
            IkStatus::Converged { residual, .. } | IkStatus::NotConverged { residual, .. } => {
                residual
            }
        }
    }
}

/// Result of [`ik_position`].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct IkResult {
    /// The joint solution (always within the joint limits).
    pub q: [f64; 7],
    /// Whether it converged.
    pub status: IkStatus,
}

/// IK for the bundled Panda: TCP at `target` (robot base frame) with `cfg.orientation`,
/// warm-started at `q_init` (clamped into the limits first).
pub fn ik_position(target: Vector3<f64>, q_init: &[f64; 7], cfg: &IkConfig) -> IkResult {
    solve_ik_7(panda_chain(), target, q_init, cfg)
}

/// IK on any 7-DOF chain (see [`ik_position`]).
#[allow(clippy::needless_range_loop)] // index-parallel arrays (q, limits, Jacobian columns)
pub fn solve_ik_7(
    chain: &KinematicChain,
    target: Vector3<f64>,
    q_init: &[f64; 7],
    cfg: &IkConfig,
) -> IkResult {
    assert_eq!(chain.dof(), 7, "solve_ik_7 needs a 7-DOF chain");
    let lo: [f64; 7] = chain
        .lower_limits()
        .try_into()
        .unwrap_or([f64::NEG_INFINITY; 7]);
    let hi: [f64; 7] = chain
        .upper_limits()
        .try_into()
        .unwrap_or([f64::INFINITY; 7]);
    let rd = cfg.target_rotation();
    let mut q = *q_init;
    for i in 0..7 {
        q[i] = q[i].clamp(lo[i], hi[i]);
    }
    let mut jac = SMatrix::<f64, 6, 7>::zeros();
    let w = cfg.orientation_weight;
    let lambda2 = cfg.damping * cfg.damping;
    let mut pos_err = f64::INFINITY;
    for it in 0..=cfg.max_iterations {
        let pose = chain.tip_jacobian(&q, &mut jac);
        let ep = target - pose.translation.vector;
        let eo = (rd * pose.rotation.inverse()).scaled_axis();
        pos_err = ep.norm();
        if pos_err <= cfg.position_tolerance && eo.norm() <= cfg.orientation_tolerance {
            return IkResult {
                q,
                status: IkStatus::Converged {
                    iterations: it,
                    residual: pos_err,
                },
            };
        }
        if it == cfg.max_iterations {
            break;
        }
        let e = Vector6::new(ep.x, ep.y, ep.z, w * eo.x, w * eo.y, w * eo.z);
        for c in 0..7 {
            for r in 3..6 {
                jac[(r, c)] *= w;
            }
        }
        // Active set: joints sitting at a limit and pushed outward are frozen.
        let mut active = [true; 7];
        let mut dq = SVector::<f64, 7>::zeros();
        for _pass in 0..3 {
            let mut jj = Matrix6::<f64>::identity() * lambda2;
            for c in 0..7 {
                if active[c] {
                    let col = jac.fixed_view::<6, 1>(0, c);
                    jj += col * col.transpose();
                }
            }
            let Some(ch) = jj.cholesky() else { break };
            let y = ch.solve(&e);
            let mut changed = false;
            for c in 0..7 {
                dq[c] = if active[c] {
                    jac.fixed_view::<6, 1>(0, c).dot(&y)
                } else {
                    0.0
                };
                let at_lo = q[c] <= lo[c] + 1e-12 && dq[c] < 0.0;
                let at_hi = q[c] >= hi[c] - 1e-12 && dq[c] > 0.0;
                if active[c] && (at_lo || at_hi) {
                    active[c] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let m = dq.amax();
        if m > cfg.max_step {
            dq *= cfg.max_step / m;
        }
        for i in 0..7 {
            q[i] = (q[i] + dq[i]).clamp(lo[i], hi[i]);
        }
    }
    IkResult {
        q,
        status: IkStatus::NotConverged {
            iterations: cfg.max_iterations,
            residual: pos_err,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{READY_POSE, tcp_pose, within_limits};

    #[test]
    fn ik_recovers_ready_pose_target() {
        let target = tcp_pose(&READY_POSE).translation.vector + Vector3::new(0.05, -0.05, -0.1);
        let r = ik_position(target, &READY_POSE, &IkConfig::default());
        assert!(r.status.converged(), "{:?}", r.status);
        assert!((tcp_pose(&r.q).translation.vector - target).norm() < 1e-4);
        assert!(within_limits(&r.q));
    }

    #[test]
    fn unreachable_target_is_not_converged_with_residual() {
        let r = ik_position(
            Vector3::new(2.0, 0.0, 0.3),
            &READY_POSE,
            &IkConfig::default(),
        );
        match r.status {
            IkStatus::NotConverged { residual, .. } => assert!(residual > 0.5),
            s => panic!("{s:?}"),
        }
        assert!(within_limits(&r.q));
    }

    #[test]
    fn config_validation_names_field() {
        let cfg = IkConfig {
            damping: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            cfg.validate(),
            Err(Error::InvalidConfig {
                field: "damping",
                ..
            })
        ));
        assert!(IkConfig::default().validate().is_ok());
    }
}
