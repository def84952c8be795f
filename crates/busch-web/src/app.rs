//! The experiment's logic, independent of HTTP: [`App`] holds the configuration, the store, the
//! robots and the participants in memory. Every method is synchronous (the server runs them on
//! blocking threads) and returns an [`ApiError`] with the HTTP status a bad request gets.
//!
//! By concept:
//! * `participants` — creating a participant (its session from busch-study's one experiment
//!   setup, [`busch_study::ExperimentSession::new`]), loading one with its key, consent, status;
//! * `trial` — the current trial and the press ([`PressBody`], [`PressReply`]);
//! * `progress` — the experimenter's views ([`Progress`], the sessions of an experiment).

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use busch_study::{ExperimentSession, Robot};
use sha2::{Digest, Sha256};

use crate::arm::ArmModel;
use crate::config::WebConfig;
use crate::error::Result;
use crate::store::{ParticipantRow, Store};

mod participants;
mod progress;
mod trial;

use crate::api_error::{ApiError, ApiResult};
pub use participants::CreateParticipant;
pub use progress::Progress;
pub use trial::{PressBody, PressReply, trajectory_hash};

/// A participant in memory: the stored row, the session, the trial on the page.
#[derive(Debug)]
struct Live {
    row: ParticipantRow,
    state: ExperimentSession,
    current: Option<trial::Current>,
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
