//! The experiment's logic, independent of HTTP: [`App`] holds the configuration, the store, the
//! robots and the participants in memory. Every method is synchronous (the server runs them on
//! blocking threads) and returns an [`ApiError`] with the HTTP status a bad request gets.
//!
//! By concept:
//! * `participants` — creating a participant (its session from busch-study's one experiment
//!   setup, [`busch_study::ExperimentSession::new`]), loading one with its key, consent, status;
//! * `trial` — the current trial and the press ([`PressBody`], [`PressReply`]);
//! * `progress` — the experimenter's views ([`Progress`], the sessions of an experiment);
//! * `watch` — the watch-and-predict experiment's trial, press and rating (watch-predict's
//!   `WatchSession` in the same participants, store, keys and showings as the Busch study);
//! * `join` — recruitment links (Prolific's or a generic `pid`): one participant per external id,
//!   a limit on the sessions a client address creates.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use busch_study::{ExperimentSession, Robot};
use sha2::{Digest, Sha256};
use watch_predict::{Design, StimulusSet, WatchSession};

use crate::arm::ArmModel;
use crate::config::WebConfig;
use crate::error::Result;
use crate::store::{ParticipantRow, Store};

mod join;
mod participants;
mod progress;
mod trial;
pub(crate) mod watch;

use crate::api_error::{ApiError, ApiResult};
pub use join::JoinQuery;
pub use participants::CreateParticipant;
pub use progress::Progress;
pub use trial::{AnyPressReply, PressBody, PressReply, trajectory_hash};
pub use watch::{RatingBody, WatchPressReply};

/// A participant's session, of either experiment.
#[derive(Debug)]
enum LiveSession {
    Busch(ExperimentSession),
    Watch(WatchSession),
}

/// A participant in memory: the stored row, the session, the trial on the page.
#[derive(Debug)]
struct Live {
    row: ParticipantRow,
    session: LiveSession,
    /// The Busch trial on the page.
    current: Option<trial::Current>,
    /// The watch-and-predict trial on the page.
    watching: Option<watch::Current>,
}

impl Live {
    fn busch_mut(&mut self) -> ApiResult<&mut ExperimentSession> {
        match &mut self.session {
            LiveSession::Busch(s) => Ok(s),
            LiveSession::Watch(_) => Err(ApiError::new(
                409,
                "a watch-and-predict participant has no Busch session",
            )),
        }
    }

    fn busch(&self) -> ApiResult<&ExperimentSession> {
        match &self.session {
            LiveSession::Busch(s) => Ok(s),
            LiveSession::Watch(_) => Err(ApiError::new(
                409,
                "a watch-and-predict participant has no Busch session",
            )),
        }
    }
}

/// The watch-and-predict experiment the server runs: its stimuli and design.
#[derive(Debug)]
struct Watch {
    set: StimulusSet,
    design: Design,
    scene_json: String,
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

/// `a == b` in time independent of where they differ.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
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
    watch: Option<Watch>,
    joins: Mutex<join::Limiter>,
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
        let watch = match &cfg.watch {
            None => None,
            Some(w) => {
                let set = StimulusSet::load(&w.stimuli)?;
                // Every participant's schedule must exist: check the first now, not at a
                // participant's arrival.
                watch_predict::schedule(&w.design, &set, 0)?;
                let scene_json = watch::scene_json(&arm, &set)?;
                Some(Watch {
                    set,
                    design: w.design.clone(),
                    scene_json,
                })
            }
        };
        let joins = Mutex::new(join::Limiter::new(cfg.online.max_sessions_per_client));
        Ok(Self {
            cfg,
            token,
            store: Mutex::new(store),
            robots,
            arm,
            scene_json,
            watch,
            joins,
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

    /// The watch-and-predict scene as JSON (arm shapes, table, cubes, keys), `None` when the
    /// server runs no watch-and-predict experiment.
    pub fn watch_scene_json(&self) -> Option<&str> {
        self.watch.as_ref().map(|w| w.scene_json.as_str())
    }

    /// The watch-and-predict stimuli (409 when the server runs none).
    pub(crate) fn watch_stimuli(&self) -> ApiResult<&StimulusSet> {
        Ok(&self.watch()?.set)
    }

    /// The watch-and-predict design (409 when the server runs none).
    pub(crate) fn watch_design(&self) -> ApiResult<&Design> {
        Ok(&self.watch()?.design)
    }

    /// The watch-and-predict analysis rules (409 when the server runs none).
    pub(crate) fn watch_analysis(&self) -> ApiResult<watch_predict::AnalysisConfig> {
        self.watch()?;
        Ok(self
            .cfg
            .watch
            .as_ref()
            .map(|w| w.analysis.clone())
            .unwrap_or_default())
    }

    fn watch(&self) -> ApiResult<&Watch> {
        self.watch.as_ref().ok_or_else(|| {
            ApiError::new(
                409,
                "this server runs no watch-and-predict experiment (config `watch`)",
            )
        })
    }

    /// `true` if `token` is the experimenter token (constant-time comparison).
    pub fn is_experimenter(&self, token: &str) -> bool {
        constant_time_eq(token.as_bytes(), self.token.as_bytes())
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

    /// The robot that executes `id`'s trials.
    fn robot_for(&self, id: &str) -> &Mutex<Robot> {
        let h = id
            .bytes()
            .fold(0usize, |a, b| a.wrapping_mul(31).wrapping_add(b as usize));
        &self.robots[h % self.robots.len()]
    }

    /// The store (for tests and the export).
    pub fn with_store<T>(&self, f: impl FnOnce(&Store) -> Result<T>) -> ApiResult<T> {
        let s = lock(&self.store)?;
        Ok(f(&s)?)
    }
}
