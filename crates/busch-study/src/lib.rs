#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod analysis;
pub mod cost;
mod error;
pub mod figures;
pub mod observer;
pub mod policies;
pub mod population;
pub mod protocol;
pub mod scene;
pub mod study;

pub use analysis::{LearningAnalysis, PresentationAnalysis};
pub use cost::{CostConfig, TrialCost};
pub use error::{Error, Result};
pub use observer::{Evaluator, ObserverParams, Response, SimulatedObserver, Trial};
pub use policies::{Execution, PolicyConfig, PolicyKind, Robot};
pub use population::{PopulationConfig, Range};
pub use protocol::{Phase, ProtocolConfig, Session, TrialRecord};
pub use scene::{ButtonWorld, Played};
pub use study::{Experiment, StudyConfig, StudySummary, WorldConfig, run_study, run_study_with};

/// A configuration error of the Busch study naming the field.
pub(crate) fn config_error(
    field: &'static str,
    value: impl std::fmt::Display,
    reason: &'static str,
) -> crate::Error {
    crate::Error::InvalidConfig {
        field,
        reason: format!("{value}: {reason}"),
    }
}

/// A malformed trial handed to an observer.
pub(crate) fn trial_error(
    index: usize,
    field: &'static str,
    value: String,
    reason: &'static str,
) -> crate::Error {
    crate::Error::BadTrial {
        index,
        field,
        reason: format!("{value}: {reason}"),
    }
}
