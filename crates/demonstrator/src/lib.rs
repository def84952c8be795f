#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod config;
mod drive;
mod error;
mod figures;
mod generate;
mod plan;
mod report;

pub use config::{ApproachMode, DemonstratorConfig, SpeedProfile};
pub use drive::{Attempt, demonstrate};
pub use error::{Error, Result};
pub use figures::{mode_colour, plot_demo_paths, plot_fig2};
pub use generate::{
    DemoStream, FailedAttempt, MakeDemosReport, balanced_targets, env_args, make_demos,
    make_demos_report, to_dataset,
};
pub use plan::DemoPlan;
pub use report::{DemoReport, ModeStats, eq8_scores, start_terms, top_fraction};
