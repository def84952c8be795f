//! The experimenter's export: every completed participant's session through busch-study's own
//! analysis and output code ([`busch_study::summarise_sessions`], [`busch_study::write_outputs`]),
//! so a human session and a simulated one give the same `trials.json`, `summary.json`,
//! `tables.txt`, `config.json` and figures.

use std::collections::BTreeMap;

use busch_study::{Experiment, PolicyKind, StudyConfig, StudySessions};
use serde::Deserialize;

use crate::api_error::{ApiError, ApiResult};
use crate::app::App;

mod watch;

pub use watch::WATCH_EXPORT_DIR;

/// Export options.
#[derive(Deserialize, Debug, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ExportRequest {
    /// Also draw the figures (svg + png).
    pub figures: bool,
    /// Which study: `None` or "busch" (the Busch study's A–D), "W" (watch and predict, into
    /// [`WATCH_EXPORT_DIR`] of the export folder).
    pub experiment: Option<String>,
    /// Watch and predict: replace the recruitment platform's ids by salted hashes
    /// (SHA-256 of `salt`, ":" and the id, 16 hex digits), so the data files can be shared.
    pub hash_external_ids: bool,
    /// The salt of `hash_external_ids` (8–128 characters); keep it private.
    pub salt: Option<String>,
}

/// A participant whose session is complete.
struct Done {
    id: String,
    source: Option<String>,
    session: busch_study::Session,
}

/// Every participant of `experiment` whose session has all its trials (A–C: the protocol's
/// trials, D: its presentation trials; a half-finished D session has no policy kind, so the
/// kind cannot tell).
fn complete(app: &App, experiment: Experiment) -> ApiResult<Vec<Done>> {
    let rows = app.with_store(|st| st.participants())?;
    rows.into_iter()
        .filter(|r| r.experiment == experiment)
        .map(|row| {
            let state = row.state()?;
            let done = state.n_trials() > 0 && state.trials().len() == state.n_trials();
            Ok(done.then(|| Done {
                id: row.id,
                source: row.source,
                session: state.to_session(),
            }))
        })
        .filter_map(Result::transpose)
        .collect()
}

fn index_in(list: &[Done], id: &str) -> Option<usize> {
    list.iter().position(|d| d.id == id)
}

/// The one value every participant of a group agrees on, or a 409 naming who differs.
fn agreed<T: PartialEq + std::fmt::Debug>(
    what: &str,
    per_participant: Vec<(String, T)>,
) -> ApiResult<Option<T>> {
    let mut it = per_participant.iter();
    let Some((first_id, first)) = it.next() else {
        return Ok(None);
    };
    if let Some((id, other)) = it.find(|(_, v)| v != first) {
        return Err(ApiError::new(
            409,
            format!(
                "{what} differ between participants (`{first_id}`: {first:?}, `{id}`: {other:?}); \
                 summary.json holds one per group: export them separately"
            ),
        ));
    }
    Ok(per_participant.into_iter().next().map(|(_, v)| v))
}

/// The file of the export that lists every showing of every exported trial ([`crate::Showing`]).
pub const SHOWINGS_FILE: &str = "showings.json";

/// Writes the export into the configured `export_dir`; returns what was written.
///
/// C's source observers (`summary.json`'s `C.dmp_source_observer` / `viapoint_source_observer`,
/// indices among the exported A / B sessions) come from the C participants' stored `source`;
/// D's label → source mapping (`D.sources`) from the D participants' stored `source`, checked
/// to be the same for all of them. Participants of one group that started from different
/// sources get a 409 and nothing is written: the summary holds one source per group. Beside the
/// study's outputs, [`SHOWINGS_FILE`] lists every showing of every exported participant's trials.
pub fn export(app: &App, req: &ExportRequest) -> ApiResult<serde_json::Value> {
    match req.experiment.as_deref() {
        None | Some("busch") => {}
        Some("W") => return watch::export(app, req),
        Some(other) => {
            return Err(ApiError::new(
                422,
                format!("field `experiment`: `{other}` is not \"busch\" or \"W\""),
            ));
        }
    }
    if req.hash_external_ids || req.salt.is_some() {
        return Err(ApiError::new(
            422,
            "field `hash_external_ids`: only for the watch-and-predict export (\"W\")",
        ));
    }
    let a = complete(app, Experiment::A)?;
    let b = complete(app, Experiment::B)?;
    let c = complete(app, Experiment::C)?;
    let d = complete(app, Experiment::D)?;
    let (c_dmp, c_vp): (Vec<_>, Vec<_>) = c
        .into_iter()
        .partition(|x| x.session.kind == Some(PolicyKind::Dmp));
    // C: the index of each participant's source among the exported A (C-DMP) or B (C-VP).
    let c_source = |group: &[Done], list: &[Done], from: &str| -> ApiResult<Option<usize>> {
        let per = group
            .iter()
            .map(|x| {
                let src = x.source.as_deref().unwrap_or("");
                index_in(list, src).map(|i| (x.id.clone(), i)).ok_or_else(|| {
                    ApiError::new(
                        409,
                        format!(
                            "C participant `{}`: source `{src}` is not a complete {from} participant",
                            x.id
                        ),
                    )
                })
            })
            .collect::<ApiResult<Vec<_>>>()?;
        agreed(&format!("the {from} sources of C"), per)
    };
    let c_sources = (
        c_source(&c_dmp, &a, "A")?.unwrap_or(0),
        c_source(&c_vp, &b, "B")?.unwrap_or(0),
    );
    // D: trajectory labels → the index of their source among the exported A (DMP_k) or B
    // (VP_k) sessions, as in the simulated study, labelled as at creation.
    let per_d = d
        .iter()
        .map(|x| {
            let mut map = BTreeMap::new();
            let mut counts = [0usize; 2];
            let src = x.source.as_deref().unwrap_or("");
            for id in src.split(',').filter(|s| !s.is_empty()).take(8) {
                let (c, fam, i) = match (index_in(&a, id), index_in(&b, id)) {
                    (Some(i), _) => (0, "DMP", i),
                    (None, Some(i)) => (1, "VP", i),
                    (None, None) => {
                        return Err(ApiError::new(
                            409,
                            format!(
                                "D participant `{}`: source `{id}` is not a complete A or B participant",
                                x.id
                            ),
                        ));
                    }
                };
                counts[c] += 1;
                map.insert(format!("{fam}_{}", counts[c]), i);
            }
            Ok((x.id.clone(), map))
        })
        .collect::<ApiResult<Vec<_>>>()?;
    let d_sources = agreed("the sources of D", per_d)?.unwrap_or_default();
    let sources: BTreeMap<String, Option<String>> = c_dmp
        .iter()
        .chain(&c_vp)
        .chain(&d)
        .map(|x| (x.id.clone(), x.source.clone()))
        .collect();
    let ids: Vec<String> = a
        .iter()
        .chain(&b)
        .chain(&c_dmp)
        .chain(&c_vp)
        .chain(&d)
        .map(|x| x.id.clone())
        .collect();
    let take = |v: Vec<Done>| v.into_iter().map(|x| x.session).collect();
    let sessions = StudySessions {
        a: take(a),
        b: take(b),
        c_dmp: take(c_dmp),
        c_viapoint: take(c_vp),
        d: take(d),
    };
    let cfg = StudyConfig {
        figures: req.figures,
        out: Some(app.config().export_dir.clone()),
        quiet: true,
        ..app.config().study.clone()
    };
    let mut robot = busch_study::Robot::new(
        cfg.policy.clone(),
        cfg.world.build().map_err(ApiError::internal)?,
    )
    .map_err(ApiError::internal)?;
    let summary = busch_study::summarise_sessions(&cfg, sessions, c_sources, d_sources, &mut robot)
        .map_err(ApiError::internal)?;
    let out = &app.config().export_dir;
    busch_study::write_outputs(out, &cfg, &summary).map_err(ApiError::internal)?;
    // Every showing of every exported participant's trials (a replay after a reload is data).
    let mut showings = Vec::new();
    for id in &ids {
        showings.extend(app.with_store(|s| s.showings(id))?);
    }
    study_kit::fs::write_json_atomic(&out.join(SHOWINGS_FILE), &showings)
        .map_err(ApiError::internal)?;
    Ok(serde_json::json!({
        "out": out.display().to_string(),
        "participants": ids,
        "sources": sources,
        "n_trials": summary.n_trials,
        "tables": summary.tables(),
    }))
}
