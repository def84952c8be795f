#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod error;
mod jerk_cost;
mod min_jerk;
mod task_trajectory;
mod viapoint_policy;

pub use error::{Error, Result};
pub use jerk_cost::{JerkCostConfig, JerkNorm, jerk_cost, jerk_cost_rows};
pub use min_jerk::{min_jerk_line, min_jerk_scaling, min_jerk_timing};
pub use task_trajectory::TaskTrajectory;
pub use viapoint_policy::{N_PARAMS, TaskState, ViapointPolicy};
