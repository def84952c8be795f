//! The trial and the press: the current trial executed and cached for the page, and a press
//! recorded through the study's own `tell`.
//!
//! Order of a press: parse → participant known and key right (404 alike, so ids cannot be enumerated) → consent (409) → already
//! stored (same press: 200 `duplicate`, another: 409) → current trial and shown (409) → values
//! (422) → the study's `tell` on a copy of the session → one SQLite transaction (trial row +
//! new state) → the copy becomes the session → the next trial is executed and cached.

use std::sync::Arc;

use busch_study::{Execution, PlannedMotion, TrialPlan, TrialRecord};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{App, Live, LiveSession, hex, lock, now_ms};
use crate::api_error::{ApiError, ApiResult};
use crate::evaluator::BrowserPress;
use crate::store::TrialRow;

/// The trial currently shown to a participant.
#[derive(Debug)]
pub(super) struct Current {
    plan: TrialPlan,
    exec: Execution,
    view: Arc<String>,
    hash: String,
    /// When the last showing of this trial was served (the press is made in the last one).
    served_ms: Option<i64>,
}

/// The page's view of a trial (motion and what it needs to run it).
#[derive(Serialize)]
struct TrialView<'a> {
    trial: usize,
    n_trials: usize,
    block: usize,
    n_blocks: usize,
    dt: f64,
    times: Vec<f64>,
    links: Vec<Vec<[f64; 7]>>,
    t_robot: f64,
    robot_pressed: Option<usize>,
    hash: &'a str,
}

/// A press as the page sends it.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct PressBody {
    /// The trial the press is for.
    pub trial: usize,
    /// Button pressed: 0 = red, 1 = yellow.
    pub pressed: usize,
    /// T_subject (s from the first frame of motion, `performance.now()`).
    pub t_subject: f64,
    /// The page's wall clock at motion onset (ms since the Unix epoch).
    #[serde(default)]
    pub onset_epoch_ms: Option<f64>,
    /// "key" or "click".
    #[serde(default)]
    pub source: Option<String>,
}

impl PressBody {
    /// The values of a press checked (either experiment: `answers` names its two answers in the
    /// message): the answer 0 or 1, a press time after onset and at most `max_t_subject`, a
    /// plausible onset, the source "key" (the default) or "click", which it returns. 422 naming
    /// the field otherwise.
    pub(crate) fn checked(&self, max_t_subject: f64, answers: &str) -> ApiResult<String> {
        if self.pressed > 1 {
            return Err(ApiError::new(
                422,
                format!("field `pressed`: {} is not {answers}", self.pressed),
            ));
        }
        if !self.t_subject.is_finite() || self.t_subject < 0.0 {
            return Err(ApiError::new(
                422,
                format!(
                    "field `t_subject`: {} s: a press before motion onset or not a time",
                    self.t_subject
                ),
            ));
        }
        if self.t_subject > max_t_subject {
            return Err(ApiError::new(
                422,
                format!(
                    "field `t_subject`: {} s exceeds {max_t_subject} s",
                    self.t_subject
                ),
            ));
        }
        if let Some(o) = self.onset_epoch_ms
            && !(o.is_finite() && o > 0.0 && o < 1e14)
        {
            return Err(ApiError::new(422, format!("field `onset_epoch_ms`: {o}")));
        }
        let source = self.source.clone().unwrap_or_else(|| "key".into());
        if source != "key" && source != "click" {
            return Err(ApiError::new(422, "field `source`: \"key\" or \"click\""));
        }
        Ok(source)
    }
}

/// The answer to a press.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct PressReply {
    /// The stored trial record.
    pub record: TrialRecord,
    /// `true` if this press had been stored before (a resent press).
    pub duplicate: bool,
    /// Completed trials after this press.
    pub n_done: usize,
    /// Trials of the session.
    pub n_trials: usize,
    /// PI^BB updates per button after this press.
    pub n_updates: [usize; 2],
}

/// The reply to a press of either experiment (serialised as the experiment's own reply).
#[derive(Serialize, Debug, Clone, PartialEq)]
#[serde(untagged)]
pub enum AnyPressReply {
    /// A Busch participant's press.
    Busch(PressReply),
    /// A watch-and-predict participant's prediction.
    Watch(crate::app::watch::WatchPressReply),
}

/// SHA-256 of a joint trajectory (times and angles as f64 little endian).
pub fn trajectory_hash(times: &[f64], q: &[[f64; 7]]) -> String {
    let mut h = Sha256::new();
    for t in times {
        h.update(t.to_le_bytes());
    }
    for row in q {
        for v in row {
            h.update(v.to_le_bytes());
        }
    }
    hex(&h.finalize())
}

impl App {
    /// Executes the next trial into `g.current` if it is not there.
    fn prepare(&self, g: &mut Live) -> ApiResult<()> {
        if g.current.is_some() {
            return Ok(());
        }
        let Some(plan) = g.busch_mut()?.next_trial() else {
            return Ok(());
        };
        let exec = {
            let mut robot = lock(self.robot_for(&g.row.id))?;
            g.busch()?
                .execute(&plan, &mut robot)
                .map_err(ApiError::internal)?
        };
        let hash = trajectory_hash(&exec.times, &exec.q);
        let block = self.cfg.study.protocol.block_size;
        let n = g.busch()?.n_trials();
        let view = TrialView {
            trial: plan.trial,
            n_trials: n,
            block: plan.trial / block + 1,
            n_blocks: n.div_ceil(block),
            dt: self.cfg.study.policy.dt,
            times: exec.times.iter().map(|t| (t * 1e6).round() / 1e6).collect(),
            links: self.arm.frames(&exec.q),
            t_robot: exec.t_robot,
            robot_pressed: exec.robot_pressed,
            hash: &hash,
        };
        let view = Arc::new(serde_json::to_string(&view).map_err(ApiError::internal)?);
        // Shown by an earlier run of the server (a restart between showing and pressing)? The
        // last showing; a database from before showings were recorded has the first in its row.
        let last_showing = lock(&self.store)?.last_showing(&g.row.id, plan.trial)?;
        let served_ms = last_showing.or_else(|| {
            g.row
                .shown
                .and_then(|(t, ms)| (t == plan.trial).then_some(ms))
        });
        g.current = Some(Current {
            plan,
            exec,
            view,
            hash,
            served_ms,
        });
        Ok(())
    }

    /// The current trial's view (JSON) for the page, recorded as one more showing of it (a
    /// reload before the press shows the trial again); 409 before consent, 410 when done.
    pub fn trial(&self, id: &str, key: Option<&str>) -> ApiResult<Arc<String>> {
        let live = self.live(id, key)?;
        let mut g = lock(&live)?;
        if g.row.consent_ms.is_none() {
            return Err(ApiError::new(409, "consent first"));
        }
        if matches!(g.session, LiveSession::Watch(_)) {
            return self.watch_trial(&mut g);
        }
        self.prepare(&mut g)?;
        let Some(c) = g.current.as_mut() else {
            return Err(ApiError::new(410, "the session is complete"));
        };
        let (t, ms) = (c.plan.trial, now_ms());
        let first = c.served_ms.is_none();
        {
            let mut store = lock(&self.store)?;
            store.record_showing(id, t, ms)?;
            if first {
                store.mark_shown(id, t, ms)?;
            }
        }
        c.served_ms = Some(ms);
        if first {
            g.row.shown = Some((t, ms));
        }
        let Some(c) = g.current.as_ref() else {
            return Err(ApiError::new(500, "the current trial vanished"));
        };
        Ok(c.view.clone())
    }

    /// A press for trial `body.trial`.
    pub fn press(&self, id: &str, key: Option<&str>, body: &PressBody) -> ApiResult<PressReply> {
        match self.press_any(id, key, body)? {
            AnyPressReply::Busch(r) => Ok(r),
            AnyPressReply::Watch(_) => Err(ApiError::new(
                409,
                "a watch-and-predict participant: its press has another reply",
            )),
        }
    }

    /// A press of either experiment: the Busch study's (its [`PressReply`]) or a
    /// watch-and-predict prediction (its [`crate::WatchPressReply`]).
    pub fn press_any(
        &self,
        id: &str,
        key: Option<&str>,
        body: &PressBody,
    ) -> ApiResult<AnyPressReply> {
        let live = self.live(id, key)?;
        let mut g = lock(&live)?;
        if g.row.consent_ms.is_none() {
            return Err(ApiError::new(409, "consent first"));
        }
        if matches!(g.session, LiveSession::Watch(_)) {
            return self.watch_press(&mut g, body).map(AnyPressReply::Watch);
        }
        self.busch_press(&mut g, body).map(AnyPressReply::Busch)
    }

    fn busch_press(&self, g: &mut Live, body: &PressBody) -> ApiResult<PressReply> {
        let id = g.row.id.clone();
        let id = id.as_str();
        let done = g.busch()?.trials().len();
        let n_trials = g.busch()?.n_trials();
        if body.trial < done {
            let stored = lock(&self.store)?
                .trial(id, body.trial)?
                .ok_or_else(|| ApiError::new(500, "a completed trial is missing its row"))?;
            if stored.pressed == body.pressed
                && stored.t_subject.to_bits() == body.t_subject.to_bits()
            {
                let record: TrialRecord =
                    serde_json::from_str(&stored.record_json).map_err(ApiError::internal)?;
                return Ok(PressReply {
                    record,
                    duplicate: true,
                    n_done: done,
                    n_trials,
                    n_updates: g.busch()?.n_updates(),
                });
            }
            return Err(ApiError::new(
                409,
                format!(
                    "trial {} is already stored with another press (button {}, {} s)",
                    body.trial, stored.pressed, stored.t_subject
                ),
            ));
        }
        if body.trial != done {
            return Err(ApiError::new(
                409,
                format!("trial {} is not the current trial ({done})", body.trial),
            ));
        }
        // After a restart the current trial is executed again (deterministically); whether it
        // was shown comes from the database.
        self.prepare(g)?;
        let Some(cur) = g.current.as_ref() else {
            return Err(ApiError::new(
                409,
                format!("trial {done} has not been shown yet"),
            ));
        };
        let Some(served_ms) = cur.served_ms else {
            return Err(ApiError::new(
                409,
                format!("trial {done} has not been shown yet"),
            ));
        };
        let source = body.checked(self.cfg.max_t_subject, "0 (red) or 1 (yellow)")?;
        let mut next = g.busch()?.clone();
        let mut press = BrowserPress {
            trial: body.trial,
            pressed: body.pressed,
            t_subject: body.t_subject,
        };
        let record = next
            .tell(&cur.exec, &mut press)
            .map_err(|e| ApiError::new(422, e.to_string()))?;
        let theta = match &cur.plan.motion {
            PlannedMotion::Policy { theta, .. } => theta.clone(),
            PlannedMotion::Presented { .. } => Vec::new(),
        };
        let row = TrialRow {
            participant: id.to_string(),
            trial: body.trial,
            phase: format!("{:?}", cur.plan.phase),
            button: cur.plan.button,
            label: cur.plan.label.clone(),
            theta_json: serde_json::to_string(&theta).map_err(ApiError::internal)?,
            traj_hash: cur.hash.clone(),
            served_ms,
            onset_epoch_ms: body.onset_epoch_ms,
            pressed: body.pressed,
            t_subject: body.t_subject,
            source,
            received_ms: now_ms(),
            record_json: serde_json::to_string(&record).map_err(ApiError::internal)?,
        };
        let state_json = serde_json::to_string(&next).map_err(ApiError::internal)?;
        lock(&self.store)?.store_trial(&row, &state_json)?;
        g.session = LiveSession::Busch(next);
        g.row.n_done += 1;
        g.current = None;
        // The next trial is ready before the reply leaves.
        self.prepare(g)?;
        Ok(PressReply {
            record,
            duplicate: false,
            n_done: g.busch()?.trials().len(),
            n_trials,
            n_updates: g.busch()?.n_updates(),
        })
    }
}
