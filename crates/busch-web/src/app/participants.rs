//! Participants: creating one (the experimenter), loading one with its key, consent, status.
//!
//! A new participant's session is busch-study's own setup ([`ExperimentSession::new`]), as in
//! the simulated study: the seed index is the number of participants the experiment had
//! before; C starts from a completed A or B participant's optimised policies, D presents those
//! of the completed A and B participants it names (and S).

use std::sync::{Arc, Mutex};

use busch_study::{Experiment, ExperimentSession, ObserverParams, Session, SourceSession};
use serde::Deserialize;

use super::{App, Live, LiveSession, constant_time_eq, lock, now_ms};
use crate::api_error::{ApiError, ApiResult};
use crate::error::Error;
use crate::store::{ExternalIds, Kind, ParticipantRow};

/// Request to create a participant (experimenter).
#[derive(Deserialize, Debug, Clone, PartialEq)]
#[serde(try_from = "CreateBody")]
pub struct CreateParticipant {
    /// Participant id: 1–64 characters of `[A-Za-z0-9_-]`.
    pub id: String,
    /// The experiment ("A", "B", "C", "D" or "W" in the JSON).
    pub experiment: Kind,
    /// C: the completed A/B participant whose optimised policies are the starting point;
    /// D: comma-separated completed A/B participants whose optimised policies are presented.
    pub source: Option<String>,
}

/// The request as sent, its experiment still a string: an unknown experiment is a wrong value
/// (422, naming it), not a malformed body (400).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct CreateBody {
    id: String,
    experiment: String,
    #[serde(default)]
    source: Option<String>,
}

impl TryFrom<CreateBody> for CreateParticipant {
    type Error = Error;
    fn try_from(b: CreateBody) -> Result<Self, Error> {
        let experiment = Kind::from_name(&b.experiment).ok_or(Error::UnknownExperiment {
            found: b.experiment,
        })?;
        Ok(Self {
            id: b.id,
            experiment,
            source: b.source,
        })
    }
}

impl CreateParticipant {
    /// Parses a request body: malformed JSON or an unknown field is a 400, an experiment other
    /// than "A" … "D" or "W" a 422 naming it.
    pub fn from_json(body: &[u8]) -> ApiResult<Self> {
        let b: CreateBody = serde_json::from_slice(body).map_err(|e| ApiError::malformed(&e))?;
        Self::try_from(b).map_err(|e| ApiError::new(422, format!("field `experiment`: {e}")))
    }
}

/// The one answer to an unknown participant and to a known one with a wrong key: the same status
/// and text, with nothing of the request in it, so ids cannot be enumerated and no request text is
/// echoed back.
fn unknown_or_wrong_key() -> ApiError {
    ApiError::new(404, "unknown participant or wrong key")
}

pub(super) fn valid_id(id: &str) -> bool {
    (1..=64).contains(&id.len())
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl App {
    /// The experiment and session of `id`, a completed A or B participant (a source of C or D).
    fn completed_session(&self, id: &str) -> ApiResult<(Experiment, Session)> {
        let row = lock(&self.store)?
            .participant(id)?
            .ok_or_else(|| ApiError::new(422, format!("source `{id}`: no such participant")))?;
        if !matches!(row.experiment.busch(), Some(Experiment::A | Experiment::B))
            || row.n_done < row.n_trials
        {
            return Err(ApiError::new(
                422,
                format!(
                    "source `{id}`: must be a completed A or B participant ({} {}/{})",
                    row.experiment, row.n_done, row.n_trials
                ),
            ));
        }
        let experiment = row.experiment.busch().unwrap_or(Experiment::A);
        Ok((experiment, row.state()?.to_session()))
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
        self.create(&req.id, req.experiment, req.source.as_deref(), None)
    }

    /// Creates participant `id` of `kind` (the experimenter's request, or a recruitment link's).
    pub(super) fn create(
        &self,
        id: &str,
        kind: Kind,
        source: Option<&str>,
        external: Option<ExternalIds>,
    ) -> ApiResult<serde_json::Value> {
        // Count and insert under one lock: the seed index is the number of participants the
        // experiment had before this one (the store's lock alone is released in between).
        let _creating = lock(&self.creating)?;
        let index = lock(&self.store)?.count_experiment(kind)?;
        let (state_json, n_trials) = match kind {
            Kind::Busch(exp) => {
                let state = self.new_busch_session(exp, index, source)?;
                (
                    serde_json::to_string(&state).map_err(ApiError::internal)?,
                    state.n_trials(),
                )
            }
            Kind::Watch => {
                if source.is_some() {
                    return Err(ApiError::new(422, "field `source`: only for C and D"));
                }
                let w = self.watch()?;
                let state = watch_predict::WatchSession::new(&w.design, &w.set, index)
                    .map_err(|e| ApiError::new(422, e.to_string()))?;
                (
                    serde_json::to_string(&state).map_err(ApiError::internal)?,
                    state.n_trials(),
                )
            }
        };
        let key = self.participant_key(id);
        let row = ParticipantRow {
            id: id.to_string(),
            key: key.clone(),
            experiment: kind,
            seed: index,
            source: source.map(str::to_string),
            created_ms: now_ms(),
            consent_ms: None,
            n_done: 0,
            n_trials,
            state_json,
            shown: None,
            external,
        };
        if !lock(&self.store)?.insert_participant(&row)? {
            return Err(ApiError::new(409, format!("participant `{id}` exists")));
        }
        Ok(serde_json::json!({
            "id": id,
            "key": key,
            "experiment": kind,
            "n_trials": row.n_trials,
            "url": self.page_url(id, kind),
        }))
    }

    /// The path of participant `id`'s page (`/p/…` for the Busch study, `/w/…` for watch and
    /// predict) with its key.
    pub(super) fn page_url(&self, id: &str, kind: Kind) -> String {
        let page = if kind == Kind::Watch { "w" } else { "p" };
        format!("/{page}/{id}?key={}", self.participant_key(id))
    }

    /// A new Busch session of experiment `exp`, the `index`-th of it, from `source` (C, D).
    fn new_busch_session(
        &self,
        exp: Experiment,
        index: u64,
        source: Option<&str>,
    ) -> ApiResult<ExperimentSession> {
        let source_ids: Vec<&str> = match (exp, source) {
            (Experiment::A | Experiment::B, None) => Vec::new(),
            (Experiment::A | Experiment::B, Some(_)) => {
                return Err(ApiError::new(422, "field `source`: only for C and D"));
            }
            (Experiment::C, None) => {
                return Err(ApiError::new(422, "field `source`: C needs a source"));
            }
            (Experiment::D, None) => {
                return Err(ApiError::new(422, "field `source`: D needs sources"));
            }
            (Experiment::C, Some(src)) => vec![src],
            (Experiment::D, Some(src)) => {
                src.split(',').filter(|s| !s.is_empty()).take(8).collect()
            }
        };
        let completed = source_ids
            .iter()
            .map(|id| self.completed_session(id))
            .collect::<ApiResult<Vec<_>>>()?;
        let sources: Vec<SourceSession<'_>> = completed
            .iter()
            .map(|(experiment, session)| SourceSession {
                experiment: *experiment,
                session,
            })
            .collect();
        let robot = lock(&self.robots[0])?;
        ExperimentSession::new(
            &self.cfg.study,
            exp,
            index,
            &sources,
            &robot,
            ObserverParams::default(),
        )
        .map_err(|e| match e {
            busch_study::Error::BadSource { .. } => ApiError::new(422, e.to_string()),
            e => ApiError::internal(e),
        })
    }

    /// The participant `id` if `key` is its key (loaded from the store the first time).
    pub(super) fn live(&self, id: &str, key: Option<&str>) -> ApiResult<Arc<Mutex<Live>>> {
        let cached = lock(&self.participants)?.get(id).cloned();
        let live = match cached {
            Some(l) => l,
            None => {
                let row = lock(&self.store)?
                    .participant(id)?
                    .ok_or_else(unknown_or_wrong_key)?;
                // The key first: nothing else about a participant is said to someone without it.
                if !constant_time_eq(key.unwrap_or("").as_bytes(), row.key.as_bytes()) {
                    return Err(unknown_or_wrong_key());
                }
                let (session, done) = match row.experiment {
                    Kind::Busch(_) => {
                        let s = row.state()?;
                        let n = s.trials().len();
                        (LiveSession::Busch(s), n)
                    }
                    Kind::Watch => {
                        let s = row.watch_state()?;
                        // Never continued under another design or other stimuli than it was
                        // created under.
                        self.same_experiment(&s)?;
                        let n = s.n_done();
                        (LiveSession::Watch(s), n)
                    }
                };
                if done != row.n_done {
                    return Err(Error::CorruptRow {
                        participant: id.into(),
                        reason: format!("state holds {done} trials, n_done = {}", row.n_done),
                    }
                    .into());
                }
                let l = Arc::new(Mutex::new(Live {
                    row,
                    session,
                    current: None,
                    watching: None,
                }));
                lock(&self.participants)?
                    .entry(id.to_string())
                    .or_insert(l)
                    .clone()
            }
        };
        let ok = {
            let g = lock(&live)?;
            constant_time_eq(key.unwrap_or("").as_bytes(), g.row.key.as_bytes())
        };
        if !ok {
            return Err(unknown_or_wrong_key());
        }
        Ok(live)
    }

    /// 409 unless `s` was created under the design and stimuli the server runs.
    pub(crate) fn same_experiment(&self, s: &watch_predict::WatchSession) -> ApiResult<()> {
        let w = self.watch()?;
        let design = w.design.hash();
        if s.design_hash != design {
            return Err(ApiError::new(
                409,
                format!(
                    "this session was created under design {} and the server runs design \
                     {design}: restore that design or start a new database",
                    s.design_hash
                ),
            ));
        }
        if s.stimuli_hash != w.set.fingerprint {
            return Err(ApiError::new(
                409,
                format!(
                    "this session was created on stimuli {} and the server shows stimuli {}: \
                     restore that study folder or start a new database",
                    s.stimuli_hash, w.set.fingerprint
                ),
            ));
        }
        Ok(())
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
        let state = match &g.session {
            LiveSession::Busch(s) => s,
            LiveSession::Watch(s) => return self.watch_status(g, s),
        };
        serde_json::json!({
            "kind": "busch",
            "id": g.row.id,
            "experiment": g.row.experiment,
            "consent": g.row.consent_ms.is_some(),
            "n_done": state.trials().len(),
            "n_trials": state.n_trials(),
            "block_size": self.cfg.study.protocol.block_size,
            "n_updates": state.n_updates(),
            "done": state.trials().len() >= state.n_trials(),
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_experiment_is_a_422_naming_it_and_a_bad_body_a_400() {
        let ok = CreateParticipant::from_json(br#"{"id":"p1","experiment":"D","source":"a,b"}"#)
            .unwrap();
        assert_eq!(ok.experiment, Kind::Busch(Experiment::D));
        let w = CreateParticipant::from_json(br#"{"id":"p1","experiment":"W"}"#).unwrap();
        assert_eq!(w.experiment, Kind::Watch);
        assert_eq!(ok.source.as_deref(), Some("a,b"));
        for name in ["E", "a", " A", "", "w"] {
            let body = format!(r#"{{"id":"p1","experiment":"{name}"}}"#);
            let e = CreateParticipant::from_json(body.as_bytes()).unwrap_err();
            assert_eq!(e.status, 422, "{name:?}: {e}");
            assert!(e.message.contains(&format!("`{name}`")), "{e}");
        }
        for body in [
            r#"{"id":"p1","experiment":"A","x":1}"#,
            r#"{"id":"p1"}"#,
            "{",
        ] {
            assert_eq!(
                CreateParticipant::from_json(body.as_bytes())
                    .unwrap_err()
                    .status,
                400
            );
        }
        // serde's own path (a library caller) refuses the same names.
        assert!(
            serde_json::from_str::<CreateParticipant>(r#"{"id":"p","experiment":"E"}"#).is_err()
        );
    }
}
