#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod config;
mod dmp;
mod error;
mod phase;
mod rbfn;
mod rollout;
mod training;
mod trajectory;

pub use config::{DmpConfig, Integrator};
pub use dmp::Dmp;
pub use error::{Error, Result};
pub use phase::{phase, phase_at_tau};
pub use rbfn::Rbfn;
pub use rollout::{MAX_SAMPLES, RolloutPlan};
pub use training::gradient;
pub use trajectory::Trajectory;
