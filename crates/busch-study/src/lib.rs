#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod analysis;
pub mod calibration;
mod config;
mod cost;
mod drift_diffusion_observer;
mod error;
mod experiment;
pub mod figures;
mod learning_only_observer;
mod observer;
mod observer_model;
mod output;
mod paper_claims;
mod policies;
mod population;
mod protocol;
mod runner;
mod scene;
mod seeds;
mod study;
mod summary;

pub use analysis::{
    BlockMeans, FamilyStats, KeyBlock, SessionSeries, Test, analyse_learning, analyse_presentation,
    compare_learning, key_block_indices, session_series,
};
pub use analysis::{LearningAnalysis, PresentationAnalysis};
pub use config::{StudyConfig, WorldConfig};
pub use cost::{CostConfig, TrialCost};
pub use drift_diffusion_observer::{DRIFT_GAIN, heading_strength};
pub use drift_diffusion_observer::{DriftDiffusionObserver, DriftDiffusionParams};
pub use error::{Error, Result};
pub use experiment::{Experiment, ExperimentSession, PresentedPolicy, SourceSession};
pub use learning_only_observer::LEARNING_ONLY_SIGMA;
pub use learning_only_observer::{LearningOnlyObserver, LearningOnlyParams};
pub use observer::{Evaluator, ObserverParams, PathMemory, Response, SimulatedObserver, Trial};
pub use observer_model::{ObserverModel, new_observer};
pub use output::write_outputs;
pub use paper_claims::CLAIMS;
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
pub use protocol::{Presented, button_order, learning_session, presentation_session};
pub use runner::WorldFactory;
pub use scene::PRESS_DEPTH;
pub use scene::{ButtonWorld, Played};
pub use seeds::seed;
pub use seeds::{BuschStream, Group};
pub use study::{run_study, run_study_with, summarise_sessions};
pub use summary::{
    LabelledPath, PresentationSummary, StudySessions, StudySummary, TransferSummary,
};
