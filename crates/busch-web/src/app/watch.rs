//! The watch-and-predict experiment's trial, press and rating (watch-predict): the same
//! participants, keys, consent, showings and one-transaction stores as the Busch study, with
//! watch-predict's [`WatchSession`] as the state.
//!
//! A trial's view holds, per frame of the recorded rollout from its first shown frame, the pose of
//! every arm link (forward kinematics of the recorded joint angles and finger opening on the
//! server, the base at the scene's `robot_base`) and both cubes' recorded poses, at the study's
//! control period `dt`. The page plays it on the `requestAnimationFrame` clock, stops it at the
//! press and sends the press at once; a confidence rating (1–7) follows when the design asks.
//!
//! Order of a press: as the Busch study's (participant and key, consent, stored already → the
//! same press `duplicate` / another 409, current and shown 409, values 422), then watch-predict's
//! `answer` on a copy of the session → one transaction (trial row + new state).

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use watch_predict::{Answer, PlannedTrial, StimulusSet, TrialRecord, WatchSession};

use super::{App, Live, LiveSession, lock, now_ms};
use crate::api_error::{ApiError, ApiResult};
use crate::arm::ArmModel;
use crate::error::Result;
use crate::store::TrialRow;
use crate::{PressBody, trajectory_hash};

/// The watch-and-predict trial on a participant's page.
#[derive(Debug)]
pub(crate) struct Current {
    trial: usize,
    plan: PlannedTrial,
    view: Arc<String>,
    hash: String,
    served_ms: Option<i64>,
}

/// The answer to a watch-and-predict press.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct WatchPressReply {
    /// The stored record (choice, time, correct, score).
    pub record: TrialRecord,
    /// `true` if this press had been stored before (a resent press).
    pub duplicate: bool,
    /// Answered trials after this press.
    pub n_done: usize,
    /// Trials of the session.
    pub n_trials: usize,
    /// The session has ended (every trial answered, or screened out).
    pub finished: bool,
    /// Screened out by failed catch trials.
    pub screened_out: bool,
}

/// A confidence rating as the page sends it.
#[derive(Deserialize, Debug, Clone, Copy)]
#[serde(deny_unknown_fields)]
pub struct RatingBody {
    /// The answered trial rated.
    pub trial: usize,
    /// 1 (guessing) … 7 (certain).
    pub rating: u8,
}

/// The page's view of a watch-and-predict trial.
#[derive(Serialize)]
struct View<'a> {
    kind: &'static str,
    trial: usize,
    n_trials: usize,
    dt: f64,
    duration: f64,
    links: Vec<Vec<[f64; 7]>>,
    cubes: Vec<[[f64; 7]; 2]>,
    confidence: bool,
    fixation_ms: u64,
    hash: &'a str,
}

/// The scene of the watch-and-predict page: the arm's shapes, the table, the cubes, the keys.
pub(crate) fn scene_json(arm: &ArmModel, set: &StimulusSet) -> Result<String> {
    let sc = &set.scene;
    Ok(serde_json::json!({
        "link_names": arm.link_names(),
        "shapes": arm.shapes(),
        "table_height": sc.table_height,
        "table_size": sc.table_size,
        "robot_base": sc.robot_base,
        "cube_half_size": sc.cube_half_size,
        // cube 0 = red, 1 = green; J for red (on the right as the camera sees it), F for green.
        "colours": ["red", "green"],
        "keys": ["j", "f"],
    })
    .to_string())
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn watch_of(g: &Live) -> ApiResult<&WatchSession> {
    match &g.session {
        LiveSession::Watch(s) => Ok(s),
        LiveSession::Busch(_) => Err(ApiError::new(
            409,
            "a Busch participant has no watch-and-predict session",
        )),
    }
}

impl App {
    /// Builds the current trial's view into `g.watching` if it is not there.
    fn watch_prepare(&self, g: &mut Live) -> ApiResult<()> {
        let w = self.watch()?;
        let s = watch_of(g)?;
        if g.watching.is_some() || s.finished(&w.design) {
            return Ok(());
        }
        let Some((i, plan)) = s.next_trial() else {
            return Ok(());
        };
        let plan = plan.clone();
        let n_trials = s.n_trials();
        let st = w.set.get(&plan.stimulus).ok_or_else(|| {
            ApiError::new(
                500,
                format!("stimulus {} is not among the stimuli", plan.stimulus),
            )
        })?;
        let frames: Vec<usize> = (plan.start_frame..st.replay.len()).collect();
        let base = w.set.scene.robot_base;
        let mut links = Vec::with_capacity(frames.len());
        let mut cubes = Vec::with_capacity(frames.len());
        let mut qs = Vec::with_capacity(frames.len());
        for &f in &frames {
            let (Some(q), Some(finger), Some(c0), Some(c1)) = (
                st.replay.q(f),
                st.replay.finger(f),
                st.replay.cube(f, 0),
                st.replay.cube(f, 1),
            ) else {
                return Err(ApiError::new(
                    500,
                    format!("{}: frame {f} missing", plan.stimulus),
                ));
            };
            links.push(self.arm.link_poses_at(&q, finger, base));
            cubes.push([c0.map(round6), c1.map(round6)]);
            qs.push(q);
        }
        let times: Vec<f64> = (0..frames.len()).map(|k| k as f64 * st.dt).collect();
        let hash = trajectory_hash(&times, &qs);
        let view = View {
            kind: "watch",
            trial: i,
            n_trials,
            dt: st.dt,
            duration: times.last().copied().unwrap_or(0.0),
            links,
            cubes,
            confidence: w.design.confidence,
            fixation_ms: w.design.fixation_ms,
            hash: &hash,
        };
        let view = Arc::new(serde_json::to_string(&view).map_err(ApiError::internal)?);
        let last = lock(&self.store)?.last_showing(&g.row.id, i)?;
        g.watching = Some(Current {
            trial: i,
            plan,
            view,
            hash,
            served_ms: last,
        });
        Ok(())
    }

    /// The current watch-and-predict trial's view, recorded as one more showing (410 when the
    /// session has ended).
    pub(super) fn watch_trial(&self, g: &mut Live) -> ApiResult<Arc<String>> {
        self.watch_prepare(g)?;
        let id = g.row.id.clone();
        let Some(c) = g.watching.as_mut() else {
            return Err(ApiError::new(410, "the session is complete"));
        };
        let (t, ms) = (c.trial, now_ms());
        let first = c.served_ms.is_none();
        {
            let mut store = lock(&self.store)?;
            store.record_showing(&id, t, ms)?;
            if first {
                store.mark_shown(&id, t, ms)?;
            }
        }
        c.served_ms = Some(ms);
        let view = c.view.clone();
        if first {
            g.row.shown = Some((t, ms));
        }
        Ok(view)
    }

    /// A prediction for the current watch-and-predict trial.
    pub(super) fn watch_press(&self, g: &mut Live, body: &PressBody) -> ApiResult<WatchPressReply> {
        let w = self.watch()?;
        let id = g.row.id.clone();
        let s = watch_of(g)?;
        let (done, n_trials) = (s.n_done(), s.n_trials());
        if body.trial < done {
            let stored = lock(&self.store)?
                .trial(&id, body.trial)?
                .ok_or_else(|| ApiError::new(500, "a completed trial is missing its row"))?;
            if stored.pressed == body.pressed
                && stored.t_subject.to_bits() == body.t_subject.to_bits()
            {
                let record: TrialRecord =
                    serde_json::from_str(&stored.record_json).map_err(ApiError::internal)?;
                return Ok(WatchPressReply {
                    record,
                    duplicate: true,
                    n_done: done,
                    n_trials,
                    finished: s.finished(&w.design),
                    screened_out: s.screened_out(&w.design),
                });
            }
            return Err(ApiError::new(
                409,
                format!(
                    "trial {} is already stored with another press (cube {}, {} s)",
                    body.trial, stored.pressed, stored.t_subject
                ),
            ));
        }
        if s.finished(&w.design) {
            return Err(ApiError::new(410, "the session is complete"));
        }
        if body.trial != done {
            return Err(ApiError::new(
                409,
                format!("trial {} is not the current trial ({done})", body.trial),
            ));
        }
        self.watch_prepare(g)?;
        let Some(cur) = g.watching.as_ref() else {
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
        let source = body.checked(self.cfg.max_t_subject, "cube 0 (red) or 1 (green)")?;
        let mut next = watch_of(g)?.clone();
        let record = next
            .answer(
                &w.set,
                &Answer {
                    trial: body.trial,
                    choice: body.pressed,
                    t_press: body.t_subject,
                },
            )
            .map_err(|e| ApiError::new(422, e.to_string()))?;
        let row = TrialRow {
            participant: id.clone(),
            trial: body.trial,
            phase: if cur.plan.catch { "Catch" } else { "Test" }.into(),
            button: cur.plan.answer,
            label: cur.plan.stimulus.to_string(),
            theta_json: "[]".into(),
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
        let (finished, screened_out) = (next.finished(&w.design), next.screened_out(&w.design));
        let n_done = next.n_done();
        g.session = LiveSession::Watch(next);
        g.row.n_done += 1;
        g.watching = None;
        self.watch_prepare(g)?;
        Ok(WatchPressReply {
            record,
            duplicate: false,
            n_done,
            n_trials,
            finished,
            screened_out,
        })
    }

    /// A confidence rating for answered trial `body.trial` (stored once, with the new state, in
    /// one transaction; the same rating again is a `duplicate`, another one a 409).
    pub fn rate(
        &self,
        id: &str,
        key: Option<&str>,
        body: &RatingBody,
    ) -> ApiResult<serde_json::Value> {
        let live = self.live(id, key)?;
        let mut g = lock(&live)?;
        if !self.watch()?.design.confidence {
            return Err(ApiError::new(
                409,
                "this design asks for no confidence ratings",
            ));
        }
        if !(1..=7).contains(&body.rating) {
            return Err(ApiError::new(
                422,
                format!("field `rating`: {} is not in 1-7", body.rating),
            ));
        }
        let mut next = watch_of(&g)?.clone();
        let before = next.records.get(body.trial).and_then(|r| r.confidence);
        next.rate(body.trial, body.rating).map_err(|e| match e {
            watch_predict::Error::Answer {
                field: "rating", ..
            } if before.is_some() => ApiError::new(409, e.to_string()),
            e => ApiError::new(422, e.to_string()),
        })?;
        if before == Some(body.rating) {
            return Ok(
                serde_json::json!({"trial": body.trial, "rating": body.rating, "duplicate": true}),
            );
        }
        let state_json = serde_json::to_string(&next).map_err(ApiError::internal)?;
        let stored =
            lock(&self.store)?.store_rating(id, body.trial, body.rating, now_ms(), &state_json)?;
        if !stored {
            return Err(ApiError::new(
                409,
                format!("trial {} is already rated", body.trial),
            ));
        }
        g.session = LiveSession::Watch(next);
        Ok(serde_json::json!({"trial": body.trial, "rating": body.rating, "duplicate": false}))
    }

    /// What the watch-and-predict page needs to know: progress, consent text, length, the end.
    pub(super) fn watch_status(&self, g: &Live, s: &WatchSession) -> serde_json::Value {
        let Some(w) = self.watch.as_ref() else {
            return serde_json::json!({"kind": "watch", "error": "no watch-and-predict experiment"});
        };
        let finished = s.finished(&w.design);
        let screened_out = s.screened_out(&w.design);
        let mean_motion = w.set.stimuli.iter().map(|s| s.duration()).sum::<f64>()
            / w.set.stimuli.len().max(1) as f64;
        let redirect = if screened_out {
            w.design.screen_out_url.clone()
        } else if finished {
            w.design.completion_url.clone()
        } else {
            None
        };
        // The last answered trial's rating, if the design asks for one and it is missing (the
        // page was reloaded or closed while asking): the page asks for it first.
        let pending_rating = s
            .records
            .last()
            .filter(|r| w.design.confidence && r.confidence.is_none())
            .map(|r| r.trial);
        serde_json::json!({
            "kind": "watch",
            "pending_rating": pending_rating,
            "id": g.row.id,
            "experiment": g.row.experiment,
            "consent": g.row.consent_ms.is_some(),
            "n_done": s.n_done(),
            "n_trials": s.n_trials(),
            "done": finished,
            "screened_out": screened_out,
            "completion_code": if finished && !screened_out { w.design.completion_code.clone() } else { None },
            "redirect": redirect,
            "consent_text": w.design.consent_text,
            "minutes": w.design.estimated_minutes(mean_motion),
            "confidence": w.design.confidence,
            "fixation_ms": w.design.fixation_ms,
        })
    }
}
