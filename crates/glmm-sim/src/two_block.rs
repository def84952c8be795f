//! The GLMM two-block pick task (GLMM §5.1, robosuite-like): a Panda on a table in front of a
//! red and a green cube, OSC_POSITION-like control at 20 Hz, contact-based grasping,
//! success = a cube lifted more than 0.04 m above the table.
//!
//! The robot is the bundled Panda or any URDF with a 7-DOF arm and a two-finger prismatic
//! gripper ([`TwoBlockConfig::robot`]); how a closing gripper grasps ([`GraspConfig`]) and what
//! a link sunk into the table does ([`TableContactConfig`]) are configurable, with today's
//! behaviour as the default.

use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::parry::query;
use rapier3d::prelude::{
    Aabb, ColliderHandle, Pose, RigidBodyHandle, RigidBodyType, Shape, SharedShape,
    Vector as RVector,
};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::ik::IkStatus;
use crate::kinematics::{FINGER_MAX, Q_MAX, Q_MIN, ROBOSUITE_INIT_POSE};
use crate::obs::{Cube, CubeObs, Obs};
use crate::osc_position::{OscPositionConfig, check_action, plan_step_for};
use crate::physics::{KinematicRobotHandles, PhysicsSets, PhysicsWorld, from_vec, to_pose, to_vec};
use crate::robot::{Robot, RobotConfig, RobotSource};

/// When a closing gripper takes hold of a cube.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum GraspRule {
    /// Both fingers' colliders within [`TwoBlockConfig::touch_tolerance`] of the cube, anywhere
    /// (the rule the studies ran with until 2026-12-15; closing with the fingertips on the cube's
    /// top face also grasps it, so it is kept only to reproduce old results).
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

/// What the task does when a robot link sinks into the table (the arm is kinematic, so it
/// can).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum TableContact {
    /// Nothing (not even checked; what the studies ran with until 2026-12-15).
    Ignore,
    /// Report the deepest penetration in [`StepInfo::table_penetration`]; the episode goes on.
    Report,
    /// Report it, and end the episode as a failure ([`StepInfo::failure`], `done`, no success).
    /// The default.
    #[default]
    EndEpisode,
}

/// Link–table penetration handling.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TableContactConfig {
    /// What to do (default [`TableContact::EndEpisode`]).
    pub mode: TableContact,
    /// Penetration depths up to this are contact, not penetration (m).
    pub tolerance: f64,
}

impl Default for TableContactConfig {
    fn default() -> Self {
        Self {
            mode: TableContact::EndEpisode,
            tolerance: 1e-3,
        }
    }
}

impl TableContactConfig {
    /// `true` for [`TableContactConfig::default`].
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(Error::InvalidConfig {
                field: "table_contact.tolerance",
                reason: format!("must be finite and ≥ 0, got {}", self.tolerance),
            });
        }
        Ok(())
    }
}

/// A robot link sunk into the table.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TablePenetration {
    /// The link (the deepest one, if several).
    pub link: String,
    /// Penetration depth (m, > [`TableContactConfig::tolerance`]).
    pub depth: f64,
}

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
    /// The robot (default: the bundled Panda). It is left out of the JSON when at its default,
    /// so a default config serialises as it did before it existed (the two fields below are
    /// always written).
    #[serde(skip_serializing_if = "RobotConfig::is_default")]
    pub robot: RobotConfig,
    /// When a closing gripper grasps a cube (default: [`GraspRule::BetweenPads`]; a file
    /// written before this field existed ran with [`GraspRule::Proximity`]).
    pub grasp: GraspConfig,
    /// Link–table penetration (default: [`TableContact::EndEpisode`]; a file written before this
    /// field existed ran with [`TableContact::Ignore`]).
    pub table_contact: TableContactConfig,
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
            robot: RobotConfig::default(),
            grasp: GraspConfig::default(),
            table_contact: TableContactConfig::default(),
        }
    }
}

impl TwoBlockConfig {
    /// Checks every field, naming the bad one. The joint limits and finger range of a robot
    /// loaded from a URDF are checked by [`TwoBlockEnv::new`], which reads it.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| Err(Error::InvalidConfig { field, reason });
        let bundled = self.robot.description == RobotSource::Bundled;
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
                nonneg(self.init_finger) && (!bundled || self.init_finger <= FINGER_MAX),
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
            if !(v.is_finite() && (!bundled || (*v >= Q_MIN[i] && *v <= Q_MAX[i]))) {
                return bad("init_q", format!("joint {i} = {v} outside the limits"));
            }
        }
        self.robot.validate()?;
        self.grasp.validate()?;
        self.table_contact.validate()
    }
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
    /// A cube is lifted (see [`TwoBlockConfig::success_height`]) and the step did not fail
    /// ([`StepInfo::failure`]).
    pub success: bool,
    /// Which cube is lifted (the higher one if both), failure or not.
    pub lifted: Option<Cube>,
    /// `success || truncated || info.failure.is_some()`.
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

/// The z range of `shape` at `pose`, in the frame `frame` (its AABB there).
fn z_range(frame: &Pose, pose: &Pose, shape: &dyn Shape) -> [f64; 2] {
    let bb = shape.compute_aabb(&(*frame * *pose));
    [bb.mins.z as f64, bb.maxs.z as f64]
}

/// The two-block pick environment.
pub struct TwoBlockEnv {
    cfg: TwoBlockConfig,
    world: PhysicsWorld,
    pristine: PhysicsSets,
    robot: KinematicRobotHandles,
    arm: Robot,
    hand_link: usize,
    /// World pose of the base link (`cfg.robot_base`): chain poses are relative to it.
    base: Isometry3<f64>,
    /// World pose of the URDF root: tree poses are relative to it (= `base` unless the base
    /// link is below the root).
    root: Isometry3<f64>,
    table: (Pose, SharedShape),
    coords: Vec<f64>,
    boxes: Vec<Option<Aabb>>,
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
        let mut cubes = [(RigidBodyHandle::invalid(), ColliderHandle::invalid()); 2];
        for (i, c) in cubes.iter_mut().enumerate() {
            let p =
                Isometry3::translation(cfg.cube_xy[i][0], cfg.cube_xy[i][1], cfg.table_height + h);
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
    /// nominal places with seeded placement noise, resting (asleep) on the table.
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

    /// Tree FK of arm joints `q` and finger opening `w` into `self.poses`.
    fn tree_fk(&mut self, q: &[f64; 7], w: f64) {
        self.arm.tree_coords(q, w, &mut self.coords);
        self.arm.tree().fk_into(&self.coords, &mut self.poses);
    }

    fn teleport_arm(&mut self) {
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
        self.base * self.arm.chain().tip_pose(&self.q)
    }

    fn hand_world(&self, q: &[f64; 7]) -> Isometry3<f64> {
        self.base * self.arm.chain().fk(q)[self.arm.hand_frame()]
    }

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

    /// The cube the closing gripper grasps now, by [`TwoBlockConfig::grasp`]; `hand` is the
    /// hand's world pose at this physics step.
    fn grasped_cube(&self, hand: &Isometry3<f64>) -> Option<Cube> {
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
        Cube::ALL.into_iter().find(|cube| {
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

    /// The deepest link–table penetration beyond the tolerance at the current configuration.
    fn table_penetration(&mut self) -> Option<TablePenetration> {
        let (q, w) = (self.q, self.finger);
        self.tree_fk(&q, w);
        let tol = self.cfg.table_contact.tolerance;
        let (table_pose, table_shape) = &self.table;
        let table_box = table_shape.compute_aabb(table_pose);
        let mut worst: Option<(usize, f64)> = None;
        for ac in &self.arm_colliders {
            let pose = to_pose(&(self.root * self.poses[ac.link] * ac.local));
            if !ac.shape.compute_aabb(&pose).intersects(&table_box) {
                continue;
            }
            let contact = query::contact(table_pose, &**table_shape, &pose, &*ac.shape, 0.0);
            if let Ok(Some(c)) = contact {
                let depth = -(c.dist as f64);
                if depth > tol && worst.is_none_or(|(_, d)| depth > d) {
                    worst = Some((ac.link, depth));
                }
            }
        }
        worst.map(|(link, depth)| TablePenetration {
            link: self.arm.tree().link_names()[link].clone(),
            depth,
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
        let (lo, hi) = (self.arm.lower_limits(), self.arm.upper_limits());
        for (i, v) in s.q.iter().enumerate() {
            if !(v.is_finite() && *v >= lo[i] - 1e-9 && *v <= hi[i] + 1e-9) {
                return bad(format!("q[{i}] = {v} outside the joint limits"));
            }
        }
        let [f_lo, f_hi] = self.arm.gripper().map_or([0.0, FINGER_MAX], |g| g.range);
        if !(s.finger.is_finite() && (f_lo..=f_hi).contains(&s.finger)) {
            return bad(format!("finger = {} outside {f_lo}..={f_hi}", s.finger));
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
