//! `sweep failures`: each finished GLMM run's `failure_anatomy.json`
//! ([`glmm_study::failure_anatomy`]: how each failed rollout failed, read from its replay), for
//! runs that finished before the study wrote it. It needs the run's raw `rollouts.json` and
//! `replays.safetensors`, so it runs on the sweep folder where the runs ran, before `export`
//! (which keeps the record, [`crate::RECORD_FILES`]); `aggregate` then reads it beside
//! `summary.json` as the metrics `failure_anatomy.<algorithm>.<field>`.

use std::path::PathBuf;

use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::spec::StudyKind;

/// Write `failure_anatomy.json` into every finished run of `plan` (one with `summary.json`);
/// returns the files written. Unfinished runs are left alone.
///
/// # Errors
/// `PlanMismatch` when the sweep is not a GLMM one; `Glmm` naming the run when its records
/// cannot be read together (an exported folder has no `rollouts.json`).
pub fn write_failure_anatomies(plan: &Plan) -> Result<Vec<PathBuf>> {
    if plan.manifest.study != StudyKind::Glmm {
        return Err(Error::PlanMismatch {
            dir: plan.dir.clone(),
            what: format!(
                "the study ({:?}): only GLMM runs have replays to read",
                plan.manifest.study
            ),
        });
    }
    let mut written = Vec::new();
    for r in plan.runs() {
        let dir = plan.run_dir(r);
        if !dir.join("summary.json").exists() {
            continue;
        }
        let file =
            glmm_study::failure_anatomy::write_later(&dir).map_err(|source| Error::Glmm {
                run: r.id.clone(),
                source: Box::new(source),
            })?;
        written.push(file);
    }
    Ok(written)
}
