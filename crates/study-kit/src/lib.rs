#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod error;
pub mod fs;
pub mod golden;
pub mod pool;
#[cfg(feature = "progress")]
pub mod progress;
mod provenance;
pub mod seeds;

pub use error::{Error, Result};
pub use provenance::Provenance;
pub use provenance::{COMPARED_FIELDS, FILE_NAME as PROVENANCE_FILE, cpu_model};
