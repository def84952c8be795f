//! Fig. 3 (the TCP paths of every rollout of one algorithm, top and side view, over the scene
//! drawn by `glmm_sim::pictures`) and Fig. 4 (box plot of the normalised legibility), each as
//! SVG and PNG.

use std::path::{Path, PathBuf};

use legible_figures::pictures::{PathStyle, SceneSketch, StyledPath, draw_scene};
use legible_figures::register_fonts;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::rollouts::Rollout;
use super::tables::Tables;
use crate::error::{Error, Result};

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Plot {
        file: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Draw Fig. 4 into `area`.
fn draw_box_plot<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    tables: &Tables,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    area.fill(&WHITE)?;
    let algs: Vec<_> = tables.algorithms.iter().collect();
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for a in &algs {
        for &x in &a.legibility {
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    let pad = 0.05 * (hi - lo);
    let n = algs.len().max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Fig. 4: legibility (Eq. 8, normalised on the demos) of successful rollouts",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), (lo - pad)..(hi + pad))?;
    let names: Vec<String> = algs
        .iter()
        .map(|a| format!("{} (n={})", a.name, a.legibility.len()))
        .collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].clone()
            } else {
                String::new()
            }
        })
        .y_desc("legibility (0 = least, 1 = most legible demo)")
        .draw()?;
    let w = 0.3;
    for (i, a) in algs.iter().enumerate() {
        let x = i as f64;
        let Some(b) = &a.legibility_box else { continue };
        let colour = Palette99::pick(i).to_rgba();
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - w, b.q1), (x + w, b.q3)],
            colour.mix(0.25).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - w, b.q1), (x + w, b.q3)],
            colour.stroke_width(2),
        )))?;
        let segs = [
            [(x - w, b.median), (x + w, b.median)],
            [(x, b.q3), (x, b.whisker_high)],
            [(x, b.q1), (x, b.whisker_low)],
            [(x - w / 2.0, b.whisker_high), (x + w / 2.0, b.whisker_high)],
            [(x - w / 2.0, b.whisker_low), (x + w / 2.0, b.whisker_low)],
        ];
        for s in segs {
            chart.draw_series(std::iter::once(PathElement::new(
                s.to_vec(),
                BLACK.stroke_width(2),
            )))?;
        }
        chart.draw_series(
            b.outliers
                .iter()
                .map(|&y| Circle::new((x, y), 3, colour.filled())),
        )?;
        if let Some(m) = a.legibility_mean {
            chart.draw_series(std::iter::once(Cross::new(
                (x, m),
                5,
                BLACK.stroke_width(2),
            )))?;
        }
    }
    area.present()?;
    Ok(())
}

/// Write Fig. 4 as `<stem>.svg` and `<stem>.png`; returns both paths.
pub fn fig4_box_plot(tables: &Tables, stem: &Path) -> Result<Vec<PathBuf>> {
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    if !register_fonts() {
        return Err(plot_err(&svg, "the bundled font could not be registered"));
    }
    let size = (215 * tables.algorithms.len().max(3) as u32 + 120, 520);
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw_box_plot(&root, tables).map_err(|e| plot_err(&svg, e))?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw_box_plot(&root, tables).map_err(|e| plot_err(&png, e))?;
    }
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

/// Write Fig. 3 for one algorithm with `glmm_sim::pictures`: its rollouts' TCP paths over the
/// scene `sketch` (table, cubes, robot base), top view and side view, coloured by the lifted
/// cube (grey = failed); as `<stem>.svg` and `<stem>.png`.
pub fn fig3_paths(
    name: &str,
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
            "Fig. 3: {name}, TCP paths of {} rollouts ({n_ok} successful)",
            rollouts.len()
        ),
        ..sketch.clone()
    };
    let (svg, png) = draw_scene(stem, &sketch, &paths)?;
    Ok(vec![svg, png])
}
