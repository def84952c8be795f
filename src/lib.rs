//! legible studies

pub mod error;
pub mod robomimic_dataset;

pub use error::{Error, Result};
