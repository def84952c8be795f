//! How a margin across seeds changes along a numeric axis of a sweep (issue 30: does GLMM's margin
//! over a baseline grow, hold or shrink with the number of goals?).
//!
//! Per group of configurations that differ only in the axis (the other overrides alike), and per
//! test across seeds of that group ([`SeedTest`](crate::aggregate::SeedTest): `a − b` on a
//! metric, one value per seed), the least-squares line of the per-seed difference on the axis
//! value over every (configuration, seed) point, with the 95 % Student-t interval of its slope
//! (n − 2 degrees of freedom). The verdict, with a band ±δ per unit of the axis for the metric:
//! * **grows**: the interval lies above 0;
//! * **shrinks**: it lies below 0;
//! * **holds**: it lies within ±δ;
//! * **unresolved**: none of these.
//!
//! A metric named as a *cost* is read as `b − a` (e.g. the success the baseline has over GLMM).
//! Rendered by `sweep docs` (`trend`).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use legible_stats::{linear_fit, student_t_ppf};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::aggregate::SweepSummary;
use crate::headline::signed3;

/// What a slope's interval says.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// The interval lies above 0.
    Grows,
    /// The interval lies below 0.
    Shrinks,
    /// The interval lies within ±δ.
    Holds,
    /// None of these.
    Unresolved,
}

impl Verdict {
    /// The rule, on an interval `[low, high]` with band `hold`.
    pub fn of(low: f64, high: f64, hold: f64) -> Self {
        if low > 0.0 {
            Verdict::Grows
        } else if high < 0.0 {
            Verdict::Shrinks
        } else if low >= -hold && high <= hold {
            Verdict::Holds
        } else {
            Verdict::Unresolved
        }
    }

    /// The word in tables.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Grows => "grows",
            Verdict::Shrinks => "shrinks",
            Verdict::Holds => "holds",
            Verdict::Unresolved => "unresolved",
        }
    }
}

/// One point of a line: (axis value, seed, difference).
pub type Point = (f64, u64, f64);

/// One slope.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrendRow {
    /// The other overrides of the group (`path=value`, comma-separated; `base` when none).
    pub group: String,
    /// What the line is of: `a − b`, or `b − a` for a cost.
    pub of: String,
    /// The metric.
    pub metric: String,
    /// (axis value, seed, difference) points, in configuration then seed order.
    pub points: Vec<Point>,
    /// Least-squares slope per unit of the axis.
    pub slope: f64,
    /// The 95 % interval of the slope.
    pub low: f64,
    /// The 95 % interval of the slope.
    pub high: f64,
    /// The band of "holds".
    pub hold: f64,
    /// The rule's reading.
    pub verdict: Verdict,
}

/// The trend of every test of `summary` whose metric has a band in `hold`, along the override
/// `axis` (its values must be numbers); metrics in `cost` are read as `b − a`. Overrides in
/// `tied` change with the axis (e.g. the models' input width with the number of goals) and do not
/// split groups.
///
/// # Errors
/// A configuration whose `axis` value is not a number; a group with fewer than two axis values
/// or three points (no slope or no interval).
pub fn trends(
    summary: &SweepSummary,
    axis: &str,
    hold: &BTreeMap<String, f64>,
    cost: &[String],
    tied: &[String],
) -> Result<Vec<TrendRow>, String> {
    // configuration id → (group, axis value)
    let mut placed: BTreeMap<&str, (String, f64)> = BTreeMap::new();
    for c in &summary.configurations {
        let Some(v) = c.overrides.get(axis) else {
            continue;
        };
        let x = v
            .as_f64()
            .ok_or_else(|| format!("configuration `{}`: `{axis}` = {v} is not a number", c.id))?;
        let rest: Vec<String> = c
            .overrides
            .iter()
            .filter(|(k, _)| k.as_str() != axis && !tied.contains(k))
            .map(|(k, v)| match v {
                Value::String(s) => format!("{k}={s}"),
                other => format!("{k}={other}"),
            })
            .collect();
        let group = if rest.is_empty() {
            "base".to_string()
        } else {
            rest.join(",")
        };
        placed.insert(c.id.as_str(), (group, x));
    }
    if placed.is_empty() {
        return Err(format!("no configuration overrides `{axis}`"));
    }
    // (group, a, b, metric) → points
    let mut lines: BTreeMap<(String, String, String, String), Vec<Point>> = BTreeMap::new();
    for t in &summary.tests {
        let (Some((group, x)), true) = (
            placed.get(t.config_id.as_str()),
            hold.contains_key(&t.metric),
        ) else {
            continue;
        };
        let sign = if cost.contains(&t.metric) { -1.0 } else { 1.0 };
        let key = (group.clone(), t.a.clone(), t.b.clone(), t.metric.clone());
        let pts = lines.entry(key).or_default();
        for (&seed, &d) in t.seeds.iter().zip(&t.differences) {
            pts.push((*x, seed, sign * d));
        }
    }
    let mut rows = Vec::new();
    for ((group, a, b, metric), points) in lines {
        let xs: Vec<f64> = points.iter().map(|p| p.0).collect();
        let ys: Vec<f64> = points.iter().map(|p| p.2).collect();
        let fit =
            linear_fit(&xs, &ys).map_err(|e| format!("{group}: {a} − {b} on {metric}: {e}"))?;
        let t =
            student_t_ppf(0.975, (points.len() - 2) as f64).map_err(|e| format!("{group}: {e}"))?;
        let (low, high) = (
            fit.slope - t * fit.slope_stderr,
            fit.slope + t * fit.slope_stderr,
        );
        let band = hold[&metric];
        let of = if cost.contains(&metric) {
            format!("{b} − {a}")
        } else {
            format!("{a} − {b}")
        };
        rows.push(TrendRow {
            group,
            of,
            metric,
            points,
            slope: fit.slope,
            low,
            high,
            hold: band,
            verdict: Verdict::of(low, high, band),
        });
    }
    Ok(rows)
}

/// The rows as a Markdown table.
pub fn trend_md(rows: &[TrendRow], axis: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| group | difference | metric | points | slope per unit of `{axis}` | 95 % interval | band | verdict |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | [{}, {}] | ±{} | **{}** |",
            r.group,
            r.of,
            r.metric,
            r.points.len(),
            signed3(r.slope),
            signed3(r.low),
            signed3(r.high),
            crate::headline::dec3(r.hold),
            r.verdict.word()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A summary of four configurations (`goals` 2–5 at one profile) with three seeds each, the
    /// test GLMM − VAE on `legibility_mean` and on `success_rate` taking `y`.
    fn summary(y: &[f64]) -> SweepSummary {
        let mut configurations = Vec::new();
        let mut tests = Vec::new();
        for (k, goals) in (2..=5).enumerate() {
            let id = format!("demonstrator.speed_profile=constant,goals={goals}");
            configurations.push(serde_json::json!({
                "id": id, "seeds": [0, 1, 2], "metrics": {},
                "overrides": {
                    "goals": goals, "demonstrator.speed_profile": "constant",
                    "vae_model.obs_dim": 9 + 10 * goals,
                },
            }));
            let d = &y[3 * k..3 * k + 3];
            for metric in ["legibility_mean", "success_rate"] {
                tests.push(serde_json::json!({
                    "config_id": id, "a": "GLMM", "b": "VAE", "metric": metric,
                    "seeds": [0, 1, 2], "differences": d,
                    "mean_difference": {"values": [], "n": 0, "mean": null, "ci": null},
                    "pooled_metric": "legibility", "pooled_n": [0, 0],
                }));
            }
        }
        serde_json::from_value(serde_json::json!({
            "study": "glmm", "level": 0.95, "configurations": configurations, "tests": tests,
            "skipped": {},
        }))
        .unwrap()
    }

    #[test]
    fn the_slope_and_its_interval_are_scipys() {
        // /tmp/scipyenv/bin/python -c "import scipy.stats as st, numpy as np
        // x = np.repeat([2., 3., 4., 5.], 3)
        // y = np.array([.10, .05, .12, .08, .02, .11, .01, .04, -.02, .00, -.05, .03])
        // r = st.linregress(x, y); t = st.t.ppf(.975, len(x) - 2)
        // print(r.slope, r.slope - t * r.stderr, r.slope + t * r.stderr)"   (scipy 1.17.1)
        // -0.034999999999999996 -0.055676253492543626 -0.014323746507456367
        let y = [
            0.10, 0.05, 0.12, 0.08, 0.02, 0.11, 0.01, 0.04, -0.02, 0.00, -0.05, 0.03,
        ];
        let hold = BTreeMap::from([
            ("legibility_mean".to_string(), 0.03),
            ("success_rate".to_string(), 0.03),
        ]);
        let tied = ["vae_model.obs_dim".to_string()];
        let cost = ["success_rate".to_string()];
        // Without `tied` every configuration is its own group: one x each, no slope.
        assert!(trends(&summary(&y), "goals", &hold, &cost, &[]).is_err());
        let rows = trends(&summary(&y), "goals", &hold, &cost, &tied).unwrap();
        assert_eq!(rows.len(), 2);
        let leg = rows.iter().find(|r| r.metric == "legibility_mean").unwrap();
        assert_eq!(leg.group, "demonstrator.speed_profile=constant");
        assert_eq!((leg.of.as_str(), leg.points.len()), ("GLMM − VAE", 12));
        for (got, want) in [
            (leg.slope, -0.034999999999999996),
            (leg.low, -0.055676253492543626),
            (leg.high, -0.014323746507456367),
        ] {
            assert!((got - want).abs() < 1e-12, "{got} vs scipy {want}");
        }
        assert_eq!(leg.verdict, Verdict::Shrinks);
        // The cost reads b − a: the same line with the sign flipped.
        let cost = rows.iter().find(|r| r.metric == "success_rate").unwrap();
        assert_eq!(cost.of, "VAE − GLMM");
        assert!((cost.slope + leg.slope).abs() < 1e-15 && (cost.low + leg.high).abs() < 1e-15);
        assert_eq!(cost.verdict, Verdict::Grows);
        let md = trend_md(&rows, "goals");
        assert!(
            md.contains("**shrinks**") && md.contains("**grows**"),
            "{md}"
        );
        // Metrics without a band are not read; an axis nobody overrides is an error.
        let only = BTreeMap::from([("legibility_mean".to_string(), 0.03)]);
        assert_eq!(
            trends(&summary(&y), "goals", &only, &[], &tied)
                .unwrap()
                .len(),
            1
        );
        assert!(trends(&summary(&y), "n_proposals", &hold, &[], &tied).is_err());
    }

    #[test]
    fn the_verdicts_follow_the_rule() {
        assert_eq!(Verdict::of(0.001, 0.05, 0.03), Verdict::Grows);
        assert_eq!(Verdict::of(-0.05, -0.001, 0.03), Verdict::Shrinks);
        assert_eq!(Verdict::of(-0.02, 0.02, 0.03), Verdict::Holds);
        assert_eq!(Verdict::of(-0.03, 0.03, 0.03), Verdict::Holds);
        assert_eq!(Verdict::of(-0.04, 0.02, 0.03), Verdict::Unresolved);
        assert_eq!(Verdict::of(-0.0, 0.05, 0.03), Verdict::Unresolved);
    }
}
