//! The analysis of the answers: [`analyse`] turns the participants' records into a
//! [`WatchSummary`] (the export's `summary.json`; [`WatchSummary::tables`] prints it),
//! [`write_outputs`] writes it with its tables and figures.
//!
#![doc = include_str!("preregistration.md")]

mod agreement;
mod comparisons;
mod config;
mod figures;
mod output;
mod scores;
mod tables;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::stimuli::StimulusSet;

pub use agreement::{Metric, MetricAgreement};
pub use comparisons::{
    Comparison, Measure, PermutationResult, SkippedComparison, label_permutation_test,
};
pub use config::AnalysisConfig;
pub use figures::{FRACTION_CORRECT_FIGURE, HUMAN_VS_METRICS_FIGURE};
pub use output::{ANALYSIS_SUMMARY_FILE, TABLES_FILE, write_outputs};
pub use scores::{
    AlgorithmScore, Counts, Exclusion, ExclusionReason, ParticipantCounts, ParticipantScore,
    ParticipantTrials, RolloutScore,
};

/// The analysis of a watch-and-predict experiment: the export's `summary.json`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct WatchSummary {
    /// The configuration it was computed with.
    pub config: AnalysisConfig,
    /// Stimuli in the set (shown or not).
    pub stimuli: usize,
    /// What went into the analysis.
    pub counts: Counts,
    /// The participants left out, with their failed catch trials.
    pub excluded: Vec<Exclusion>,
    /// The normalised times τ of every fraction-correct curve.
    pub time_grid: Vec<f64>,
    /// Each analysed participant's summary of each algorithm they saw.
    pub participants: Vec<ParticipantScore>,
    /// Every rollout shown in a test trial, in the stimuli's order.
    pub rollouts: Vec<RolloutScore>,
    /// Every algorithm shown in a test trial, in the stimuli's order.
    pub algorithms: Vec<AlgorithmScore>,
    /// The comparisons made, each on both measures, Holm-adjusted together.
    pub comparisons: Vec<Comparison>,
    /// The configured comparisons not made, with the reason.
    pub skipped_comparisons: Vec<SkippedComparison>,
    /// Spearman's ρ of the human score with each of the study's metrics.
    pub agreement: Vec<MetricAgreement>,
}

/// Analyses the answers of `participants` to the stimuli `set` by the pre-registered rules below.
///
#[doc = include_str!("preregistration.md")]
///
/// # Errors
/// [`Error::AnalysisConfig`] naming a bad field of `cfg`; [`Error::Analysis`]: a record the
/// session could not have written, a repeated participant id, nobody left to analyse, an algorithm
/// seen by only one analysed participant; a non-finite value in the result.
///
/// ```no_run
/// use std::path::Path;
/// use watch_predict::{AnalysisConfig, Design, ParticipantTrials, StimulusSet};
/// use watch_predict::{analyse, dragan_posterior_observer, simulate_session, write_outputs};
///
/// let set = StimulusSet::load(Path::new("out/glmm_two_blocks"))?;
/// let design = Design::default();
/// let observer = dragan_posterior_observer(140.0, 0.05);
/// let participants = (0..12)
///     .map(|p| {
///         let s = simulate_session(&design, &set, p, &observer)?;
///         Ok(ParticipantTrials { participant: format!("sim{p:02}"), records: s.records })
///     })
///     .collect::<watch_predict::Result<Vec<_>>>()?;
/// let summary = analyse(&participants, &set, &AnalysisConfig::default())?;
/// print!("{}", summary.tables());
/// write_outputs(Path::new("out/watch"), &summary, true)?;
/// # Ok::<(), watch_predict::Error>(())
/// ```
pub fn analyse(
    participants: &[ParticipantTrials],
    set: &StimulusSet,
    cfg: &AnalysisConfig,
) -> Result<WatchSummary> {
    cfg.validate()?;
    let cleaned = scores::clean(participants, set, cfg)?;
    let grid = cfg.time_grid();
    let per_participant = scores::participant_scores(&cleaned.analysed, &set.algorithms);
    let rollouts = scores::rollout_scores(&cleaned.analysed, set, &grid);
    let algorithms = scores::algorithm_scores(
        &cleaned.analysed,
        &per_participant,
        &rollouts,
        &set.algorithms,
        &grid,
        cfg.level,
    )?;
    let (comparisons, skipped_comparisons) =
        comparisons::compare(&per_participant, &rollouts, cfg)?;
    let agreement = agreement::agreement(&rollouts, cfg)?;
    let summary = WatchSummary {
        config: cfg.clone(),
        stimuli: set.stimuli.len(),
        counts: cleaned.counts,
        excluded: cleaned.excluded,
        time_grid: grid,
        participants: per_participant,
        rollouts,
        algorithms,
        comparisons,
        skipped_comparisons,
        agreement,
    };
    summary.check_finite()?;
    Ok(summary)
}

impl WatchSummary {
    /// Every number of the summary with its name, so that a NaN is caught before it becomes a
    /// `null` in the JSON.
    pub(crate) fn check_finite(&self) -> Result<()> {
        let mut values: Vec<(String, f64)> = vec![("config.level".into(), self.config.level)];
        let ci = |v: &mut Vec<(String, f64)>, name: String, c: &legible_stats::MeanCi| {
            for (f, x) in [
                ("mean", c.mean),
                ("std", c.std),
                ("half_width", c.half_width),
                ("low", c.low),
                ("high", c.high),
                ("level", c.level),
            ] {
                v.push((format!("{name}.{f}"), x));
            }
        };
        for (i, &t) in self.time_grid.iter().enumerate() {
            values.push((format!("time_grid[{i}]"), t));
        }
        for p in &self.participants {
            let name = format!("participants[{}/{}]", p.participant, p.algorithm);
            values.push((format!("{name}.human_score"), p.human_score));
            values.push((format!("{name}.accuracy"), p.accuracy));
            values.extend(
                p.time_to_correct
                    .map(|t| (format!("{name}.time_to_correct"), t)),
            );
        }
        for r in &self.rollouts {
            let name = format!("rollouts[{}]", r.id);
            values.push((format!("{name}.human_score"), r.human_score));
            values.push((format!("{name}.accuracy"), r.accuracy));
            values.extend(
                r.time_to_correct
                    .map(|t| (format!("{name}.time_to_correct"), t)),
            );
            values.push((format!("{name}.eq8"), r.eq8));
            values.push((format!("{name}.posterior"), r.posterior));
            for (i, &f) in r.fraction_correct_by_time.iter().enumerate() {
                values.push((format!("{name}.fraction_correct_by_time[{i}]"), f));
            }
        }
        for a in &self.algorithms {
            let name = format!("algorithms[{}]", a.algorithm);
            ci(&mut values, format!("{name}.human_score"), &a.human_score);
            ci(&mut values, format!("{name}.accuracy"), &a.accuracy);
            if let Some(t) = &a.time_to_correct {
                ci(&mut values, format!("{name}.time_to_correct"), t);
            }
            for (i, &f) in a.fraction_correct_by_time.iter().enumerate() {
                values.push((format!("{name}.fraction_correct_by_time[{i}]"), f));
            }
        }
        for c in &self.comparisons {
            let name = format!("comparisons[{} - {}, {}]", c.a, c.b, c.measure.label());
            ci(&mut values, format!("{name}.difference"), &c.difference);
            for (i, &d) in c.differences.iter().enumerate() {
                values.push((format!("{name}.differences[{i}]"), d));
            }
            for (f, x) in [
                ("p_participant", c.p_participant),
                ("rollout_difference", c.rollout_difference),
                ("p_rollout", c.p_rollout),
                ("p", c.p),
                ("p_holm", c.p_holm),
            ] {
                values.push((format!("{name}.{f}"), x));
            }
        }
        for a in &self.agreement {
            if let Some(s) = &a.spearman {
                let name = format!("agreement[{}].spearman", a.metric.label());
                for (f, x) in [
                    ("estimate", s.estimate),
                    ("lo", s.lo),
                    ("hi", s.hi),
                    ("level", s.level),
                ] {
                    values.push((format!("{name}.{f}"), x));
                }
            }
        }
        match values.into_iter().find(|(_, x)| !x.is_finite()) {
            Some((name, x)) => Err(Error::Analysis(format!("{name} = {x} is not finite"))),
            None => Ok(()),
        }
    }
}
