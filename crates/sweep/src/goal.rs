//! `goal`: the trade-off goal of issue 15 for a GLMM sweep with the diffusion actor — is there a
//! diffusion setting whose legibility is at least GLMM's while its success stays within
//! [`SUCCESS_MARGIN`] of the VAE's, over the sweep's seeds?
//!
//! One [`GoalRow`] per configuration, diffusion algorithm (every algorithm of the diffusion actor,
//! [`glmm_study::Algorithm::is_diffusion`]: unguided, each CG w, each CFG γ, best-of-N) and
//! legibility measure ([`LEGIBILITY_MEASURES`]: Eq. 8's `legibility_mean`, the Dragan posterior
//! `posterior_legibility_mean`). Two readings, both
//! fixed in docs/GLMM_STUDY.md before the sweep ran:
//! * **on the means** ([`GoalRow::meets_on_means`]): mean success ≥ the VAE's mean success −
//!   [`SUCCESS_MARGIN`] and mean legibility ≥ GLMM's mean legibility;
//! * **shown** ([`GoalRow::shown`]): over the per-seed paired differences, the lower end of the
//!   95 % interval of (setting − VAE) success is ≥ −[`SUCCESS_MARGIN`] and that of (setting −
//!   GLMM) legibility is ≥ 0.
//!
//! A seed where either side has no legibility (no successful rollout) is left out of that
//! measure's pairs, and the row says how many seeds are paired.

use serde::{Deserialize, Serialize};

use glmm_study::Algorithm;

use crate::aggregate::{ConfigSummary, LEGIBILITY_MEASURES, Metric, algorithm_names};

/// How far below the VAE's success a setting may be and still count as "no trade-off" (the
/// issue's .03).
pub const SUCCESS_MARGIN: f64 = 0.03;

/// Rounding slack of the comparisons: success rates are multiples of 1/n_rollouts averaged over
/// seeds, so `0.97 ≥ 1.00 − 0.03` must not fail on the last bit.
const SLACK: f64 = 1e-9;

/// One diffusion setting against the VAE's success and GLMM's legibility.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct GoalRow {
    /// The configuration.
    pub config_id: String,
    /// The diffusion algorithm, e.g. `Diffusion CG (w=2)`.
    pub setting: String,
    /// The legibility metric (`legibility_mean` or `posterior_legibility_mean`).
    pub measure: String,
    /// The setting's success rate over seeds.
    pub success: Metric,
    /// The setting's legibility over seeds.
    pub legibility: Metric,
    /// Per seed, the setting's success − the VAE's.
    pub success_vs_vae: Metric,
    /// Per seed, the setting's legibility − GLMM's (seeds where both have one).
    pub legibility_vs_glmm: Metric,
    /// The goal on the means; None when a mean is missing.
    pub meets_on_means: Option<bool>,
    /// The goal on the paired intervals; None when an interval is missing (fewer than 2 pairs).
    pub shown: Option<bool>,
}

/// Per seed `a − b` where both have a value, as a [`Metric`] over those seeds.
fn paired(a: &Metric, b: &Metric) -> Metric {
    Metric::new(
        a.values
            .iter()
            .zip(&b.values)
            .filter_map(|(x, y)| Some(Some((*x)? - (*y)?)))
            .collect(),
    )
}

/// The goal rows of one configuration; empty when it has no diffusion algorithm or lacks the
/// VAE or GLMM.
pub fn goal_rows(c: &ConfigSummary) -> Vec<GoalRow> {
    let get = |name: &str, m: &str| c.metrics.get(&format!("algorithms.{name}.{m}"));
    let Some(vae_success) = get(&Algorithm::Vae.name(), "success_rate") else {
        return Vec::new();
    };
    let settings: Vec<String> = algorithm_names(c)
        .into_iter()
        .filter(|n| n.parse::<Algorithm>().is_ok_and(|a| a.is_diffusion()))
        .collect();
    let mut rows = Vec::new();
    for measure in LEGIBILITY_MEASURES.map(|m| m.metric) {
        let Some(glmm_leg) = get(&Algorithm::GLMM.name(), measure) else {
            continue;
        };
        for setting in &settings {
            let (Some(success), Some(legibility)) =
                (get(setting, "success_rate"), get(setting, measure))
            else {
                continue;
            };
            let success_vs_vae = paired(success, vae_success);
            let legibility_vs_glmm = paired(legibility, glmm_leg);
            let meets_on_means = match (
                success.mean,
                vae_success.mean,
                legibility.mean,
                glmm_leg.mean,
            ) {
                (Some(s), Some(v), Some(l), Some(g)) => {
                    Some(s >= v - SUCCESS_MARGIN - SLACK && l >= g - SLACK)
                }
                _ => None,
            };
            let shown = match (success_vs_vae.ci, legibility_vs_glmm.ci) {
                (Some(s), Some(l)) => Some(s.low >= -SUCCESS_MARGIN - SLACK && l.low >= -SLACK),
                _ => None,
            };
            rows.push(GoalRow {
                config_id: c.id.clone(),
                setting: setting.clone(),
                measure: measure.to_string(),
                success: success.clone(),
                legibility: legibility.clone(),
                success_vs_vae,
                legibility_vs_glmm,
                meets_on_means,
                shown,
            });
        }
    }
    rows
}

fn verdict(b: Option<bool>) -> &'static str {
    match b {
        Some(true) => "yes",
        Some(false) => "no",
        None => "n/a",
    }
}

/// The goal as a Markdown table (empty string when there are no rows).
pub fn goal_md(rows: &[GoalRow]) -> String {
    use std::fmt::Write as _;
    let mut t = String::new();
    if rows.is_empty() {
        return t;
    }
    let _ = writeln!(
        t,
        "\nThe goal (issue 15): success ≥ the VAE's − {SUCCESS_MARGIN} and legibility ≥ GLMM's. \
         *On means*: the means over seeds; *shown*: the lower ends of the per-seed paired \
         differences' intervals (success ≥ −{SUCCESS_MARGIN}, legibility ≥ 0).\n"
    );
    let _ = writeln!(
        t,
        "| configuration | measure | setting | success | legibility | success − VAE (seeds) | legibility − GLMM (seeds) | on means | shown |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let label = LEGIBILITY_MEASURES
            .iter()
            .find(|m| m.metric == r.measure)
            .map_or(r.measure.as_str(), |m| m.short);
        let _ = writeln!(
            t,
            "| {} | {label} | {} | {} | {} | {} ({}) | {} ({}) | {} | {} |",
            r.config_id,
            r.setting,
            r.success.cell(),
            r.legibility.cell(),
            r.success_vs_vae.cell(),
            r.success_vs_vae.n,
            r.legibility_vs_glmm.cell(),
            r.legibility_vs_glmm.n,
            verdict(r.meets_on_means),
            verdict(r.shown),
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    fn config(rows: &[(&str, &str, &[Option<f64>])]) -> ConfigSummary {
        ConfigSummary {
            id: "base".into(),
            overrides: BTreeMap::new(),
            seeds: vec![0, 1, 2],
            metrics: rows
                .iter()
                .map(|(alg, m, v)| (format!("algorithms.{alg}.{m}"), Metric::new(v.to_vec())))
                .collect(),
        }
    }

    #[test]
    fn a_tie_at_the_margin_meets_and_a_missing_seed_is_left_out_of_the_pairs() {
        let c = config(&[
            ("VAE", "success_rate", &[Some(1.0), Some(1.0), Some(1.0)]),
            (
                "GLMM",
                "legibility_mean",
                &[Some(0.5), Some(0.6), Some(0.7)],
            ),
            (
                "Diffusion",
                "success_rate",
                &[Some(0.97), Some(0.97), Some(0.97)],
            ),
            (
                "Diffusion",
                "legibility_mean",
                &[Some(0.5), None, Some(0.7)],
            ),
        ]);
        let rows = goal_rows(&c);
        assert_eq!(rows.len(), 1, "no posterior rows without GLMM's posterior");
        let r = &rows[0];
        assert_eq!(r.legibility_vs_glmm.n, 2);
        assert_eq!(r.success_vs_vae.n, 3);
        // means: .97 ≥ 1 − .03 and .6 ≥ .6; paired differences are exactly −.03 and 0
        assert_eq!(r.meets_on_means, Some(true));
        assert_eq!(r.shown, Some(true));
    }

    #[test]
    fn no_vae_or_no_diffusion_gives_no_rows() {
        let no_vae = config(&[
            ("GLMM", "legibility_mean", &[Some(0.5); 3]),
            ("Diffusion", "success_rate", &[Some(0.9); 3]),
            ("Diffusion", "legibility_mean", &[Some(0.5); 3]),
        ]);
        assert!(goal_rows(&no_vae).is_empty());
        let no_diffusion = config(&[
            ("VAE", "success_rate", &[Some(1.0); 3]),
            ("GLMM", "legibility_mean", &[Some(0.5); 3]),
        ]);
        assert!(goal_rows(&no_diffusion).is_empty());
        assert_eq!(goal_md(&[]), "");
    }
}
