#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod error;
pub mod fs;
pub mod pool;
#[cfg(feature = "progress")]
pub mod progress;
pub mod provenance;
pub mod seeds;

pub use error::{Error, Result};
pub use provenance::Provenance;
