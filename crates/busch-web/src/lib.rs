#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod api_error;
pub mod app;
pub mod arm;
pub mod assets;
pub mod config;
mod error;
pub mod evaluator;
pub mod export;
pub mod server;
pub mod store;

pub use api_error::{ApiError, ApiResult};
pub use app::{App, CreateParticipant, PressBody, PressReply, Progress};
pub use arm::ArmModel;
/// The stored session of a participant: busch-study's [`ExperimentSession`](busch_study::ExperimentSession).
#[deprecated(note = "use busch_study::ExperimentSession (one session type for both studies)")]
pub type SessionState = busch_study::ExperimentSession;
pub use config::{WebConfig, random_token};
pub use error::{Error, Result};
pub use evaluator::BrowserPress;
pub use server::{ServerHandle, router};
pub use store::Store;
