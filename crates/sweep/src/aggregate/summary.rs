//! `sweep_summary.json`: every configuration's metrics over its seeds ([`Metric`]: mean ± t
//! interval), the tests across seeds, the goal rows and the provenance; [`summarise`] makes it
//! from a finished sweep folder, [`read_summary_file`] reads one back.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use legible_stats::{MeanCi, mean_ci};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::comparisons::{SeedTest, comparisons, derive_test_fields, seed_test};
use super::load::{add_failure_anatomy, read_run_summary};
use super::{LEVEL, shape};
use crate::error::{Error, Result, io};
use crate::goal::{GoalRow, goal_rows};
use crate::plan::Plan;
use crate::provenance::ProvenanceSummary;
use crate::spec::StudyKind;

/// One number over seeds.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Metric {
    /// Per seed (the configuration's seed order); None where the run has no number there.
    pub values: Vec<Option<f64>>,
    /// Seeds with a number.
    pub n: usize,
    /// Their mean (None when n = 0).
    pub mean: Option<f64>,
    /// Sample standard deviation and the t interval (None when n < 2).
    pub ci: Option<MeanCi>,
}

impl Metric {
    pub(crate) fn new(values: Vec<Option<f64>>) -> Self {
        let x: Vec<f64> = values.iter().flatten().copied().collect();
        let mean = (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64);
        let ci = mean_ci(&x, LEVEL).ok();
        Self {
            n: x.len(),
            mean: ci.map(|c| c.mean).or(mean),
            values,
            ci,
        }
    }

    pub(crate) fn cell(&self) -> String {
        match (self.mean, &self.ci) {
            (_, Some(c)) => format!("{:.4} ± {:.4}", c.mean, c.half_width),
            (Some(m), None) => format!("{m:.4}"),
            _ => "n/a".into(),
        }
    }
}

/// One configuration over its seeds.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ConfigSummary {
    /// Its id (the overrides).
    pub id: String,
    /// The overrides.
    pub overrides: BTreeMap<String, Value>,
    /// The seeds, in the sweep file's order.
    pub seeds: Vec<u64>,
    /// Metric path (dotted, e.g. `algorithms.GLMM.legibility_mean`) → over seeds.
    pub metrics: BTreeMap<String, Metric>,
}

/// `sweep_summary.json`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SweepSummary {
    /// The study.
    pub study: StudyKind,
    /// Confidence level of the intervals.
    pub level: f64,
    /// What made the runs ([`crate::provenance`]); `None` only in a summary read back from a
    /// sweep aggregated before provenance was compared.
    #[serde(default)]
    pub provenance: Option<ProvenanceSummary>,
    /// Every configuration.
    pub configurations: Vec<ConfigSummary>,
    /// Tests across seeds.
    pub tests: Vec<SeedTest>,
    /// The trade-off goal of issue 15, per diffusion setting ([`crate::goal`]); absent when no
    /// configuration has the diffusion actor.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub goal: Vec<GoalRow>,
    /// What was not aggregated: path → why.
    pub skipped: BTreeMap<String, String>,
}

/// Read a sweep's `sweep_summary.json` back (also one written by an older `aggregate`: its
/// missing fields are derived again, its provenance is `None`).
pub fn read_summary_file(file: &Path) -> Result<SweepSummary> {
    let bytes = std::fs::read(file).map_err(io(file, "read"))?;
    let mut s: SweepSummary = serde_json::from_slice(&bytes).map_err(|source| Error::Json {
        file: file.to_path_buf(),
        source,
    })?;
    derive_test_fields(&mut s.tests);
    Ok(s)
}

/// Aggregate the finished runs of `plan` (every run must have its completion marker).
pub fn summarise(plan: &Plan) -> Result<SweepSummary> {
    let missing: Vec<String> = plan.pending().iter().map(|r| r.id.clone()).collect();
    if !missing.is_empty() {
        return Err(Error::Unfinished { missing });
    }
    let study = plan.manifest.study;
    let excluded = shape(study).excluded;
    let mut order: Vec<String> = Vec::new();
    let mut groups: BTreeMap<String, Vec<&crate::spec::Run>> = BTreeMap::new();
    for r in plan.runs() {
        if !groups.contains_key(&r.config_id) {
            order.push(r.config_id.clone());
        }
        groups.entry(r.config_id.clone()).or_default().push(r);
    }
    let mut skipped = BTreeMap::new();
    for e in excluded {
        skipped.insert(
            (*e).to_string(),
            "input or timing, not a result".to_string(),
        );
    }
    let mut configurations = Vec::new();
    let mut tests = Vec::new();
    for id in &order {
        let runs = &groups[id];
        let mut summaries = Vec::new();
        let mut flat = Vec::new();
        for r in runs {
            let file = plan.run_dir(r).join("summary.json");
            let (v, mut out) = read_run_summary(&file, excluded, &mut skipped)?;
            if study == StudyKind::Glmm {
                add_failure_anatomy(&plan.run_dir(r), &mut out, &mut skipped)?;
            }
            flat.push(out);
            summaries.push(v);
        }
        let paths: BTreeSet<&String> = flat.iter().flat_map(|f| f.keys()).collect();
        let metrics = paths
            .into_iter()
            .map(|p| {
                let values = flat.iter().map(|f| f.get(p).copied()).collect();
                (p.clone(), Metric::new(values))
            })
            .collect();
        let seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
        for c in comparisons(study, &summaries) {
            tests.extend(seed_test(id, &seeds, &summaries, &c));
        }
        configurations.push(ConfigSummary {
            id: id.clone(),
            overrides: runs[0].overrides.clone(),
            seeds,
            metrics,
        });
    }
    derive_test_fields(&mut tests);
    let goal = match study {
        StudyKind::Glmm => configurations.iter().flat_map(goal_rows).collect(),
        StudyKind::Busch => Vec::new(),
    };
    let records = plan
        .runs()
        .iter()
        .map(|r| Ok((r.id.clone(), study_kit::Provenance::read(&plan.run_dir(r))?)))
        .collect::<Result<Vec<_>>>()?;
    Ok(SweepSummary {
        study,
        level: LEVEL,
        provenance: Some(ProvenanceSummary::new(&records)),
        configurations,
        tests,
        goal,
        skipped,
    })
}

/// The sides of a table or figure for the metric `m`: (name, metric path) per algorithm (GLMM:
/// every `algorithms.<name>.<m>`; a name may contain dots: `GLMM OOD latent (q=0.5)`) or
/// experiment (Busch: every `<name>.<m>`) of the first configuration, in its metric order.
pub(crate) fn series(summary: &SweepSummary, m: &str) -> Vec<(String, String)> {
    let first = summary.configurations.first();
    let mut names: Vec<String> = Vec::new();
    let prefix = shape(summary.study).prefix;
    if let Some(c) = first {
        for p in c.metrics.keys() {
            if let Some(rest) = p.strip_prefix(prefix)
                && let Some(name) = rest.strip_suffix(&format!(".{m}"))
                && !names.contains(&name.to_string())
            {
                names.push(name.to_string());
            }
        }
    }
    names
        .into_iter()
        .map(|n| (n.clone(), format!("{prefix}{n}.{m}")))
        .collect()
}
