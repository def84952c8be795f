//! The figures `sweep_<metric>.{svg,png}`: each of the study's figure metrics against the swept
//! value (a numeric axis when one override path varies, log10 when it spans ≥ 100×; else one
//! category per configuration), one line per algorithm (Busch: per experiment) with its CI band.
//! A GLMM sweep whose runs have `failure_anatomy.json` also gets `sweep_failure_kinds` (one per
//! configuration, `_<index>` after the name when there are several): each algorithm's failed
//! rollouts per run by kind, grouped bars with their CI whiskers (the kinds have no order, so no
//! lines join them).

use std::path::{Path, PathBuf};

use legible_figures::{
    Bar, BarChart, BarChartStyle, BarSeries, Line, LineChart, LineChartStyle, LinePoint,
    write_bar_chart, write_line_chart,
};

use super::summary::{SweepSummary, series};
use super::{LEVEL, shape};
use crate::error::Result;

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

/// Write the figures into `dir`; a metric no configuration has gets none.
pub(crate) fn figures(summary: &SweepSummary, dir: &Path) -> Result<Vec<PathBuf>> {
    let (xs, x_desc, x_labels) = x_axis(summary);
    let mut files = Vec::new();
    for m in shape(summary.study).figure_metrics {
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

/// The kinds of `glmm_study::failure_anatomy`, in the figure's order, and the pushed count.
const FAILURE_KINDS: [&str; 5] = [
    "closed_on_nothing",
    "never_closed",
    "closed_on_cube",
    "raised_then_lost",
    "pushed_a_cube",
];

/// `sweep_failure_kinds[_<i>].{svg,png}` for each configuration with failure-anatomy metrics.
pub(crate) fn failure_figures(summary: &SweepSummary, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let several = summary.configurations.len() > 1;
    for (i, c) in summary.configurations.iter().enumerate() {
        let algorithms: Vec<&str> = c
            .metrics
            .keys()
            .filter_map(|p| {
                p.strip_prefix("failure_anatomy.")?
                    .strip_suffix(".n_failures")
            })
            .collect();
        if algorithms.is_empty() {
            continue;
        }
        let series: Vec<BarSeries> = algorithms
            .iter()
            .map(|alg| BarSeries {
                label: (*alg).to_string(),
                bars: FAILURE_KINDS
                    .iter()
                    .map(|kind| {
                        let m = c.metrics.get(&format!("failure_anatomy.{alg}.{kind}"))?;
                        Some(Bar {
                            value: m.mean?,
                            interval: m.ci.map(|ci| (ci.low, ci.high)),
                        })
                    })
                    .collect(),
            })
            .filter(|s| s.bars.iter().any(Option::is_some))
            .collect();
        let style = BarChartStyle {
            title: format!(
                "failed rollouts by kind{}: mean and {:.0} % CI over seeds",
                if several {
                    format!(" (configuration {i})")
                } else {
                    String::new()
                },
                100.0 * LEVEL
            ),
            x_desc: "kind (glmm_study::failure_anatomy)".into(),
            y_desc: "failed rollouts per run".into(),
            ..Default::default()
        };
        let categories = FAILURE_KINDS.iter().map(|k| k.replace('_', " ")).collect();
        let stem = if several {
            format!("sweep_failure_kinds_{i}")
        } else {
            "sweep_failure_kinds".to_string()
        };
        let chart = BarChart {
            categories,
            series,
            style,
        };
        let (svg, png) = write_bar_chart(dir.join(stem), (900, 520), &chart)?;
        files.push(svg);
        files.push(png);
    }
    Ok(files)
}
