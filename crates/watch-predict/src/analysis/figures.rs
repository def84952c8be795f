//! The analysis' two figures, drawn by `legible-figures` (SVG and PNG, each written atomically):
//! the fraction correct by normalised time per algorithm (its line chart) and the human score of
//! every rollout against the study's two metrics (two of its scatter charts side by side).

use std::path::{Path, PathBuf};

use legible_figures::{
    Draw, Line, LineChart, LineChartStyle, LinePoint, ScatterChart, ScatterGroup, ScatterPoint,
    scatter_chart, write_line_chart, write_svg_png,
};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::Result;

use super::WatchSummary;
use super::agreement::Metric;

/// File stem of the fraction-correct-by-time figure (`.svg`, `.png`).
pub const FRACTION_CORRECT_FIGURE: &str = "fraction_correct_by_time";
/// File stem of the human-score-against-metrics figure (`.svg`, `.png`).
pub const HUMAN_VS_METRICS_FIGURE: &str = "human_vs_metrics";

/// The scatter charts' group colours (`legible-figures`' Tableau 10 start, which it keeps private),
/// so that an algorithm has one colour in both figures (the line chart's default palette has a
/// yellow third colour).
const COLOURS: [[u8; 3]; 6] = [
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [31, 119, 180],
    [148, 103, 189],
    [140, 86, 75],
];

/// One line per algorithm: x = normalised time τ, y = fraction of its trials correct by τ.
fn fraction_correct_chart(s: &WatchSummary) -> LineChart {
    LineChart {
        lines: s
            .algorithms
            .iter()
            .map(|a| Line {
                label: a.algorithm.clone(),
                points: s
                    .time_grid
                    .iter()
                    .zip(&a.fraction_correct_by_time)
                    .map(|(&x, &y)| LinePoint { x, y, band: None })
                    .collect(),
            })
            .collect(),
        style: LineChartStyle {
            title: "Fraction correct by normalised time".into(),
            x_desc: "normalised time τ = t_press / T".into(),
            y_desc: "fraction of trials correct by τ".into(),
            colours: COLOURS.to_vec(),
            ..Default::default()
        },
    }
}

/// The human score of every rollout against `metric`, one group per algorithm.
fn human_vs(s: &WatchSummary, metric: Metric) -> ScatterChart {
    let rho = s
        .agreement
        .iter()
        .find(|a| a.metric == metric)
        .and_then(|a| a.spearman.as_ref())
        .map_or_else(String::new, |b| format!(" (ρ = {:+.2})", b.estimate));
    ScatterChart {
        groups: s
            .algorithms
            .iter()
            .map(|a| ScatterGroup {
                label: a.algorithm.clone(),
                points: s
                    .rollouts
                    .iter()
                    .filter(|r| r.id.algorithm == a.algorithm)
                    .map(|r| ScatterPoint {
                        label: String::new(),
                        x: metric.of(r),
                        y: r.human_score,
                        x_bar: None,
                        y_bar: None,
                    })
                    .collect(),
                joined: false,
            })
            .collect(),
        title: format!("Human score against {}{rho}", metric.label()),
        x_desc: metric.label().into(),
        y_desc: "human score (per rollout)".into(),
    }
}

/// Two scatter charts side by side.
struct SideBySide([ScatterChart; 2]);

impl Draw for SideBySide {
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        root.fill(&WHITE).map_err(|e| format!("{e:?}"))?;
        let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
        scatter_chart(&left, &self.0[0])?;
        scatter_chart(&right, &self.0[1])?;
        root.present().map_err(|e| format!("{e:?}"))
    }
}

/// Writes both figures into `dir`; returns the files written.
pub(crate) fn write_figures(dir: &Path, s: &WatchSummary) -> Result<Vec<PathBuf>> {
    let (a, b) = write_line_chart(
        dir.join(FRACTION_CORRECT_FIGURE),
        (760, 520),
        &fraction_correct_chart(s),
    )?;
    let pair = SideBySide([human_vs(s, Metric::Eq8), human_vs(s, Metric::Posterior)]);
    let (c, d) = write_svg_png(dir.join(HUMAN_VS_METRICS_FIGURE), (1280, 560), &pair)?;
    Ok(vec![a, b, c, d])
}
