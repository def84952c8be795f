//! The button scene as a step environment ([`ButtonPressEnv`]), for Gymnasium: each step moves
//! the TCP goal by a clipped action (at most [`ButtonPressConfig::max_step`] per axis), solves IK
//! warm-started from the current joints, and checks for a press. Kinematic, like
//! [`ButtonScene::play`]: no physics.

use std::ops::Range;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::button_scene::{Button, ButtonScene, ButtonSceneConfig};
use crate::error::{Error, Result};
use crate::ik::{IkStatus, solve_ik_7};

/// Settings of [`ButtonPressEnv`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ButtonPressConfig {
    /// The scene (table, buttons, home pose, IK, robot).
    pub scene: ButtonSceneConfig,
    /// Control period (s): the time between two path samples ([`ButtonPressEnv::path_times`]).
    pub dt: f64,
    /// Episode length in steps (`truncated` from then on).
    pub horizon: usize,
    /// TCP goal displacement per unit action and axis (m).
    pub max_step: f64,
    /// The button to press; `None` (the default) draws it per reset from the seed.
    pub target: Option<Button>,
}

impl Default for ButtonPressConfig {
    fn default() -> Self {
        Self {
            scene: ButtonSceneConfig::default(),
            dt: 0.01,
            horizon: 300,
            max_step: 0.005,
            target: None,
        }
    }
}

impl ButtonPressConfig {
    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| Err(Error::InvalidConfig { field, reason });
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad("dt", format!("must be finite and > 0, got {}", self.dt));
        }
        if self.horizon == 0 {
            return bad("horizon", "must be at least 1, got 0".into());
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0) {
            return bad(
                "max_step",
                format!("must be finite and > 0, got {}", self.max_step),
            );
        }
        self.scene.validate()
    }
}

/// The action length of [`ButtonPressEnv::step`]: `[dx, dy, dz]`.
pub const BUTTON_ACTION_DIM: usize = 3;

/// The flat observation's length, [`BUTTON_OBS_LAYOUT`]'s end.
pub const BUTTON_OBS_DIM: usize = 18;

/// Key → index range of [`ButtonObs::to_flat`], robosuite-style names.
pub const BUTTON_OBS_LAYOUT: [(&str, Range<usize>); 5] = [
    ("robot0_eef_pos", 0..3),
    ("robot0_joint_pos", 3..10),
    ("buttonA_pos", 10..13),
    ("buttonB_pos", 13..16),
    ("target", 16..18),
];

/// An observation of [`ButtonPressEnv`].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct ButtonObs {
    /// TCP position (robot base frame).
    pub robot0_eef_pos: [f64; 3],
    /// Arm joints.
    pub robot0_joint_pos: [f64; 7],
    /// The red button's top centre (`buttonA`).
    pub button_a_pos: [f64; 3],
    /// The yellow button's top centre (`buttonB`).
    pub button_b_pos: [f64; 3],
    /// The target, one-hot `[red, yellow]`.
    pub target: [f64; 2],
}

impl ButtonObs {
    /// Writes the flat vector ([`BUTTON_OBS_LAYOUT`]) into `out[..BUTTON_OBS_DIM]`.
    ///
    /// # Panics
    /// If `out` is shorter than [`BUTTON_OBS_DIM`].
    pub fn write_flat(&self, out: &mut [f64]) {
        out[0..3].copy_from_slice(&self.robot0_eef_pos);
        out[3..10].copy_from_slice(&self.robot0_joint_pos);
        out[10..13].copy_from_slice(&self.button_a_pos);
        out[13..16].copy_from_slice(&self.button_b_pos);
        out[16..18].copy_from_slice(&self.target);
    }

    /// The flat vector, laid out as [`BUTTON_OBS_LAYOUT`].
    pub fn to_flat(&self) -> [f64; BUTTON_OBS_DIM] {
        let mut out = [0.0; BUTTON_OBS_DIM];
        self.write_flat(&mut out);
        out
    }
}

/// The result of [`ButtonPressEnv::step`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ButtonStep {
    /// The observation after the step.
    pub obs: ButtonObs,
    /// +1 for pressing the target, −1 for the other button, 0 otherwise.
    pub reward: f64,
    /// The button the TCP reached at this step, if any.
    pub pressed: Option<Button>,
    /// A button was pressed (the episode ends).
    pub terminated: bool,
    /// The horizon was reached.
    pub truncated: bool,
    /// IK outcome for this step's TCP goal.
    pub ik: IkStatus,
    /// Steps taken in this episode (after this one).
    pub step: usize,
}

/// Busch et al.'s button scene stepped at a control rate: the TCP goal moves by
/// `clip(action, -1, 1) · max_step`, IK (gripper down, warm-started from the current joints)
/// gives the joints, clamped to the limits; the TCP reaching a button's top surface ends the
/// episode with +1 (the target) or −1 (the other). Kinematic and deterministic; the target is
/// [`ButtonPressConfig::target`] or drawn from the reset seed (ChaCha8, one draw).
#[derive(Clone, Debug)]
pub struct ButtonPressEnv {
    scene: ButtonScene,
    cfg: ButtonPressConfig,
    q: [f64; 7],
    tcp: Vector3<f64>,
    target: Button,
    step: usize,
    path: Vec<[f64; 3]>,
}

impl ButtonPressEnv {
    /// Builds the scene ([`ButtonScene::new`]: the buttons must be reachable) and resets with
    /// seed 0.
    pub fn new(cfg: ButtonPressConfig) -> Result<Self> {
        cfg.validate()?;
        let scene = ButtonScene::new(cfg.scene.clone())?;
        let q = scene.home_q();
        let tcp = scene.home_tcp();
        let mut env = Self {
            scene,
            cfg,
            q,
            tcp,
            target: Button::Red,
            step: 0,
            path: Vec::new(),
        };
        env.reset(0);
        Ok(env)
    }

    /// The configuration.
    pub fn config(&self) -> &ButtonPressConfig {
        &self.cfg
    }

    /// The scene (button positions, `button_at`, the robot).
    pub fn scene(&self) -> &ButtonScene {
        &self.scene
    }

    /// Starts an episode at the home pose; the target is the config's, or `Red` when the
    /// first `bool` of ChaCha8(`seed`) is true, else `Yellow`.
    pub fn reset(&mut self, seed: u64) -> ButtonObs {
        self.target = self.cfg.target.unwrap_or_else(|| {
            if ChaCha8Rng::seed_from_u64(seed).random_bool(0.5) {
                Button::Red
            } else {
                Button::Yellow
            }
        });
        self.q = self.scene.home_q();
        self.tcp = self.scene.home_tcp();
        self.step = 0;
        self.path.clear();
        self.path.push([self.tcp.x, self.tcp.y, self.tcp.z]);
        self.observe()
    }

    /// The observation now.
    pub fn observe(&self) -> ButtonObs {
        let a = self.scene.button_position(Button::Red);
        let b = self.scene.button_position(Button::Yellow);
        let mut target = [0.0; 2];
        target[self.target.index()] = 1.0;
        ButtonObs {
            robot0_eef_pos: [self.tcp.x, self.tcp.y, self.tcp.z],
            robot0_joint_pos: self.q,
            button_a_pos: [a.x, a.y, a.z],
            button_b_pos: [b.x, b.y, b.z],
            target,
        }
    }

    /// This episode's target.
    pub fn target(&self) -> Button {
        self.target
    }

    /// Steps taken in this episode.
    pub fn steps_taken(&self) -> usize {
        self.step
    }

    /// The TCP path of this episode so far (the reset position first), for Dragan's
    /// legibility; sample `i` is at time `i · dt` ([`Self::path_times`]).
    pub fn path(&self) -> &[[f64; 3]] {
        &self.path
    }

    /// The times of [`Self::path`]'s samples, `i · dt`.
    pub fn path_times(&self) -> Vec<f64> {
        (0..self.path.len())
            .map(|i| i as f64 * self.cfg.dt)
            .collect()
    }

    /// One control step with `action = [dx, dy, dz]` (clipped to [-1, 1]). A wrong length or a
    /// NaN/∞ entry is an error and leaves the environment unchanged. Steps after the end are
    /// not refused.
    pub fn step(&mut self, action: &[f64]) -> Result<ButtonStep> {
        if action.len() != BUTTON_ACTION_DIM {
            return Err(Error::WrongLength {
                what: "action",
                expected: BUTTON_ACTION_DIM,
                found: action.len(),
            });
        }
        if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "action",
                index,
                value,
            });
        }
        let s = self.cfg.max_step;
        let goal = self.tcp
            + Vector3::new(
                action[0].clamp(-1.0, 1.0) * s,
                action[1].clamp(-1.0, 1.0) * s,
                action[2].clamp(-1.0, 1.0) * s,
            );
        let arm = self.scene.robot();
        let r = solve_ik_7(arm.chain(), goal, &self.q, &self.scene.config().ik);
        let (lo, hi) = (arm.lower_limits(), arm.upper_limits());
        let mut q = r.q;
        for j in 0..7 {
            q[j] = q[j].clamp(lo[j], hi[j]);
        }
        self.q = q;
        self.tcp = arm.chain().tip_pose(&q).translation.vector;
        self.path.push([self.tcp.x, self.tcp.y, self.tcp.z]);
        self.step += 1;
        let pressed = self.scene.button_at(&self.tcp);
        let reward = match pressed {
            Some(b) if b == self.target => 1.0,
            Some(_) => -1.0,
            None => 0.0,
        };
        Ok(ButtonStep {
            obs: self.observe(),
            reward,
            pressed,
            terminated: pressed.is_some(),
            truncated: self.step >= self.cfg.horizon,
            ik: r.status,
            step: self.step,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Full-speed steps towards `goal` (P-control on the TCP, as a policy would).
    fn towards(obs: &ButtonObs, goal: Vector3<f64>, max_step: f64) -> [f64; 3] {
        std::array::from_fn(|i| ((goal[i] - obs.robot0_eef_pos[i]) / max_step).clamp(-1.0, 1.0))
    }

    #[test]
    fn driving_to_each_button_presses_it_with_the_right_reward() {
        for target in Button::ALL {
            let cfg = ButtonPressConfig {
                target: Some(Button::Red),
                ..Default::default()
            };
            let mut env = ButtonPressEnv::new(cfg).unwrap();
            let mut obs = env.reset(3);
            assert_eq!(obs.target, [1.0, 0.0]);
            let goal = env.scene().button_position(target);
            let mut last = None;
            for _ in 0..300 {
                let r = env.step(&towards(&obs, goal, 0.005)).unwrap();
                obs = r.obs;
                if r.terminated || r.truncated {
                    last = Some(r);
                    break;
                }
            }
            let r = last.expect("the episode must end");
            assert!(r.terminated && r.pressed == Some(target), "{r:?}");
            let want = if target == Button::Red { 1.0 } else { -1.0 };
            assert_eq!(r.reward, want);
            assert_eq!(env.path().len(), r.step + 1);
            assert_eq!(env.path_times()[1], 0.01);
        }
    }

    #[test]
    fn same_seed_same_bits_and_the_target_is_drawn() {
        let mut a = ButtonPressEnv::new(ButtonPressConfig::default()).unwrap();
        let mut b = ButtonPressEnv::new(ButtonPressConfig::default()).unwrap();
        let targets: Vec<_> = (0..20).map(|s| a.reset(s).target).collect();
        assert!(targets.contains(&[1.0, 0.0]) && targets.contains(&[0.0, 1.0]));
        a.reset(5);
        b.reset(5);
        for k in 0..30 {
            let act = [0.7, -0.3 + 0.02 * k as f64, -1.5];
            let (ra, rb) = (a.step(&act).unwrap(), b.step(&act).unwrap());
            let bits = |o: &ButtonObs| o.to_flat().map(f64::to_bits);
            assert_eq!(bits(&ra.obs), bits(&rb.obs));
        }
    }

    #[test]
    fn truncates_at_the_horizon_and_bad_input_is_a_typed_error() {
        let cfg = ButtonPressConfig {
            horizon: 3,
            ..Default::default()
        };
        let mut env = ButtonPressEnv::new(cfg).unwrap();
        env.reset(0);
        let before = env.observe();
        assert!(matches!(
            env.step(&[0.0; 4]),
            Err(Error::WrongLength {
                what: "action",
                expected: 3,
                found: 4
            })
        ));
        let e = env.step(&[0.0, f64::NAN, 0.0]).unwrap_err();
        assert_eq!(e.to_string(), "action[1] is not finite (NaN)");
        assert_eq!(env.observe(), before);
        assert_eq!(env.steps_taken(), 0);
        let flags: Vec<_> = (0..4)
            .map(|_| env.step(&[0.0; 3]).unwrap().truncated)
            .collect();
        assert_eq!(flags, [false, false, true, true]);
        for (cfg, field) in [
            (
                ButtonPressConfig {
                    horizon: 0,
                    ..Default::default()
                },
                "horizon",
            ),
            (
                ButtonPressConfig {
                    max_step: -1.0,
                    ..Default::default()
                },
                "max_step",
            ),
            (
                ButtonPressConfig {
                    dt: f64::NAN,
                    ..Default::default()
                },
                "dt",
            ),
        ] {
            assert!(
                matches!(ButtonPressEnv::new(cfg), Err(Error::InvalidConfig { field: f, .. }) if f == field)
            );
        }
    }

    #[test]
    fn layout_matches_write_flat() {
        let env = ButtonPressEnv::new(ButtonPressConfig::default()).unwrap();
        let o = env.observe();
        let f = o.to_flat();
        assert_eq!(BUTTON_OBS_LAYOUT[4].1.end, BUTTON_OBS_DIM);
        assert_eq!(&f[BUTTON_OBS_LAYOUT[1].1.clone()], &o.robot0_joint_pos);
        assert_eq!(&f[BUTTON_OBS_LAYOUT[3].1.clone()], &o.button_b_pos);
    }
}
