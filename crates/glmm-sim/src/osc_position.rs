//! robosuite-OSC_POSITION-like control: an action `[dx, dy, dz, grip]` in `[-1, 1]⁴` moves the
//! TCP goal by up to `max_delta` per control step with the orientation held; the joint goal
//! comes from warm-started IK and is scaled to honour the joint velocity limits over the
//! control period. Grip `+1` closes, `−1` opens, at the finger speed.

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::ik::{IkConfig, IkStatus, solve_ik_7};
use crate::kinematics::{FINGER_MAX, FINGER_SPEED, KinematicChain, VELOCITY_LIMITS, panda_chain};
use crate::robot::Robot;

/// Action length: 3 position deltas + 1 gripper.
pub const ACTION_DIM: usize = 4;

/// Controller settings.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct OscPositionConfig {
    /// Control rate (Hz). robosuite: 20.
    pub control_hz: f64,
    /// TCP goal displacement for a delta of 1.0 (m). robosuite OSC_POSITION: 0.05.
    pub max_delta: f64,
    /// Finger speed (m/s per finger). Franka hand: 0.2.
    pub finger_speed: f64,
    /// IK settings for the per-step solve (warm-started from the current q).
    pub ik: IkConfig,
}

impl Default for OscPositionConfig {
    fn default() -> Self {
        Self {
            control_hz: 20.0,
            max_delta: 0.05,
            finger_speed: FINGER_SPEED,
            ik: IkConfig {
                max_iterations: 30,
                ..IkConfig::default()
            },
        }
    }
}

impl OscPositionConfig {
    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("control_hz", self.control_hz),
            ("max_delta", self.max_delta),
            ("finger_speed", self.finger_speed),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidConfig {
                    field,
                    reason: format!("must be finite and > 0, got {v}"),
                });
            }
        }
        self.ik.validate()
    }

    /// Control period (s).
    pub fn period(&self) -> f64 {
        1.0 / self.control_hz
    }
}

/// Checks an action (length 4, finite) and clips it to `[-1, 1]` as robosuite does.
pub fn check_action(action: &[f64]) -> Result<[f64; ACTION_DIM]> {
    if action.len() != ACTION_DIM {
        return Err(Error::WrongLength {
            what: "action",
            expected: ACTION_DIM,
            found: action.len(),
        });
    }
    let mut a = [0.0; ACTION_DIM];
    for (i, &v) in action.iter().enumerate() {
        if !v.is_finite() {
            return Err(Error::NonFinite {
                what: "action",
                index: i,
                value: v,
            });
        }
        a[i] = v.clamp(-1.0, 1.0);
    }
    Ok(a)
}

/// One control step's plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlPlan {
    /// Joint goal at the end of the period (within limits and velocity limits).
    pub q_goal: [f64; 7],
    /// The TCP goal that was asked of IK (robot base frame).
    pub tcp_goal: Vector3<f64>,
    /// IK outcome for that goal.
    pub ik: IkStatus,
    /// `true` when the velocity limits scaled the joint motion down.
    pub velocity_limited: bool,
    /// Finger opening goal at the end of the period (m per finger).
    pub finger_goal: f64,
}

/// Plans one control step of the bundled Panda from joint state `q`, finger opening `finger`
/// and a checked action. `min_tcp_z` (robot base frame) keeps the TCP goal above the table.
pub fn plan_step(
    cfg: &OscPositionConfig,
    q: &[f64; 7],
    finger: f64,
    action: &[f64; ACTION_DIM],
    min_tcp_z: f64,
) -> ControlPlan {
    plan(
        cfg,
        panda_chain(),
        &VELOCITY_LIMITS,
        [0.0, FINGER_MAX],
        q,
        finger,
        action,
        min_tcp_z,
    )
}

/// [`plan_step`] for a loaded robot: its chain, velocity limits and finger range (an arm
/// without a gripper keeps the fingers at 0).
pub fn plan_step_for(
    cfg: &OscPositionConfig,
    robot: &Robot,
    q: &[f64; 7],
    finger: f64,
    action: &[f64; ACTION_DIM],
    min_tcp_z: f64,
) -> ControlPlan {
    let range = robot.gripper().map_or([0.0, 0.0], |g| g.range);
    plan(
        cfg,
        robot.chain(),
        robot.velocity_limits(),
        range,
        q,
        finger,
        action,
        min_tcp_z,
    )
}

#[allow(clippy::too_many_arguments)] // the two public wrappers above name the cases
fn plan(
    cfg: &OscPositionConfig,
    chain: &KinematicChain,
    velocity_limits: &[f64; 7],
    finger_range: [f64; 2],
    q: &[f64; 7],
    finger: f64,
    action: &[f64; ACTION_DIM],
    min_tcp_z: f64,
) -> ControlPlan {
    let p = chain.tip_pose(q).translation.vector;
    let mut goal = p + Vector3::new(action[0], action[1], action[2]) * cfg.max_delta;
    goal.z = goal.z.max(min_tcp_z);
    let ik = solve_ik_7(chain, goal, q, &cfg.ik);
    let t = cfg.period();
    let mut scale: f64 = 1.0;
    for i in 0..7 {
        let d = (ik.q[i] - q[i]).abs();
        let m = velocity_limits[i] * t;
        if d > m {
            scale = scale.min(m / d);
        }
    }
    let mut q_goal = *q;
    for i in 0..7 {
        q_goal[i] = q[i] + scale * (ik.q[i] - q[i]);
    }
    let finger_goal =
        (finger - action[3] * cfg.finger_speed * t).clamp(finger_range[0], finger_range[1]);
    ControlPlan {
        q_goal,
        tcp_goal: goal,
        ik: ik.status,
        velocity_limited: scale < 1.0,
        finger_goal,
    }
}

/// World pose of the TCP for a robot whose base sits at `base`.
pub fn tcp_world(base: &Isometry3<f64>, q: &[f64; 7]) -> Isometry3<f64> {
    base * crate::kinematics::tcp_pose(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{READY_POSE, tcp_position};

    #[test]
    fn action_checks() {
        assert!(matches!(
            check_action(&[0.0; 3]),
            Err(Error::WrongLength { found: 3, .. })
        ));
        assert!(matches!(
            check_action(&[0.0, f64::NAN, 0.0, 0.0]),
            Err(Error::NonFinite { index: 1, .. })
        ));
        assert!(check_action(&[0.0, 0.0, f64::INFINITY, 0.0]).is_err());
        assert_eq!(
            check_action(&[2.0, -3.0, 0.5, 1.0]).unwrap(),
            [1.0, -1.0, 0.5, 1.0]
        );
    }

    #[test]
    fn unit_delta_moves_goal_five_cm_and_respects_velocity_limits() {
        let cfg = OscPositionConfig::default();
        let q = READY_POSE;
        let plan = plan_step(&cfg, &q, 0.04, &[1.0, 0.0, 0.0, 1.0], -1.0);
        let p0 = tcp_position(&q);
        assert!((plan.tcp_goal - p0 - Vector3::new(0.05, 0.0, 0.0)).norm() < 1e-12);
        for i in 0..7 {
            assert!((plan.q_goal[i] - q[i]).abs() <= VELOCITY_LIMITS[i] * 0.05 + 1e-12);
        }
        // Grip +1 closes by 0.2 m/s × 0.05 s = 1 cm.
        assert!((plan.finger_goal - 0.03).abs() < 1e-12);
    }
}
