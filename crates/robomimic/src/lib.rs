#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod dataset;
mod demo;
mod error;
mod matrix;
mod read;
mod write;

pub use dataset::Dataset;
pub use demo::{CUBE_POS_KEYS, Demo, EEF_POS_KEY, Eq8Episode, MAX_CUBES, cube_pos_key};
pub use error::{Error, Result};
pub use matrix::Matrix;
