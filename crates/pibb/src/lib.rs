#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod config;
mod covariance_decay;
mod eq6;
mod eq7;
mod error;
mod exploration;
mod history;
mod matrix_serde;
mod optimiser;

pub use config::{MAX_SAMPLE_VALUES, PiBBConfig};
pub use covariance_decay::CovarianceDecay;
pub use eq6::cost_weights;
pub use eq7::reward_weighted_mean;
pub use error::{Error, Result};
/// The old name of [`Error`], kept for one release.
#[deprecated(note = "renamed to `Error`")]
pub type PiBBError = Error;
pub use history::UpdateRecord;
pub use optimiser::{MinimizeReport, PiBB};
