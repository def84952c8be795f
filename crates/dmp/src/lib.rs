#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod config;
pub mod dmp;
pub mod error;
pub mod phase;
pub mod rbfn;
pub mod rollout;
pub mod training;
pub mod trajectory;

pub use config::{DmpConfig, Integrator};
pub use dmp::Dmp;
pub use error::{Error, Result};
pub use rbfn::Rbfn;
pub use rollout::RolloutPlan;
pub use trajectory::Trajectory;
