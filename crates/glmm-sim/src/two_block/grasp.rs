//! When a closing gripper takes hold of a cube: the rule ([`GraspRule`], [`GraspConfig`]), the
//! held cube ([`Held`]) and the checks the step runs at each physics substep while the gripper
//! closes.

use nalgebra::Isometry3;
use rapier3d::parry::query;
use rapier3d::prelude::{Pose, Shape};
use serde::{Deserialize, Serialize};

use super::TwoBlockEnv;
use crate::error::{Error, Result};
use crate::obs::Cube;
use crate::physics::{from_vec, to_pose};

/// When a closing gripper takes hold of a cube.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum GraspRule {
    /// Both fingers' colliders within
    /// [`TwoBlockConfig::touch_tolerance`](super::TwoBlockConfig::touch_tolerance) of the cube,
    /// anywhere (the rule the studies ran with until 2026-12-15; closing with the fingertips on the
    /// cube's top face also grasps it, so it is kept only to reproduce old results).
    Proximity,
    /// The cube between the finger pads: each finger touches it with a collider whose contact
    /// normal on the cube points along that finger's opening direction (so the two contacts
    /// are on opposing faces, those the fingers squeeze), and that collider overlaps the cube
    /// by at least [`GraspConfig::min_pad_overlap`] along the hand's z (approach) axis. The
    /// default.
    #[default]
    BetweenPads,
}

/// The grasp rule and its parameters.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct GraspConfig {
    /// The rule (default [`GraspRule::BetweenPads`]).
    pub rule: GraspRule,
    /// [`GraspRule::BetweenPads`]: least overlap of a pad and the cube along the hand's z (m).
    pub min_pad_overlap: f64,
    /// [`GraspRule::BetweenPads`]: largest angle between a contact normal (on the cube,
    /// towards the finger) and the finger's opening direction (rad).
    pub max_normal_angle: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            rule: GraspRule::BetweenPads,
            min_pad_overlap: 0.005,
            max_normal_angle: 0.5,
        }
    }
}

impl GraspConfig {
    /// `true` for [`GraspConfig::default`].
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        if !(self.min_pad_overlap.is_finite() && (0.0..1.0).contains(&self.min_pad_overlap)) {
            return Err(Error::InvalidConfig {
                field: "grasp.min_pad_overlap",
                reason: format!("must be in [0, 1) m, got {}", self.min_pad_overlap),
            });
        }
        let a = self.max_normal_angle;
        if !(a.is_finite() && a > 0.0 && a <= std::f64::consts::FRAC_PI_2) {
            return Err(Error::InvalidConfig {
                field: "grasp.max_normal_angle",
                reason: format!("must be in (0, π/2] rad, got {a}"),
            });
        }
        Ok(())
    }
}

/// A held cube: its pose in the hand frame and the finger opening it froze.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Held {
    /// Which cube.
    pub cube: Cube,
    /// Cube translation in the hand frame.
    pub rel_translation: [f64; 3],
    /// Cube rotation in the hand frame `[x, y, z, w]`.
    pub rel_quat: [f64; 4],
    /// Finger opening when grasped (m).
    pub width: f64,
}

/// The z range of `shape` at `pose`, in the frame `frame` (its AABB there).
fn z_range(frame: &Pose, pose: &Pose, shape: &dyn Shape) -> [f64; 2] {
    let bb = shape.compute_aabb(&(*frame * *pose));
    [bb.mins.z as f64, bb.maxs.z as f64]
}

impl TwoBlockEnv {
    /// The cube the closing gripper grasps now, by
    /// [`TwoBlockConfig::grasp`](super::TwoBlockConfig::grasp); `hand` is the hand's world pose at
    /// this physics step.
    pub(super) fn grasped_cube(&self, hand: &Isometry3<f64>) -> Option<Cube> {
        match self.cfg.grasp.rule {
            GraspRule::Proximity => self.touching_cube(),
            GraspRule::BetweenPads => self.cube_between_pads(hand),
        }
    }

    /// [`GraspRule::BetweenPads`]: a cube that both fingers squeeze on opposing faces with
    /// pads overlapping it along the hand's z.
    fn cube_between_pads(&self, hand: &Isometry3<f64>) -> Option<Cube> {
        let g = self.arm.gripper()?;
        let tol = self.cfg.touch_tolerance;
        let cos_max = self.cfg.grasp.max_normal_angle.cos();
        let min_overlap = self.cfg.grasp.min_pad_overlap;
        let in_hand = to_pose(&hand.inverse());
        let colliders = &self.world.sets.colliders;
        let open_dirs = [0, 1].map(|k| {
            let finger = self.root * self.poses[g.links[k]];
            finger.rotation * g.axes[k].into_inner()
        });
        self.cubes().iter().copied().find(|cube| {
            let cc = &colliders[self.cubes[cube.index()].1];
            let cube_z = z_range(&in_hand, cc.position(), cc.shape());
            [&self.left_pads, &self.right_pads]
                .into_iter()
                .zip(open_dirs)
                .all(|(pads, open)| {
                    pads.iter().any(|p| {
                        let pc = &colliders[*p];
                        let contact = query::contact(
                            cc.position(),
                            cc.shape(),
                            pc.position(),
                            pc.shape(),
                            tol as f32,
                        );
                        let Ok(Some(c)) = contact else {
                            return false;
                        };
                        if c.dist as f64 > tol || from_vec(c.normal1).dot(&open) < cos_max {
                            return false;
                        }
                        let pad_z = z_range(&in_hand, pc.position(), pc.shape());
                        pad_z[1].min(cube_z[1]) - pad_z[0].max(cube_z[0]) >= min_overlap
                    })
                })
        })
    }

    /// A cube both finger colliders touch, if any.
    fn touching_cube(&self) -> Option<Cube> {
        let tol = self.cfg.touch_tolerance;
        for &cube in self.cubes() {
            let ch = self.cubes[cube.index()].1;
            let l = self
                .left_pads
                .iter()
                .any(|p| self.world.collider_distance(*p, ch) <= tol);
            let r = self
                .right_pads
                .iter()
                .any(|p| self.world.collider_distance(*p, ch) <= tol);
            if l && r {
                return Some(cube);
            }
        }
        None
    }
}
