//! The tests across seeds (the seed is the unit): per [`Comparison`] of a side `a` with a side `b`
//! on a per-seed metric, the paired differences with the Wilcoxon signed-rank test over seeds and,
//! as the paper's test, Welch's test over the pooled items (rollouts, observers); then every
//! configuration's tests as one Holm family per kind of p. Which pairs a study compares is its own
//! (`glmm::comparisons`, `busch::comparison`).

use legible_stats::{TestResult, holm_adjust, welch_t_test, wilcoxon_signed_rank};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::load::{number, number_array};
use super::summary::Metric;
use super::{busch, glmm};
use crate::spec::StudyKind;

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

/// What the pooled Welch test compares.
#[derive(Clone, Copy)]
pub(crate) enum Pooled {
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

/// One pair (a, b) compared, the per-seed metric, and the pooled items.
pub(crate) struct Comparison {
    pub a: String,
    pub b: String,
    /// path of the per-seed number under the side's object
    pub metric: &'static str,
    /// what the pooled test compares
    pub pooled: Pooled,
    /// the side's object: `algorithms.<side>` (GLMM) or `<side>` (Busch)
    pub prefix: Option<&'static str>,
}

/// The pairs compared in one configuration of `study` (`summaries`: its runs' summaries).
pub(crate) fn comparisons(study: StudyKind, summaries: &[Value]) -> Vec<Comparison> {
    match study {
        StudyKind::Glmm => glmm::comparisons(summaries),
        StudyKind::Busch => vec![busch::comparison()],
    }
}

fn side<'a>(c: &Comparison, name: &'a str) -> Vec<&'a str> {
    match c.prefix {
        Some(p) => vec![p, name],
        None => vec![name],
    }
}

/// The test of `c` over one configuration's runs (`summaries`, in the order of `seeds`); None
/// when a side has the metric in no run.
pub(crate) fn seed_test(
    config_id: &str,
    seeds: &[u64],
    summaries: &[Value],
    c: &Comparison,
) -> Option<SeedTest> {
    let (pa, pb) = (side(c, &c.a), side(c, &c.b));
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
        b: c.b.clone(),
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
/// configuration): [`super::summarise`] does it, and so does [`super::read_summary_file`] for a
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
