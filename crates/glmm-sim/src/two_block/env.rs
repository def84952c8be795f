//! The environment: the scene [`TwoBlockEnv::new`] builds (robot, table, floor, cubes), `reset`,
//! the observation and the poses. Its steps, grasps, table check and snapshots are in the
//! sibling modules.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rapier3d::prelude::{
    Aabb, ColliderHandle, Pose, RigidBodyHandle, SharedShape, Vector as RVector,
};

use super::{Held, TwoBlockConfig};
use crate::error::{Error, Result};
use crate::kinematics::{FINGER_MAX, ROBOSUITE_INIT_POSE};
use crate::obs::{Cube, CubeObs, CubeObsSet, Obs};
use crate::physics::{KinematicRobotHandles, PhysicsSets, PhysicsWorld, to_pose};
use crate::robot::Robot;

/// One collider of the arm: its link (index in the tree), its pose in the link frame, its shape.
pub(super) struct ArmCollider {
    pub(super) link: usize,
    pub(super) local: Isometry3<f64>,
    pub(super) shape: SharedShape,
}

/// The pick environment (GLMM §5.1): a 7-DOF arm with a two-finger gripper on a table in
/// front of a red and a green cube (or of the two to five cubes of
/// [`TwoBlockConfig::layout`]), stepped at the control rate by [`Self::step`], restarted by
/// [`Self::reset`], snapshotted by [`Self::state`]. Its settings are a [`TwoBlockConfig`].
pub struct TwoBlockEnv {
    pub(super) cfg: TwoBlockConfig,
    pub(super) world: PhysicsWorld,
    pub(super) pristine: PhysicsSets,
    pub(super) robot: KinematicRobotHandles,
    pub(super) arm: Robot,
    pub(super) hand_link: usize,
    /// World pose of the base link (`cfg.robot_base`): chain poses are relative to it.
    pub(super) base: Isometry3<f64>,
    /// World pose of the URDF root: tree poses are relative to it (= `base` unless the base
    /// link is below the root).
    pub(super) root: Isometry3<f64>,
    pub(super) table: (Pose, SharedShape),
    pub(super) coords: Vec<f64>,
    pub(super) boxes: Vec<Option<Aabb>>,
    /// The cubes' bodies and colliders, in index order.
    pub(super) cubes: Vec<(RigidBodyHandle, ColliderHandle)>,
    /// Nominal cube centres x, y (before the noise), in index order.
    pub(super) nominal: Vec<[f64; 2]>,
    /// Scratch for the quiet-step check: one AABB per cube (no allocation per step).
    pub(super) cube_boxes: Vec<Aabb>,
    pub(super) left_pads: Vec<ColliderHandle>,
    pub(super) right_pads: Vec<ColliderHandle>,
    pub(super) arm_colliders: Vec<ArmCollider>,
    pub(super) q: [f64; 7],
    pub(super) finger: f64,
    pub(super) held: Option<Held>,
    pub(super) step: usize,
    pub(super) cube_start: Vec<[f64; 3]>,
    pub(super) synced: bool,
    pub(super) poses: Vec<Isometry3<f64>>,
}

impl std::fmt::Debug for TwoBlockEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TwoBlockEnv")
            .field("cfg", &self.cfg)
            .field("step", &self.step)
            .field("q", &self.q)
            .field("finger", &self.finger)
            .field("held", &self.held)
            .field("cube_start", &self.cube_start)
            .field("world", &self.world)
            .finish_non_exhaustive()
    }
}

impl TwoBlockEnv {
    /// Builds the scene (robot, table, floor, cubes). Call [`Self::reset`] before stepping.
    ///
    /// Reads the robot description of `cfg.robot` (and its collision meshes); every missing or
    /// wrong part is a typed error (see [`Robot::load`]).
    pub fn new(cfg: TwoBlockConfig) -> Result<Self> {
        cfg.validate()?;
        let arm = Robot::load(&cfg.robot)?;
        let gripper = arm
            .gripper()
            .cloned()
            .unwrap_or_else(|| unreachable!("Robot::load checks the gripper"));
        if !arm.is_bundled() {
            for (i, v) in cfg.init_q.iter().enumerate() {
                let (lo, hi) = (arm.lower_limits()[i], arm.upper_limits()[i]);
                if !(*v >= lo && *v <= hi) {
                    return Err(Error::InvalidConfig {
                        field: "init_q",
                        reason: format!("joint {i} = {v} outside the robot's limits [{lo}, {hi}]"),
                    });
                }
            }
            let [lo, hi] = gripper.range;
            if !(cfg.init_finger >= lo && cfg.init_finger <= hi) {
                return Err(Error::InvalidConfig {
                    field: "init_finger",
                    reason: format!(
                        "{} outside the robot's finger range [{lo}, {hi}]",
                        cfg.init_finger
                    ),
                });
            }
        }
        let dt = cfg.control.period() / cfg.substeps as f64;
        let mut world = PhysicsWorld::new(dt);
        let base = Isometry3::translation(cfg.robot_base[0], cfg.robot_base[1], cfg.robot_base[2]);
        let root = arm.root_pose(&base);
        let hand_link = arm.hand_link();
        let robot = world.insert_robot_kinematic_bodies(arm.description(), arm.tree(), &root)?;
        let table_half_z = 0.025;
        let table_pose = Isometry3::translation(0.0, 0.0, cfg.table_height - table_half_z);
        let table_half = Vector3::new(
            cfg.table_size[0] / 2.0,
            cfg.table_size[1] / 2.0,
            table_half_z,
        );
        world.add_static_box(&table_pose, table_half);
        let table = (
            to_pose(&table_pose),
            SharedShape::cuboid(
                table_half.x as f32,
                table_half.y as f32,
                table_half.z as f32,
            ),
        );
        world.add_static_box(
            &Isometry3::translation(0.0, 0.0, -0.05),
            Vector3::new(5.0, 5.0, 0.05),
        );
        let h = cfg.cube_half_size;
        let nominal = cfg.nominal_cube_xy();
        let n_cubes = nominal.len();
        let mut cubes = vec![(RigidBodyHandle::invalid(), ColliderHandle::invalid()); n_cubes];
        for (c, xy) in cubes.iter_mut().zip(&nominal) {
            let p = Isometry3::translation(xy[0], xy[1], cfg.table_height + h);
            *c = world.add_dynamic_box(&p, Vector3::new(h, h, h), cfg.cube_density, cfg.friction);
        }
        let left_pads = robot.colliders(&cfg.robot.finger_links[0]).to_vec();
        let right_pads = robot.colliders(&cfg.robot.finger_links[1]).to_vec();
        for (pads, link) in [(&left_pads, 0), (&right_pads, 1)] {
            if pads.is_empty() {
                return Err(Error::RobotStructure {
                    field: "finger_links",
                    expected: format!(
                        "finger link `{}` with collision geometry",
                        cfg.robot.finger_links[link]
                    ),
                    found: "no collider".into(),
                });
            }
        }
        let mut arm_colliders = Vec::new();
        for (_name, ti, _body, colls) in &robot.links {
            for ch in colls {
                let c = &world.sets.colliders[*ch];
                let local = c
                    .position_wrt_parent()
                    .map(crate::physics::from_pose)
                    .unwrap_or_else(Isometry3::identity);
                arm_colliders.push(ArmCollider {
                    link: *ti,
                    local,
                    shape: c.shared_shape().clone(),
                });
            }
        }
        for c in &cubes {
            let act = world.sets.bodies[c.0].activation_mut();
            act.time_until_sleep = 0.5;
        }
        let pristine = world.sets.clone();
        let n_links = arm.tree().link_names().len();
        let n_coords = arm.tree().dof();
        let n_colliders = arm_colliders.len();
        let mut env = Self {
            cfg,
            world,
            pristine,
            poses: vec![Isometry3::identity(); n_links],
            robot,
            arm,
            hand_link,
            base,
            root,
            table,
            coords: vec![0.0; n_coords],
            boxes: vec![None; n_colliders],
            cubes,
            nominal,
            cube_boxes: vec![Aabb::new_invalid(); n_cubes],
            left_pads,
            right_pads,
            arm_colliders,
            q: ROBOSUITE_INIT_POSE,
            finger: FINGER_MAX,
            held: None,
            step: 0,
            cube_start: vec![[0.0; 3]; n_cubes],
            synced: false,
        };
        env.reset(0);
        Ok(env)
    }

    /// The configuration.
    pub fn config(&self) -> &TwoBlockConfig {
        &self.cfg
    }

    /// Robot base pose (world).
    pub fn robot_base(&self) -> Isometry3<f64> {
        self.base
    }

    /// The loaded robot (description, chain, limits, gripper).
    pub fn robot(&self) -> &Robot {
        &self.arm
    }

    /// The robot's rapier bodies and colliders (including
    /// [`KinematicRobotHandles::meshes_without_collider`]).
    pub fn robot_bodies(&self) -> &KinematicRobotHandles {
        &self.robot
    }

    /// Starts an episode: robosuite's init pose with seeded joint noise, cubes at their
    /// nominal places with seeded placement noise, resting (asleep) on the table. The draws:
    /// the joint noise, then per cube in index order dx, dy, yaw (no rejection: the layout's
    /// check guarantees the spacing for any draw).
    pub fn reset(&mut self, seed: u64) -> Obs {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut q = self.cfg.init_q;
        if self.cfg.joint_noise > 0.0 {
            let n = Normal::new(0.0, self.cfg.joint_noise).unwrap_or_else(|_| unreachable!());
            for (i, v) in q.iter_mut().enumerate() {
                *v = (*v + n.sample(&mut rng))
                    .clamp(self.arm.lower_limits()[i], self.arm.upper_limits()[i]);
            }
        }
        self.world.sets.clone_from(&self.pristine);
        let h = self.cfg.cube_half_size;
        for i in 0..self.cubes.len() {
            let r = self.cfg.placement_noise;
            let (dx, dy) = if r > 0.0 {
                (rng.random_range(-r..=r), rng.random_range(-r..=r))
            } else {
                (0.0, 0.0)
            };
            let yaw = if self.cfg.yaw_noise > 0.0 {
                rng.random_range(-self.cfg.yaw_noise..=self.cfg.yaw_noise)
            } else {
                0.0
            };
            let p = [
                self.nominal[i][0] + dx,
                self.nominal[i][1] + dy,
                self.cfg.table_height + h,
            ];
            self.cube_start[i] = p;
            let iso = Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            );
            let b = &mut self.world.sets.bodies[self.cubes[i].0];
            b.set_position(to_pose(&iso), false);
            b.set_linvel(RVector::ZERO, false);
            b.set_angvel(RVector::ZERO, false);
            b.sleep();
        }
        self.q = q;
        self.finger = self.cfg.init_finger;
        self.held = None;
        self.step = 0;
        self.teleport_arm();
        self.observe()
    }

    /// Tree FK of arm joints `q` and finger opening `w` into `self.poses`.
    pub(super) fn tree_fk(&mut self, q: &[f64; 7], w: f64) {
        self.arm.tree_coords(q, w, &mut self.coords);
        self.arm.tree().fk_into(&self.coords, &mut self.poses);
    }

    pub(super) fn teleport_arm(&mut self) {
        let (q, w) = (self.q, self.finger);
        self.tree_fk(&q, w);
        self.world
            .drive_kinematic_robot(&self.robot, &self.poses, true);
        self.synced = true;
    }

    /// Current arm joints.
    pub fn q(&self) -> [f64; 7] {
        self.q
    }

    /// Current finger opening (m per finger).
    pub fn finger_opening(&self) -> f64 {
        self.finger
    }

    /// The held cube, if any.
    pub fn held(&self) -> Option<Cube> {
        self.held.map(|h| h.cube)
    }

    /// Control steps taken in this episode.
    pub fn steps_taken(&self) -> usize {
        self.step
    }

    /// Cube centres at the last reset, in index order: the goals for Eq. 8 (`[red, green, …]`).
    pub fn cube_start_positions(&self) -> &[[f64; 3]] {
        &self.cube_start
    }

    /// The number of cubes ([`TwoBlockConfig::n_cubes`]).
    pub fn n_cubes(&self) -> usize {
        self.cubes.len()
    }

    /// The scene's cubes in index order ([`Cube::first`]`(self.n_cubes())`).
    pub fn cubes(&self) -> &'static [Cube] {
        Cube::first(self.cubes.len())
    }

    /// Current world pose of a cube.
    ///
    /// # Panics
    /// If the scene has no such cube (`cube.index() >= self.n_cubes()`).
    pub fn cube_pose(&self, cube: Cube) -> Isometry3<f64> {
        self.world.body_pose(self.cubes[cube.index()].0)
    }

    /// World pose of the TCP.
    pub fn tcp_pose(&self) -> Isometry3<f64> {
        self.base * self.arm.chain().tip_pose(&self.q)
    }

    fn hand_world(&self, q: &[f64; 7]) -> Isometry3<f64> {
        self.base * self.arm.chain().fk(q)[self.arm.hand_frame()]
    }

    /// The observation now.
    pub fn observe(&self) -> Obs {
        let tcp = self.tcp_pose();
        let p = tcp.translation.vector;
        let r = tcp.rotation.quaternion();
        let eef = [p.x, p.y, p.z];
        let mut cubes = CubeObsSet::zeroed(self.cubes.len())
            .unwrap_or_else(|_| unreachable!("validate checks the cube count"));
        for (i, c) in cubes.iter_mut().enumerate() {
            let pose = self.world.body_pose(self.cubes[i].0);
            let cp = pose.translation.vector;
            let cq = pose.rotation.quaternion();
            *c = CubeObs {
                pos: [cp.x, cp.y, cp.z],
                quat: [cq.i, cq.j, cq.k, cq.w],
                gripper_to_cube: [eef[0] - cp.x, eef[1] - cp.y, eef[2] - cp.z],
            };
        }
        Obs {
            robot0_eef_pos: eef,
            robot0_eef_quat: [r.i, r.j, r.k, r.w],
            robot0_gripper_qpos: [self.finger, -self.finger],
            cubes,
        }
    }

    /// World pose of the hand (for pictures and demonstrators).
    pub fn hand_pose(&self) -> Isometry3<f64> {
        self.hand_world(&self.q)
    }
}
