//! legible studies

pub mod busch;
pub mod error;
pub mod robomimic_dataset;

pub use error::{Error, Result};
