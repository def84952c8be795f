//! Fig. 3 (the TCP paths of every rollout of one algorithm, top and side view, over the scene
//! drawn by `legible_figures::pictures`) and Fig. 4 (box plot of the normalised legibility, drawn
//! by `legible_figures::box_plot`), each as SVG and PNG, written atomically.

use std::path::{Path, PathBuf};

use glmm_metrics::stats::BoxStats;
use legible_figures::pictures::{PathStyle, SceneSketch, StyledPath, draw_scene};
use legible_figures::{BoxPlotStyle, Draw, box_plot, write_svg_png};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::policies::Algorithm;
use super::rollouts::Rollout;
use super::tables::Tables;
use crate::error::Result;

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

/// Colour and legend label of a rollout: the lifted cube's colour, grey for a failure.
fn rollout_style(r: &Rollout) -> ([u8; 3], &'static str) {
    match (r.success, r.lifted) {
        (true, Some(0)) => ([220, 40, 40], "lifted red"),
        (true, Some(_)) => ([40, 170, 60], "lifted green"),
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
