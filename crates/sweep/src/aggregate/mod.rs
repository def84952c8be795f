//! `aggregate`: per configuration (the runs that differ only in seed), mean ± 95 % CI (Student t)
//! over seeds of every scalar number in the runs' `summary.json`; tests across seeds; written as
//! `sweep_summary.json` (deterministic: no timestamps, no paths), `tables.txt`, `tables.md` and
//! the figures `sweep_<metric>.{svg,png}`.
//!
//! What is skipped, and recorded under `skipped` in `sweep_summary.json`: arrays (per-rollout
//! legibility, learning curves, training histories, paths, comparisons: the tests below use the
//! per-rollout arrays they need), booleans, strings and nulls, and the inputs and timings
//! (GLMM `config`, `paper`, `seed`; Busch `seed`, `wall_time_s`).
//!
//! Tests across seeds (the seed is the unit):
//! * GLMM: GLMM vs VAE and GLMM vs G-VAE on `legibility_mean`, `posterior_legibility_mean` and
//!   `success_rate`: the per-seed paired differences (mean ± 95 % t interval, and on how many
//!   seeds the difference is positive) with the Wilcoxon signed-rank test over seeds (paired by
//!   seed; exact p for small n) — the headline test — and, labelled as the paper's test, Welch's
//!   test pooled over every rollout of all seeds (successful rollouts' legibility; success as 1/0
//!   per rollout), which treats the rollouts as independent. GLMM at other proposal counts
//!   (`GLMM (N=8)`, the study's `other_proposal_counts`) is tested the same way, in the order the
//!   runs list it.
//! * Every configuration's tests are one family: beside each raw p (Wilcoxon and pooled Welch,
//!   each its own family) is its Holm-adjusted p over the tests of that configuration
//!   ([`legible_stats::holm_adjust`]).
//! * Busch: Experiment A (DMP) vs B (viapoint) on `optimisation_change_percent` (the change of
//!   normalised T_subject from habituation end to optimisation end) per seed, Wilcoxon over seeds,
//!   and the pooled Welch test over every observer's `observer_drop_percent`.
//!
//! A GLMM sweep with the diffusion actor also gets the trade-off goal of issue 15 per diffusion
//! setting ([`crate::goal`]) and the legibility-against-success frontier figures.
//!
//! Each run's `provenance.json` (commit, build, CPU, instruction set, jobs) is read and compared
//! ([`crate::provenance`]): `sweep_summary.json` lists the values, and the tables say in their first
//! line whether the runs differ and how many have no record.
//!
//! One concept per file: `load` (reading a run's records and flattening its `summary.json`),
//! `summary` (the `sweep_summary.json` types and the per-configuration aggregation),
//! `comparisons` (the tests across seeds and their Holm families), `glmm` and `busch` (what each
//! study's records look like: algorithm names, measures, the columns and figures of each study),
//! `tables` (`tables.txt`, `tables.md`), `figures` (metric against the swept value) and
//! `frontier` (legibility against success, the diffusion actor).

mod busch;
mod comparisons;
mod figures;
mod frontier;
mod glmm;
mod load;
mod summary;
mod tables;

use std::path::PathBuf;

pub use busch::robustness_md;
pub use comparisons::{SeedTest, derive_test_fields};
pub(crate) use glmm::algorithm_names;
pub use glmm::{LEGIBILITY_MEASURES, LegibilityMeasure};
pub use summary::{ConfigSummary, Metric, SweepSummary, read_summary_file, summarise};
pub use tables::{provenance_lines, tables_md, tables_txt};

use crate::error::Result;
use crate::plan::Plan;
use crate::spec::StudyKind;

/// The confidence level of every interval.
pub const LEVEL: f64 = 0.95;

/// What `aggregate` wrote.
#[derive(Clone, Debug)]
pub struct Written {
    /// The summary.
    pub summary: SweepSummary,
    /// The files.
    pub files: Vec<PathBuf>,
}

/// What the records of one study look like to the aggregation: the paths left out, where the
/// per-algorithm (GLMM) or per-experiment (Busch) objects sit, the figures' metrics and the
/// headline columns of `tables.md` ([`glmm::SHAPE`], [`busch::SHAPE`]).
pub(crate) struct Shape {
    /// Top-level keys of `summary.json` that are inputs or timings, not results.
    pub excluded: &'static [&'static str],
    /// The prefix of a side's metrics: `algorithms.` (GLMM) or nothing (Busch).
    pub prefix: &'static str,
    /// The metrics drawn against the swept value, one figure each.
    pub figure_metrics: &'static [&'static str],
    /// The headline columns of `tables.md` (the first is always shown; a later one no run has
    /// is left out).
    pub table_columns: &'static [&'static str],
    /// The heading of the side column in `tables.md`.
    pub side_heading: &'static str,
}

/// The shape of `study`'s records.
pub(crate) fn shape(study: StudyKind) -> &'static Shape {
    match study {
        StudyKind::Glmm => &glmm::SHAPE,
        StudyKind::Busch => &busch::SHAPE,
    }
}

/// Aggregate and write `sweep_summary.json`, `tables.txt`, `tables.md` and the figures into the
/// sweep folder, each atomically.
pub fn aggregate(plan: &Plan) -> Result<Written> {
    let summary = summarise(plan)?;
    let mut files = vec![
        plan.dir.join("sweep_summary.json"),
        plan.dir.join("tables.txt"),
        plan.dir.join("tables.md"),
    ];
    study_kit::fs::write_json_atomic(&files[0], &summary)?;
    study_kit::fs::write_atomic(&files[1], tables_txt(&summary).as_bytes())?;
    study_kit::fs::write_atomic(&files[2], tables_md(&summary).as_bytes())?;
    files.extend(figures::figures(&summary, &plan.dir)?);
    files.extend(figures::failure_figures(&summary, &plan.dir)?);
    files.extend(frontier::frontier_figures(&summary, &plan.dir)?);
    if summary.study == StudyKind::Busch {
        let file = plan.dir.join("robustness.md");
        study_kit::fs::write_atomic(&file, robustness_md(plan)?.as_bytes())?;
        files.push(file);
    }
    Ok(Written { summary, files })
}
