#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod button_env;
mod button_scene;
mod collision_mesh;
mod error;
mod ik;
mod kinematics;
mod obs;
mod osc_position;
pub mod physics;
mod robot;
mod robot_description;
mod two_block;

pub use button_env::{
    BUTTON_ACTION_DIM, BUTTON_OBS_DIM, BUTTON_OBS_LAYOUT, ButtonObs, ButtonPressConfig,
    ButtonPressEnv, ButtonStep,
};
pub use button_scene::{Button, ButtonRollout, ButtonScene, ButtonSceneConfig, JointTrajectory};
pub use collision_mesh::MeshColliders;
pub use error::{Error, Result};
/// The old name of [`Error`], kept for one release.
#[deprecated(note = "renamed to `Error`")]
pub type SimError = Error;
pub use collision_mesh::{SUPPORTED_MESH_EXTENSIONS, is_supported_mesh, load_collider_shape};
pub use ik::solve_ik_7;
pub use ik::{IkConfig, IkResult, IkStatus, ik_position};
pub use kinematics::{ChainJoint, JointKind, KinematicTree};
pub use kinematics::{
    FINGER_MAX, FINGER_SPEED, KinematicChain, PANDA_FRAMES, Q_MAX, Q_MIN, READY_POSE,
    ROBOSUITE_INIT_POSE, TCP_OFFSET, VELOCITY_LIMITS, fk_links, panda_chain, tcp_pose,
    tcp_position,
};
pub use kinematics::{HAND_FRAME, PANDA_DOF, TCP_FRAME, within_limits};
pub use obs::{Cube, CubeObs, CubeObsSet, OBS_DIM, OBS_LAYOUT, Obs};
pub use obs::{MAX_CUBES, MIN_CUBES, obs_dim, obs_layout, obs_range};
pub use osc_position::OscPositionConfig;
pub use osc_position::{
    ACTION_DIM, ControlPlan, check_action, plan_step, plan_step_for, tcp_world,
};
pub use robot::ARM_DOF;
pub use robot::Gripper;
pub use robot::{Robot, RobotConfig, RobotSource};
pub use robot_description::ResolvedMesh;
pub use robot_description::{BUNDLED_ORIGIN, MAX_URDF_BYTES, MAX_URDF_DEPTH, PANDA_URDF};
pub use robot_description::{RobotDescription, UrdfLoadOptions, VisualMeshes};
pub use two_block::{
    Autoreset, BatchBuffers, BatchChunk, BatchOut, TwoBlockBatch, autoreset_seeds,
};
pub use two_block::{CubeLayout, Placement};
pub use two_block::{
    EnvState, FailureReason, GraspConfig, GraspRule, Held, StepInfo, StepResult, TableContact,
    TableContactConfig, TablePenetration, TwoBlockConfig, TwoBlockEnv,
};
