#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod busch;
pub mod demonstrator;
pub mod error;
pub mod glmm_study;
pub mod robomimic_dataset;

pub use error::{Error, Result};
