//! The experimenter's views: every participant's progress, and the sessions of an experiment in
//! the study's format (the export's input).

use busch_study::{Experiment, Session, TrialRecord};
use serde::Serialize;

use super::{App, lock};
use crate::api_error::ApiResult;
use crate::store::Kind;

/// What the experimenter sees of a participant.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct Progress {
    /// Id.
    pub id: String,
    /// Experiment ("A" … "D", "W").
    pub experiment: Kind,
    /// Consent given.
    pub consent: bool,
    /// Completed trials.
    pub n_done: usize,
    /// Trials of the session.
    pub n_trials: usize,
    /// PI^BB updates per button.
    pub n_updates: [usize; 2],
    /// Mean T_subject per block of 8, in % of the last habituation block (empty before it).
    pub normalised_t_subject: Vec<f64>,
    /// Error rate per block (%).
    pub error_percent: Vec<f64>,
    /// Completion (the study's measure, %), per block.
    pub completion_percent: Vec<f64>,
    /// Last stored press (ms since the Unix epoch).
    pub last_press_ms: Option<i64>,
    /// Watch and predict: catch trials answered wrongly.
    pub failed_catches: Option<usize>,
    /// The recruitment platform the participant came from ("prolific", "generic").
    pub platform: Option<String>,
}

impl App {
    /// Every participant's progress (experimenter).
    pub fn progress(&self, token: Option<&str>) -> ApiResult<Vec<Progress>> {
        self.check_experimenter(token)?;
        let rows = lock(&self.store)?.participants()?;
        let block = self.cfg.study.protocol.block_size;
        let hab = self.cfg.study.protocol.habituation_trials;
        rows.into_iter()
            .map(|row| {
                let last_press_ms = lock(&self.store)?
                    .trials(&row.id)?
                    .last()
                    .map(|t| t.received_ms);
                let platform = row.external.as_ref().map(|x| x.platform.clone());
                if row.experiment == Kind::Watch {
                    let s = row.watch_state()?;
                    return Ok(Progress {
                        id: row.id.clone(),
                        experiment: row.experiment,
                        consent: row.consent_ms.is_some(),
                        n_done: s.n_done(),
                        n_trials: s.n_trials(),
                        n_updates: [0, 0],
                        normalised_t_subject: Vec::new(),
                        error_percent: Vec::new(),
                        completion_percent: Vec::new(),
                        last_press_ms,
                        failed_catches: Some(s.failed_catches()),
                        platform,
                    });
                }
                let state = row.state()?;
                let trials = state.trials();
                let blocks: Vec<&[TrialRecord]> = trials.chunks(block).collect();
                let mean = |b: &[TrialRecord]| {
                    b.iter().map(|r| r.t_subject).sum::<f64>() / b.len().max(1) as f64
                };
                let reference =
                    if row.experiment != Experiment::D && trials.len() >= hab && hab >= block {
                        Some(mean(&trials[hab - block..hab]))
                    } else {
                        None
                    };
                Ok(Progress {
                    id: row.id.clone(),
                    experiment: row.experiment,
                    consent: row.consent_ms.is_some(),
                    n_done: trials.len(),
                    n_trials: state.n_trials(),
                    n_updates: state.n_updates(),
                    normalised_t_subject: match reference {
                        Some(r) if r > 0.0 => blocks.iter().map(|b| 100.0 * mean(b) / r).collect(),
                        _ => Vec::new(),
                    },
                    error_percent: blocks
                        .iter()
                        .map(|b| {
                            100.0 * b.iter().filter(|r| r.error).count() as f64 / b.len() as f64
                        })
                        .collect(),
                    completion_percent: blocks
                        .iter()
                        .map(|b| {
                            b.iter()
                                .map(|r| 100.0 * (1.0 - (r.t_robot - r.t_subject) / r.t_robot))
                                .sum::<f64>()
                                / b.len() as f64
                        })
                        .collect(),
                    last_press_ms,
                    failed_catches: None,
                    platform,
                })
            })
            .collect()
    }

    /// The sessions of every participant of `experiment` in the study's format.
    pub fn sessions(&self, experiment: Experiment) -> ApiResult<Vec<(String, Session)>> {
        let rows = lock(&self.store)?.participants()?;
        rows.into_iter()
            .filter(|r| r.experiment == experiment)
            .map(|row| Ok((row.id.clone(), row.state()?.to_session())))
            .collect()
    }
}
