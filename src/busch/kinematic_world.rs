//! A kinematic button world: the Panda's forward kinematics, glmm-sim's damped-least-squares
//! IK (TCP position, orientation held at the home pose's) and geometric press detection, without
//! physics.
//!
//! The robot follows its joint trajectory exactly (no dynamics); a button counts as pressed at
//! the first sample where the TCP lies within `button_radius` of the button's axis and at least
//! `press_travel` below its cap. It is the fast stand-in for glmm-sim's physical button scene
//! (same interface, [`ButtonWorld`]), used by the tests and benches; figures and numbers of the
//! example come from whichever world the caller passes.

use glmm_sim::ik::{IkConfig, ik_position};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::busch::config_error;
use crate::busch::scene::{ButtonWorld, Played};
use crate::error::Result;

/// Geometry and IK settings of the kinematic world (robot base frame, metres).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct KinematicButtonsConfig {
    /// Joint configuration at the start of every trial (Franka's ready pose).
    pub home_q: [f64; 7],
    /// Cap centres of the red and yellow buttons.
    pub buttons: [[f64; 3]; 2],
    /// Radius of a button cap.
    pub button_radius: f64,
    /// How far below the cap the TCP must go for a press to register.
    pub press_travel: f64,
    /// Depth below the cap of the press point the policies aim for (> `press_travel`).
    pub press_depth: f64,
    /// glmm-sim's IK settings; its `orientation` is replaced by the home pose's TCP orientation.
    pub ik: IkConfig,
}

impl Default for KinematicButtonsConfig {
    fn default() -> Self {
        Self {
            home_q: glmm_sim::READY_POSE,
            buttons: [[0.55, 0.15, 0.10], [0.55, -0.15, 0.10]],
            button_radius: 0.03,
            press_travel: 0.004,
            press_depth: 0.008,
            ik: IkConfig {
                max_iterations: 30,
                position_tolerance: 2e-4,
                ..IkConfig::default()
            },
        }
    }
}

impl KinematicButtonsConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if let Some(v) = self
            .home_q
            .iter()
            .chain(self.buttons.iter().flatten())
            .find(|v| !v.is_finite())
        {
            return Err(config_error(
                "kinematic.home_q/buttons",
                v,
                "must be finite",
            ));
        }
        if !glmm_sim::kinematics::within_limits(&self.home_q) {
            return Err(config_error(
                "kinematic.home_q",
                format!("{:?}", self.home_q),
                "outside the joint limits",
            ));
        }
        for (f, v) in [
            ("kinematic.button_radius", self.button_radius),
            ("kinematic.press_travel", self.press_travel),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(config_error(f, v, "must be finite and > 0"));
            }
        }
        if !(self.press_depth.is_finite() && self.press_depth > self.press_travel) {
            return Err(config_error(
                "kinematic.press_depth",
                self.press_depth,
                "must exceed press_travel",
            ));
        }
        self.ik.validate()?;
        Ok(())
    }
}

/// The kinematic world.
#[derive(Clone, Debug)]
pub struct KinematicButtons {
    cfg: KinematicButtonsConfig,
    home_tcp: [f64; 3],
    ik: IkConfig,
}

impl KinematicButtons {
    /// A world with the given geometry.
    pub fn new(cfg: KinematicButtonsConfig) -> Result<Self> {
        cfg.validate()?;
        let pose = glmm_sim::tcp_pose(&cfg.home_q);
        let p = pose.translation.vector;
        let r = pose.rotation.into_inner().coords; // [x, y, z, w]
        let ik = IkConfig {
            orientation: [r.x, r.y, r.z, r.w],
            ..cfg.ik.clone()
        };
        Ok(Self {
            home_tcp: [p.x, p.y, p.z],
            ik,
            cfg,
        })
    }
}

impl ButtonWorld for KinematicButtons {
    fn home_q(&self) -> [f64; 7] {
        self.cfg.home_q
    }

    fn home_tcp(&self) -> [f64; 3] {
        self.home_tcp
    }

    fn buttons(&self) -> [[f64; 3]; 2] {
        self.cfg.buttons
    }

    fn press_point(&self, button: usize) -> [f64; 3] {
        let b = self.cfg.buttons[button.min(1)];
        [b[0], b[1], b[2] - self.cfg.press_depth]
    }

    fn task_to_joints(&mut self, times: &[f64], tcp: &[[f64; 3]]) -> Result<(Vec<[f64; 7]>, bool)> {
        if times.len() != tcp.len() || tcp.is_empty() {
            return Err(config_error(
                "tcp",
                tcp.len(),
                "needs one TCP position per time",
            ));
        }
        let mut q = self.cfg.home_q;
        let mut ok = true;
        let mut out = Vec::with_capacity(tcp.len());
        for p in tcp {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(config_error("tcp", format!("{p:?}"), "must be finite"));
            }
            let r = ik_position(Vector3::from(*p), &q, &self.ik);
            ok &= r.status.converged();
            q = r.q;
            out.push(q);
        }
        Ok((out, ok))
    }

    fn play(&mut self, times: &[f64], q: &[[f64; 7]]) -> Result<Played> {
        if times.len() != q.len() || q.is_empty() {
            return Err(config_error(
                "q",
                q.len(),
                "needs one configuration per time",
            ));
        }
        let mut tcp = Vec::with_capacity(q.len());
        let (mut t_robot, mut pressed) = (None, None);
        let r2 = self.cfg.button_radius * self.cfg.button_radius;
        for (t, qi) in times.iter().zip(q) {
            let p = glmm_sim::tcp_position(qi);
            if pressed.is_none() {
                for (b, c) in self.cfg.buttons.iter().enumerate() {
                    let d2 = (p.x - c[0]).powi(2) + (p.y - c[1]).powi(2);
                    if d2 <= r2 && p.z <= c[2] - self.cfg.press_travel {
                        pressed = Some(b);
                        t_robot = Some(*t);
                        break;
                    }
                }
            }
            tcp.push([p.x, p.y, p.z]);
        }
        Ok(Played {
            t_robot,
            pressed,
            times: times.to_vec(),
            tcp,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::busch::policies::min_jerk_line;

    #[test]
    fn straight_line_presses_its_button() {
        let mut w = KinematicButtons::new(KinematicButtonsConfig::default()).unwrap();
        for b in 0..2 {
            let (t, path) = min_jerk_line(w.home_tcp(), w.press_point(b), 151, 0.02);
            let (q, ok) = w.task_to_joints(&t, &path).unwrap();
            assert!(ok);
            let played = w.play(&t, &q).unwrap();
            assert_eq!(played.pressed, Some(b));
            let t_robot = played.t_robot.unwrap();
            assert!(t_robot > 2.0 && t_robot <= 3.0, "{t_robot}");
            let end = played.tcp.last().unwrap();
            let target = w.press_point(b);
            assert!((0..3).all(|i| (end[i] - target[i]).abs() < 1e-3));
        }
    }
}
