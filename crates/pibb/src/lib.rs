#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod config;
pub mod covariance_decay;
pub mod eq6;
pub mod eq7;
pub mod error;
pub mod exploration;
pub mod history;
pub mod optimiser;

pub use config::PiBBConfig;
pub use covariance_decay::CovarianceDecay;
pub use eq6::cost_weights;
pub use eq7::reward_weighted_mean;
pub use error::{Error, Result};
/// The old name of [`Error`], kept for one release.
#[deprecated(note = "renamed to `Error`")]
pub type PiBBError = Error;
pub use history::UpdateRecord;
pub use optimiser::{MinimizeReport, PiBB};
