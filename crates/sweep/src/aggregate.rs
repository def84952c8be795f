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
//!   ([`glmm_metrics::stats::holm_adjust`]).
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

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glmm_metrics::stats::{
    MeanCi, PMethod, TestResult, holm_adjust, mean_ci, welch_t_test, wilcoxon_signed_rank,
};
use legible_figures::{
    Line, LineChart, LineChartStyle, LinePoint, ScatterChart, ScatterGroup, ScatterPoint,
    write_line_chart, write_scatter_chart,
};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result, io};
use crate::goal::{GoalRow, goal_md, goal_rows};
use crate::plan::Plan;
use crate::provenance::ProvenanceSummary;
use crate::spec::StudyKind;

/// The confidence level of every interval.
pub const LEVEL: f64 = 0.95;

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

/// A comparison across seeds.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SeedTest {
    /// The configuration.
    pub config_id: String,
    /// First side (GLMM; Busch experiment A).
    pub a: String,
    /// Second side (a baseline; Busch experiment B).
    pub b: String,
    /// The per-seed metric compared.
    pub metric: String,
    /// Seeds where both sides have it.
    pub seeds: Vec<u64>,
    /// a − b per seed.
    pub differences: Vec<f64>,
    /// Mean ± CI of the differences.
    pub mean_difference: Metric,
    /// Seeds whose difference is positive (a above b).
    #[serde(default)]
    pub n_positive: usize,
    /// Wilcoxon signed-rank over seeds (paired by seed).
    pub wilcoxon: Option<TestResult>,
    /// Why there is no Wilcoxon result.
    pub wilcoxon_note: Option<String>,
    /// The Wilcoxon p Holm-adjusted over the configuration's tests that have one.
    #[serde(default)]
    pub wilcoxon_holm: Option<f64>,
    /// How many tests that family has.
    #[serde(default)]
    pub wilcoxon_family: usize,
    /// The pooled per-item values the Welch test compares (GLMM: rollout legibility; Busch:
    /// observer drop %).
    pub pooled_metric: String,
    /// Items pooled on each side.
    pub pooled_n: [usize; 2],
    /// Welch's t-test on the pooled items.
    pub pooled_welch: Option<TestResult>,
    /// Why there is no Welch result.
    pub pooled_note: Option<String>,
    /// The pooled Welch p Holm-adjusted over the configuration's tests that have one.
    #[serde(default)]
    pub pooled_welch_holm: Option<f64>,
    /// How many tests that family has.
    #[serde(default)]
    pub pooled_family: usize,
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

/// What `aggregate` wrote.
#[derive(Clone, Debug)]
pub struct Written {
    /// The summary.
    pub summary: SweepSummary,
    /// The files.
    pub files: Vec<PathBuf>,
}

fn excluded(study: StudyKind) -> &'static [&'static str] {
    match study {
        StudyKind::Glmm => &["config", "paper", "seed"],
        StudyKind::Busch => &["seed", "wall_time_s"],
    }
}

fn flatten(
    v: &Value,
    path: &str,
    out: &mut BTreeMap<String, f64>,
    skipped: &mut BTreeMap<String, String>,
) {
    let mut skip = |why: &str| {
        skipped
            .entry(path.to_string())
            .or_insert_with(|| why.to_string());
    };
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) => {
                out.insert(path.to_string(), x);
            }
            None => skip("number not representable as f64"),
        },
        Value::Object(m) => {
            for (k, x) in m {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                if PROVENANCE.contains(&k.as_str()) {
                    skipped
                        .entry(p)
                        .or_insert_with(|| "how the run went, not a result".to_string());
                    continue;
                }
                flatten(x, &p, out, skipped);
            }
        }
        Value::Array(items) => match named_items(items) {
            // one object per model or algorithm (GLMM `training`, the diagnostics' rows): each
            // is flattened under its name, e.g. `training.classifier.held_out.early`
            Some(named) => {
                for (name, item) in named {
                    flatten(&item, &format!("{path}.{name}"), out, skipped);
                }
            }
            None => skip("array"),
        },
        Value::Bool(_) => skip("boolean"),
        Value::String(_) => skip("string"),
        Value::Null => {}
    }
}

/// Keys, at any depth, that say how a run went rather than what it found (a resumed GLMM model's
/// `resumed_from_epoch`): an interrupted and resumed sweep aggregates to the same bytes.
const PROVENANCE: [&str; 1] = ["resumed_from_epoch"];

/// The keys that name an object in an array of rows.
const NAME_KEYS: [&str; 3] = ["model", "name", "algorithm"];

/// When every item of `items` is an object with the same one of [`NAME_KEYS`] holding a string,
/// and the names are distinct: (name, the object without that key) per item.
fn named_items(items: &[Value]) -> Option<Vec<(String, Value)>> {
    let first = items.first()?.as_object()?;
    let key = NAME_KEYS
        .into_iter()
        .find(|k| first.get(*k).is_some_and(Value::is_string))?;
    let mut seen = BTreeSet::new();
    items
        .iter()
        .map(|it| {
            let mut m = it.as_object()?.clone();
            let name = m.remove(key)?.as_str()?.to_string();
            seen.insert(name.clone())
                .then_some((name, Value::Object(m)))
        })
        .collect()
}

fn read_summary(file: &Path) -> Result<Value> {
    let bytes = std::fs::read(file).map_err(io(file, "read"))?;
    serde_json::from_slice(&bytes).map_err(|source| Error::Json {
        file: file.to_path_buf(),
        source,
    })
}

fn number_array(v: &Value, path: &[&str]) -> Option<Vec<f64>> {
    let mut cur = v;
    for p in path {
        cur = cur.get(p)?;
    }
    cur.as_array()?.iter().map(Value::as_f64).collect()
}

fn number(v: &Value, path: &[&str]) -> Option<f64> {
    let mut cur = v;
    for p in path {
        cur = cur.get(p)?;
    }
    cur.as_f64()
}

/// What the pooled Welch test compares.
#[derive(Clone, Copy)]
enum Pooled {
    /// The array at this path under the side's object (per-rollout legibility, per-observer drop).
    Array(&'static str),
    /// Every rollout as 1 (success) or 0, from the side's `n_successes` of `n_rollouts`.
    Successes,
}

impl Pooled {
    fn name(self) -> &'static str {
        match self {
            Pooled::Array(p) => p,
            Pooled::Successes => "success (1/0 per rollout)",
        }
    }

    fn items(self, summary: &Value, side: &[&str]) -> Vec<f64> {
        let at = |m: &'static str| -> Vec<&str> {
            let mut q = side.to_vec();
            q.push(m);
            q
        };
        match self {
            Pooled::Array(p) => number_array(summary, &at(p)).unwrap_or_default(),
            Pooled::Successes => {
                match (
                    number(summary, &at("n_successes")),
                    number(summary, &at("n_rollouts")),
                ) {
                    (Some(k), Some(n)) if k >= 0.0 && n >= k => {
                        let (k, n) = (k as usize, n as usize);
                        let mut v = vec![1.0; k];
                        v.resize(n, 0.0);
                        v
                    }
                    _ => Vec::new(),
                }
            }
        }
    }
}

/// The pairs (a, b) compared per study, the per-seed metric, and the pooled items.
struct Comparison {
    a: String,
    b: &'static str,
    /// path of the per-seed number under the side's object
    metric: &'static str,
    /// what the pooled test compares
    pooled: Pooled,
    /// the side's object: `algorithms.<side>` (GLMM) or `<side>` (Busch)
    prefix: Option<&'static str>,
}

/// The GLMM algorithms compared with the baselines: "GLMM", then every "GLMM (N=…)" of the
/// configuration's runs (by N).
fn glmm_sides(summaries: &[Value]) -> Vec<String> {
    let mut at_n: BTreeMap<u64, String> = BTreeMap::new();
    for s in summaries {
        let Some(algs) = s.get("algorithms").and_then(Value::as_object) else {
            continue;
        };
        for name in algs.keys() {
            let n = name
                .strip_prefix("GLMM (N=")
                .and_then(|r| r.strip_suffix(')'))
                .and_then(|n| n.parse::<u64>().ok());
            if let Some(n) = n {
                at_n.insert(n, name.clone());
            }
        }
    }
    std::iter::once("GLMM".to_string())
        .chain(at_n.into_values())
        .collect()
}

fn comparisons(study: StudyKind, summaries: &[Value]) -> Vec<Comparison> {
    match study {
        // both legibility measures, Eq. 8 (the paper's) and the Dragan posterior one, and success
        StudyKind::Glmm => {
            let sides = glmm_sides(summaries);
            let mut v = Vec::new();
            for a in &sides {
                for (metric, pooled) in [
                    ("legibility_mean", Pooled::Array("legibility")),
                    (
                        "posterior_legibility_mean",
                        Pooled::Array("posterior_legibility"),
                    ),
                    ("success_rate", Pooled::Successes),
                ] {
                    for b in ["VAE", "G-VAE"] {
                        v.push(Comparison {
                            a: a.clone(),
                            b,
                            metric,
                            pooled,
                            prefix: Some("algorithms"),
                        });
                    }
                }
            }
            v
        }
        StudyKind::Busch => vec![Comparison {
            a: "A".into(),
            b: "B",
            metric: "optimisation_change_percent",
            pooled: Pooled::Array("observer_drop_percent"),
            prefix: None,
        }],
    }
}

fn side<'a>(c: &Comparison, name: &'a str) -> Vec<&'a str> {
    match c.prefix {
        Some(p) => vec![p, name],
        None => vec![name],
    }
}

fn seed_test(
    config_id: &str,
    seeds: &[u64],
    summaries: &[Value],
    c: &Comparison,
) -> Option<SeedTest> {
    let (pa, pb) = (side(c, &c.a), side(c, c.b));
    let with = |p: &[&str], m: &str| {
        let mut q = p.to_vec();
        q.push(m);
        q.into_iter().map(str::to_string).collect::<Vec<_>>()
    };
    // only where both sides have the metric in some run, if only as null (no successes): Busch
    // without experiment B, or summaries written before the second legibility measure existed,
    // get no test
    let present = |p: &[String]| {
        summaries
            .iter()
            .any(|s| p.iter().try_fold(s, |v, k| v.get(k)).is_some())
    };
    if !present(&with(&pa, c.metric)) || !present(&with(&pb, c.metric)) {
        return None;
    }
    let (ma, mb) = (with(&pa, c.metric), with(&pb, c.metric));
    let (mut xs, mut ys, mut used) = (Vec::new(), Vec::new(), Vec::new());
    for (s, &seed) in summaries.iter().zip(seeds) {
        let ra: Vec<&str> = ma.iter().map(String::as_str).collect();
        let rb: Vec<&str> = mb.iter().map(String::as_str).collect();
        if let (Some(x), Some(y)) = (number(s, &ra), number(s, &rb)) {
            xs.push(x);
            ys.push(y);
            used.push(seed);
        }
    }
    let differences: Vec<f64> = xs.iter().zip(&ys).map(|(x, y)| x - y).collect();
    let (wilcoxon, wilcoxon_note) = match wilcoxon_signed_rank(&xs, &ys) {
        Ok(t) => (Some(t), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let (mut pa_items, mut pb_items) = (Vec::new(), Vec::new());
    for s in summaries {
        pa_items.extend(c.pooled.items(s, &pa));
        pb_items.extend(c.pooled.items(s, &pb));
    }
    let (pooled_welch, pooled_note) = match welch_t_test(&pa_items, &pb_items) {
        Ok(t) => (Some(t), None),
        Err(e) => (None, Some(e.to_string())),
    };
    Some(SeedTest {
        config_id: config_id.to_string(),
        a: c.a.clone(),
        b: c.b.to_string(),
        metric: c.metric.to_string(),
        seeds: used,
        mean_difference: Metric::new(differences.iter().map(|d| Some(*d)).collect()),
        n_positive: differences.iter().filter(|d| **d > 0.0).count(),
        differences,
        wilcoxon,
        wilcoxon_note,
        wilcoxon_holm: None,
        wilcoxon_family: 0,
        pooled_metric: c.pooled.name().to_string(),
        pooled_n: [pa_items.len(), pb_items.len()],
        pooled_welch,
        pooled_note,
        pooled_welch_holm: None,
        pooled_family: 0,
    })
}

/// Holm-adjust the tests of one configuration: the Wilcoxon p's as one family and the pooled
/// Welch p's as another, each over the tests that have that p.
fn adjust_family(tests: &mut [SeedTest]) {
    type Get = fn(&SeedTest) -> Option<f64>;
    type Set = fn(&mut SeedTest, Option<f64>, usize);
    let families: [(Get, Set); 2] = [
        (
            |t| t.wilcoxon.as_ref().map(|w| w.p_value),
            |t, p, k| {
                t.wilcoxon_holm = p;
                t.wilcoxon_family = k;
            },
        ),
        (
            |t| t.pooled_welch.as_ref().map(|w| w.p_value),
            |t, p, k| {
                t.pooled_welch_holm = p;
                t.pooled_family = k;
            },
        ),
    ];
    for (get, set) in families {
        let idx: Vec<usize> = (0..tests.len())
            .filter(|&i| get(&tests[i]).is_some())
            .collect();
        let p: Vec<f64> = idx.iter().filter_map(|&i| get(&tests[i])).collect();
        let adjusted = holm_adjust(&p).unwrap_or_default();
        for t in tests.iter_mut() {
            set(t, None, idx.len());
        }
        for (&i, a) in idx.iter().zip(adjusted) {
            set(&mut tests[i], Some(a), idx.len());
        }
    }
}

/// Fill in what is derived from the tests (seeds positive, the Holm-adjusted p's per
/// configuration): [`summarise`] does it, and so does [`read_summary_file`] for a
/// `sweep_summary.json` written before these fields existed.
pub fn derive_test_fields(tests: &mut [SeedTest]) {
    for t in tests.iter_mut() {
        t.n_positive = t.differences.iter().filter(|d| **d > 0.0).count();
    }
    let mut start = 0;
    while start < tests.len() {
        let id = tests[start].config_id.clone();
        let end = start
            + tests[start..]
                .iter()
                .take_while(|t| t.config_id == id)
                .count();
        adjust_family(&mut tests[start..end]);
        start = end;
    }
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
    let mut order: Vec<String> = Vec::new();
    let mut groups: BTreeMap<String, Vec<&crate::spec::Run>> = BTreeMap::new();
    for r in plan.runs() {
        if !groups.contains_key(&r.config_id) {
            order.push(r.config_id.clone());
        }
        groups.entry(r.config_id.clone()).or_default().push(r);
    }
    let mut skipped = BTreeMap::new();
    for e in excluded(study) {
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
            let mut v = read_summary(&file)?;
            if let Value::Object(m) = &mut v {
                for e in excluded(study) {
                    m.remove(*e);
                }
            } else {
                return Err(Error::BadSummary {
                    file,
                    reason: "is not a JSON object".into(),
                });
            }
            let mut out = BTreeMap::new();
            flatten(&v, "", &mut out, &mut skipped);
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

/// The series of a figure: (label, metric path) per line, for the metric `m`: every
/// `algorithms.<name>.<m>` (GLMM; a name may contain dots: `GLMM OOD latent (q=0.5)`) or `<name>.<m>`
/// (Busch) of the first configuration.
fn series(summary: &SweepSummary, m: &str) -> Vec<(String, String)> {
    let first = summary.configurations.first();
    let mut names: Vec<String> = Vec::new();
    let prefix = match summary.study {
        StudyKind::Glmm => "algorithms.",
        StudyKind::Busch => "",
    };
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

/// The metrics drawn, per study.
fn figure_metrics(study: StudyKind) -> &'static [&'static str] {
    match study {
        StudyKind::Glmm => &[
            "legibility_mean",
            "posterior_legibility_mean",
            "success_rate",
        ],
        StudyKind::Busch => &["optimisation_change_percent"],
    }
}

/// The x axis: numeric when one override path varies and all its values are numbers (log10 when
/// they are positive and span at least a factor 100), else one category per configuration.
fn x_axis(summary: &SweepSummary) -> (Vec<f64>, String, Option<Vec<String>>) {
    let cfgs = &summary.configurations;
    let varying: Vec<&String> = cfgs
        .first()
        .map(|c| {
            c.overrides
                .keys()
                .filter(|k| {
                    cfgs.iter()
                        .any(|d| d.overrides.get(*k) != c.overrides.get(*k))
                })
                .collect()
        })
        .unwrap_or_default();
    let all_same_keys = cfgs.iter().all(|c| {
        cfgs.first()
            .is_some_and(|f| f.overrides.keys().eq(c.overrides.keys()))
    });
    if varying.len() == 1 && all_same_keys {
        let path = varying[0];
        let xs: Option<Vec<f64>> = cfgs.iter().map(|c| c.overrides[path].as_f64()).collect();
        if let Some(xs) = xs {
            let (lo, hi) = xs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            if lo > 0.0 && hi / lo >= 100.0 {
                return (
                    xs.iter().map(|x| x.log10()).collect(),
                    format!("log10({path})"),
                    None,
                );
            }
            return (xs, path.clone(), None);
        }
    }
    let labels: Vec<String> = cfgs.iter().map(|c| c.id.clone()).collect();
    (
        (0..cfgs.len()).map(|i| i as f64).collect(),
        "configuration".into(),
        Some(labels),
    )
}

fn figures(summary: &SweepSummary, dir: &Path) -> Result<Vec<PathBuf>> {
    let (xs, x_desc, x_labels) = x_axis(summary);
    let mut files = Vec::new();
    for m in figure_metrics(summary.study) {
        let series = series(summary, m);
        // on a categorical axis the series are spread a little around each category, so that
        // their CI bars do not hide each other
        let n_series = series.len() as f64;
        let lines: Vec<Line> = series
            .into_iter()
            .enumerate()
            .map(|(k, (label, path))| {
                let dodge = if x_labels.is_some() && n_series > 1.0 {
                    0.3 * (k as f64 / (n_series - 1.0) - 0.5)
                } else {
                    0.0
                };
                let mut points: Vec<LinePoint> = summary
                    .configurations
                    .iter()
                    .zip(&xs)
                    .filter_map(|(c, &x)| {
                        let metric = c.metrics.get(&path)?;
                        Some(LinePoint {
                            x: x + dodge,
                            y: metric.mean?,
                            band: metric.ci.map(|ci| (ci.low, ci.high)),
                        })
                    })
                    .collect();
                points.sort_by(|a, b| a.x.total_cmp(&b.x));
                Line { label, points }
            })
            .filter(|l| !l.points.is_empty())
            .collect();
        if lines.is_empty() {
            continue;
        }
        let style = LineChartStyle {
            title: format!("{m}: mean and {:.0} % CI over seeds", 100.0 * LEVEL),
            x_desc: x_desc.clone(),
            y_desc: m.to_string(),
            x_labels: x_labels.clone(),
            ..Default::default()
        };
        let (svg, png) = write_line_chart(
            dir.join(format!("sweep_{m}")),
            (800, 500),
            &LineChart { lines, style },
        )?;
        files.push(svg);
        files.push(png);
    }
    Ok(files)
}

/// The algorithms of a GLMM configuration (the `algorithms.<name>.success_rate` metrics).
pub(crate) fn algorithm_names(c: &ConfigSummary) -> Vec<String> {
    c.metrics
        .keys()
        .filter_map(|k| k.strip_prefix("algorithms.")?.strip_suffix(".success_rate"))
        .map(str::to_string)
        .collect()
}

/// The frontier figures of a GLMM configuration with the diffusion actor (issue 15; the
/// paper's §7 trade-off): legibility (Eq. 8, and the Dragan posterior measure) against success,
/// every algorithm and every guidance weight a point with its 95 % CI over seeds on both axes.
/// Classifier guidance and classifier-free guidance are each joined in the order of their
/// weight. Written as `sweep_frontier_{eq8,posterior}[_<k>].{svg,png}` (`_<k>`, the
/// configuration's index, when the sweep has several); configurations without a diffusion
/// algorithm get none.
fn frontier_figures(summary: &SweepSummary, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    if summary.study != StudyKind::Glmm {
        return Ok(files);
    }
    let several = summary.configurations.len() > 1;
    for (k, c) in summary.configurations.iter().enumerate() {
        let names = algorithm_names(c);
        if !names.iter().any(|n| n.starts_with("Diffusion")) {
            continue;
        }
        for (measure, file, y_desc) in [
            ("legibility_mean", "eq8", "Eq. 8 legibility (normalised)"),
            (
                "posterior_legibility_mean",
                "posterior",
                "Dragan legibility, integral of P(g* | ξ)",
            ),
        ] {
            let point = |name: &str, label: String| -> Option<ScatterPoint> {
                let sx = c.metrics.get(&format!("algorithms.{name}.success_rate"))?;
                let ly = c.metrics.get(&format!("algorithms.{name}.{measure}"))?;
                let bar = |m: &Metric| m.ci.map(|ci| (ci.low, ci.high));
                Some(ScatterPoint {
                    label,
                    x: sx.mean?,
                    y: ly.mean?,
                    x_bar: bar(sx),
                    y_bar: bar(ly),
                })
            };
            // the points of one guidance method, by weight, labelled `<label_key>=<w>`
            let weighted = |prefix: &str, key: &str, label_key: &str| -> Vec<ScatterPoint> {
                let mut v: Vec<(f64, ScatterPoint)> = names
                    .iter()
                    .filter_map(|n| {
                        let w: f64 = n
                            .strip_prefix(prefix)?
                            .strip_prefix(key)?
                            .strip_suffix(')')?
                            .parse()
                            .ok()?;
                        point(n, format!("{label_key}={w}")).map(|p| (w, p))
                    })
                    .collect();
                v.sort_by(|a, b| a.0.total_cmp(&b.0));
                v.into_iter().map(|(_, p)| p).collect()
            };
            let others = |diffusion: bool| -> Vec<ScatterPoint> {
                names
                    .iter()
                    .filter(|n| {
                        n.starts_with("Diffusion") == diffusion
                            && !n.starts_with("Diffusion CG (")
                            && !n.starts_with("Diffusion CFG (")
                    })
                    .filter_map(|n| point(n, n.clone()))
                    .collect()
            };
            let groups: Vec<ScatterGroup> = [
                ("VAE, G-VAE, GLMM and its variants", others(false), false),
                ("diffusion: unguided, best-of-N", others(true), false),
                (
                    "diffusion + classifier guidance (w)",
                    weighted("Diffusion CG (", "w=", "w"),
                    true,
                ),
                (
                    "diffusion + classifier-free guidance (γ)",
                    weighted("Diffusion CFG (", "scale=", "γ"),
                    true,
                ),
            ]
            .into_iter()
            .filter(|(_, points, _)| !points.is_empty())
            .map(|(label, points, joined)| ScatterGroup {
                label: label.into(),
                points,
                joined,
            })
            .collect();
            if groups.is_empty() {
                continue;
            }
            let stem = if several {
                format!("sweep_frontier_{file}_{k}")
            } else {
                format!("sweep_frontier_{file}")
            };
            let chart = ScatterChart {
                groups,
                title: format!(
                    "{}: legibility against success, mean and {:.0} % CI over {} seeds",
                    c.id,
                    100.0 * LEVEL,
                    c.seeds.len()
                ),
                x_desc: "success rate".into(),
                y_desc: y_desc.into(),
            };
            let (svg, png) = write_scatter_chart(dir.join(stem), (1000, 700), &chart)?;
            files.push(svg);
            files.push(png);
        }
    }
    Ok(files)
}

fn p_cell(t: &Option<TestResult>, note: &Option<String>) -> String {
    match (t, note) {
        (Some(t), _) if t.method == PMethod::Normal => {
            format!("{:.3e} (normal approx.)", t.p_value)
        }
        (Some(t), _) => format!("{:.3e}", t.p_value),
        (None, Some(n)) => format!("n/a ({n})"),
        _ => "n/a".into(),
    }
}

fn holm_cell(p: Option<f64>) -> String {
    p.map_or("n/a".into(), |p| format!("{p:.3e}"))
}

/// The provenance lines of the summary (a summary read back from a sweep aggregated before
/// provenance was compared says so).
pub fn provenance_lines(s: &SweepSummary) -> Vec<String> {
    match &s.provenance {
        Some(p) => p.lines(),
        None => vec![
            "provenance: not compared (this summary was aggregated before sweeps read the runs' provenance.json)"
                .to_string(),
        ],
    }
}

/// "6 tests per configuration", or each configuration's count when they differ.
fn family_sizes(s: &SweepSummary) -> String {
    let mut sizes: Vec<(String, usize)> = Vec::new();
    for t in &s.tests {
        match sizes.iter_mut().find(|(id, _)| *id == t.config_id) {
            Some((_, n)) => *n += 1,
            None => sizes.push((t.config_id.clone(), 1)),
        }
    }
    let word = |n: usize| if n == 1 { "test" } else { "tests" };
    match sizes.first() {
        Some((_, n)) if sizes.iter().all(|(_, m)| m == n) => {
            format!("{n} {} per configuration", word(*n))
        }
        _ => sizes
            .iter()
            .map(|(id, n)| format!("{n} {} in {id}", word(*n)))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// `tables.txt`: the provenance, every metric of every configuration, then the tests.
pub fn tables_txt(s: &SweepSummary) -> String {
    let mut t = String::new();
    for line in provenance_lines(s) {
        let _ = writeln!(t, "{line}");
    }
    t.push('\n');
    for c in &s.configurations {
        let seeds: Vec<String> = c.seeds.iter().map(u64::to_string).collect();
        let _ = writeln!(
            t,
            "== {} (seeds {}; mean ± {:.0} % CI half width)",
            c.id,
            seeds.join(", "),
            100.0 * s.level
        );
        let w = c.metrics.keys().map(String::len).max().unwrap_or(0);
        for (p, m) in &c.metrics {
            let range =
                m.ci.map(|ci| format!("[{:.4}, {:.4}]", ci.low, ci.high))
                    .unwrap_or_default();
            let _ = writeln!(t, "{p:<w$}  n={}  {}  {range}", m.n, m.cell());
        }
        t.push('\n');
    }
    if !s.tests.is_empty() {
        let _ = writeln!(
            t,
            "== tests across seeds (the seed is the unit; Holm-adjusted over the {})",
            family_sizes(s)
        );
        for x in &s.tests {
            let _ = writeln!(
                t,
                "{}: {} vs {} on {}: difference {} over {} seeds, positive on {} of {}; Wilcoxon p = {} (Holm {}); \
                 the paper's test (pooled rollouts; treats rollouts as independent): Welch on {} (n = {} vs {}) p = {} (Holm {})",
                x.config_id,
                x.a,
                x.b,
                x.metric,
                x.mean_difference.cell(),
                x.seeds.len(),
                x.n_positive,
                x.seeds.len(),
                p_cell(&x.wilcoxon, &x.wilcoxon_note),
                holm_cell(x.wilcoxon_holm),
                x.pooled_metric,
                x.pooled_n[0],
                x.pooled_n[1],
                p_cell(&x.pooled_welch, &x.pooled_note),
                holm_cell(x.pooled_welch_holm),
            );
        }
    }
    if !s.goal.is_empty() {
        let _ = writeln!(t, "\n== the goal of issue 15 (per diffusion setting)");
        t.push_str(&goal_md(&s.goal));
    }
    if !s.skipped.is_empty() {
        let _ = writeln!(t, "\n== not aggregated");
        for (p, why) in &s.skipped {
            let _ = writeln!(t, "{p}: {why}");
        }
    }
    t
}

/// The caption of the tests table in `tables.md`.
fn tests_caption(s: &SweepSummary) -> String {
    format!(
        "Tests across seeds (the seed is the unit; {}): the per-seed paired difference (mean ± half \
         width of the {:.0} % t interval over seeds), the seeds on which it is positive, the Wilcoxon \
         signed-rank p over seeds (exact, unless marked) and its Holm-adjusted p over the \
         configuration's tests. Beside them, the paper's test (pooled rollouts; treats rollouts as \
         independent): Welch's p over every rollout of every seed, Holm-adjusted over the same tests.",
        family_sizes(s),
        100.0 * s.level
    )
}

/// `tables.md`: the provenance line(s), the headline numbers per configuration (GLMM: per
/// algorithm success rate, legibility, goal accuracy; Busch: per experiment the T_subject
/// changes), then the tests.
pub fn tables_md(s: &SweepSummary) -> String {
    let mut t = String::new();
    for line in provenance_lines(s) {
        let _ = writeln!(t, "{line}\n");
    }
    let (prefix, all_cols): (&str, &[&str]) = match s.study {
        StudyKind::Glmm => (
            "algorithms.",
            &[
                "success_rate",
                "legibility_mean",
                "posterior_legibility_mean",
                "goal_accuracy",
            ],
        ),
        StudyKind::Busch => (
            "",
            &["optimisation_change_percent", "habituation_change_percent"],
        ),
    };
    // a column no run has (a summary from before the posterior measure existed) is left out
    let cols: Vec<&str> = all_cols
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, m)| {
            *i == 0
                || s.configurations.iter().any(|c| {
                    c.metrics
                        .keys()
                        .any(|k| k.starts_with(prefix) && k.ends_with(&format!(".{m}")))
                })
        })
        .map(|(_, m)| m)
        .collect();
    let head = if s.study == StudyKind::Glmm {
        "algorithm"
    } else {
        "experiment"
    };
    let _ = writeln!(
        t,
        "| configuration | seeds | {head} | {} |",
        cols.join(" | ")
    );
    let _ = writeln!(t, "|---|---|---|{}", "---|".repeat(cols.len()));
    for c in &s.configurations {
        for (name, _) in series(s, cols[0]) {
            let cells: Vec<String> = cols
                .iter()
                .map(|m| {
                    c.metrics
                        .get(&format!("{prefix}{name}.{m}"))
                        .map_or("n/a".into(), Metric::cell)
                })
                .collect();
            let _ = writeln!(
                t,
                "| {} | {} | {name} | {} |",
                c.id,
                c.seeds.len(),
                cells.join(" | ")
            );
        }
    }
    if !s.tests.is_empty() {
        let _ = writeln!(t, "\n{}\n", tests_caption(s));
        let _ = writeln!(
            t,
            "| configuration | comparison | per-seed difference | seeds positive | Wilcoxon p (seeds) | Holm | the paper's test: pooled Welch p (n) | Holm |"
        );
        let _ = writeln!(t, "|---|---|---|---|---|---|---|---|");
        for x in &s.tests {
            let _ = writeln!(
                t,
                "| {} | {} − {} ({}) | {} | {}/{} | {} ({}) | {} | {} ({} vs {}) | {} |",
                x.config_id,
                x.a,
                x.b,
                x.metric,
                x.mean_difference.cell(),
                x.n_positive,
                x.seeds.len(),
                p_cell(&x.wilcoxon, &x.wilcoxon_note),
                x.seeds.len(),
                holm_cell(x.wilcoxon_holm),
                p_cell(&x.pooled_welch, &x.pooled_note),
                x.pooled_n[0],
                x.pooled_n[1],
                holm_cell(x.pooled_welch_holm),
            );
        }
    }
    t.push_str(&goal_md(&s.goal));
    let _ = writeln!(
        t,
        "\nmean ± half width of the {:.0} % Student-t interval over seeds; written by `sweep aggregate`.",
        100.0 * s.level
    );
    t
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
    files.extend(figures(&summary, &plan.dir)?);
    files.extend(frontier_figures(&summary, &plan.dir)?);
    if summary.study == StudyKind::Busch {
        let file = plan.dir.join("robustness.md");
        study_kit::fs::write_atomic(&file, robustness_md(plan)?.as_bytes())?;
        files.push(file);
    }
    Ok(Written { summary, files })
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
