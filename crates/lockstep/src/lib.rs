#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

mod error;
mod pool;

pub use error::{Error, Result};
pub use pool::{DEFAULT_SPIN, MAX_SPIN, MAX_THREADS, Pool};
