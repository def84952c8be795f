#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod error;
pub mod ik;
pub mod kinematics;
pub mod robot_description;

pub use error::{Result, SimError};
pub use kinematics::{
    FINGER_MAX, FINGER_SPEED, KinematicChain, PANDA_FRAMES, Q_MAX, Q_MIN, READY_POSE,
    ROBOSUITE_INIT_POSE, TCP_OFFSET, VELOCITY_LIMITS, fk_links, panda_chain, tcp_pose,
    tcp_position,
};
pub use robot_description::{RobotDescription, UrdfLoadOptions};
