#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod button_scene;
pub mod collision_mesh;
mod error;
pub mod ik;
pub mod kinematics;
pub mod obs;
pub mod osc_position;
pub mod physics;
pub mod robot;
pub mod robot_description;
mod two_block;

pub use button_scene::{Button, ButtonRollout, ButtonScene, ButtonSceneConfig, JointTrajectory};
pub use collision_mesh::MeshColliders;
pub use error::{Error, Result};
/// The old name of [`Error`], kept for one release.
#[deprecated(note = "renamed to `Error`")]
pub type SimError = Error;
pub use ik::{IkConfig, IkResult, IkStatus, ik_position};
pub use kinematics::{
    FINGER_MAX, FINGER_SPEED, KinematicChain, PANDA_FRAMES, Q_MAX, Q_MIN, READY_POSE,
    ROBOSUITE_INIT_POSE, TCP_OFFSET, VELOCITY_LIMITS, fk_links, panda_chain, tcp_pose,
    tcp_position,
};
pub use obs::{Cube, CubeObs, OBS_DIM, OBS_LAYOUT, Obs};
pub use osc_position::OscPositionConfig;
pub use robot::{Robot, RobotConfig, RobotSource};
pub use robot_description::{RobotDescription, UrdfLoadOptions, VisualMeshes};
pub use two_block::{
    EnvState, FailureReason, GraspConfig, GraspRule, Held, StepInfo, StepResult, TableContact,
    TableContactConfig, TablePenetration, TwoBlockConfig, TwoBlockEnv,
};
