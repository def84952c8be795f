#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod error;
pub mod jerk_cost;
pub mod min_jerk;
pub mod task_trajectory;
pub mod viapoint_policy;

pub use error::{Error, Result};
pub use jerk_cost::{JerkCostConfig, JerkNorm, jerk_cost, jerk_cost_rows};
pub use min_jerk::{min_jerk_line, min_jerk_scaling, min_jerk_timing};
pub use task_trajectory::TaskTrajectory;
pub use viapoint_policy::{N_PARAMS, TaskState, ViapointPolicy};
