//! A participant's session: the planned trials, the answers so far and the confidence ratings.
//! It is plain data (serde): the server stores it whole with every answer, in one transaction.

use serde::{Deserialize, Serialize};

use crate::design::Design;
use crate::error::{Error, Result};
use crate::schedule::{PlannedTrial, schedule};
use crate::stimuli::{StimulusId, StimulusSet};

/// An answer as the page sends it.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Answer {
    /// The trial answered.
    pub trial: usize,
    /// The cube chosen (0 = red, 1 = green).
    pub choice: usize,
    /// Press time (s from the first frame of motion shown).
    pub t_press: f64,
}

/// An answered trial.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrialRecord {
    /// Trial index in the session.
    pub trial: usize,
    /// The rollout shown.
    pub stimulus: StimulusId,
    /// A catch trial.
    pub catch: bool,
    /// The first frame shown.
    pub start_frame: usize,
    /// The correct answer (the cube the robot lifted).
    pub answer: usize,
    /// The cube chosen.
    pub choice: usize,
    /// Press time (s from motion onset).
    pub t_press: f64,
    /// The shown motion's length T (s, from the first frame shown to the last).
    pub duration: f64,
    /// `choice == answer`.
    pub correct: bool,
    /// The trial's legibility score: `correct · max(0, 1 − t_press / T)`.
    pub score: f64,
    /// Confidence 1–7, when rated.
    #[serde(default)]
    pub confidence: Option<u8>,
}

/// The trial's legibility score: a correct prediction made at `t_press` of a motion of length
/// `duration` scores `1 − t_press / duration` (1 at onset, 0 at the end or later); a wrong one 0.
pub fn trial_score(correct: bool, t_press: f64, duration: f64) -> f64 {
    if !correct || duration <= 0.0 {
        return 0.0;
    }
    (1.0 - t_press / duration).clamp(0.0, 1.0)
}

/// A participant's session.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WatchSession {
    /// The design's hash ([`Design::hash`]) when the session was created.
    pub design_hash: String,
    /// The stimuli's fingerprint ([`StimulusSet::fingerprint`]) when the session was created.
    pub stimuli_hash: String,
    /// The participant's index (its seed of the order; the `p` of the rotation).
    pub participant: u64,
    /// Every planned trial.
    pub plan: Vec<PlannedTrial>,
    /// The answered trials, in order.
    pub records: Vec<TrialRecord>,
}

impl WatchSession {
    /// The session of the `participant`-th participant of the experiment.
    pub fn new(design: &Design, set: &StimulusSet, participant: u64) -> Result<Self> {
        Ok(Self {
            design_hash: design.hash(),
            stimuli_hash: set.fingerprint.clone(),
            participant,
            plan: schedule(design, set, participant)?,
            records: Vec::new(),
        })
    }

    /// Trials of the session.
    pub fn n_trials(&self) -> usize {
        self.plan.len()
    }

    /// Answered trials.
    pub fn n_done(&self) -> usize {
        self.records.len()
    }

    /// The next trial to show, with its index, `None` when every trial is answered.
    pub fn next_trial(&self) -> Option<(usize, &PlannedTrial)> {
        let i = self.records.len();
        self.plan.get(i).map(|p| (i, p))
    }

    /// Catch trials answered wrongly so far.
    pub fn failed_catches(&self) -> usize {
        self.records
            .iter()
            .filter(|r| r.catch && !r.correct)
            .count()
    }

    /// `true` if `design` screens this participant out (a screen-out URL is set and
    /// `screen_out_after` catch trials have failed).
    pub fn screened_out(&self, design: &Design) -> bool {
        design.screen_out_url.is_some() && self.failed_catches() >= design.screen_out_after
    }

    /// `true` when the session has ended: every trial answered, or screened out.
    pub fn finished(&self, design: &Design) -> bool {
        self.next_trial().is_none() || self.screened_out(design)
    }

    /// Records `a` for the current trial and returns the record.
    ///
    /// # Errors
    /// [`Error::Answer`]: another trial than the current one, a cube other than 0 or 1, a time
    /// that is negative or not finite, a stimulus the set does not hold.
    pub fn answer(&mut self, set: &StimulusSet, a: &Answer) -> Result<TrialRecord> {
        let Some((i, plan)) = self.next_trial() else {
            return Err(Error::Answer {
                field: "trial",
                reason: format!("{}: the session is complete", a.trial),
            });
        };
        if a.trial != i {
            return Err(Error::Answer {
                field: "trial",
                reason: format!("{} is not the current trial ({i})", a.trial),
            });
        }
        if a.choice > 1 {
            return Err(Error::Answer {
                field: "choice",
                reason: format!("{} is not cube 0 or 1", a.choice),
            });
        }
        if !(a.t_press.is_finite() && a.t_press >= 0.0) {
            return Err(Error::Answer {
                field: "t_press",
                reason: format!("{} s is not a time after motion onset", a.t_press),
            });
        }
        let s = set.get(&plan.stimulus).ok_or_else(|| Error::Answer {
            field: "trial",
            reason: format!("stimulus {} is not in the stimuli", plan.stimulus),
        })?;
        let duration = s.steps.saturating_sub(plan.start_frame) as f64 * s.dt;
        let correct = a.choice == plan.answer;
        let rec = TrialRecord {
            trial: i,
            stimulus: plan.stimulus.clone(),
            catch: plan.catch,
            start_frame: plan.start_frame,
            answer: plan.answer,
            choice: a.choice,
            t_press: a.t_press,
            duration,
            correct,
            score: trial_score(correct, a.t_press, duration),
            confidence: None,
        };
        self.records.push(rec.clone());
        Ok(rec)
    }

    /// Records confidence `rating` (1–7) for answered trial `trial` (once).
    ///
    /// # Errors
    /// [`Error::Answer`]: a trial not answered yet, a rating outside 1–7, a trial already rated
    /// with another rating (the same rating again is accepted: a resent request).
    pub fn rate(&mut self, trial: usize, rating: u8) -> Result<()> {
        if !(1..=7).contains(&rating) {
            return Err(Error::Answer {
                field: "rating",
                reason: format!("{rating} is not in 1-7"),
            });
        }
        let r = self.records.get_mut(trial).ok_or_else(|| Error::Answer {
            field: "trial",
            reason: format!("{trial} has not been answered"),
        })?;
        match r.confidence {
            Some(c) if c != rating => Err(Error::Answer {
                field: "rating",
                reason: format!("trial {trial} is already rated {c}"),
            }),
            _ => {
                r.confidence = Some(rating);
                Ok(())
            }
        }
    }
}
