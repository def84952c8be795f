//! The SQLite store (rusqlite, WAL mode): participants with their whole session state (PI^BB
//! included), and one row per completed trial, both written in one transaction per press.
//!
//! ```text
//! participants(id PK, key, experiment, seed, source, created_ms, consent_ms, n_done, n_trials, state_json,
//!              shown_trial, shown_ms, platform, external_id, study_id, session_id,
//!              UNIQUE(platform, external_id))
//! trials(participant, trial, PK(participant, trial), phase, button, label, theta_json, traj_hash,
//!        served_ms, onset_epoch_ms, pressed, t_subject, source, received_ms, record_json)
//! showings(participant, trial, showing, PK(participant, trial, showing), served_ms)
//! ratings(participant, trial, PK(participant, trial), rating, received_ms)
//! ```
//!
//! `experiment` is "A" … "D" for the Busch study and "W" for watch-and-predict ([`Kind`]); the
//! state is that experiment's session (busch-study's `ExperimentSession`, watch-predict's
//! `WatchSession`). A participant who came through a recruitment link carries the platform's ids
//! (`platform`, `external_id`, `study_id`, `session_id`); one participant per platform and external
//! id. A database from before these columns is migrated on open (the columns are added, empty).
//!
//! A trial is shown once per time the page fetches it: a reload or a closed lid before the press
//! shows it again, and every showing is a row of `showings` (a replay is data). The trial row's
//! `served_ms` is the showing the press was made in, the last one before the press was stored.

use std::path::{Path, PathBuf};

use busch_study::{Experiment, ExperimentSession};
use rusqlite::types::Type;
use rusqlite::{Connection, OptionalExtension, params};
use watch_predict::WatchSession;

use crate::error::{Error, Result};

/// Which experiment a participant takes: one of the Busch study's A–D, or watch-and-predict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Kind {
    /// Busch et al.'s experiment A, B, C or D.
    Busch(Experiment),
    /// Watch and predict (the GLMM study's rollouts judged by people; `watch-predict`).
    Watch,
}

impl Kind {
    /// "A" … "D", or "W".
    pub fn name(self) -> &'static str {
        match self {
            Kind::Busch(e) => e.name(),
            Kind::Watch => "W",
        }
    }

    /// The kind called `name` ("A" … "D", "W").
    pub fn from_name(name: &str) -> Option<Self> {
        if name == "W" {
            return Some(Kind::Watch);
        }
        Experiment::from_name(name).map(Kind::Busch)
    }

    /// The Busch experiment, `None` for watch-and-predict.
    pub fn busch(self) -> Option<Experiment> {
        match self {
            Kind::Busch(e) => Some(e),
            Kind::Watch => None,
        }
    }
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl From<Kind> for String {
    fn from(k: Kind) -> String {
        k.name().to_string()
    }
}

impl TryFrom<String> for Kind {
    type Error = Error;
    fn try_from(s: String) -> Result<Self> {
        Kind::from_name(&s).ok_or(Error::UnknownExperiment { found: s })
    }
}

impl From<Experiment> for Kind {
    fn from(e: Experiment) -> Self {
        Kind::Busch(e)
    }
}

impl PartialEq<Experiment> for Kind {
    fn eq(&self, other: &Experiment) -> bool {
        *self == Kind::Busch(*other)
    }
}

/// The ids a recruitment platform gave a participant (Prolific's `PROLIFIC_PID`, `STUDY_ID`,
/// `SESSION_ID`, or a generic `pid`).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct ExternalIds {
    /// "prolific" or "generic".
    pub platform: String,
    /// The participant's id on the platform.
    pub external_id: String,
    /// The platform's study id, if it sent one.
    pub study_id: Option<String>,
    /// The platform's session id, if it sent one.
    pub session_id: Option<String>,
}

/// A participant row.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticipantRow {
    /// Participant id (given by the experimenter).
    pub id: String,
    /// The participant's access key (the page's URL carries it).
    pub key: String,
    /// The experiment (stored as "A", "B", "C", "D" or "W").
    pub experiment: Kind,
    /// The session seed.
    pub seed: u64,
    /// For C and D: the participant(s) whose policies are replayed.
    pub source: Option<String>,
    /// Creation time (ms since the Unix epoch).
    pub created_ms: i64,
    /// Consent time, if given.
    pub consent_ms: Option<i64>,
    /// Completed trials.
    pub n_done: usize,
    /// Trials of the session.
    pub n_trials: usize,
    /// The session state (JSON of [`ExperimentSession`]; [`ParticipantRow::state`] decodes it).
    pub state_json: String,
    /// The trial last handed to the page and when (ms since the Unix epoch): a press for it
    /// after a server restart is still a press for a shown trial.
    pub shown: Option<(usize, i64)>,
    /// The recruitment platform's ids, for a participant who came through a recruitment link.
    pub external: Option<ExternalIds>,
}

impl ParticipantRow {
    fn decode<T: serde::de::DeserializeOwned>(&self) -> Result<T> {
        serde_json::from_str(&self.state_json).map_err(|source| Error::CorruptState {
            participant: self.id.clone(),
            source,
        })
    }

    /// The Busch participant's session, decoded from [`state_json`](Self::state_json): the one
    /// place a stored Busch state is read back ([`Error::CorruptState`] if it does not parse,
    /// [`Error::CorruptRow`] for a watch-and-predict participant).
    pub fn state(&self) -> Result<ExperimentSession> {
        if self.experiment == Kind::Watch {
            return Err(Error::CorruptRow {
                participant: self.id.clone(),
                reason: "a watch-and-predict participant has no Busch session".into(),
            });
        }
        self.decode()
    }

    /// The watch-and-predict participant's session (the one place it is read back).
    pub fn watch_state(&self) -> Result<WatchSession> {
        if self.experiment != Kind::Watch {
            return Err(Error::CorruptRow {
                participant: self.id.clone(),
                reason: format!(
                    "experiment {} has no watch-and-predict session",
                    self.experiment
                ),
            });
        }
        self.decode()
    }
}

/// A completed trial row.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialRow {
    /// Participant id.
    pub participant: String,
    /// Trial index.
    pub trial: usize,
    /// "Habituation", "Optimisation" or "Presentation".
    pub phase: String,
    /// The robot's button.
    pub button: usize,
    /// Trajectory label.
    pub label: String,
    /// θ shown (JSON array; empty for D).
    pub theta_json: String,
    /// SHA-256 of the played joint trajectory (times and angles, f64 little endian).
    pub traj_hash: String,
    /// When the server handed the trial to the page for the showing the press was made in, the
    /// last before the press (ms since the Unix epoch); every showing is in [`Store::showings`].
    pub served_ms: i64,
    /// The page's wall clock at motion onset (ms since the Unix epoch), as reported.
    pub onset_epoch_ms: Option<f64>,
    /// Button pressed.
    pub pressed: usize,
    /// T_subject (s from the first frame of motion).
    pub t_subject: f64,
    /// "key" or "click".
    pub source: String,
    /// When the press was stored (ms since the Unix epoch).
    pub received_ms: i64,
    /// The study's `TrialRecord` (JSON).
    pub record_json: String,
}

/// The database.
#[derive(Debug)]
pub struct Store {
    conn: Connection,
    path: PathBuf,
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS participants (
    id TEXT PRIMARY KEY NOT NULL,
    key TEXT NOT NULL,
    experiment TEXT NOT NULL,
    seed INTEGER NOT NULL,
    source TEXT,
    created_ms INTEGER NOT NULL,
    consent_ms INTEGER,
    n_done INTEGER NOT NULL,
    n_trials INTEGER NOT NULL,
    state_json TEXT NOT NULL,
    shown_trial INTEGER,
    shown_ms INTEGER,
    platform TEXT,
    external_id TEXT,
    study_id TEXT,
    session_id TEXT
) STRICT;
CREATE TABLE IF NOT EXISTS trials (
    participant TEXT NOT NULL REFERENCES participants(id),
    trial INTEGER NOT NULL,
    phase TEXT NOT NULL,
    button INTEGER NOT NULL,
    label TEXT NOT NULL,
    theta_json TEXT NOT NULL,
    traj_hash TEXT NOT NULL,
    served_ms INTEGER NOT NULL,
    onset_epoch_ms REAL,
    pressed INTEGER NOT NULL,
    t_subject REAL NOT NULL,
    source TEXT NOT NULL,
    received_ms INTEGER NOT NULL,
    record_json TEXT NOT NULL,
    PRIMARY KEY (participant, trial)
) STRICT;
CREATE TABLE IF NOT EXISTS showings (
    participant TEXT NOT NULL REFERENCES participants(id),
    trial INTEGER NOT NULL,
    showing INTEGER NOT NULL,
    served_ms INTEGER NOT NULL,
    PRIMARY KEY (participant, trial, showing)
) STRICT;
CREATE TABLE IF NOT EXISTS ratings (
    participant TEXT NOT NULL REFERENCES participants(id),
    trial INTEGER NOT NULL,
    rating INTEGER NOT NULL,
    received_ms INTEGER NOT NULL,
    PRIMARY KEY (participant, trial)
) STRICT;
";

/// Columns added after the first release, added on open to a database that lacks them.
const ADDED_COLUMNS: [&str; 4] = ["platform", "external_id", "study_id", "session_id"];

/// One showing of a trial: the page fetched it (first showing 0, a replay after a reload 1, …).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Showing {
    /// Participant id.
    pub participant: String,
    /// Trial index.
    pub trial: usize,
    /// 0 for the first showing of the trial, 1 for the first replay, …
    pub showing: usize,
    /// When the server handed the trial to the page (ms since the Unix epoch).
    pub served_ms: i64,
}

fn u(v: i64) -> usize {
    usize::try_from(v).unwrap_or(0)
}

impl Store {
    /// Opens (creating if missing) the database at `path` in WAL mode.
    pub fn open(path: &Path) -> Result<Self> {
        let db = |source| Error::Db {
            path: path.to_path_buf(),
            source,
        };
        let conn = Connection::open(path).map_err(db)?;
        conn.pragma_update(None, "journal_mode", "WAL")
            .map_err(db)?;
        conn.pragma_update(None, "synchronous", "FULL")
            .map_err(db)?;
        conn.pragma_update(None, "foreign_keys", "ON").map_err(db)?;
        conn.busy_timeout(std::time::Duration::from_secs(5))
            .map_err(db)?;
        conn.execute_batch(SCHEMA).map_err(db)?;
        let have: Vec<String> = conn
            .prepare("SELECT name FROM pragma_table_info('participants')")
            .and_then(|mut st| {
                st.query_map([], |r| r.get::<_, String>(0))?
                    .collect::<rusqlite::Result<Vec<_>>>()
            })
            .map_err(db)?;
        for c in ADDED_COLUMNS {
            if !have.iter().any(|h| h == c) {
                conn.execute_batch(&format!("ALTER TABLE participants ADD COLUMN {c} TEXT"))
                    .map_err(db)?;
            }
        }
        conn.execute_batch(
            "CREATE UNIQUE INDEX IF NOT EXISTS participants_external
             ON participants(platform, external_id) WHERE external_id IS NOT NULL",
        )
        .map_err(db)?;
        Ok(Self {
            conn,
            path: path.to_path_buf(),
        })
    }

    fn err(&self, source: rusqlite::Error) -> Error {
        Error::Db {
            path: self.path.clone(),
            source,
        }
    }

    /// The journal mode in force ("wal").
    pub fn journal_mode(&self) -> Result<String> {
        self.conn
            .query_row("PRAGMA journal_mode", [], |r| r.get(0))
            .map_err(|e| self.err(e))
    }

    /// Inserts a new participant; `false` if the id exists (nothing changed).
    pub fn insert_participant(&mut self, p: &ParticipantRow) -> Result<bool> {
        let n = self
            .conn
            .execute(
                "INSERT OR IGNORE INTO participants
                 (id, key, experiment, seed, source, created_ms, consent_ms, n_done, n_trials, state_json,
                  platform, external_id, study_id, session_id)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)",
                params![
                    p.id,
                    p.key,
                    p.experiment.name(),
                    p.seed as i64,
                    p.source,
                    p.created_ms,
                    p.consent_ms,
                    p.n_done as i64,
                    p.n_trials as i64,
                    p.state_json,
                    p.external.as_ref().map(|x| x.platform.as_str()),
                    p.external.as_ref().map(|x| x.external_id.as_str()),
                    p.external.as_ref().and_then(|x| x.study_id.as_deref()),
                    p.external.as_ref().and_then(|x| x.session_id.as_deref()),
                ],
            )
            .map_err(|e| self.err(e))?;
        Ok(n == 1)
    }

    fn row(r: &rusqlite::Row<'_>) -> rusqlite::Result<ParticipantRow> {
        Ok(ParticipantRow {
            id: r.get(0)?,
            key: r.get(1)?,
            experiment: {
                let name: String = r.get(2)?;
                Kind::from_name(&name).ok_or_else(|| {
                    rusqlite::Error::FromSqlConversionFailure(
                        2,
                        Type::Text,
                        Box::new(Error::UnknownExperiment { found: name }),
                    )
                })?
            },
            seed: r.get::<_, i64>(3)? as u64,
            source: r.get(4)?,
            created_ms: r.get(5)?,
            consent_ms: r.get(6)?,
            n_done: u(r.get(7)?),
            n_trials: u(r.get(8)?),
            state_json: r.get(9)?,
            shown: match (r.get::<_, Option<i64>>(10)?, r.get::<_, Option<i64>>(11)?) {
                (Some(t), Some(ms)) => Some((u(t), ms)),
                _ => None,
            },
            external: match (
                r.get::<_, Option<String>>(12)?,
                r.get::<_, Option<String>>(13)?,
            ) {
                (Some(platform), Some(external_id)) => Some(ExternalIds {
                    platform,
                    external_id,
                    study_id: r.get(14)?,
                    session_id: r.get(15)?,
                }),
                _ => None,
            },
        })
    }

    /// One participant.
    pub fn participant(&self, id: &str) -> Result<Option<ParticipantRow>> {
        self.conn
            .query_row(
                "SELECT id, key, experiment, seed, source, created_ms, consent_ms, n_done, n_trials, state_json,
                        shown_trial, shown_ms, platform, external_id, study_id, session_id
                 FROM participants WHERE id = ?1",
                [id],
                Self::row,
            )
            .optional()
            .map_err(|e| self.err(e))
    }

    /// Every participant, in creation order.
    pub fn participants(&self) -> Result<Vec<ParticipantRow>> {
        let mut st = self
            .conn
            .prepare(
                "SELECT id, key, experiment, seed, source, created_ms, consent_ms, n_done, n_trials, state_json,
                        shown_trial, shown_ms, platform, external_id, study_id, session_id
                 FROM participants ORDER BY created_ms, id",
            )
            .map_err(|e| self.err(e))?;
        let rows = st
            .query_map([], Self::row)
            .map_err(|e| self.err(e))?
            .collect::<rusqlite::Result<Vec<_>>>()
            .map_err(|e| self.err(e))?;
        Ok(rows)
    }

    /// The participant who came from `platform` with `external_id`, if any.
    pub fn participant_by_external(
        &self,
        platform: &str,
        external_id: &str,
    ) -> Result<Option<String>> {
        self.conn
            .query_row(
                "SELECT id FROM participants WHERE platform = ?1 AND external_id = ?2",
                [platform, external_id],
                |r| r.get(0),
            )
            .optional()
            .map_err(|e| self.err(e))
    }

    /// Participants created so far for `experiment` (for the next seed index).
    pub fn count_experiment(&self, experiment: impl Into<Kind>) -> Result<u64> {
        let experiment: Kind = experiment.into();
        self.conn
            .query_row(
                "SELECT COUNT(*) FROM participants WHERE experiment = ?1",
                [experiment.name()],
                |r| r.get::<_, i64>(0),
            )
            .map(|n| n as u64)
            .map_err(|e| self.err(e))
    }

    /// Records that trial `trial` (the next one to store) was handed to the page at `at_ms`.
    pub fn mark_shown(&mut self, id: &str, trial: usize, at_ms: i64) -> Result<()> {
        self.conn
            .execute(
                "UPDATE participants SET shown_trial = ?2, shown_ms = ?3 WHERE id = ?1 AND n_done = ?2",
                params![id, trial as i64, at_ms],
            )
            .map_err(|e| self.err(e))?;
        Ok(())
    }

    /// Records a showing of trial `trial` of `id` at `at_ms` and returns it (its index is the
    /// number of earlier showings of that trial).
    pub fn record_showing(&mut self, id: &str, trial: usize, at_ms: i64) -> Result<Showing> {
        let path = self.path.clone();
        let err = |source| Error::Db {
            path: path.clone(),
            source,
        };
        let tx = self.conn.transaction().map_err(err)?;
        let n: i64 = tx
            .query_row(
                "SELECT COUNT(*) FROM showings WHERE participant = ?1 AND trial = ?2",
                params![id, trial as i64],
                |r| r.get(0),
            )
            .map_err(err)?;
        tx.execute(
            "INSERT INTO showings (participant, trial, showing, served_ms) VALUES (?1, ?2, ?3, ?4)",
            params![id, trial as i64, n, at_ms],
        )
        .map_err(err)?;
        tx.commit().map_err(err)?;
        Ok(Showing {
            participant: id.to_string(),
            trial,
            showing: u(n),
            served_ms: at_ms,
        })
    }

    /// When the last showing of `participant`'s trial `trial` was served, if it was shown.
    pub fn last_showing(&self, participant: &str, trial: usize) -> Result<Option<i64>> {
        self.conn
            .query_row(
                "SELECT served_ms FROM showings WHERE participant = ?1 AND trial = ?2
                 ORDER BY showing DESC LIMIT 1",
                params![participant, trial as i64],
                |r| r.get(0),
            )
            .optional()
            .map_err(|e| self.err(e))
    }

    /// Every showing of `participant`'s trials, in trial and showing order.
    pub fn showings(&self, participant: &str) -> Result<Vec<Showing>> {
        let mut st = self
            .conn
            .prepare(
                "SELECT participant, trial, showing, served_ms FROM showings
                 WHERE participant = ?1 ORDER BY trial, showing",
            )
            .map_err(|e| self.err(e))?;
        let rows = st
            .query_map([participant], |r| {
                Ok(Showing {
                    participant: r.get(0)?,
                    trial: u(r.get(1)?),
                    showing: u(r.get(2)?),
                    served_ms: r.get(3)?,
                })
            })
            .map_err(|e| self.err(e))?
            .collect::<rusqlite::Result<Vec<_>>>()
            .map_err(|e| self.err(e))?;
        Ok(rows)
    }

    /// A confidence rating and the participant's new state, in one transaction; `false` (and
    /// nothing changed) if the trial is already rated.
    pub fn store_rating(
        &mut self,
        id: &str,
        trial: usize,
        rating: u8,
        at_ms: i64,
        state_json: &str,
    ) -> Result<bool> {
        let path = self.path.clone();
        let err = |source| Error::Db {
            path: path.clone(),
            source,
        };
        let tx = self.conn.transaction().map_err(err)?;
        let n = tx
            .execute(
                "INSERT OR IGNORE INTO ratings (participant, trial, rating, received_ms)
                 VALUES (?1, ?2, ?3, ?4)",
                params![id, trial as i64, i64::from(rating), at_ms],
            )
            .map_err(err)?;
        if n == 1 {
            tx.execute(
                "UPDATE participants SET state_json = ?2 WHERE id = ?1",
                params![id, state_json],
            )
            .map_err(err)?;
        }
        tx.commit().map_err(err)?;
        Ok(n == 1)
    }

    /// Every rating of `participant`: `(trial, rating, received_ms)` in trial order.
    pub fn ratings(&self, participant: &str) -> Result<Vec<(usize, u8, i64)>> {
        let mut st = self
            .conn
            .prepare(
                "SELECT trial, rating, received_ms FROM ratings WHERE participant = ?1 ORDER BY trial",
            )
            .map_err(|e| self.err(e))?;
        let rows = st
            .query_map([participant], |r| {
                Ok((
                    u(r.get(0)?),
                    u8::try_from(r.get::<_, i64>(1)?).unwrap_or(0),
                    r.get(2)?,
                ))
            })
            .map_err(|e| self.err(e))?
            .collect::<rusqlite::Result<Vec<_>>>()
            .map_err(|e| self.err(e))?;
        Ok(rows)
    }

    /// Records consent (first time only).
    pub fn consent(&mut self, id: &str, at_ms: i64) -> Result<()> {
        self.conn
            .execute(
                "UPDATE participants SET consent_ms = COALESCE(consent_ms, ?2) WHERE id = ?1",
                params![id, at_ms],
            )
            .map_err(|e| self.err(e))?;
        Ok(())
    }

    /// The press: the trial row and the participant's new state, in one transaction. Fails
    /// (and changes nothing) if the trial is already stored or `n_done` is not `row.trial`.
    pub fn store_trial(&mut self, row: &TrialRow, state_json: &str) -> Result<()> {
        let path = self.path.clone();
        let err = |source| Error::Db {
            path: path.clone(),
            source,
        };
        let tx = self.conn.transaction().map_err(err)?;
        tx.execute(
            "INSERT INTO trials (participant, trial, phase, button, label, theta_json, traj_hash,
              served_ms, onset_epoch_ms, pressed, t_subject, source, received_ms, record_json)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)",
            params![
                row.participant,
                row.trial as i64,
                row.phase,
                row.button as i64,
                row.label,
                row.theta_json,
                row.traj_hash,
                row.served_ms,
                row.onset_epoch_ms,
                row.pressed as i64,
                row.t_subject,
                row.source,
                row.received_ms,
                row.record_json
            ],
        )
        .map_err(err)?;
        let n = tx
            .execute(
                "UPDATE participants SET state_json = ?2, n_done = n_done + 1
                 WHERE id = ?1 AND n_done = ?3",
                params![row.participant, state_json, row.trial as i64],
            )
            .map_err(err)?;
        if n != 1 {
            return Err(Error::CorruptRow {
                participant: row.participant.clone(),
                reason: format!("trial {} is not the next one to store", row.trial),
            });
        }
        tx.commit().map_err(err)
    }

    /// A stored trial.
    pub fn trial(&self, participant: &str, trial: usize) -> Result<Option<TrialRow>> {
        self.trials_where(participant, Some(trial))
            .map(|mut v| v.pop())
    }

    /// Every stored trial of `participant`, in order.
    pub fn trials(&self, participant: &str) -> Result<Vec<TrialRow>> {
        self.trials_where(participant, None)
    }

    fn trials_where(&self, participant: &str, trial: Option<usize>) -> Result<Vec<TrialRow>> {
        let mut st = self
            .conn
            .prepare(
                "SELECT participant, trial, phase, button, label, theta_json, traj_hash, served_ms,
                        onset_epoch_ms, pressed, t_subject, source, received_ms, record_json
                 FROM trials WHERE participant = ?1 AND (?2 IS NULL OR trial = ?2) ORDER BY trial",
            )
            .map_err(|e| self.err(e))?;
        let rows = st
            .query_map(params![participant, trial.map(|t| t as i64)], |r| {
                Ok(TrialRow {
                    participant: r.get(0)?,
                    trial: u(r.get(1)?),
                    phase: r.get(2)?,
                    button: u(r.get(3)?),
                    label: r.get(4)?,
                    theta_json: r.get(5)?,
                    traj_hash: r.get(6)?,
                    served_ms: r.get(7)?,
                    onset_epoch_ms: r.get(8)?,
                    pressed: u(r.get(9)?),
                    t_subject: r.get(10)?,
                    source: r.get(11)?,
                    received_ms: r.get(12)?,
                    record_json: r.get(13)?,
                })
            })
            .map_err(|e| self.err(e))?
            .collect::<rusqlite::Result<Vec<_>>>()
            .map_err(|e| self.err(e))?;
        Ok(rows)
    }

    /// A digest of every row of both tables (for "the database is unchanged" checks).
    pub fn digest(&self) -> Result<String> {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        for p in self.participants()? {
            h.update(format!("{p:?}").as_bytes());
            for t in self.trials(&p.id)? {
                h.update(format!("{t:?}").as_bytes());
            }
            for r in self.ratings(&p.id)? {
                h.update(format!("{r:?}").as_bytes());
            }
        }
        Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(state_json: &str) -> ParticipantRow {
        ParticipantRow {
            id: "p1".into(),
            key: "k".into(),
            experiment: Kind::Busch(Experiment::A),
            seed: 0,
            source: None,
            created_ms: 0,
            consent_ms: None,
            n_done: 0,
            n_trials: 0,
            state_json: state_json.into(),
            shown: None,
            external: None,
        }
    }

    #[test]
    fn every_showing_is_recorded_in_order_and_survives_a_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sqlite");
        let mut st = Store::open(&path).unwrap();
        assert!(st.insert_participant(&row("{}")).unwrap());
        assert_eq!(st.record_showing("p1", 0, 10).unwrap().showing, 0);
        assert_eq!(st.record_showing("p1", 0, 20).unwrap().showing, 1);
        assert_eq!(st.record_showing("p1", 1, 30).unwrap().showing, 0);
        drop(st);
        let st = Store::open(&path).unwrap();
        let got: Vec<(usize, usize, i64)> = st
            .showings("p1")
            .unwrap()
            .iter()
            .map(|s| (s.trial, s.showing, s.served_ms))
            .collect();
        assert_eq!(got, vec![(0, 0, 10), (0, 1, 20), (1, 0, 30)]);
        assert!(st.showings("nobody").unwrap().is_empty());
        assert_eq!(st.last_showing("p1", 0).unwrap(), Some(20));
        assert_eq!(st.last_showing("p1", 2).unwrap(), None);
    }

    #[test]
    fn a_state_that_does_not_parse_is_corrupt_state_naming_the_participant() {
        match row(r#"{"Learning":{"kind":"Dmp"}}"#).state() {
            Err(Error::CorruptState { participant, .. }) => assert_eq!(participant, "p1"),
            other => panic!("expected CorruptState, got {other:?}"),
        }
    }

    #[test]
    fn experiments_are_stored_by_name_and_an_unknown_one_is_refused_on_read() {
        let dir = tempfile::tempdir().unwrap();
        let mut st = Store::open(&dir.path().join("s.sqlite")).unwrap();
        assert!(st.insert_participant(&row("{}")).unwrap());
        assert_eq!(st.count_experiment(Experiment::A).unwrap(), 1);
        assert_eq!(st.count_experiment(Experiment::B).unwrap(), 0);
        assert_eq!(
            st.participant("p1").unwrap().unwrap().experiment,
            Kind::Busch(Experiment::A)
        );
        st.conn
            .execute(
                "UPDATE participants SET experiment = 'E' WHERE id = 'p1'",
                [],
            )
            .unwrap();
        let e = st.participant("p1").unwrap_err();
        assert!(e.to_string().contains("`E` is not A, B, C, D or W"), "{e}");
    }
}
