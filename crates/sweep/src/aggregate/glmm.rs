//! What a GLMM run's records look like to the aggregation: one object per algorithm under
//! `algorithms`, keyed by [`glmm_study::Algorithm::name`]; the two legibility measures
//! ([`LEGIBILITY_MEASURES`], the one list the tests, figures, goal and headline read); which
//! algorithms are compared with which.
//!
//! An algorithm is recognised by parsing its key with [`glmm_study::Algorithm`]'s `FromStr`, the
//! inverse of the name the study wrote (the study deserialises its own outputs through it, so it
//! keeps every name it ever wrote parseable). A key that does not parse (a name no current
//! algorithm has) is still aggregated like any other metric; it is only not a side of a test, a
//! diffusion setting or a guidance weight.

use std::collections::BTreeMap;

use glmm_study::DiffusionVariant;
use glmm_study::{Algorithm, GlmmVariant};
use serde_json::Value;

use super::Shape;
use super::comparisons::{Comparison, Pooled};
use super::summary::ConfigSummary;

/// The object holding one entry per algorithm in a GLMM `summary.json`.
const ALGORITHMS: &str = "algorithms";

/// One legibility measure of the GLMM study's summaries, with the words each output uses for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LegibilityMeasure {
    /// The per-algorithm mean, e.g. `algorithms.GLMM.legibility_mean`.
    pub metric: &'static str,
    /// The per-rollout values under the algorithm's object (the pooled Welch test's items).
    pub rollouts: &'static str,
    /// Its name in the goal table (`Eq. 8`, `posterior`).
    pub short: &'static str,
    /// Its name in the headline (`Eq. 8 legibility`, …).
    pub label: &'static str,
    /// The frontier figure's y axis.
    pub axis: &'static str,
    /// The frontier figure's file name part (`sweep_frontier_<stem>`).
    pub stem: &'static str,
}

/// The two legibility measures of the GLMM study, Eq. 8 (the paper's) and the Dragan posterior
/// one, in the order every table lists them.
pub const LEGIBILITY_MEASURES: [LegibilityMeasure; 2] = [
    LegibilityMeasure {
        metric: "legibility_mean",
        rollouts: "legibility",
        short: "Eq. 8",
        label: "Eq. 8 legibility",
        axis: "Eq. 8 legibility (normalised)",
        stem: "eq8",
    },
    LegibilityMeasure {
        metric: "posterior_legibility_mean",
        rollouts: "posterior_legibility",
        short: "posterior",
        label: "Dragan's P(g* | ξ) legibility",
        axis: "Dragan legibility, integral of P(g* | ξ)",
        stem: "posterior",
    },
];

/// The GLMM study's record shape.
pub(crate) const SHAPE: Shape = Shape {
    excluded: &["config", "paper", "seed"],
    prefix: "algorithms.",
    figure_metrics: &[
        LEGIBILITY_MEASURES[0].metric,
        LEGIBILITY_MEASURES[1].metric,
        "success_rate",
    ],
    table_columns: &[
        "success_rate",
        LEGIBILITY_MEASURES[0].metric,
        LEGIBILITY_MEASURES[1].metric,
        "goal_accuracy",
    ],
    side_heading: "algorithm",
};

/// The baselines GLMM is tested against, in the tables' order.
pub(crate) const BASELINES: [Algorithm; 2] = [Algorithm::Vae, Algorithm::GVae];

/// The algorithm a summary's key names (None: no algorithm of today's study has that name).
pub(crate) fn algorithm(name: &str) -> Option<Algorithm> {
    name.parse().ok()
}

/// Whether the key names one of the diffusion actor's algorithms.
pub(crate) fn is_diffusion(name: &str) -> bool {
    algorithm(name).is_some_and(|a| a.is_diffusion())
}

/// The guidance weight of a classifier-guided (`cfg` false: `Diffusion CG (w=…)`) or
/// classifier-free (`cfg` true: `Diffusion CFG (scale=…)`) diffusion algorithm.
pub(crate) fn guidance_weight(name: &str, cfg: bool) -> Option<f64> {
    match (algorithm(name)?, cfg) {
        (Algorithm::Diffusion(DiffusionVariant::Classifier(w)), false)
        | (Algorithm::Diffusion(DiffusionVariant::ClassifierFree(w)), true) => Some(w.value()),
        _ => None,
    }
}

/// The GLMM algorithms compared with the baselines: GLMM, then every GLMM at another proposal
/// count (`GLMM (N=…)`) of the configuration's runs, by N.
fn glmm_sides(summaries: &[Value]) -> Vec<String> {
    let mut at_n: BTreeMap<usize, String> = BTreeMap::new();
    for s in summaries {
        let Some(algs) = s.get(ALGORITHMS).and_then(Value::as_object) else {
            continue;
        };
        for name in algs.keys() {
            if let Some(Algorithm::Glmm(GlmmVariant::Proposals(n))) = algorithm(name) {
                at_n.insert(n, name.clone());
            }
        }
    }
    std::iter::once(Algorithm::GLMM.name())
        .chain(at_n.into_values())
        .collect()
}

/// Every GLMM side against every baseline, on both legibility measures (the successful rollouts'
/// values pooled) and on success (every rollout as 1 or 0).
pub(crate) fn comparisons(summaries: &[Value]) -> Vec<Comparison> {
    let metrics = LEGIBILITY_MEASURES
        .iter()
        .map(|m| (m.metric, Pooled::Array(m.rollouts)))
        .chain([("success_rate", Pooled::Successes)]);
    let mut v = Vec::new();
    let sides = glmm_sides(summaries);
    for a in &sides {
        for (metric, pooled) in metrics.clone() {
            for b in BASELINES {
                v.push(Comparison {
                    a: a.clone(),
                    b: b.name(),
                    metric,
                    pooled,
                    prefix: Some(ALGORITHMS),
                });
            }
        }
    }
    v
}

/// The algorithms of a GLMM configuration (the `algorithms.<name>.success_rate` metrics).
pub(crate) fn algorithm_names(c: &ConfigSummary) -> Vec<String> {
    c.metrics
        .keys()
        .filter_map(|k| k.strip_prefix(SHAPE.prefix)?.strip_suffix(".success_rate"))
        .map(str::to_string)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every algorithm key of the committed records (`docs/sweeps/*/runs/*/summary.json`,
    /// written by the study since issue 13) parses: the tests, the goal and the frontier
    /// recognise each of them.
    #[test]
    fn every_algorithm_of_the_committed_records_parses() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/sweeps");
        let mut n = 0;
        for sweep in std::fs::read_dir(&root).unwrap() {
            let runs = sweep.unwrap().path().join("runs");
            let Ok(dirs) = std::fs::read_dir(&runs) else {
                continue;
            };
            for run in dirs {
                let file = run.unwrap().path().join("summary.json");
                let v: Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
                for name in v[ALGORITHMS].as_object().unwrap().keys() {
                    let a = algorithm(name)
                        .unwrap_or_else(|| panic!("{}: `{name}` does not parse", file.display()));
                    assert_eq!(a.name(), *name);
                    n += 1;
                }
            }
        }
        assert!(n > 0, "no committed records under {}", root.display());
    }

    #[test]
    fn sides_and_weights_come_from_the_names() {
        let s: Value = serde_json::json!({ "algorithms": {
            "GLMM (N=256)": {}, "GLMM (N=8)": {}, "GLMM": {}, "VAE": {}, "GLMM n-th best (n=2)": {}
        }});
        assert_eq!(
            glmm_sides(&[s]),
            ["GLMM", "GLMM (N=8)", "GLMM (N=256)"].map(String::from)
        );
        assert_eq!(guidance_weight("Diffusion CG (w=0.5)", false), Some(0.5));
        assert_eq!(guidance_weight("Diffusion CG (w=0.5)", true), None);
        assert_eq!(guidance_weight("Diffusion CFG (scale=4)", true), Some(4.0));
        assert!(is_diffusion("Diffusion best-of-N (N=64)") && !is_diffusion("GLMM"));
        assert!(!is_diffusion("Diffusion of something else"));
    }
}
