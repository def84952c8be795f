//! From the participants' records to scores: the records checked, the inattentive participants
//! excluded, and the human score, accuracy, time to a correct press and fraction correct by time
//! per participant and algorithm, per rollout and per algorithm.

use std::collections::HashMap;

use legible_stats::{MeanCi, mean_ci};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::session::{TrialRecord, trial_score};
use crate::stimuli::{Stimulus, StimulusId, StimulusSet};

use super::config::AnalysisConfig;

/// How far a record's stored score may lie from [`trial_score`] of its own press.
const SCORE_TOLERANCE: f64 = 1e-12;

/// One participant's answered trials (test and catch), as a session or the server's export
/// stores them.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ParticipantTrials {
    /// The participant's id (unique within an analysis).
    pub participant: String,
    /// The answered trials, in session order.
    pub records: Vec<TrialRecord>,
}

/// Why a participant is not analysed.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ExclusionReason {
    /// At least [`AnalysisConfig::exclude_after_failed_catches`] wrong catch trials.
    FailedCatches,
    /// Attentive, but no test trial answered (nothing to analyse).
    NoTestTrials,
}

/// A participant left out of the analysis, with the reason.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Exclusion {
    /// The participant.
    pub participant: String,
    /// Catch trials answered wrongly.
    pub failed_catches: usize,
    /// Catch trials answered.
    pub catch_trials: usize,
    /// Why.
    pub reason: ExclusionReason,
}

/// One participant's trials, counted.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ParticipantCounts {
    /// The participant.
    pub participant: String,
    /// Test trials answered.
    pub test_trials: usize,
    /// Catch trials answered.
    pub catch_trials: usize,
    /// Catch trials answered wrongly.
    pub failed_catches: usize,
    /// Why the participant is excluded (`None`: analysed).
    pub excluded: Option<ExclusionReason>,
}

/// What went into the analysis.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Counts {
    /// Participants given.
    pub participants: usize,
    /// Participants analysed.
    pub analysed: usize,
    /// Participants excluded ([`super::WatchSummary::excluded`] lists them).
    pub excluded: usize,
    /// Test trials of the analysed participants (every later number rests on these).
    pub test_trials: usize,
    /// Catch trials of the analysed participants.
    pub catch_trials: usize,
    /// Wrong catch trials of the analysed participants.
    pub failed_catches: usize,
    /// Every participant given, in id order.
    pub per_participant: Vec<ParticipantCounts>,
}

/// One analysed participant's test trials of one algorithm, summarised.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ParticipantScore {
    /// The participant.
    pub participant: String,
    /// The algorithm.
    pub algorithm: String,
    /// Test trials of the algorithm.
    pub trials: usize,
    /// Mean trial score (`correct · (1 − τ)`).
    pub human_score: f64,
    /// Fraction of the trials answered correctly.
    pub accuracy: f64,
    /// Mean normalised press time τ of the correct trials (`None`: none correct).
    pub time_to_correct: Option<f64>,
}

/// One rollout, over the analysed participants' test trials that showed it.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct RolloutScore {
    /// The rollout (its `algorithm` is the algorithm that made it).
    pub id: StimulusId,
    /// The cube it lifted (the correct answer).
    pub lifted: usize,
    /// Test trials that showed it.
    pub views: usize,
    /// Mean trial score over those trials.
    pub human_score: f64,
    /// Fraction of those trials answered correctly.
    pub accuracy: f64,
    /// Mean normalised press time τ of the correct ones (`None`: none correct).
    pub time_to_correct: Option<f64>,
    /// For each point τ of [`super::WatchSummary::time_grid`]: the share of its trials answered
    /// correctly by then (correct and pressed at a normalised time ≤ τ).
    pub fraction_correct_by_time: Vec<f64>,
    /// The study's normalised Eq. 8 score of the rollout.
    pub eq8: f64,
    /// The study's Dragan posterior legibility of the rollout.
    pub posterior: f64,
}

/// One algorithm, over the analysed participants who saw it.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct AlgorithmScore {
    /// The algorithm.
    pub algorithm: String,
    /// Analysed participants who saw it.
    pub participants: usize,
    /// Test trials of it.
    pub trials: usize,
    /// Its rollouts that were shown.
    pub rollouts: usize,
    /// Mean over participants of each one's mean trial score, with its t interval.
    pub human_score: MeanCi,
    /// Mean over participants of each one's accuracy, with its t interval.
    pub accuracy: MeanCi,
    /// Mean over participants of each one's mean τ of a correct press, with its t interval, over
    /// the participants with a correct press (`None`: fewer than two of them).
    pub time_to_correct: Option<MeanCi>,
    /// The fraction correct by normalised time, pooled over its trials (the curve's last point
    /// is the pooled accuracy).
    pub fraction_correct_by_time: Vec<f64>,
}

/// A checked test trial.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Trial<'a> {
    pub(crate) stimulus: usize,
    pub(crate) algorithm: &'a str,
    pub(crate) correct: bool,
    pub(crate) score: f64,
    /// Normalised press time, `min(t_press / T, 1)`.
    pub(crate) tau: f64,
}

/// An analysed participant's test trials.
#[derive(Debug)]
pub(crate) struct Analysed<'a> {
    pub(crate) participant: &'a str,
    pub(crate) trials: Vec<Trial<'a>>,
}

/// The checked records: counts, exclusions and the analysed participants in id order.
#[derive(Debug)]
pub(crate) struct Cleaned<'a> {
    pub(crate) counts: Counts,
    pub(crate) excluded: Vec<Exclusion>,
    pub(crate) analysed: Vec<Analysed<'a>>,
}

fn bad_record(p: &str, r: &TrialRecord, what: String) -> Error {
    Error::Analysis(format!("participant {p:?}, trial {}: {what}", r.trial))
}

/// Checks one record against the stimuli and against itself (a record the session could not have
/// written is an error, never silently scored).
fn check_record<'s>(
    p: &str,
    r: &TrialRecord,
    set: &'s StimulusSet,
    index: &HashMap<&StimulusId, usize>,
) -> Result<(usize, &'s Stimulus)> {
    let &k = index.get(&r.stimulus).ok_or_else(|| {
        bad_record(
            p,
            r,
            format!("stimulus {} is not in the stimuli", r.stimulus),
        )
    })?;
    let s = &set.stimuli[k];
    if r.answer != s.lifted {
        return Err(bad_record(
            p,
            r,
            format!(
                "answer {} but {} lifted cube {}",
                r.answer, r.stimulus, s.lifted
            ),
        ));
    }
    if r.choice > 1 {
        return Err(bad_record(
            p,
            r,
            format!("choice {} is not cube 0 or 1", r.choice),
        ));
    }
    if !(r.t_press.is_finite() && r.t_press >= 0.0) {
        return Err(bad_record(
            p,
            r,
            format!("t_press {} is not a time", r.t_press),
        ));
    }
    if !(r.duration.is_finite() && r.duration > 0.0) {
        return Err(bad_record(
            p,
            r,
            format!("duration {} is not a motion's length", r.duration),
        ));
    }
    if r.correct != (r.choice == r.answer) {
        return Err(bad_record(
            p,
            r,
            format!(
                "correct = {} but choice {} and answer {}",
                r.correct, r.choice, r.answer
            ),
        ));
    }
    let want = trial_score(r.correct, r.t_press, r.duration);
    if !(r.score.is_finite() && (r.score - want).abs() <= SCORE_TOLERANCE) {
        return Err(bad_record(
            p,
            r,
            format!("score {} but its press scores {want}", r.score),
        ));
    }
    Ok((k, s))
}

/// Checks every record, counts, and applies the exclusion rule.
///
/// # Errors
/// [`Error::Analysis`]: an empty or repeated participant id, a record of a stimulus the set does
/// not hold or that contradicts itself or the stimulus.
pub(crate) fn clean<'a>(
    participants: &'a [ParticipantTrials],
    set: &'a StimulusSet,
    cfg: &AnalysisConfig,
) -> Result<Cleaned<'a>> {
    let index: HashMap<&StimulusId, usize> = set
        .stimuli
        .iter()
        .enumerate()
        .map(|(k, s)| (&s.id, k))
        .collect();
    let mut order: Vec<&ParticipantTrials> = participants.iter().collect();
    order.sort_by(|a, b| a.participant.cmp(&b.participant));
    for w in order.windows(2) {
        if w[0].participant == w[1].participant {
            return Err(Error::Analysis(format!(
                "participant {:?} is given twice",
                w[0].participant
            )));
        }
    }
    let mut per_participant = Vec::with_capacity(order.len());
    let mut excluded = Vec::new();
    let mut analysed = Vec::new();
    let (mut test_trials, mut catch_trials, mut failed_catches) = (0, 0, 0);
    for pt in order {
        let p = pt.participant.as_str();
        if p.trim().is_empty() {
            return Err(Error::Analysis("a participant id is empty".into()));
        }
        let mut trials = Vec::new();
        let (mut n_catch, mut n_failed) = (0, 0);
        for r in &pt.records {
            let (k, s) = check_record(p, r, set, &index)?;
            if r.catch {
                n_catch += 1;
                n_failed += usize::from(!r.correct);
            } else {
                trials.push(Trial {
                    stimulus: k,
                    algorithm: &s.id.algorithm,
                    correct: r.correct,
                    score: r.score,
                    tau: (r.t_press / r.duration).min(1.0),
                });
            }
        }
        let reason = if n_failed >= cfg.exclude_after_failed_catches {
            Some(ExclusionReason::FailedCatches)
        } else if trials.is_empty() {
            Some(ExclusionReason::NoTestTrials)
        } else {
            None
        };
        per_participant.push(ParticipantCounts {
            participant: p.to_string(),
            test_trials: trials.len(),
            catch_trials: n_catch,
            failed_catches: n_failed,
            excluded: reason,
        });
        match reason {
            Some(reason) => excluded.push(Exclusion {
                participant: p.to_string(),
                failed_catches: n_failed,
                catch_trials: n_catch,
                reason,
            }),
            None => {
                test_trials += trials.len();
                catch_trials += n_catch;
                failed_catches += n_failed;
                analysed.push(Analysed {
                    participant: p,
                    trials,
                });
            }
        }
    }
    if analysed.is_empty() {
        return Err(Error::Analysis(format!(
            "no participant to analyse ({} given, {} excluded)",
            participants.len(),
            excluded.len()
        )));
    }
    Ok(Cleaned {
        counts: Counts {
            participants: participants.len(),
            analysed: analysed.len(),
            excluded: excluded.len(),
            test_trials,
            catch_trials,
            failed_catches,
            per_participant,
        },
        excluded,
        analysed,
    })
}

fn mean(x: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = x.len();
    x.sum::<f64>() / n as f64
}

/// Mean score, accuracy and mean τ of the correct trials of the non-empty `trials`.
fn summarise(trials: &[&Trial<'_>]) -> (f64, f64, Option<f64>) {
    let score = mean(trials.iter().map(|t| t.score));
    let accuracy = mean(trials.iter().map(|t| f64::from(u8::from(t.correct))));
    let taus: Vec<f64> = trials.iter().filter(|t| t.correct).map(|t| t.tau).collect();
    let time = (!taus.is_empty()).then(|| mean(taus.into_iter()));
    (score, accuracy, time)
}

/// For each τ of `grid`, the share of `trials` that are correct with a normalised press time
/// `≤ τ`.
pub(crate) fn fraction_correct_by_time(trials: &[&Trial<'_>], grid: &[f64]) -> Vec<f64> {
    let n = trials.len() as f64;
    grid.iter()
        .map(|&g| trials.iter().filter(|t| t.correct && t.tau <= g).count() as f64 / n)
        .collect()
}

/// Each analysed participant's summary of each algorithm they saw: participants in id order,
/// algorithms in the stimuli's order.
pub(crate) fn participant_scores(
    analysed: &[Analysed<'_>],
    algorithms: &[String],
) -> Vec<ParticipantScore> {
    let mut out = Vec::new();
    for a in analysed {
        for alg in algorithms {
            let ts: Vec<&Trial<'_>> = a.trials.iter().filter(|t| t.algorithm == alg).collect();
            if ts.is_empty() {
                continue;
            }
            let (human_score, accuracy, time_to_correct) = summarise(&ts);
            out.push(ParticipantScore {
                participant: a.participant.to_string(),
                algorithm: alg.clone(),
                trials: ts.len(),
                human_score,
                accuracy,
                time_to_correct,
            });
        }
    }
    out
}

/// Every rollout shown in a test trial, in the stimuli's order.
pub(crate) fn rollout_scores(
    analysed: &[Analysed<'_>],
    set: &StimulusSet,
    grid: &[f64],
) -> Vec<RolloutScore> {
    let mut by: Vec<Vec<&Trial<'_>>> = vec![Vec::new(); set.stimuli.len()];
    for t in analysed.iter().flat_map(|a| &a.trials) {
        by[t.stimulus].push(t);
    }
    set.stimuli
        .iter()
        .zip(&by)
        .filter(|(_, ts)| !ts.is_empty())
        .map(|(s, ts)| {
            let (human_score, accuracy, time_to_correct) = summarise(ts);
            RolloutScore {
                id: s.id.clone(),
                lifted: s.lifted,
                views: ts.len(),
                human_score,
                accuracy,
                time_to_correct,
                fraction_correct_by_time: fraction_correct_by_time(ts, grid),
                eq8: s.eq8,
                posterior: s.posterior,
            }
        })
        .collect()
}

fn ci(what: &str, alg: &str, x: &[f64], level: f64) -> Result<MeanCi> {
    mean_ci(x, level).map_err(|e| {
        Error::Analysis(format!(
            "{alg}: the {what} interval over participants: {e} ({} participants saw it; an \
             interval needs two)",
            x.len()
        ))
    })
}

/// Every algorithm shown in a test trial, in the stimuli's order.
///
/// # Errors
/// [`Error::Analysis`]: an algorithm seen by only one analysed participant (no interval over
/// participants).
pub(crate) fn algorithm_scores(
    analysed: &[Analysed<'_>],
    per_participant: &[ParticipantScore],
    rollouts: &[RolloutScore],
    algorithms: &[String],
    grid: &[f64],
    level: f64,
) -> Result<Vec<AlgorithmScore>> {
    let mut out = Vec::new();
    for alg in algorithms {
        let ps: Vec<&ParticipantScore> = per_participant
            .iter()
            .filter(|p| &p.algorithm == alg)
            .collect();
        if ps.is_empty() {
            continue;
        }
        let trials: Vec<&Trial<'_>> = analysed
            .iter()
            .flat_map(|a| &a.trials)
            .filter(|t| t.algorithm == alg)
            .collect();
        let scores: Vec<f64> = ps.iter().map(|p| p.human_score).collect();
        let acc: Vec<f64> = ps.iter().map(|p| p.accuracy).collect();
        let times: Vec<f64> = ps.iter().filter_map(|p| p.time_to_correct).collect();
        out.push(AlgorithmScore {
            algorithm: alg.clone(),
            participants: ps.len(),
            trials: trials.len(),
            rollouts: rollouts.iter().filter(|r| &r.id.algorithm == alg).count(),
            human_score: ci("human score", alg, &scores, level)?,
            accuracy: ci("accuracy", alg, &acc, level)?,
            time_to_correct: if times.len() >= 2 {
                Some(ci("time to correct", alg, &times, level)?)
            } else {
                None
            },
            fraction_correct_by_time: fraction_correct_by_time(&trials, grid),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(correct: bool, tau: f64) -> Trial<'static> {
        Trial {
            stimulus: 0,
            algorithm: "A",
            correct,
            score: if correct { 1.0 - tau } else { 0.0 },
            tau,
        }
    }

    #[test]
    fn fraction_correct_counts_correct_presses_up_to_each_time() {
        let ts = [
            trial(true, 0.2),
            trial(false, 0.1),
            trial(true, 0.5),
            trial(true, 1.0),
        ];
        let refs: Vec<&Trial<'_>> = ts.iter().collect();
        let f = fraction_correct_by_time(&refs, &[0.0, 0.2, 0.4, 0.5, 0.99, 1.0]);
        assert_eq!(f, [0.0, 0.25, 0.25, 0.5, 0.5, 0.75]);
        let (score, acc, time) = summarise(&refs);
        assert!((score - (0.8 + 0.5) / 4.0).abs() < 1e-15);
        assert_eq!(acc, 0.75);
        assert!((time.unwrap() - 1.7 / 3.0).abs() < 1e-15);
        // the score is accuracy times one minus the mean time of a correct press
        assert!((score - acc * (1.0 - time.unwrap())).abs() < 1e-15);
        let wrong = [trial(false, 0.3)];
        let refs: Vec<&Trial<'_>> = wrong.iter().collect();
        assert_eq!(summarise(&refs), (0.0, 0.0, None));
    }
}
