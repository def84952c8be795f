//! The GLMM two-block pick task (GLMM §5.1, robosuite-like): a Panda on a table in front of a
//! red and a green cube, OSC_POSITION-like control at 20 Hz, contact-based grasping,
//! success = a cube lifted more than 0.04 m above the table.

use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::prelude::{
    Aabb, ColliderHandle, RigidBodyHandle, RigidBodyType, SharedShape, Vector as RVector,
};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::ik::IkStatus;
use crate::kinematics::{FINGER_MAX, KinematicTree, Q_MAX, Q_MIN, ROBOSUITE_INIT_POSE};
use crate::obs::{Cube, CubeObs, Obs};
use crate::osc_position::{OscPositionConfig, check_action, plan_step};
use crate::physics::{KinematicRobotHandles, PhysicsSets, PhysicsWorld, from_vec, to_pose, to_vec};
use crate::robot_description::RobotDescription;

/// Settings of the two-block task. `Default` = robosuite-like values.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TwoBlockConfig {
    /// Episode length in control steps (robomimic rollouts: 400).
    pub horizon: usize,
    /// Physics steps per control step (5 → 100 Hz physics at 20 Hz control).
    pub substeps: usize,
    /// Controller.
    pub control: OscPositionConfig,
    /// Table top height (m). robosuite: 0.8.
    pub table_height: f64,
    /// Table size x, y (m). robosuite: 0.8 × 0.8.
    pub table_size: [f64; 2],
    /// Robot base position (world). robosuite's Panda: (−0.56, 0, 0.912).
    pub robot_base: [f64; 3],
    /// Cube half-size (m).
    pub cube_half_size: f64,
    /// Nominal cube centres x, y (world) before noise: `[red, green]`.
    pub cube_xy: [[f64; 2]; 2],
    /// Uniform placement noise half-range in x and y (m).
    pub placement_noise: f64,
    /// Uniform yaw noise half-range (rad); 0 keeps the cubes square to the gripper.
    pub yaw_noise: f64,
    /// Std of Gaussian noise on the initial joints (rad). robosuite: 0.02.
    pub joint_noise: f64,
    /// Initial joints before noise. robosuite's init pose.
    pub init_q: [f64; 7],
    /// Initial finger opening (m per finger).
    pub init_finger: f64,
    /// Cube density (kg/m³).
    pub cube_density: f64,
    /// Friction coefficient of cubes and fingers.
    pub friction: f64,
    /// Success when a cube centre is this far above the table top (robosuite Lift: 0.04).
    pub success_height: f64,
    /// Finger–cube distance that counts as touching (m).
    pub touch_tolerance: f64,
    /// The TCP goal is kept this far above the table top (m) (fingertips reach ~1 cm below the TCP).
    pub min_tcp_height: f64,
}

impl Default for TwoBlockConfig {
    fn default() -> Self {
        Self {
            horizon: 400,
            substeps: 5,
            control: OscPositionConfig::default(),
            table_height: 0.8,
            table_size: [0.8, 0.8],
            robot_base: [-0.56, 0.0, 0.912],
            cube_half_size: 0.02,
            cube_xy: [[0.0, 0.10], [0.0, -0.10]],
            placement_noise: 0.02,
            yaw_noise: 0.0,
            joint_noise: 0.02,
            init_q: ROBOSUITE_INIT_POSE,
            init_finger: FINGER_MAX,
            cube_density: 1000.0,
            friction: 1.0,
            success_height: 0.04,
            touch_tolerance: 1e-3,
            min_tcp_height: 0.012,
        }
    }
}

impl TwoBlockConfig {
    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| Err(Error::InvalidConfig { field, reason });
        if self.horizon == 0 {
            return bad("horizon", "must be ≥ 1".into());
        }
        if self.substeps == 0 || self.substeps > 100 {
            return bad(
                "substeps",
                format!("must be in 1..=100, got {}", self.substeps),
            );
        }
        self.control.validate()?;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        for (f, v, ok) in [
            (
                "table_height",
                self.table_height,
                self.table_height.is_finite(),
            ),
            (
                "table_size",
                self.table_size[0],
                pos(self.table_size[0]) && pos(self.table_size[1]),
            ),
            (
                "cube_half_size",
                self.cube_half_size,
                pos(self.cube_half_size) && self.cube_half_size < 0.04,
            ),
            (
                "placement_noise",
                self.placement_noise,
                nonneg(self.placement_noise),
            ),
            ("yaw_noise", self.yaw_noise, nonneg(self.yaw_noise)),
            ("joint_noise", self.joint_noise, nonneg(self.joint_noise)),
            (
                "init_finger",
                self.init_finger,
                nonneg(self.init_finger) && self.init_finger <= FINGER_MAX,
            ),
            ("cube_density", self.cube_density, pos(self.cube_density)),
            ("friction", self.friction, nonneg(self.friction)),
            (
                "success_height",
                self.success_height,
                pos(self.success_height),
            ),
            (
                "touch_tolerance",
                self.touch_tolerance,
                nonneg(self.touch_tolerance),
            ),
            (
                "min_tcp_height",
                self.min_tcp_height,
                self.min_tcp_height.is_finite(),
            ),
        ] {
            if !ok {
                return bad(f, format!("out of range: {v}"));
            }
        }
        if self
            .robot_base
            .iter()
            .chain(self.cube_xy.iter().flatten())
            .any(|v| !v.is_finite())
        {
            return bad("robot_base/cube_xy", "must be finite".into());
        }
        for (i, v) in self.init_q.iter().enumerate() {
            if !(v.is_finite() && *v >= Q_MIN[i] && *v <= Q_MAX[i]) {
                return bad("init_q", format!("joint {i} = {v} outside the limits"));
            }
        }
        Ok(())
    }
}

/// Extra information of a step.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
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
}

/// Result of [`TwoBlockEnv::step`].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    /// Observation after the step.
    pub obs: Obs,
    /// Sparse reward: 1 on success, else 0.
    pub reward: f64,
    /// A cube is lifted (see [`TwoBlockConfig::success_height`]).
    pub success: bool,
    /// Which cube is lifted (the higher one if both).
    pub lifted: Option<Cube>,
    /// `success || truncated`.
    pub done: bool,
    /// Details.
    pub info: StepInfo,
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

/// Complete environment state, for exact replay.
///
/// `state()` also snapshots rapier's internal state (contacts, islands) in memory, so
/// `set_state(&state())` continues bit-for-bit. After a serde round trip that snapshot is
/// gone: the bodies are restored from the f64 fields and contacts are rebuilt (close, not
/// bitwise — see the crate Limitations).
#[derive(Serialize, Deserialize, Clone)]
pub struct EnvState {
    /// Arm joints.
    pub q: [f64; 7],
    /// Finger opening per finger (m).
    pub finger: f64,
    /// Held cube.
    pub held: Option<Held>,
    /// Control steps taken.
    pub step: usize,
    /// Cube poses `[x, y, z, qx, qy, qz, qw]` (world).
    pub cube_poses: [[f64; 7]; 2],
    /// Cube linear and angular velocities.
    pub cube_velocities: [[f64; 6]; 2],
    /// Cube sleeping flags.
    pub cube_sleeping: [bool; 2],
    /// Cube positions at reset.
    pub cube_start: [[f64; 3]; 2],
    /// Whether rapier's arm pose was in sync with `q`.
    pub synced: bool,
    #[serde(skip)]
    physics: Option<Arc<PhysicsSets>>,
}

impl std::fmt::Debug for EnvState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EnvState")
            .field("q", &self.q)
            .field("finger", &self.finger)
            .field("held", &self.held)
            .field("step", &self.step)
            .field("cube_poses", &self.cube_poses)
            .field("physics_snapshot", &self.physics.is_some())
            .finish()
    }
}

struct ArmCollider {
    link: usize,
    local: Isometry3<f64>,
    shape: SharedShape,
}

/// The two-block pick environment.
pub struct TwoBlockEnv {
    cfg: TwoBlockConfig,
    world: PhysicsWorld,
    pristine: PhysicsSets,
    robot: KinematicRobotHandles,
    tree: KinematicTree,
    hand_link: usize,
    base: Isometry3<f64>,
    cubes: [(RigidBodyHandle, ColliderHandle); 2],
    left_pads: Vec<ColliderHandle>,
    right_pads: Vec<ColliderHandle>,
    arm_colliders: Vec<ArmCollider>,
    q: [f64; 7],
    finger: f64,
    held: Option<Held>,
    step: usize,
    cube_start: [[f64; 3]; 2],
    synced: bool,
    poses: Vec<Isometry3<f64>>,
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
    pub fn new(cfg: TwoBlockConfig) -> Result<Self> {
        cfg.validate()?;
        let dt = cfg.control.period() / cfg.substeps as f64;
        let mut world = PhysicsWorld::new(dt);
        let base = Isometry3::translation(cfg.robot_base[0], cfg.robot_base[1], cfg.robot_base[2]);
        let desc = RobotDescription::panda();
        let tree = desc.tree();
        let expected = [
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4",
            "panda_joint5",
            "panda_joint6",
            "panda_joint7",
            "panda_finger_joint1",
            "panda_finger_joint2",
        ];
        if tree.dof_names() != expected {
            return Err(Error::WrongDof {
                root: "panda_link0".into(),
                tip: "panda_leftfinger/panda_rightfinger".into(),
                expected: 9,
                found: tree.dof(),
            });
        }
        let hand_link = tree
            .link_index("panda_hand")
            .ok_or_else(|| Error::LinkNotFound {
                link: "panda_hand".into(),
            })?;
        let robot = world.insert_robot_kinematic_bodies(&desc, &tree, &base)?;
        let table_half_z = 0.025;
        world.add_static_box(
            &Isometry3::translation(0.0, 0.0, cfg.table_height - table_half_z),
            Vector3::new(
                cfg.table_size[0] / 2.0,
                cfg.table_size[1] / 2.0,
                table_half_z,
            ),
        );
        world.add_static_box(
            &Isometry3::translation(0.0, 0.0, -0.05),
            Vector3::new(5.0, 5.0, 0.05),
        );
        let h = cfg.cube_half_size;
        let mut cubes = [(RigidBodyHandle::invalid(), ColliderHandle::invalid()); 2];
        for (i, c) in cubes.iter_mut().enumerate() {
            let p =
                Isometry3::translation(cfg.cube_xy[i][0], cfg.cube_xy[i][1], cfg.table_height + h);
            *c = world.add_dynamic_box(&p, Vector3::new(h, h, h), cfg.cube_density, cfg.friction);
        }
        let left_pads = robot.colliders("panda_leftfinger").to_vec();
        let right_pads = robot.colliders("panda_rightfinger").to_vec();
        if left_pads.is_empty() || right_pads.is_empty() {
            return Err(Error::LinkNotFound {
                link: "panda_leftfinger/panda_rightfinger collision".into(),
            });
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
        let mut env = Self {
            cfg,
            world,
            pristine,
            poses: vec![Isometry3::identity(); tree.link_names().len()],
            robot,
            tree,
            hand_link,
            base,
            cubes,
            left_pads,
            right_pads,
            arm_colliders,
            q: ROBOSUITE_INIT_POSE,
            finger: FINGER_MAX,
            held: None,
            step: 0,
            cube_start: [[0.0; 3]; 2],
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

    /// Starts an episode: robosuite's init pose with seeded joint noise, cubes at their
    /// nominal places with seeded placement noise, resting (asleep) on the table.
    pub fn reset(&mut self, seed: u64) -> Obs {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut q = self.cfg.init_q;
        if self.cfg.joint_noise > 0.0 {
            let n = Normal::new(0.0, self.cfg.joint_noise).unwrap_or_else(|_| unreachable!());
            for (i, v) in q.iter_mut().enumerate() {
                *v = (*v + n.sample(&mut rng)).clamp(Q_MIN[i], Q_MAX[i]);
            }
        }
        self.world.sets.clone_from(&self.pristine);
        let h = self.cfg.cube_half_size;
        for i in 0..2 {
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
                self.cfg.cube_xy[i][0] + dx,
                self.cfg.cube_xy[i][1] + dy,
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

    fn coords9(&self) -> [f64; 9] {
        let mut c = [0.0; 9];
        c[..7].copy_from_slice(&self.q);
        c[7] = self.finger;
        c[8] = self.finger;
        c
    }

    fn teleport_arm(&mut self) {
        let c = self.coords9();
        self.tree.fk_into(&c, &mut self.poses);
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

    /// Cube centres at the last reset: the goals for Eq. 8 (`[red, green]`).
    pub fn cube_start_positions(&self) -> [[f64; 3]; 2] {
        self.cube_start
    }

    /// Current world pose of a cube.
    pub fn cube_pose(&self, cube: Cube) -> Isometry3<f64> {
        self.world.body_pose(self.cubes[cube.index()].0)
    }

    /// World pose of the TCP.
    pub fn tcp_pose(&self) -> Isometry3<f64> {
        self.base * crate::kinematics::tcp_pose(&self.q)
    }

    fn hand_world(&self, q: &[f64; 7]) -> Isometry3<f64> {
        self.base * crate::kinematics::panda_chain().fk(q)[crate::kinematics::HAND_FRAME]
    }

    /// Steps the environment by one control period.
    ///
    /// `action = [dx, dy, dz, grip]`; values outside `[-1, 1]` are clipped. A wrong length or
    /// a NaN/∞ entry is an error and leaves the environment unchanged.
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult> {
        let a = check_action(action)?;
        let min_z_world = self.cfg.table_height + self.cfg.min_tcp_height;
        let min_z_base = min_z_world - self.base.translation.vector.z;
        let mut plan = plan_step(&self.cfg.control, &self.q, self.finger, &a, min_z_base);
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
                let mut c9 = [0.0; 9];
                for i in 0..7 {
                    c9[i] = q0[i] + s * (q1[i] - q0[i]);
                }
                let mut wk = w0 + s * (w_end - w0);
                if let Some(h) = self.held {
                    wk = wk.max(h.width);
                }
                c9[7] = wk;
                c9[8] = wk;
                self.tree.fk_into(&c9, &mut self.poses);
                self.world
                    .drive_kinematic_robot(&self.robot, &self.poses, false);
                let hand = self.base * self.poses[self.hand_link];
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
                    && let Some(cube) = self.touching_cube()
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
        let success = lifted.is_some();
        let truncated = self.step >= self.cfg.horizon;
        let g = self.base * nalgebra::Point3::from(plan.tcp_goal);
        Ok(StepResult {
            obs,
            reward: if success { 1.0 } else { 0.0 },
            success,
            lifted,
            done: success || truncated,
            info: StepInfo {
                step: self.step,
                ik: plan.ik,
                tcp_goal: [g.x, g.y, g.z],
                velocity_limited: plan.velocity_limited,
                held: self.held.map(|h| h.cube),
                physics_steps,
                truncated,
            },
        })
    }

    /// A cube both finger colliders touch, if any.
    fn touching_cube(&self) -> Option<Cube> {
        let tol = self.cfg.touch_tolerance;
        for cube in Cube::ALL {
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

    /// The lifted cube (higher one if both), by the success criterion.
    fn lifted(&self) -> Option<Cube> {
        let thr = self.cfg.table_height + self.cfg.success_height;
        let z0 = self.cube_pose(Cube::Red).translation.vector.z;
        let z1 = self.cube_pose(Cube::Green).translation.vector.z;
        match (z0 > thr, z1 > thr) {
            (true, true) => Some(if z0 >= z1 { Cube::Red } else { Cube::Green }),
            (true, false) => Some(Cube::Red),
            (false, true) => Some(Cube::Green),
            _ => None,
        }
    }

    /// Whether any arm collider's swept AABB (between the two configurations) comes within
    /// 2 cm of a cube's AABB.
    fn arm_near_cubes(&mut self, q0: &[f64; 7], w0: f64, q1: &[f64; 7], w1: f64) -> bool {
        let margin = 0.02f32;
        let mut cube_boxes = [Aabb::new_invalid(); 2];
        for (i, c) in self.cubes.iter().enumerate() {
            let a = self.world.sets.colliders[c.1].compute_aabb();
            cube_boxes[i] = a.loosened(margin);
        }
        let mut boxes: [Option<Aabb>; 32] = [None; 32];
        for (q, w) in [(q0, w0), (q1, w1)] {
            let mut c9 = [0.0; 9];
            c9[..7].copy_from_slice(q);
            c9[7] = w;
            c9[8] = w;
            self.tree.fk_into(&c9, &mut self.poses);
            for (k, ac) in self.arm_colliders.iter().enumerate().take(32) {
                let pose = to_pose(&(self.base * self.poses[ac.link] * ac.local));
                let bb = ac.shape.compute_aabb(&pose);
                boxes[k] = Some(match boxes[k] {
                    Some(b) => b.merged(&bb),
                    None => bb,
                });
            }
        }
        boxes
            .iter()
            .flatten()
            .any(|b| cube_boxes.iter().any(|c| c.intersects(b)))
    }

    /// The observation now.
    pub fn observe(&self) -> Obs {
        let tcp = self.tcp_pose();
        let p = tcp.translation.vector;
        let r = tcp.rotation.quaternion();
        let eef = [p.x, p.y, p.z];
        let mut cubes = [CubeObs::default(); 2];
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

    /// Snapshot for exact replay (see [`EnvState`]).
    pub fn state(&self) -> EnvState {
        let mut cube_poses = [[0.0; 7]; 2];
        let mut cube_velocities = [[0.0; 6]; 2];
        let mut cube_sleeping = [false; 2];
        for i in 0..2 {
            let b = &self.world.sets.bodies[self.cubes[i].0];
            let p = crate::physics::from_pose(b.position());
            let t = p.translation.vector;
            let q = p.rotation.quaternion();
            cube_poses[i] = [t.x, t.y, t.z, q.i, q.j, q.k, q.w];
            let lv = from_vec(b.linvel());
            let av = from_vec(b.angvel());
            cube_velocities[i] = [lv.x, lv.y, lv.z, av.x, av.y, av.z];
            cube_sleeping[i] = b.is_sleeping();
        }
        EnvState {
            q: self.q,
            finger: self.finger,
            held: self.held,
            step: self.step,
            cube_poses,
            cube_velocities,
            cube_sleeping,
            cube_start: self.cube_start,
            synced: self.synced,
            physics: Some(Arc::new(self.world.sets.clone())),
        }
    }

    /// Restores a snapshot from [`Self::state`]. Checks joint limits, finger range and
    /// finiteness first; on error the environment is unchanged.
    pub fn set_state(&mut self, s: &EnvState) -> Result<()> {
        let bad = |reason: String| Err(Error::InvalidState { reason });
        for (i, v) in s.q.iter().enumerate() {
            if !(v.is_finite() && *v >= Q_MIN[i] - 1e-9 && *v <= Q_MAX[i] + 1e-9) {
                return bad(format!("q[{i}] = {v} outside the joint limits"));
            }
        }
        if !(s.finger.is_finite() && (0.0..=FINGER_MAX).contains(&s.finger)) {
            return bad(format!("finger = {} outside 0..=0.04", s.finger));
        }
        let all = s
            .cube_poses
            .iter()
            .flatten()
            .chain(s.cube_velocities.iter().flatten())
            .chain(s.cube_start.iter().flatten());
        if all.into_iter().any(|v| !v.is_finite()) {
            return bad("cube pose/velocity not finite".into());
        }
        self.q = s.q;
        self.finger = s.finger;
        self.held = s.held;
        self.step = s.step;
        self.cube_start = s.cube_start;
        if let Some(snap) = &s.physics {
            self.world.sets.clone_from(snap);
            self.synced = s.synced;
            return Ok(());
        }
        self.world.sets.clone_from(&self.pristine);
        for i in 0..2 {
            let p = s.cube_poses[i];
            let iso = Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(p[6], p[3], p[4], p[5])),
            );
            let v = s.cube_velocities[i];
            let held_here = s.held.map(|h| h.cube.index()) == Some(i);
            let b = &mut self.world.sets.bodies[self.cubes[i].0];
            b.set_position(to_pose(&iso), false);
            if held_here {
                b.set_body_type(RigidBodyType::KinematicPositionBased, false);
            }
            b.set_linvel(to_vec(&Vector3::new(v[0], v[1], v[2])), false);
            b.set_angvel(to_vec(&Vector3::new(v[3], v[4], v[5])), false);
            if s.cube_sleeping[i] {
                b.sleep();
            }
        }
        self.teleport_arm();
        Ok(())
    }

    /// World pose of the hand (for pictures and demonstrators).
    pub fn hand_pose(&self) -> Isometry3<f64> {
        self.hand_world(&self.q)
    }
}
