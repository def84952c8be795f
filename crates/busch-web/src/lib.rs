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
mod tls;

pub use api_error::{ApiError, ApiResult};
pub use app::trajectory_hash;
pub use app::{
    AnyPressReply, App, CreateParticipant, JoinQuery, PressBody, PressReply, Progress, RatingBody,
    WatchPressReply,
};
pub use arm::{ArmModel, Shape};
pub use config::{OnlineConfig, TlsConfig, WatchConfig, WebConfig, random_token};
pub use error::{Error, Result};
pub use evaluator::BrowserPress;
pub use export::{ExportRequest, SHOWINGS_FILE, WATCH_EXPORT_DIR, export};
pub use server::{ServerHandle, router};
pub use store::{ExternalIds, Kind, ParticipantRow, Showing, Store, TrialRow};
