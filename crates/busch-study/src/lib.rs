#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod analysis;
pub mod calibration;
pub mod config;
pub mod cost;
pub mod drift_diffusion_observer;
mod error;
mod experiment;
pub mod figures;
pub mod learning_only_observer;
pub mod observer;
pub mod observer_model;
mod output;
pub mod paper_claims;
pub mod policies;
pub mod population;
pub mod protocol;
mod runner;
pub mod scene;
pub mod seeds;
pub mod study;
pub mod summary;

pub use analysis::{LearningAnalysis, PresentationAnalysis};
pub use config::{StudyConfig, WorldConfig};
pub use cost::{CostConfig, TrialCost};
pub use drift_diffusion_observer::{DriftDiffusionObserver, DriftDiffusionParams};
pub use error::{Error, Result};
pub use experiment::{Experiment, ExperimentSession, PresentedPolicy, SourceSession};
pub use learning_only_observer::{LearningOnlyObserver, LearningOnlyParams};
pub use observer::{Evaluator, ObserverParams, Response, SimulatedObserver, Trial};
pub use observer_model::{ObserverModel, new_observer};
pub use output::write_outputs;
pub use paper_claims::{ClaimFigure, ClaimRun, claim_figures, robustness_table};
pub use policies::{
    ButtonPolicy, DmpPolicy, Execution, JointPlan, PolicyConfig, PolicyKind, Robot, StraightLine,
    ViapointPolicy,
};
pub use population::{DriftDiffusionRanges, PopulationConfig, PopulationModel, Range};
pub use protocol::{
    LearningSession, Phase, PlannedMotion, PresentationSession, ProtocolConfig, Session, TrialPlan,
    TrialRecord,
};
pub use runner::WorldFactory;
pub use scene::{ButtonWorld, Played};
pub use seeds::{BuschStream, Group};
pub use study::{run_study, run_study_with, summarise_sessions};
pub use summary::{
    LabelledPath, PresentationSummary, StudySessions, StudySummary, TransferSummary,
};
