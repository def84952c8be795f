//! What a Busch run's records look like to the aggregation: one object per experiment (`A` … `D`)
//! at the top of `summary.json`; Experiment A (DMP) against B (viapoint) as the test across seeds;
//! and `robustness.md`, busch-study's table of the paper's claims over the sweep's runs.

use std::collections::BTreeMap;

use serde_json::Value;

use super::Shape;
use super::comparisons::{Comparison, Pooled};
use super::load::read_summary;
use crate::error::{Error, Result};
use crate::plan::Plan;

/// The Busch study's record shape.
pub(crate) const SHAPE: Shape = Shape {
    excluded: &["seed", "wall_time_s"],
    prefix: "",
    figure_metrics: &["optimisation_change_percent"],
    table_columns: &["optimisation_change_percent", "habituation_change_percent"],
    side_heading: "experiment",
};

/// Experiment A (DMP) against B (viapoint) on the change of normalised T_subject from habituation
/// end to optimisation end, pooled over every observer's drop.
pub(crate) fn comparison() -> Comparison {
    Comparison {
        a: "A".into(),
        b: "B".into(),
        metric: "optimisation_change_percent",
        pooled: Pooled::Array("observer_drop_percent"),
        prefix: None,
    }
}

/// `robustness.md` of a Busch sweep: busch-study's robustness table over the runs, one column
/// group per observer model (`population.model`), one variant per configuration (its overrides
/// other than the model and those every run shares; `default` when none is left).
pub fn robustness_md(plan: &Plan) -> Result<String> {
    let runs = plan.runs();
    let mut summaries = Vec::with_capacity(runs.len());
    let mut models = Vec::with_capacity(runs.len());
    for r in runs {
        let file = plan.run_dir(r).join("summary.json");
        let v = read_summary(&file)?;
        let s: busch_study::StudySummary =
            serde_json::from_value(v).map_err(|e| Error::BadSummary {
                file: file.clone(),
                reason: format!("is not a Busch study summary: {e}"),
            })?;
        let cfg = plan.run_file(r)?.config;
        let model: busch_study::PopulationModel = cfg
            .pointer("/population/model")
            .cloned()
            .map(serde_json::from_value)
            .transpose()
            .map_err(|e| Error::BadSummary {
                file: plan.run_dir(r).join("sweep_run.json"),
                reason: format!("population.model: {e}"),
            })?
            .unwrap_or_default();
        summaries.push(s);
        models.push(model.name().to_string());
    }
    // Overrides every run shares (threads, figures, …) say nothing about a variant.
    let shared: BTreeMap<&String, &Value> = runs
        .first()
        .map(|r0| {
            r0.overrides
                .iter()
                .filter(|(k, v)| runs.iter().all(|r| r.overrides.get(*k) == Some(*v)))
                .collect()
        })
        .unwrap_or_default();
    let variants: Vec<String> = runs
        .iter()
        .map(|r| {
            let parts: Vec<String> = r
                .overrides
                .iter()
                .filter(|(k, _)| k.as_str() != "population.model" && !shared.contains_key(k))
                .map(|(k, v)| format!("{k} = {v}"))
                .collect();
            if parts.is_empty() {
                "default".to_string()
            } else {
                parts.join(", ")
            }
        })
        .collect();
    let claim_runs: Vec<busch_study::ClaimRun<'_>> = summaries
        .iter()
        .zip(&models)
        .zip(&variants)
        .map(|((summary, model), variant)| busch_study::ClaimRun {
            model,
            variant,
            summary,
        })
        .collect();
    Ok(busch_study::robustness_table(
        &claim_runs,
        &format!(
            "`sweep aggregate` of the sweep `{}`",
            plan.dir.file_name().map_or_else(
                || plan.dir.display().to_string(),
                |n| n.to_string_lossy().into_owned()
            )
        ),
    ))
}
