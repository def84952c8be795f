//! The Busch et al. button-press scene (§3.1.1): the arm in front of a table with a red and a
//! yellow button a hand-width apart. Plays back joint trajectories, detects the press (TCP
//! reaches a button's top surface), and reports T_robot, the TCP path and the joint path.
//!
//! World frame = robot base frame; the table top is at `table_height` (robot mounted on it).
//! The arm is the bundled Panda or any 7-DOF URDF arm ([`ButtonSceneConfig::robot`]).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::ik::{IkConfig, IkStatus, solve_ik_7};
use crate::kinematics::{Q_MAX, Q_MIN, READY_POSE};
use crate::robot::{Robot, RobotConfig, RobotSource};

/// The two buttons.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Button {
    /// Red button (index 0), on the robot's left (+y).
    Red,
    /// Yellow button (index 1), on the robot's right (−y).
    Yellow,
}

impl Button {
    /// Both buttons in index order.
    pub const ALL: [Button; 2] = [Button::Red, Button::Yellow];

    /// 0 for red, 1 for yellow.
    pub fn index(self) -> usize {
        match self {
            Button::Red => 0,
            Button::Yellow => 1,
        }
    }
}

/// Scene settings.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ButtonSceneConfig {
    /// Table top height (m, world = robot base frame).
    pub table_height: f64,
    /// Centre between the two buttons, x and y (m).
    pub buttons_center: [f64; 2],
    /// Centre-to-centre distance of the buttons along y (m): about a hand width.
    pub button_separation: f64,
    /// Button radius (m).
    pub button_radius: f64,
    /// Button height above the table (m); its top surface is what the TCP must reach.
    pub button_height: f64,
    /// The TCP counts as on the surface when within this height of it (m).
    pub press_tolerance: f64,
    /// Home joint configuration (default: Franka's ready pose).
    pub home_q: [f64; 7],
    /// IK settings for [`ButtonScene::task_path_to_joints`].
    pub ik: IkConfig,
    /// The arm (default: the bundled Panda; the finger names are not used here). Left out of
    /// the JSON when at its default, so a default config serialises as before it existed.
    #[serde(skip_serializing_if = "RobotConfig::is_default")]
    pub robot: RobotConfig,
}

impl Default for ButtonSceneConfig {
    fn default() -> Self {
        Self {
            table_height: 0.0,
            buttons_center: [0.55, 0.0],
            button_separation: 0.10,
            button_radius: 0.025,
            button_height: 0.03,
            press_tolerance: 0.002,
            home_q: READY_POSE,
            ik: IkConfig {
                max_iterations: 50,
                ..IkConfig::default()
            },
            robot: RobotConfig::default(),
        }
    }
}

impl ButtonSceneConfig {
    /// Checks every field, naming the bad one (the limits of a URDF robot are checked by
    /// [`ButtonScene::new`], which reads it).
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, v: f64| {
            Err(Error::InvalidConfig {
                field,
                reason: format!("out of range: {v}"),
            })
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !self.table_height.is_finite() {
            return bad("table_height", self.table_height);
        }
        if !self.buttons_center.iter().all(|v| v.is_finite()) {
            return bad("buttons_center", self.buttons_center[0]);
        }
        for (f, v) in [
            ("button_separation", self.button_separation),
            ("button_radius", self.button_radius),
            ("button_height", self.button_height),
            ("press_tolerance", self.press_tolerance),
        ] {
            if !pos(v) {
                return bad(f, v);
            }
        }
        if self.button_separation < 2.0 * self.button_radius {
            return bad("button_separation", self.button_separation);
        }
        let bundled = self.robot.description == RobotSource::Bundled;
        for (i, v) in self.home_q.iter().enumerate() {
            if !(v.is_finite() && (!bundled || (*v >= Q_MIN[i] && *v <= Q_MAX[i]))) {
                return Err(Error::InvalidConfig {
                    field: "home_q",
                    reason: format!("joint {i} = {v} outside the limits"),
                });
            }
        }
        self.ik.validate()?;
        self.robot.validate()
    }
}

/// Joint positions over time.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct JointTrajectory {
    /// Sample times (s), strictly increasing.
    pub times: Vec<f64>,
    /// Joint positions at those times.
    pub q: Vec<[f64; 7]>,
}

impl JointTrajectory {
    /// Checks lengths, finiteness and strictly increasing times.
    pub fn validate(&self) -> Result<()> {
        let bad = |reason: String| Err(Error::InvalidTrajectory { reason });
        if self.times.is_empty() {
            return bad("no samples".into());
        }
        if self.times.len() != self.q.len() {
            return bad(format!(
                "{} times but {} joint rows",
                self.times.len(),
                self.q.len()
            ));
        }
        for (i, t) in self.times.iter().enumerate() {
            if !t.is_finite() {
                return bad(format!("times[{i}] = {t} is not finite"));
            }
            if i > 0 && *t <= self.times[i - 1] {
                return bad(format!("times[{i}] = {t} is not after times[{}]", i - 1));
            }
        }
        for (i, row) in self.q.iter().enumerate() {
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                return bad(format!("q[{i}][{j}] = {} is not finite", row[j]));
            }
        }
        Ok(())
    }
}

/// Result of playing a trajectory.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ButtonRollout {
    /// Press time T_robot (s, relative to the first sample), linearly interpolated between
    /// the two samples around the crossing; `None` if no button was pressed.
    pub t_robot: Option<f64>,
    /// The pressed button.
    pub pressed: Option<Button>,
    /// Index of the first sample at or past the press.
    pub press_index: Option<usize>,
    /// Sample times (copied).
    pub times: Vec<f64>,
    /// TCP positions at every sample (world).
    pub tcp: Vec<[f64; 3]>,
    /// The joint path actually played (clamped into the joint limits).
    pub q: Vec<[f64; 7]>,
    /// `true` if some sample was outside the joint limits and got clamped.
    pub limits_clamped: bool,
}

/// The button-press scene.
#[derive(Clone, Debug)]
pub struct ButtonScene {
    cfg: ButtonSceneConfig,
    arm: Robot,
}

impl ButtonScene {
    /// Builds the scene; checks the config and that a point just above each button is
    /// reachable (with the gripper pointing down) from the home pose.
    pub fn new(cfg: ButtonSceneConfig) -> Result<Self> {
        cfg.validate()?;
        let arm = Robot::load_arm(&cfg.robot)?;
        if !arm.within_limits(&cfg.home_q) {
            return Err(Error::InvalidConfig {
                field: "home_q",
                reason: format!("{:?} outside the robot's joint limits", cfg.home_q),
            });
        }
        let s = Self { cfg, arm };
        for b in Button::ALL {
            let target = s.button_position(b);
            let r = solve_ik_7(s.arm.chain(), target, &s.cfg.home_q, &s.cfg.ik);
            if !r.status.converged() {
                return Err(Error::InvalidConfig {
                    field: "buttons_center",
                    reason: format!(
                        "{b:?} button surface {target:?} unreachable (IK residual {:.4} m)",
                        r.status.residual()
                    ),
                });
            }
        }
        Ok(s)
    }

    /// The configuration.
    pub fn config(&self) -> &ButtonSceneConfig {
        &self.cfg
    }

    /// The loaded arm.
    pub fn robot(&self) -> &Robot {
        &self.arm
    }

    fn tcp_position(&self, q: &[f64; 7]) -> Vector3<f64> {
        self.arm.chain().tip_pose(q).translation.vector
    }

    /// Home joints.
    pub fn home_q(&self) -> [f64; 7] {
        self.cfg.home_q
    }

    /// TCP at home.
    pub fn home_tcp(&self) -> Vector3<f64> {
        self.tcp_position(&self.cfg.home_q)
    }

    /// Centre of a button's top surface (the press target).
    pub fn button_position(&self, b: Button) -> Vector3<f64> {
        let [cx, cy] = self.cfg.buttons_center;
        let dy = self.cfg.button_separation / 2.0;
        let y = match b {
            Button::Red => cy + dy,
            Button::Yellow => cy - dy,
        };
        Vector3::new(cx, y, self.cfg.table_height + self.cfg.button_height)
    }

    /// The button whose top surface the point `p` reaches, if any.
    pub fn button_at(&self, p: &Vector3<f64>) -> Option<Button> {
        Button::ALL.into_iter().find(|&b| {
            let c = self.button_position(b);
            let horiz = ((p.x - c.x).powi(2) + (p.y - c.y).powi(2)).sqrt();
            horiz <= self.cfg.button_radius && p.z <= c.z + self.cfg.press_tolerance
        })
    }

    /// Plays a joint trajectory (kinematically) and detects the first press.
    pub fn play(&self, traj: &JointTrajectory) -> Result<ButtonRollout> {
        traj.validate()?;
        let mut limits_clamped = false;
        let mut q = Vec::with_capacity(traj.q.len());
        let mut tcp = Vec::with_capacity(traj.q.len());
        let mut press: Option<(usize, Button)> = None;
        let (lo, hi) = (self.arm.lower_limits(), self.arm.upper_limits());
        for (i, row) in traj.q.iter().enumerate() {
            let mut r = *row;
            for j in 0..7 {
                let c = r[j].clamp(lo[j], hi[j]);
                limits_clamped |= c != r[j];
                r[j] = c;
            }
            let p = self.tcp_position(&r);
            if press.is_none()
                && let Some(b) = self.button_at(&p)
            {
                press = Some((i, b));
            }
            q.push(r);
            tcp.push([p.x, p.y, p.z]);
        }
        let t0 = traj.times[0];
        let t_robot = press.map(|(i, b)| {
            if i == 0 {
                return 0.0;
            }
            // Interpolate the crossing of the surface height between samples i-1 and i.
            let zs = self.button_position(b).z + self.cfg.press_tolerance;
            let (za, zb) = (tcp[i - 1][2], tcp[i][2]);
            let f = if za > zb {
                ((za - zs) / (za - zb)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            traj.times[i - 1] + f * (traj.times[i] - traj.times[i - 1]) - t0
        });
        Ok(ButtonRollout {
            t_robot,
            pressed: press.map(|p| p.1),
            press_index: press.map(|p| p.0),
            times: traj.times.clone(),
            tcp,
            q,
            limits_clamped,
        })
    }

    /// IK of a task-space TCP path into a joint trajectory (gripper down), warm-started from
    /// the home pose and then from each previous solution. Returns the trajectory and the
    /// worst IK status (largest residual) along it.
    pub fn task_path_to_joints(
        &self,
        times: &[f64],
        tcp_path: &[[f64; 3]],
    ) -> Result<(JointTrajectory, IkStatus)> {
        if times.len() != tcp_path.len() {
            return Err(Error::InvalidTrajectory {
                reason: format!("{} times but {} path points", times.len(), tcp_path.len()),
            });
        }
        if let Some((i, p)) = tcp_path
            .iter()
            .enumerate()
            .find(|(_, p)| p.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::InvalidTrajectory {
                reason: format!("tcp_path[{i}] = {p:?} is not finite"),
            });
        }
        let mut q = self.cfg.home_q;
        let mut out = Vec::with_capacity(times.len());
        let mut worst = IkStatus::Converged {
            iterations: 0,
            residual: 0.0,
        };
        for p in tcp_path {
            let r = solve_ik_7(self.arm.chain(), Vector3::from(*p), &q, &self.cfg.ik);
            q = r.q;
            let worse = match (r.status.converged(), worst.converged()) {
                (false, true) => true,
                (a, b) if a == b => r.status.residual() > worst.residual(),
                _ => false,
            };
            if worse {
                worst = r.status;
            }
            out.push(q);
        }
        let traj = JointTrajectory {
            times: times.to_vec(),
            q: out,
        };
        traj.validate()?;
        Ok((traj, worst))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(scene: &ButtonScene, b: Button, n: usize, dur: f64) -> (Vec<f64>, Vec<[f64; 3]>) {
        let (s, g) = (scene.home_tcp(), scene.button_position(b));
        viapoint::min_jerk_line([s.x, s.y, s.z], [g.x, g.y, g.z], n, dur / (n - 1) as f64)
    }

    #[test]
    fn straight_paths_press_the_intended_button_at_the_end() {
        let scene = ButtonScene::new(ButtonSceneConfig::default()).unwrap();
        for b in Button::ALL {
            let (t, p) = straight(&scene, b, 151, 1.5);
            let (traj, worst) = scene.task_path_to_joints(&t, &p).unwrap();
            assert!(worst.converged(), "{worst:?}");
            let r = scene.play(&traj).unwrap();
            assert_eq!(r.pressed, Some(b));
            let tr = r.t_robot.unwrap();
            assert!(tr > 1.2 && tr <= 1.5, "T_robot = {tr}");
            assert!(!r.limits_clamped);
            assert_eq!(r.tcp.len(), 151);
        }
    }

    #[test]
    fn staying_home_presses_nothing() {
        let scene = ButtonScene::new(ButtonSceneConfig::default()).unwrap();
        let traj = JointTrajectory {
            times: vec![0.0, 1.0],
            q: vec![scene.home_q(); 2],
        };
        let r = scene.play(&traj).unwrap();
        assert_eq!((r.pressed, r.t_robot), (None, None));
    }

    #[test]
    fn bad_trajectories_are_typed_errors() {
        let scene = ButtonScene::new(ButtonSceneConfig::default()).unwrap();
        let home = scene.home_q();
        for traj in [
            JointTrajectory::default(),
            JointTrajectory {
                times: vec![0.0, 0.0],
                q: vec![home; 2],
            },
            JointTrajectory {
                times: vec![0.0],
                q: vec![home; 2],
            },
            JointTrajectory {
                times: vec![0.0],
                q: vec![[f64::NAN; 7]],
            },
        ] {
            assert!(matches!(
                scene.play(&traj),
                Err(Error::InvalidTrajectory { .. })
            ));
        }
    }

    #[test]
    fn buttons_are_a_hand_width_apart_and_unreachable_config_is_rejected() {
        let scene = ButtonScene::new(ButtonSceneConfig::default()).unwrap();
        let d = scene.button_position(Button::Red) - scene.button_position(Button::Yellow);
        assert!((d.norm() - 0.10).abs() < 1e-12);
        let far = ButtonSceneConfig {
            buttons_center: [1.5, 0.0],
            ..Default::default()
        };
        assert!(matches!(
            ButtonScene::new(far),
            Err(Error::InvalidConfig {
                field: "buttons_center",
                ..
            })
        ));
    }
}
