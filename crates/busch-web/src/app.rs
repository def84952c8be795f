//! The experiment's logic, independent of HTTP: participants, their sessions, the current trial,
//! presses, the experimenter's views. Every method is synchronous (the server runs them on
//! blocking threads) and returns an [`ApiError`] with the HTTP status a bad request gets.
//!
//! Order of a press: parse → participant known (404) → key (403) → consent (409) → already
//! stored (same press: 200 `duplicate`, another: 409) → current trial and shown (409) → values
//! (422) → the study's `tell` on a copy of the session → one SQLite transaction (trial row +
//! new state) → the copy becomes the session → the next trial is executed and cached.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use busch_study::seeds::{BuschStream, Group, seed};
use busch_study::{
    Execution, LearningSession, ObserverParams, PlannedMotion, PolicyKind, PresentationSession,
    Robot, Session, TrialPlan, TrialRecord,
};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::arm::ArmModel;
use crate::config::WebConfig;
use crate::error::{Error, Result};
use crate::evaluator::BrowserPress;
use crate::store::{ParticipantRow, Store, TrialRow};

/// A request that cannot be served: the HTTP status and a message for the client.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("HTTP {status}: {message}")]
pub struct ApiError {
    /// HTTP status (4xx for the client's mistakes, 500 for the server's).
    pub status: u16,
    /// What is wrong.
    pub message: String,
}

impl ApiError {
    pub(crate) fn new(status: u16, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }
}

impl From<Error> for ApiError {
    fn from(e: Error) -> Self {
        Self::new(500, e.to_string())
    }
}

/// `Result` of an API call.
pub type ApiResult<T> = std::result::Result<T, ApiError>;

/// A trajectory type of Experiment D: a stored participant's optimised policy (or S).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PresentedPolicy {
    /// "DMP_1", "VP_1", ..., "S".
    pub label: String,
    /// Policy representation.
    pub kind: PolicyKind,
    /// θ per button (empty for S).
    pub theta: [Vec<f64>; 2],
}

/// A participant's session: the study's own step-able sessions.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub enum SessionState {
    /// Experiments A, B, C.
    Learning(Box<LearningSession>),
    /// Experiment D, with the trajectory types it presents.
    Presentation {
        /// The session.
        session: Box<PresentationSession>,
        /// Its trajectory types, by index.
        presented: Vec<PresentedPolicy>,
    },
}

impl SessionState {
    /// The next trial.
    pub fn next_trial(&mut self) -> Option<TrialPlan> {
        match self {
            Self::Learning(s) => s.next_trial(),
            Self::Presentation { session, .. } => session.next_trial(),
        }
    }

    /// Records the press of the current trial.
    pub fn tell(
        &mut self,
        exec: &Execution,
        press: &mut BrowserPress,
    ) -> busch_study::Result<TrialRecord> {
        match self {
            Self::Learning(s) => s.tell(exec, press).cloned(),
            Self::Presentation { session, .. } => session.tell(exec, press).cloned(),
        }
    }

    /// Executes `plan` with `robot`.
    pub fn execute(&self, plan: &TrialPlan, robot: &mut Robot) -> busch_study::Result<Execution> {
        match (&plan.motion, self) {
            (PlannedMotion::Presented { index }, Self::Presentation { presented, .. }) => {
                let p = presented.get(*index).ok_or(busch_study::Error::BadTrial {
                    index: plan.trial,
                    field: "motion",
                    reason: format!("trajectory type {index} of {}", presented.len()),
                })?;
                robot.execute(p.kind, plan.button, &p.theta[plan.button])
            }
            _ => robot.execute_plan(plan),
        }
    }

    /// Trials recorded.
    pub fn trials(&self) -> &[TrialRecord] {
        match self {
            Self::Learning(s) => s.trials(),
            Self::Presentation { session, .. } => session.trials(),
        }
    }

    /// Trials of the whole session.
    pub fn n_trials(&self) -> usize {
        match self {
            Self::Learning(s) => s.n_trials(),
            Self::Presentation { session, .. } => session.n_trials(),
        }
    }

    /// PI^BB updates per button (zeros for D).
    pub fn n_updates(&self) -> [usize; 2] {
        match self {
            Self::Learning(s) => s.n_updates(),
            Self::Presentation { .. } => [0, 0],
        }
    }

    /// The (partial) session in the study's format.
    pub fn to_session(&self) -> Session {
        match self {
            Self::Learning(s) => s.as_ref().clone().into_session(),
            Self::Presentation { session, .. } => session.as_ref().clone().into_session(),
        }
    }
}

/// The trial currently shown to a participant.
#[derive(Debug)]
struct Current {
    plan: TrialPlan,
    exec: Execution,
    view: Arc<String>,
    hash: String,
    served_ms: Option<i64>,
}

/// A participant in memory.
#[derive(Debug)]
struct Live {
    row: ParticipantRow,
    state: SessionState,
    current: Option<Current>,
}

/// Request to create a participant (experimenter).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct CreateParticipant {
    /// Participant id: 1–64 characters of `[A-Za-z0-9_-]`.
    pub id: String,
    /// "A", "B", "C" or "D".
    pub experiment: String,
    /// C: the completed A/B participant whose optimised policies are the starting point;
    /// D: comma-separated completed A/B participants whose optimised policies are presented.
    #[serde(default)]
    pub source: Option<String>,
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

/// What the experimenter sees of a participant.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct Progress {
    /// Id.
    pub id: String,
    /// Experiment.
    pub experiment: String,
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
}

fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

fn lock<T>(m: &Mutex<T>) -> ApiResult<MutexGuard<'_, T>> {
    m.lock()
        .map_err(|_| ApiError::new(500, "internal lock poisoned by an earlier failure"))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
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

fn valid_id(id: &str) -> bool {
    (1..=64).contains(&id.len())
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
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

/// The whole experiment.
#[derive(Debug)]
pub struct App {
    cfg: WebConfig,
    token: String,
    store: Mutex<Store>,
    robots: Vec<Mutex<Robot>>,
    arm: ArmModel,
    scene_json: String,
    participants: Mutex<HashMap<String, Arc<Mutex<Live>>>>,
    /// Held by [`App::create_participant`] from counting the experiment's participants (the
    /// seed index) to inserting the new one, so two creations at once cannot get one seed.
    creating: Mutex<()>,
}

impl App {
    /// Opens the database and builds the robots; `token` is the experimenter token.
    pub fn new(cfg: WebConfig, token: String) -> Result<Self> {
        cfg.validate()?;
        let store = Store::open(&cfg.db)?;
        let robots = (0..cfg.robot_workers)
            .map(|_| {
                Ok(Mutex::new(Robot::new(
                    cfg.study.policy.clone(),
                    cfg.study.world.build()?,
                )?))
            })
            .collect::<Result<Vec<_>>>()?;
        let arm = ArmModel::panda()?;
        let scene = cfg.study.world.build()?;
        let buttons = scene.buttons();
        let busch_study::WorldConfig::ButtonScene(sc) = &cfg.study.world;
        let scene_json = serde_json::json!({
            "link_names": arm.link_names(),
            "shapes": arm.shapes(),
            "buttons": buttons,
            "button_radius": sc.button_radius,
            "button_height": sc.button_height,
            "table_height": sc.table_height,
            "keys": ["j", "f"],
        })
        .to_string();
        Ok(Self {
            cfg,
            token,
            store: Mutex::new(store),
            robots,
            arm,
            scene_json,
            participants: Mutex::new(HashMap::new()),
            creating: Mutex::new(()),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &WebConfig {
        &self.cfg
    }

    /// The scene as JSON: link names and shapes, buttons, table, keys (0 = red: "j", 1 = yellow: "f").
    pub fn scene_json(&self) -> &str {
        &self.scene_json
    }

    /// `true` if `token` is the experimenter token (constant-time comparison).
    pub fn is_experimenter(&self, token: &str) -> bool {
        let (a, b) = (token.as_bytes(), self.token.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }

    /// The access key of participant `id`: SHA-256 of the experimenter token and the id.
    pub fn participant_key(&self, id: &str) -> String {
        let mut h = Sha256::new();
        h.update(self.token.as_bytes());
        h.update(b":participant:");
        h.update(id.as_bytes());
        hex(&h.finalize()[..16])
    }

    fn check_experimenter(&self, token: Option<&str>) -> ApiResult<()> {
        match token {
            Some(t) if self.is_experimenter(t) => Ok(()),
            Some(_) => Err(ApiError::new(403, "wrong experimenter token")),
            None => Err(ApiError::new(401, "experimenter token required")),
        }
    }

    fn completed_session(&self, id: &str) -> ApiResult<(ParticipantRow, Session)> {
        let row = lock(&self.store)?
            .participant(id)?
            .ok_or_else(|| ApiError::new(422, format!("source `{id}`: no such participant")))?;
        let state: SessionState = serde_json::from_str(&row.state_json).map_err(|e| {
            ApiError::from(Error::CorruptRow {
                participant: id.into(),
                reason: e.to_string(),
            })
        })?;
        if !(row.experiment == "A" || row.experiment == "B") || row.n_done < row.n_trials {
            return Err(ApiError::new(
                422,
                format!(
                    "source `{id}`: must be a completed A or B participant ({} {}/{})",
                    row.experiment, row.n_done, row.n_trials
                ),
            ));
        }
        Ok((row, state.to_session()))
    }

    /// Creates a participant (experimenter). Returns its id and access key.
    pub fn create_participant(
        &self,
        token: Option<&str>,
        req: &CreateParticipant,
    ) -> ApiResult<serde_json::Value> {
        self.check_experimenter(token)?;
        if !valid_id(&req.id) {
            return Err(ApiError::new(
                422,
                "field `id`: 1-64 characters of [A-Za-z0-9_-]",
            ));
        }
        let cfg = &self.cfg.study;
        let exp = req.experiment.as_str();
        // Count and insert under one lock: the seed index is the number of participants the
        // experiment had before this one (the store's lock alone is released in between).
        let _creating = lock(&self.creating)?;
        let index = lock(&self.store)?.count_experiment(exp)?;
        let observer = ObserverParams::default();
        let (state, source) = match exp {
            "A" | "B" => {
                if req.source.is_some() {
                    return Err(ApiError::new(422, "field `source`: only for C and D"));
                }
                let (kind, group) = if exp == "A" {
                    (PolicyKind::Dmp, Group::A)
                } else {
                    (PolicyKind::Viapoint, Group::B)
                };
                let theta0 = lock(&self.robots[0])?.theta0_pair(kind);
                let s = LearningSession::new(
                    kind,
                    &theta0,
                    observer,
                    &cfg.protocol,
                    seed(cfg.seed, BuschStream::Session, group, index),
                )
                .map_err(|e| ApiError::new(500, e.to_string()))?;
                (SessionState::Learning(Box::new(s)), None)
            }
            "C" => {
                let src = req
                    .source
                    .as_deref()
                    .ok_or_else(|| ApiError::new(422, "field `source`: C needs a source"))?;
                let (row, sess) = self.completed_session(src)?;
                let (kind, group) = if row.experiment == "A" {
                    (PolicyKind::Dmp, Group::CDmp)
                } else {
                    (PolicyKind::Viapoint, Group::CViapoint)
                };
                let theta0 = [sess.final_theta[0].clone(), sess.final_theta[1].clone()];
                let s = LearningSession::new(
                    kind,
                    &theta0,
                    observer,
                    &cfg.protocol,
                    seed(cfg.seed, BuschStream::Session, group, index),
                )
                .map_err(|e| ApiError::new(500, e.to_string()))?;
                (SessionState::Learning(Box::new(s)), Some(src.to_string()))
            }
            "D" => {
                let src = req
                    .source
                    .as_deref()
                    .ok_or_else(|| ApiError::new(422, "field `source`: D needs sources"))?;
                let mut presented = Vec::new();
                let mut counts = [0usize; 2];
                for id in src.split(',').filter(|s| !s.is_empty()).take(8) {
                    let (row, sess) = self.completed_session(id)?;
                    let (fam, kind, c) = if row.experiment == "A" {
                        ("DMP", PolicyKind::Dmp, 0)
                    } else {
                        ("VP", PolicyKind::Viapoint, 1)
                    };
                    counts[c] += 1;
                    presented.push(PresentedPolicy {
                        label: format!("{fam}_{}", counts[c]),
                        kind,
                        theta: [sess.final_theta[0].clone(), sess.final_theta[1].clone()],
                    });
                }
                presented.push(PresentedPolicy {
                    label: "S".into(),
                    kind: PolicyKind::Straight,
                    theta: [Vec::new(), Vec::new()],
                });
                let s = PresentationSession::new(
                    presented.iter().map(|p| p.label.clone()).collect(),
                    self.cfg.study.d_sequences,
                    observer,
                    seed(cfg.seed, BuschStream::Session, Group::D, index),
                )
                .map_err(|e| ApiError::new(422, e.to_string()))?;
                (
                    SessionState::Presentation {
                        session: Box::new(s),
                        presented,
                    },
                    Some(src.to_string()),
                )
            }
            other => {
                return Err(ApiError::new(
                    422,
                    format!("field `experiment`: `{other}` is not A, B, C or D"),
                ));
            }
        };
        let key = self.participant_key(&req.id);
        let row = ParticipantRow {
            id: req.id.clone(),
            key: key.clone(),
            experiment: exp.to_string(),
            seed: index,
            source,
            created_ms: now_ms(),
            consent_ms: None,
            n_done: 0,
            n_trials: state.n_trials(),
            state_json: serde_json::to_string(&state)
                .map_err(|e| ApiError::new(500, e.to_string()))?,
            shown: None,
        };
        if !lock(&self.store)?.insert_participant(&row)? {
            return Err(ApiError::new(
                409,
                format!("participant `{}` exists", req.id),
            ));
        }
        Ok(serde_json::json!({
            "id": req.id,
            "key": key,
            "experiment": exp,
            "n_trials": row.n_trials,
            "url": format!("/p/{}?key={}", req.id, key),
        }))
    }

    /// The participant `id` if `key` is its key.
    fn live(&self, id: &str, key: Option<&str>) -> ApiResult<Arc<Mutex<Live>>> {
        let cached = lock(&self.participants)?.get(id).cloned();
        let live = match cached {
            Some(l) => l,
            None => {
                let row = lock(&self.store)?
                    .participant(id)?
                    .ok_or_else(|| ApiError::new(404, format!("unknown participant `{id}`")))?;
                let state: SessionState = serde_json::from_str(&row.state_json).map_err(|e| {
                    ApiError::from(Error::CorruptRow {
                        participant: id.into(),
                        reason: e.to_string(),
                    })
                })?;
                if state.trials().len() != row.n_done {
                    return Err(Error::CorruptRow {
                        participant: id.into(),
                        reason: format!(
                            "state holds {} trials, n_done = {}",
                            state.trials().len(),
                            row.n_done
                        ),
                    }
                    .into());
                }
                let l = Arc::new(Mutex::new(Live {
                    row,
                    state,
                    current: None,
                }));
                lock(&self.participants)?
                    .entry(id.to_string())
                    .or_insert(l)
                    .clone()
            }
        };
        let ok = {
            let g = lock(&live)?;
            let (a, b) = (key.unwrap_or("").as_bytes(), g.row.key.as_bytes());
            a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
        };
        if !ok {
            return Err(ApiError::new(403, "wrong participant key"));
        }
        Ok(live)
    }

    /// Records consent.
    pub fn consent(&self, id: &str, key: Option<&str>) -> ApiResult<serde_json::Value> {
        let live = self.live(id, key)?;
        let mut g = lock(&live)?;
        if g.row.consent_ms.is_none() {
            let t = now_ms();
            lock(&self.store)?.consent(id, t)?;
            g.row.consent_ms = Some(t);
        }
        Ok(self.status_of(&g))
    }

    fn status_of(&self, g: &Live) -> serde_json::Value {
        serde_json::json!({
            "id": g.row.id,
            "experiment": g.row.experiment,
            "consent": g.row.consent_ms.is_some(),
            "n_done": g.state.trials().len(),
            "n_trials": g.state.n_trials(),
            "block_size": self.cfg.study.protocol.block_size,
            "n_updates": g.state.n_updates(),
            "done": g.state.trials().len() >= g.state.n_trials(),
            // A trial's motion with its final hold (s), for the page's length estimate.
            "motion_s": self.cfg.study.policy.duration + self.cfg.study.policy.hold,
        })
    }

    /// Where the participant stands (consent, trials done).
    pub fn status(&self, id: &str, key: Option<&str>) -> ApiResult<serde_json::Value> {
        let live = self.live(id, key)?;
        let g = lock(&live)?;
        Ok(self.status_of(&g))
    }

    fn robot_for(&self, id: &str) -> &Mutex<Robot> {
        let h = id
            .bytes()
            .fold(0usize, |a, b| a.wrapping_mul(31).wrapping_add(b as usize));
        &self.robots[h % self.robots.len()]
    }

    /// Executes the next trial into `g.current` if it is not there.
    fn prepare(&self, g: &mut Live) -> ApiResult<()> {
        if g.current.is_some() {
            return Ok(());
        }
        let Some(plan) = g.state.next_trial() else {
            return Ok(());
        };
        let exec = {
            let mut robot = lock(self.robot_for(&g.row.id))?;
            g.state
                .execute(&plan, &mut robot)
                .map_err(|e| ApiError::new(500, e.to_string()))?
        };
        let hash = trajectory_hash(&exec.times, &exec.q);
        let block = self.cfg.study.protocol.block_size;
        let n = g.state.n_trials();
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
        let view =
            Arc::new(serde_json::to_string(&view).map_err(|e| ApiError::new(500, e.to_string()))?);
        // Shown by an earlier run of the server (a restart between showing and pressing)?
        let served_ms = g
            .row
            .shown
            .and_then(|(t, ms)| (t == plan.trial).then_some(ms));
        g.current = Some(Current {
            plan,
            exec,
            view,
            hash,
            served_ms,
        });
        Ok(())
    }

    /// The current trial's view (JSON) for the page; 409 before consent, 410 when done.
    pub fn trial(&self, id: &str, key: Option<&str>) -> ApiResult<Arc<String>> {
        let live = self.live(id, key)?;
        let mut g = lock(&live)?;
        if g.row.consent_ms.is_none() {
            return Err(ApiError::new(409, "consent first"));
        }
        self.prepare(&mut g)?;
        let Some(c) = g.current.as_mut() else {
            return Err(ApiError::new(410, "the session is complete"));
        };
        if c.served_ms.is_none() {
            let (t, ms) = (c.plan.trial, now_ms());
            lock(&self.store)?.mark_shown(id, t, ms)?;
            c.served_ms = Some(ms);
            g.row.shown = Some((t, ms));
        }
        let Some(c) = g.current.as_ref() else {
            return Err(ApiError::new(500, "the current trial vanished"));
        };
        Ok(c.view.clone())
    }

    /// A press for trial `body.trial`.
    pub fn press(&self, id: &str, key: Option<&str>, body: &PressBody) -> ApiResult<PressReply> {
        let live = self.live(id, key)?;
        let mut g = lock(&live)?;
        if g.row.consent_ms.is_none() {
            return Err(ApiError::new(409, "consent first"));
        }
        let done = g.state.trials().len();
        let n_trials = g.state.n_trials();
        if body.trial < done {
            let stored = lock(&self.store)?
                .trial(id, body.trial)?
                .ok_or_else(|| ApiError::new(500, "a completed trial is missing its row"))?;
            if stored.pressed == body.pressed
                && stored.t_subject.to_bits() == body.t_subject.to_bits()
            {
                let record: TrialRecord = serde_json::from_str(&stored.record_json)
                    .map_err(|e| ApiError::new(500, e.to_string()))?;
                return Ok(PressReply {
                    record,
                    duplicate: true,
                    n_done: done,
                    n_trials,
                    n_updates: g.state.n_updates(),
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
        self.prepare(&mut g)?;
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
        if body.pressed > 1 {
            return Err(ApiError::new(
                422,
                format!(
                    "field `pressed`: {} is not 0 (red) or 1 (yellow)",
                    body.pressed
                ),
            ));
        }
        if !body.t_subject.is_finite() || body.t_subject < 0.0 {
            return Err(ApiError::new(
                422,
                format!(
                    "field `t_subject`: {} s: a press before motion onset or not a time",
                    body.t_subject
                ),
            ));
        }
        if body.t_subject > self.cfg.max_t_subject {
            return Err(ApiError::new(
                422,
                format!(
                    "field `t_subject`: {} s exceeds {} s",
                    body.t_subject, self.cfg.max_t_subject
                ),
            ));
        }
        if let Some(o) = body.onset_epoch_ms
            && !(o.is_finite() && o > 0.0 && o < 1e14)
        {
            return Err(ApiError::new(422, format!("field `onset_epoch_ms`: {o}")));
        }
        let source = body.source.clone().unwrap_or_else(|| "key".into());
        if source != "key" && source != "click" {
            return Err(ApiError::new(422, "field `source`: \"key\" or \"click\""));
        }
        let mut next = g.state.clone();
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
            theta_json: serde_json::to_string(&theta)
                .map_err(|e| ApiError::new(500, e.to_string()))?,
            traj_hash: cur.hash.clone(),
            served_ms,
            onset_epoch_ms: body.onset_epoch_ms,
            pressed: body.pressed,
            t_subject: body.t_subject,
            source,
            received_ms: now_ms(),
            record_json: serde_json::to_string(&record)
                .map_err(|e| ApiError::new(500, e.to_string()))?,
        };
        let state_json =
            serde_json::to_string(&next).map_err(|e| ApiError::new(500, e.to_string()))?;
        lock(&self.store)?.store_trial(&row, &state_json)?;
        g.state = next;
        g.row.n_done += 1;
        g.current = None;
        // The next trial is ready before the reply leaves.
        self.prepare(&mut g)?;
        Ok(PressReply {
            record,
            duplicate: false,
            n_done: g.state.trials().len(),
            n_trials,
            n_updates: g.state.n_updates(),
        })
    }

    /// Every participant's progress (experimenter).
    pub fn progress(&self, token: Option<&str>) -> ApiResult<Vec<Progress>> {
        self.check_experimenter(token)?;
        let rows = lock(&self.store)?.participants()?;
        let block = self.cfg.study.protocol.block_size;
        let hab = self.cfg.study.protocol.habituation_trials;
        rows.into_iter()
            .map(|row| {
                let state: SessionState = serde_json::from_str(&row.state_json).map_err(|e| {
                    ApiError::from(Error::CorruptRow {
                        participant: row.id.clone(),
                        reason: e.to_string(),
                    })
                })?;
                let trials = state.trials();
                let last_press_ms = lock(&self.store)?
                    .trials(&row.id)?
                    .last()
                    .map(|t| t.received_ms);
                let blocks: Vec<&[TrialRecord]> = trials.chunks(block).collect();
                let mean = |b: &[TrialRecord]| {
                    b.iter().map(|r| r.t_subject).sum::<f64>() / b.len().max(1) as f64
                };
                let reference = if row.experiment != "D" && trials.len() >= hab && hab >= block {
                    Some(mean(&trials[hab - block..hab]))
                } else {
                    None
                };
                Ok(Progress {
                    id: row.id.clone(),
                    experiment: row.experiment.clone(),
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
                })
            })
            .collect()
    }

    /// The sessions of every participant of `experiment` in the study's format.
    pub fn sessions(&self, experiment: &str) -> ApiResult<Vec<(String, Session)>> {
        let rows = lock(&self.store)?.participants()?;
        rows.into_iter()
            .filter(|r| r.experiment == experiment)
            .map(|row| {
                let state: SessionState = serde_json::from_str(&row.state_json).map_err(|e| {
                    ApiError::from(Error::CorruptRow {
                        participant: row.id.clone(),
                        reason: e.to_string(),
                    })
                })?;
                Ok((row.id, state.to_session()))
            })
            .collect()
    }

    /// The store (for tests and the export).
    pub fn with_store<T>(&self, f: impl FnOnce(&Store) -> Result<T>) -> ApiResult<T> {
        let s = lock(&self.store)?;
        Ok(f(&s)?)
    }
}
