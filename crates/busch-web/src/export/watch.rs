//! The watch-and-predict export: every watch-and-predict participant's answers through
//! watch-predict's analysis ([`watch_predict::analyse`], [`watch_predict::write_outputs`]:
//! `summary.json`, `tables.txt`, figures), the design (`design.json`) and the data as stored —
//! `trials.json` (the trial rows), `ratings.json`, `showings.json`, `participants.json` — with
//! `provenance.json`, into
//! [`WATCH_EXPORT_DIR`] of the export folder. With `hash_external_ids` every recruitment-platform
//! id is replaced by a salted hash, so the files can be shared.

use std::time::Instant;

use serde::Serialize;
use sha2::{Digest, Sha256};
use watch_predict::{ParticipantTrials, TrialRecord};

use super::ExportRequest;
use crate::api_error::{ApiError, ApiResult};
use crate::app::App;
use crate::store::Kind;

/// The folder of the export folder the watch-and-predict export is written to.
pub const WATCH_EXPORT_DIR: &str = "watch_predict";

/// A participant as exported.
#[derive(Serialize)]
struct ExportedParticipant {
    id: String,
    seed: u64,
    created_ms: i64,
    consent_ms: Option<i64>,
    n_done: usize,
    n_trials: usize,
    failed_catches: usize,
    platform: Option<String>,
    external_id: Option<String>,
    study_id: Option<String>,
    session_id: Option<String>,
}

/// A trial row as exported: the row's columns, its record parsed.
#[derive(Serialize)]
struct ExportedTrial {
    participant: String,
    trial: usize,
    phase: String,
    answer: usize,
    stimulus: String,
    traj_hash: String,
    served_ms: i64,
    onset_epoch_ms: Option<f64>,
    pressed: usize,
    t_subject: f64,
    source: String,
    received_ms: i64,
    record: TrialRecord,
}

#[derive(Serialize)]
struct ExportedRating {
    participant: String,
    trial: usize,
    rating: u8,
    received_ms: i64,
}

fn salted(salt: &str, v: &str) -> String {
    let mut h = Sha256::new();
    h.update(salt.as_bytes());
    h.update(b":");
    h.update(v.as_bytes());
    h.finalize()[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Writes the watch-and-predict export; returns what was written.
pub(super) fn export(app: &App, req: &ExportRequest) -> ApiResult<serde_json::Value> {
    let started = Instant::now();
    let salt = match (req.hash_external_ids, req.salt.as_deref()) {
        (false, None) => None,
        (true, Some(s)) if (8..=128).contains(&s.len()) => Some(s.to_string()),
        (true, _) => {
            return Err(ApiError::new(
                422,
                "field `salt`: hashing the external ids needs a salt of 8-128 characters",
            ));
        }
        (false, Some(_)) => {
            return Err(ApiError::new(
                422,
                "field `salt`: only with `hash_external_ids`",
            ));
        }
    };
    let set = app.watch_stimuli()?;
    let rows = app.with_store(|s| s.participants())?;
    let mut participants = Vec::new();
    let mut answers = Vec::new();
    let mut trials = Vec::new();
    let mut ratings = Vec::new();
    let mut showings = Vec::new();
    for row in rows.into_iter().filter(|r| r.experiment == Kind::Watch) {
        let session = row.watch_state()?;
        // One analysis holds one design on one set of stimuli.
        app.same_experiment(&session)
            .map_err(|e| ApiError::new(409, format!("participant `{}`: {}", row.id, e.message)))?;
        let hash = |v: &Option<String>| match (&salt, v) {
            (Some(s), Some(v)) => Some(salted(s, v)),
            (_, v) => v.clone(),
        };
        let ext = row.external.clone();
        participants.push(ExportedParticipant {
            id: row.id.clone(),
            seed: row.seed,
            created_ms: row.created_ms,
            consent_ms: row.consent_ms,
            n_done: session.n_done(),
            n_trials: session.n_trials(),
            failed_catches: session.failed_catches(),
            platform: ext.as_ref().map(|x| x.platform.clone()),
            external_id: hash(&ext.as_ref().map(|x| x.external_id.clone())),
            study_id: hash(&ext.as_ref().and_then(|x| x.study_id.clone())),
            session_id: hash(&ext.as_ref().and_then(|x| x.session_id.clone())),
        });
        for t in app.with_store(|s| s.trials(&row.id))? {
            let record: TrialRecord = serde_json::from_str(&t.record_json).map_err(|e| {
                ApiError::internal(format!(
                    "participant `{}` trial {}: record: {e}",
                    row.id, t.trial
                ))
            })?;
            trials.push(ExportedTrial {
                participant: t.participant,
                trial: t.trial,
                phase: t.phase,
                answer: t.button,
                stimulus: t.label,
                traj_hash: t.traj_hash,
                served_ms: t.served_ms,
                onset_epoch_ms: t.onset_epoch_ms,
                pressed: t.pressed,
                t_subject: t.t_subject,
                source: t.source,
                received_ms: t.received_ms,
                record,
            });
        }
        for (trial, rating, received_ms) in app.with_store(|s| s.ratings(&row.id))? {
            ratings.push(ExportedRating {
                participant: row.id.clone(),
                trial,
                rating,
                received_ms,
            });
        }
        showings.extend(app.with_store(|s| s.showings(&row.id))?);
        if session.n_done() > 0 {
            answers.push(ParticipantTrials {
                participant: row.id.clone(),
                records: session.records.clone(),
            });
        }
    }
    if answers.is_empty() {
        return Err(ApiError::new(
            409,
            "no watch-and-predict participant has answered a trial yet",
        ));
    }
    let summary = watch_predict::analyse(&answers, set, &app.watch_analysis()?)
        .map_err(|e| ApiError::new(409, e.to_string()))?;
    let out = app.config().export_dir.join(WATCH_EXPORT_DIR);
    std::fs::create_dir_all(&out)
        .map_err(|e| ApiError::internal(format!("{}: {e}", out.display())))?;
    watch_predict::write_outputs(&out, &summary, req.figures).map_err(ApiError::internal)?;
    let w = |name: &str, v: &dyn erased::Json| -> ApiResult<()> { v.write(&out.join(name)) };
    w("design.json", &app.watch_design()?)?;
    w("participants.json", &participants)?;
    w("trials.json", &trials)?;
    w("ratings.json", &ratings)?;
    w(super::SHOWINGS_FILE, &showings)?;
    study_kit::Provenance::collect(1, started.elapsed().as_secs_f64())
        .write(&out)
        .map_err(ApiError::internal)?;
    Ok(serde_json::json!({
        "out": out.display().to_string(),
        "participants": participants.iter().map(|p| p.id.clone()).collect::<Vec<_>>(),
        "n_trials": trials.len(),
        "tables": summary.tables(),
    }))
}

/// Writing any serialisable value as an atomic JSON file through one closure.
mod erased {
    use crate::api_error::{ApiError, ApiResult};

    pub(super) trait Json {
        fn write(&self, path: &std::path::Path) -> ApiResult<()>;
    }

    impl<T: serde::Serialize> Json for T {
        fn write(&self, path: &std::path::Path) -> ApiResult<()> {
            study_kit::fs::write_json_atomic(path, self).map_err(ApiError::internal)
        }
    }
}
