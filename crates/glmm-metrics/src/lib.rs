#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod completion;
mod eq8;
mod error;
mod goal_posterior;
pub mod stats;

pub use completion::trajectory_completion;
pub use eq8::{
    Eq8Normaliser, Eq8Summary, NormaliserMode, Rollout, distance_legibility, start_term,
    summarise_rollouts,
};
pub use error::{Error, Result};
/// The old name of [`Error`], kept for one release.
#[deprecated(note = "renamed to `Error`")]
pub type MetricsError = Error;
pub use eq8::distance;
pub use goal_posterior::{
    GoalPosterior, GoalPosteriorConfig, OptimalPathModel, PosteriorCurves, Weighting,
};
pub use stats::{
    BoxStats, HistogramBin, MeanStd, PMethod, TestResult, box_stats, histogram, histogram_in,
    holm_adjust, mann_whitney_u, mean_std, pearson, welch_t_test, wilcoxon_signed_rank,
};
