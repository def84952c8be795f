#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod api_error;
mod app;
mod arm;
mod assets;
mod config;
mod error;
mod evaluator;
mod export;
mod server;
mod store;

pub use api_error::{ApiError, ApiResult};
pub use app::{App, CreateParticipant, PressBody, PressReply, Progress};
pub use arm::{ArmModel, Shape};
/// The stored session of a participant: busch-study's [`ExperimentSession`](busch_study::ExperimentSession).
#[deprecated(note = "use busch_study::ExperimentSession (one session type for both studies)")]
pub type SessionState = busch_study::ExperimentSession;
pub use app::trajectory_hash;
pub use config::{WebConfig, random_token};
pub use error::{Error, Result};
pub use evaluator::BrowserPress;
pub use export::{ExportRequest, SHOWINGS_FILE, export};
pub use server::{ServerHandle, router};
pub use store::{ParticipantRow, Showing, Store, TrialRow};
