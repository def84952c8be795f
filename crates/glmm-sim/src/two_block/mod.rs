//! The GLMM two-block pick task (GLMM §5.1, robosuite-like): a Panda on a table in front of a
//! red and a green cube (or two to five cubes placed by a [`CubeLayout`]), OSC_POSITION-like
//! control at 20 Hz, contact-based grasping, success = a cube lifted more than 0.04 m above the
//! table.
//!
//! The robot is the bundled Panda or any URDF with a 7-DOF arm and a two-finger prismatic
//! gripper ([`TwoBlockConfig::robot`]); how a closing gripper grasps ([`GraspConfig`]) and what
//! a link sunk into the table does ([`TableContactConfig`]) are configurable, with today's
//! behaviour as the default.
//!
//! One concept per file, all of them `impl`s of the one [`TwoBlockEnv`] or types it uses:
//!
//! * `config`: [`TwoBlockConfig`] (the task's settings, `validate`);
//! * `layout`: the N-cube scene ([`CubeLayout`], [`Placement`]: how many cubes, where, and the
//!   check that they fit);
//! * `env`: the environment itself: building the scene, `reset`, the observation and the poses;
//! * `step`: one control step (interpolated substeps, grasp and release, the quiet-step skip,
//!   success and failure), [`StepResult`], [`StepInfo`], [`FailureReason`];
//! * `grasp`: when a closing gripper takes hold of a cube ([`GraspRule`], [`GraspConfig`], the
//!   held cube [`Held`]);
//! * `table_contact`: a link sunk into the table ([`TableContact`], [`TableContactConfig`],
//!   [`TablePenetration`]);
//! * `state`: the snapshot for exact replay ([`EnvState`], `state`/`set_state`);
//! * `batch`: N environments stepped together into flat buffers with Gymnasium's autoreset modes
//!   ([`TwoBlockBatch`], [`Autoreset`], [`BatchOut`], [`BatchChunk`], [`autoreset_seeds`]), for vector
//!   environments.

mod batch;
mod config;
mod env;
mod grasp;
mod layout;
mod state;
mod step;
mod table_contact;

pub use batch::{Autoreset, BatchBuffers, BatchChunk, BatchOut, TwoBlockBatch, autoreset_seeds};
pub use config::TwoBlockConfig;
pub use env::TwoBlockEnv;
pub use grasp::{GraspConfig, GraspRule, Held};
pub use layout::{CubeLayout, Placement};
pub use state::EnvState;
pub use step::{FailureReason, StepInfo, StepResult};
pub use table_contact::{TableContact, TableContactConfig, TablePenetration};
