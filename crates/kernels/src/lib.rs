#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod error;
pub mod isa;
mod matmul;

pub use error::{Error, Result};
pub use matmul::{MatRef, matmul, matmul_with};
