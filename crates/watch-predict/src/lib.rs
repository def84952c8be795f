#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod analysis;
mod design;
mod error;
mod observers;
mod power;
mod schedule;
mod session;
mod stimuli;

pub use analysis::{
    ANALYSIS_SUMMARY_FILE, AlgorithmScore, AnalysisConfig, Comparison, Counts, Exclusion,
    ExclusionReason, FRACTION_CORRECT_FIGURE, HUMAN_VS_METRICS_FIGURE, Measure, Metric,
    MetricAgreement, ParticipantCounts, ParticipantScore, ParticipantTrials, PermutationResult,
    RolloutScore, SkippedComparison, TABLES_FILE, WatchSummary, analyse, label_permutation_test,
    write_outputs,
};
pub use design::{DEFAULT_CONSENT, Design};
pub use error::{Error, Result};
pub use observers::{
    dragan_posterior_observer, observer_answer, simulate_participants, simulate_session,
};
pub use power::{EFFECTS, POWERS, PowerAssumptions, power_table};
pub use schedule::{PlannedTrial, schedule};
pub use session::{Answer, TrialRecord, WatchSession, trial_score};
pub use stimuli::{ROLLOUTS_FILE, SUMMARY_FILE, SceneGeometry, Stimulus, StimulusId, StimulusSet};
