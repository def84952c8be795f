//! Fig. 3 (the TCP paths of every rollout of one algorithm, top and side view, over the scene
//! drawn by `legible_figures::pictures`) and Fig. 4 (box plot of the normalised legibility, drawn
//! by `legible_figures::box_plot`), each as SVG and PNG, written atomically.

use std::path::{Path, PathBuf};

use legible_figures::pictures::{PathStyle, SceneSketch, StyledPath, draw_scene};
use legible_figures::{BoxPlotStyle, Draw, box_plot, write_svg_png};
use legible_stats::BoxStats;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::classifier_holdout::WindowAccuracy;
use super::policies::Algorithm;
use super::rollouts::Rollout;
use super::tables::Tables;
use crate::error::Result;

/// A file-name slug of an algorithm name ("GLMM n-th best (n=2)" → "glmm_n_th_best_n_2").
pub fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('_') {
            s.push('_');
        }
    }
    s.trim_matches('_').to_string()
}

/// Fig. 4: one box per algorithm, labelled with its name and its number of scored rollouts.
struct Fig4<'a>(&'a Tables);

impl Draw for Fig4<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(err)?;
        let groups: Vec<(String, Option<BoxStats>)> = self
            .0
            .algorithms
            .iter()
            .map(|a| {
                (
                    format!("{} (n={})", a.name, a.legibility.len()),
                    a.legibility_box.clone(),
                )
            })
            .collect();
        let style = BoxPlotStyle::glmm(
            "Fig. 4: legibility (Eq. 8, normalised on the demos) of successful rollouts",
            "legibility (0 = least, 1 = most legible demo)",
            groups.len(),
        );
        box_plot(&root, &groups, &style)?;
        root.present().map_err(err)
    }
}

/// Write Fig. 4 (box plot of the normalised legibility of every algorithm's successful rollouts)
/// as `<stem>.svg` and `<stem>.png`, atomically; returns both paths.
pub fn fig4_box_plot(tables: &Tables, stem: &Path) -> Result<Vec<PathBuf>> {
    let size = (215 * tables.algorithms.len().max(3) as u32 + 120, 520);
    let (svg, png) = write_svg_png(stem, size, &Fig4(tables))?;
    Ok(vec![svg, png])
}

/// Colour and legend label of a rollout: the lifted cube's colour (`glmm_sim::Cube::rgb`), grey
/// for a failure.
fn rollout_style(r: &Rollout) -> ([u8; 3], &'static str) {
    const LABELS: [&str; glmm_sim::MAX_CUBES] = [
        "lifted red",
        "lifted green",
        "lifted blue",
        "lifted yellow",
        "lifted purple",
    ];
    match (r.success, r.lifted.and_then(glmm_sim::Cube::from_index)) {
        (true, Some(c)) => (c.rgb(), LABELS[c.index()]),
        _ => ([130, 130, 130], "failed"),
    }
}

/// Write Fig. 3 for one algorithm with `legible_figures::pictures`: its rollouts' TCP paths over the
/// scene `sketch` (table, cubes, robot base), top view and side view, coloured by the lifted
/// cube (grey = failed); as `<stem>.svg` and `<stem>.png`.
pub fn fig3_paths(
    algorithm: &Algorithm,
    rollouts: &[Rollout],
    sketch: &SceneSketch,
    stem: &Path,
) -> Result<Vec<PathBuf>> {
    let mut labelled = std::collections::BTreeSet::new();
    // Failures first, so the successful paths are drawn on top of them.
    let mut ordered: Vec<&Rollout> = rollouts.iter().filter(|r| !r.tcp.is_empty()).collect();
    ordered.sort_by_key(|r| r.success);
    let paths: Vec<StyledPath<'_>> = ordered
        .into_iter()
        .map(|r| {
            let (color, label) = rollout_style(r);
            let n = rollouts
                .iter()
                .filter(|q| rollout_style(q).1 == label)
                .count();
            StyledPath {
                points: &r.tcp,
                style: PathStyle {
                    // One legend entry per category.
                    label: if labelled.insert(label) {
                        format!("{label} ({n})")
                    } else {
                        String::new()
                    },
                    color,
                    dashed: false,
                },
            }
        })
        .collect();
    let n_ok = rollouts.iter().filter(|r| r.success).count();
    let sketch = SceneSketch {
        title: format!(
            "Fig. 3: {algorithm}, TCP paths of {} rollouts ({n_ok} successful)",
            rollouts.len()
        ),
        ..sketch.clone()
    };
    let (svg, png) = draw_scene(stem, &sketch, &paths)?;
    Ok(vec![svg, png])
}

/// The classifier's reliability diagram: accuracy against mean predicted probability per bin of
/// the predicted class's probability, the diagonal of perfect calibration, and each bin's count.
struct Reliability<'a>(&'a WindowAccuracy, &'a str);

impl Draw for Reliability<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(err)?;
        let acc = self.0;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Classifier calibration on {} ({} windows, ECE {:.3})",
                    self.1, acc.n_windows, acc.ece
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0f64..1.0, 0.0f64..1.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("predicted probability of the predicted cube")
            .y_desc("fraction correct")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.0), (1.0, 1.0)],
                RGBColor(150, 150, 150).stroke_width(1),
            ))
            .map_err(err)?
            .label("perfect calibration");
        let pts: Vec<(f64, f64, usize)> = acc
            .reliability
            .iter()
            .filter_map(|b| Some((b.mean_confidence?, b.accuracy?, b.n)))
            .collect();
        let blue = RGBColor(40, 90, 200);
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|&(x, y, _)| (x, y)),
                blue.stroke_width(2),
            ))
            .map_err(err)?
            .label("bins (label: windows)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue));
        chart
            .draw_series(
                pts.iter()
                    .map(|&(x, y, _)| Circle::new((x, y), 4, blue.filled())),
            )
            .map_err(err)?;
        chart
            .draw_series(pts.iter().map(|&(x, y, n)| {
                Text::new(
                    format!("{n}"),
                    (x, (y - 0.06).max(0.02)),
                    ("sans-serif", 12),
                )
            }))
            .map_err(err)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)
    }
}

/// Write the reliability diagram of `accuracy` (measured on `what`) as `<stem>.svg` and
/// `<stem>.png`, atomically; returns both paths.
pub fn reliability_diagram(
    accuracy: &WindowAccuracy,
    what: &str,
    stem: &Path,
) -> Result<Vec<PathBuf>> {
    let (svg, png) = write_svg_png(stem, (620, 560), &Reliability(accuracy, what))?;
    Ok(vec![svg, png])
}
