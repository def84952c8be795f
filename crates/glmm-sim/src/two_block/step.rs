//! One control step of [`TwoBlockEnv`]: the OSC plan, release and grasp, the interpolated
//! physics substeps (skipped while the arm is far from resting cubes), success and failure
//! ([`StepResult`], [`StepInfo`], [`FailureReason`]).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::prelude::{RigidBodyType, Vector as RVector};
use serde::{Deserialize, Serialize};

use super::{Held, TableContact, TablePenetration, TwoBlockEnv};
use crate::error::Result;
use crate::ik::IkStatus;
use crate::obs::{Cube, Obs};
use crate::osc_position::{check_action, plan_step_for};
use crate::physics::to_pose;

/// Why an episode ended as a failure before its horizon.
#[non_exhaustive]
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub enum FailureReason {
    /// A link sank into the table ([`TableContact::EndEpisode`]).
    TablePenetration {
        /// The link.
        link: String,
        /// Penetration depth (m).
        depth: f64,
    },
}

/// Extra information of a step.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StepInfo {
    /// Control steps taken in this episode (after this one).
    pub step: usize,
    /// IK outcome for this step's TCP goal.
    pub ik: IkStatus,
    /// TCP goal (world) after clipping.
    pub tcp_goal: [f64; 3],
    /// Whether the joint velocity limits scaled this step's motion.
    pub velocity_limited: bool,
    /// The cube held at the end of the step.
    pub held: Option<Cube>,
    /// Physics steps run (0 when the arm was far from resting cubes and physics was skipped).
    pub physics_steps: usize,
    /// The horizon was reached.
    pub truncated: bool,
    /// The deepest link–table penetration at the end of the step
    /// ([`TableContact::Report`] and [`TableContact::EndEpisode`]; `None` with `Ignore`).
    #[serde(default)]
    pub table_penetration: Option<TablePenetration>,
    /// Why the episode ended as a failure at this step ([`TableContact::EndEpisode`]).
    #[serde(default)]
    pub failure: Option<FailureReason>,
}

/// Result of [`TwoBlockEnv::step`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StepResult {
    /// Observation after the step.
    pub obs: Obs,
    /// Sparse reward: 1 on success, else 0.
    pub reward: f64,
    /// A cube is lifted (see
    /// [`TwoBlockConfig::success_height`](super::TwoBlockConfig::success_height)) and the step did
    /// not fail ([`StepInfo::failure`]).
    pub success: bool,
    /// Which cube is lifted (the highest one if several; on a tie the lowest index), failure or
    /// not.
    pub lifted: Option<Cube>,
    /// `success || truncated || info.failure.is_some()`.
    pub done: bool,
    /// Details.
    pub info: StepInfo,
}

impl TwoBlockEnv {
    /// Steps the environment by one control period.
    ///
    /// `action = [dx, dy, dz, grip]`; values outside `[-1, 1]` are clipped. A wrong length or
    /// a NaN/∞ entry is an error and leaves the environment unchanged.
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult> {
        let a = check_action(action)?;
        let min_z_world = self.cfg.table_height + self.cfg.min_tcp_height;
        let min_z_base = min_z_world - self.base.translation.vector.z;
        let mut plan = plan_step_for(
            &self.cfg.control,
            &self.arm,
            &self.q,
            self.finger,
            &a,
            min_z_base,
        );
        // Release on an opening command.
        if a[3] < 0.0
            && let Some(h) = self.held.take()
        {
            let b = &mut self.world.sets.bodies[self.cubes[h.cube.index()].0];
            b.set_body_type(RigidBodyType::Dynamic, true);
            b.set_linvel(RVector::ZERO, true);
            b.set_angvel(RVector::ZERO, true);
        }
        if let Some(h) = self.held {
            plan.finger_goal = plan.finger_goal.max(h.width);
        }
        let q0 = self.q;
        let w0 = self.finger;
        let q1 = plan.q_goal;
        let w1 = plan.finger_goal;
        let quiet = self.held.is_none()
            && self
                .cubes
                .iter()
                .all(|c| self.world.sets.bodies[c.0].is_sleeping())
            && !self.arm_near_cubes(&q0, w0, &q1, w1);
        let mut physics_steps = 0;
        if quiet {
            self.q = q1;
            self.finger = w1;
            self.synced = false;
        } else {
            if !self.synced {
                self.teleport_arm();
            }
            for c in &self.cubes {
                self.world.sets.bodies[c.0].wake_up(true);
            }
            let n = self.cfg.substeps;
            let closing = w1 < w0;
            let mut w_end = w1;
            for k in 1..=n {
                let s = k as f64 / n as f64;
                let mut qk = [0.0; 7];
                for i in 0..7 {
                    qk[i] = q0[i] + s * (q1[i] - q0[i]);
                }
                let mut wk = w0 + s * (w_end - w0);
                if let Some(h) = self.held {
                    wk = wk.max(h.width);
                }
                self.tree_fk(&qk, wk);
                self.world
                    .drive_kinematic_robot(&self.robot, &self.poses, false);
                let hand = self.root * self.poses[self.hand_link];
                if let Some(h) = self.held {
                    let rel = Isometry3::from_parts(
                        Translation3::from(Vector3::from(h.rel_translation)),
                        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                            h.rel_quat[3],
                            h.rel_quat[0],
                            h.rel_quat[1],
                            h.rel_quat[2],
                        )),
                    );
                    let b = &mut self.world.sets.bodies[self.cubes[h.cube.index()].0];
                    b.set_next_kinematic_position(to_pose(&(hand * rel)));
                }
                self.world.step();
                physics_steps += 1;
                if closing
                    && self.held.is_none()
                    && let Some(cube) = self.grasped_cube(&hand)
                {
                    let cube_pose = self.world.body_pose(self.cubes[cube.index()].0);
                    let rel = hand.inverse() * cube_pose;
                    let rq = rel.rotation.quaternion();
                    let width = wk;
                    self.held = Some(Held {
                        cube,
                        rel_translation: rel.translation.vector.into(),
                        rel_quat: [rq.i, rq.j, rq.k, rq.w],
                        width,
                    });
                    let b = &mut self.world.sets.bodies[self.cubes[cube.index()].0];
                    b.set_body_type(RigidBodyType::KinematicPositionBased, true);
                    w_end = width;
                }
            }
            self.q = q1;
            self.finger = match self.held {
                Some(h) => w_end.max(h.width),
                None => w1,
            };
            self.synced = true;
        }
        self.step += 1;
        let obs = self.observe();
        let lifted = self.lifted();
        let table_penetration = match self.cfg.table_contact.mode {
            TableContact::Ignore => None,
            TableContact::Report | TableContact::EndEpisode => self.table_penetration(),
        };
        let failure = match (&self.cfg.table_contact.mode, &table_penetration) {
            (TableContact::EndEpisode, Some(p)) => Some(FailureReason::TablePenetration {
                link: p.link.clone(),
                depth: p.depth,
            }),
            _ => None,
        };
        let success = lifted.is_some() && failure.is_none();
        let truncated = self.step >= self.cfg.horizon;
        let g = self.base * nalgebra::Point3::from(plan.tcp_goal);
        Ok(StepResult {
            obs,
            reward: if success { 1.0 } else { 0.0 },
            success,
            lifted,
            done: success || truncated || failure.is_some(),
            info: StepInfo {
                step: self.step,
                ik: plan.ik,
                tcp_goal: [g.x, g.y, g.z],
                velocity_limited: plan.velocity_limited,
                held: self.held.map(|h| h.cube),
                physics_steps,
                truncated,
                table_penetration,
                failure,
            },
        })
    }

    /// The lifted cube by the success criterion: the highest above the threshold, the lowest
    /// index on a tie (as the two-cube rule `z0 >= z1` did).
    fn lifted(&self) -> Option<Cube> {
        let thr = self.cfg.table_height + self.cfg.success_height;
        let mut best: Option<(Cube, f64)> = None;
        for &cube in self.cubes() {
            let z = self.cube_pose(cube).translation.vector.z;
            if z > thr && best.is_none_or(|(_, zb)| z > zb) {
                best = Some((cube, z));
            }
        }
        best.map(|(c, _)| c)
    }

    /// Whether any arm collider's swept AABB (between the two configurations) comes within
    /// 2 cm of a cube's AABB.
    fn arm_near_cubes(&mut self, q0: &[f64; 7], w0: f64, q1: &[f64; 7], w1: f64) -> bool {
        let margin = 0.02f32;
        for (b, c) in self.cube_boxes.iter_mut().zip(&self.cubes) {
            *b = self.world.sets.colliders[c.1]
                .compute_aabb()
                .loosened(margin);
        }
        self.boxes.fill(None);
        for (q, w) in [(q0, w0), (q1, w1)] {
            self.tree_fk(q, w);
            for (k, ac) in self.arm_colliders.iter().enumerate() {
                let pose = to_pose(&(self.root * self.poses[ac.link] * ac.local));
                let bb = ac.shape.compute_aabb(&pose);
                self.boxes[k] = Some(match self.boxes[k] {
                    Some(b) => b.merged(&bb),
                    None => bb,
                });
            }
        }
        self.boxes
            .iter()
            .flatten()
            .any(|b| self.cube_boxes.iter().any(|c| c.intersects(b)))
    }
}
