//! Figures of the study, each a [`Draw`] written as `<stem>.svg` and `<stem>.png` by
//! `legible_figures::write_svg_png` (box plots by `legible_figures::box_plot`, paths by
//! `legible_figures::pictures`):
//!
//! * `fig4_experiment_a`, `fig7_experiment_b`: one observer's T_subject per trial (circles:
//!   correct, crosses: errors), completion at the key blocks (μ ± σ over observers), box plots of
//!   the normalised T_subject and the errors per block at the key blocks.
//! * `fig5_dmp_paths`, `fig8_viapoint_paths`: top and side (y–z) views of the straight, initial and
//!   optimised trajectories of the most legible observer.
//! * `fig10_experiment_c`: box plots of the normalised T_subject of C at the key blocks.
//! * `fig11_experiment_d`: T_subject (μ ± σ) and error rate per trajectory type.
//! * `learning_curve`: mean normalised T_subject over all trials (± σ band) for A, B and C.

use std::path::Path;

use legible_stats::BoxStats;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::analysis::{FamilyStats, KeyBlock, LearningAnalysis};
use crate::config::WorldConfig;
use crate::error::Result;
use crate::protocol::Session;
use crate::summary::StudySummary;
use legible_figures::padded_range;
use legible_figures::pictures::{PathStyle, SceneSketch, SideAxis, StyledPath, draw_scene};
use legible_figures::{BoxPlotStyle, Draw, box_plot, write_svg_png};

type DrawResult = std::result::Result<(), String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

const BLUE_C: RGBColor = RGBColor(31, 119, 180);
const ORANGE_C: RGBColor = RGBColor(255, 127, 14);
const GREEN_C: RGBColor = RGBColor(44, 160, 44);
const RED_C: RGBColor = RGBColor(214, 39, 40);
const GREY_C: RGBColor = RGBColor(120, 120, 120);

/// A key-block box plot of the normalised T_subject, with the 100 % reference line.
fn draw_boxes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    boxes: &[(String, Option<BoxStats>)],
) -> DrawResult {
    let style = BoxPlotStyle {
        title: title.into(),
        y_desc: "normalised T_subject".into(),
        references: vec![100.0],
        ..BoxPlotStyle::default()
    };
    box_plot(area, boxes, &style)
}

/// Bars (with optional ± error) at integer x positions.
fn draw_bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    bars: &[(String, f64, f64)],
) -> DrawResult {
    let hi = bars
        .iter()
        .map(|b| b.1 + b.2)
        .fold(0.0f64, f64::max)
        .max(1e-3)
        * 1.15;
    let n = bars.len().max(1) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(25)
        .y_label_area_size(45)
        .build_cartesian_2d(-0.5f64..n - 0.5, 0.0..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    for (i, (label, v, e)) in bars.iter().enumerate() {
        let x = i as f64;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x - 0.3, 0.0), (x + 0.3, *v)],
                ORANGE_C.mix(0.7).filled(),
            )))
            .map_err(err)?;
        if *e > 0.0 {
            chart
                .draw_series(LineSeries::new(
                    [(x, v - e), (x, v + e)],
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (x - 0.25, hi * 0.97),
                ("sans-serif", 13),
            )))
            .map_err(err)?;
    }
    Ok(())
}

fn key_labels(k: &[KeyBlock]) -> Vec<String> {
    k.iter().map(|b| b.label.clone()).collect()
}

fn draw_learning<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    name: &str,
    a: &LearningAnalysis,
    example: Option<&Session>,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((2, 2));
    // Example observer.
    if let Some(s) = example {
        let n = s.trials.len() as f64;
        let (lo, hi) = padded_range(s.trials.iter().map(|r| r.t_subject), 0.1);
        let mut chart = ChartBuilder::on(&areas[0])
            .caption(
                format!("{name}: one observer (x = error)"),
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(45)
            .build_cartesian_2d(0.0..n + 1.0, lo.min(0.0)..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc("T_subject (s)")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(s.trials.iter().filter(|r| !r.error).map(|r| {
                Circle::new(
                    (r.trial as f64 + 1.0, r.t_subject),
                    3,
                    BLUE_C.stroke_width(1),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(s.trials.iter().filter(|r| r.error).map(|r| {
                Cross::new(
                    (r.trial as f64 + 1.0, r.t_subject),
                    4,
                    RED_C.stroke_width(2),
                )
            }))
            .map_err(err)?;
        if let Some(h) = s
            .trials
            .iter()
            .position(|r| r.phase != crate::protocol::Phase::Habituation)
        {
            let x = h as f64 + 0.5;
            chart
                .draw_series(DashedLineSeries::new(
                    [(x, lo.min(0.0)), (x, hi)],
                    5,
                    5,
                    GREY_C.stroke_width(1),
                ))
                .map_err(err)?;
        }
    }
    let labels = key_labels(&a.key_blocks);
    let comp: Vec<(String, f64, f64)> = a
        .key_blocks
        .iter()
        .map(|k| (k.label.clone(), k.completion, k.completion_std))
        .collect();
    draw_bars(
        &areas[1],
        "completion at prediction (μ ± σ)",
        "completion (%)",
        &comp,
    )?;
    let boxes: Vec<(String, Option<BoxStats>)> = a
        .key_blocks
        .iter()
        .zip(&labels)
        .map(|(k, l)| (l.clone(), k.boxplot.clone()))
        .collect();
    draw_boxes(&areas[2], "normalised T_subject", &boxes)?;
    let errors: Vec<(String, f64, f64)> = a
        .key_blocks
        .iter()
        .map(|k| (k.label.clone(), k.errors, 0.0))
        .collect();
    draw_bars(&areas[3], "errors per block of 8", "errors", &errors)
}

fn draw_c<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    dmp: &LearningAnalysis,
    vp: &LearningAnalysis,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((2, 1));
    for (area, (name, a)) in areas.iter().zip([
        ("C: optimised DMP policies", dmp),
        ("C: optimised viapoint policies", vp),
    ]) {
        let boxes: Vec<(String, Option<BoxStats>)> = a
            .key_blocks
            .iter()
            .map(|k| (k.label.clone(), k.boxplot.clone()))
            .collect();
        draw_boxes(area, name, &boxes)?;
    }
    Ok(())
}

fn draw_d<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fams: &[FamilyStats]) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((2, 1));
    let t: Vec<(String, f64, f64)> = fams
        .iter()
        .map(|f| (f.family.clone(), f.t_subject, f.t_subject_std))
        .collect();
    draw_bars(
        &areas[0],
        "D: T_subject per trajectory type (μ ± σ)",
        "T_subject (s)",
        &t,
    )?;
    let e: Vec<(String, f64, f64)> = fams
        .iter()
        .map(|f| (f.family.clone(), 100.0 * f.error_rate, 0.0))
        .collect();
    draw_bars(
        &areas[1],
        "D: prediction errors per trajectory type",
        "errors (% of trials)",
        &e,
    )
}

fn draw_curve<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    curves: &[(&str, &LearningAnalysis)],
    habituation: usize,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let n = curves.iter().map(|c| c.1.curve.len()).max().unwrap_or(1) as f64;
    let (lo, hi) = padded_range(
        curves.iter().flat_map(|(_, a)| {
            a.curve
                .iter()
                .zip(&a.curve_std)
                .flat_map(|(m, s)| [m - s, m + s])
                .collect::<Vec<_>>()
        }),
        0.05,
    );
    let mut chart = ChartBuilder::on(root)
        .caption(
            "learning curve: normalised T_subject (mean ± σ over observers)",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..n + 1.0, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("trial")
        .y_desc("normalised T_subject")
        .draw()
        .map_err(err)?;
    let colours = [BLUE_C, ORANGE_C, GREEN_C, RED_C];
    for (i, (name, a)) in curves.iter().enumerate() {
        let c = colours[i % colours.len()];
        let band: Vec<(f64, f64)> = a
            .curve
            .iter()
            .zip(&a.curve_std)
            .enumerate()
            .map(|(t, (m, s))| (t as f64 + 1.0, m + s))
            .chain(
                a.curve
                    .iter()
                    .zip(&a.curve_std)
                    .enumerate()
                    .rev()
                    .map(|(t, (m, s))| (t as f64 + 1.0, m - s)),
            )
            .collect();
        if i < 2 {
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.12))))
                .map_err(err)?;
        }
        chart
            .draw_series(LineSeries::new(
                a.curve
                    .iter()
                    .enumerate()
                    .map(|(t, m)| (t as f64 + 1.0, *m)),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    let x = habituation as f64 + 0.5;
    chart
        .draw_series(DashedLineSeries::new(
            [(x, lo), (x, hi)],
            5,
            5,
            GREY_C.stroke_width(1),
        ))
        .map_err(err)?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Figures 5 and 8: top and side views of the straight, initial and optimised paths of the most
/// legible observer over the button scene (`legible_figures::pictures`).
fn paths_figures(out: &Path, summary: &StudySummary, world: &WorldConfig) -> Result<()> {
    let WorldConfig::ButtonScene(scene_cfg) = world;
    let scene = glmm_sim::ButtonScene::new(scene_cfg.clone())?;
    for (fam, stem, name) in [
        ("DMP", "fig5_dmp_paths", "DMP"),
        ("VP", "fig8_viapoint_paths", "viapoint"),
    ] {
        let paths: Vec<StyledPath> = summary
            .paths
            .iter()
            .filter(|p| p.label.starts_with(fam) || p.label == "S")
            .map(|p| {
                let color = match (p.label.contains("optimised"), p.label == "S", p.button) {
                    (true, _, 0) => [214, 39, 40],
                    (true, _, _) => [230, 170, 0],
                    (_, true, _) => [190, 190, 190],
                    _ => [110, 110, 110],
                };
                StyledPath {
                    points: &p.tcp,
                    style: PathStyle {
                        label: format!(
                            "{} ({})",
                            p.label,
                            if p.button == 0 { "red" } else { "yellow" }
                        ),
                        color,
                        dashed: p.button == 1,
                    },
                }
            })
            .collect();
        if !paths.iter().any(|p| p.style.label.starts_with(fam)) {
            continue;
        }
        let mut sketch = SceneSketch::buttons(&scene);
        sketch.title = format!("{name} policies of the most legible observer");
        sketch.side = SideAxis::YZ;
        draw_scene(out.join(stem), &sketch, &paths)?;
    }
    Ok(())
}

/// Figs. 4 and 7: one experiment's learning (example observer, completion, normalised
/// T_subject box plots and errors at the key blocks).
#[derive(Clone, Copy, Debug)]
pub struct LearningFigure<'a> {
    /// Experiment name in the captions, e.g. "A (DMP)".
    pub name: &'a str,
    /// The experiment's analysis.
    pub analysis: &'a LearningAnalysis,
    /// The observer whose trials are shown in the first panel.
    pub example: Option<&'a Session>,
}

impl Draw for LearningFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> DrawResult {
        draw_learning(&root, self.name, self.analysis, self.example)?;
        root.present().map_err(err)
    }
}

/// Fig. 10: box plots of the normalised T_subject of both arms of Experiment C.
#[derive(Clone, Copy, Debug)]
pub struct TransferFigure<'a> {
    /// C with the DMP policies of A.
    pub dmp: &'a LearningAnalysis,
    /// C with the viapoint policies of B.
    pub viapoint: &'a LearningAnalysis,
}

impl Draw for TransferFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> DrawResult {
        draw_c(&root, self.dmp, self.viapoint)?;
        root.present().map_err(err)
    }
}

/// Fig. 11: T_subject and error rate per trajectory type of Experiment D.
#[derive(Clone, Copy, Debug)]
pub struct PresentationFigure<'a> {
    /// Per trajectory type (DMP, VP, S).
    pub families: &'a [FamilyStats],
}

impl Draw for PresentationFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> DrawResult {
        draw_d(&root, self.families)?;
        root.present().map_err(err)
    }
}

/// The learning curves: mean normalised T_subject per trial (± σ band for the first two).
#[derive(Clone, Debug)]
pub struct LearningCurves<'a> {
    /// Legend label and analysis per curve.
    pub curves: Vec<(&'a str, &'a LearningAnalysis)>,
    /// Habituation trials (a dashed line after them).
    pub habituation: usize,
}

impl Draw for LearningCurves<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> DrawResult {
        draw_curve(&root, &self.curves, self.habituation)?;
        root.present().map_err(err)
    }
}

/// Writes every figure the summary has data for into `out`.
pub fn write_all(out: &Path, summary: &StudySummary, world: &WorldConfig) -> Result<()> {
    let s = &summary.sessions;
    let habituation =
        s.a.first()
            .or(s.b.first())
            .map(|x| {
                x.trials
                    .iter()
                    .filter(|r| r.phase == crate::protocol::Phase::Habituation)
                    .count()
            })
            .unwrap_or(0);
    if let Some(a) = &summary.a {
        let best = summary
            .c
            .as_ref()
            .map(|c| c.dmp_source_observer)
            .unwrap_or(0);
        let fig = LearningFigure {
            name: "A (DMP)",
            analysis: a,
            example: s.a.get(best),
        };
        write_svg_png(out.join("fig4_experiment_a"), (1200, 800), &fig)?;
    }
    if let Some(b) = &summary.b {
        let best = summary
            .c
            .as_ref()
            .map(|c| c.viapoint_source_observer)
            .unwrap_or(0);
        let fig = LearningFigure {
            name: "B (viapoint)",
            analysis: b,
            example: s.b.get(best),
        };
        write_svg_png(out.join("fig7_experiment_b"), (1200, 800), &fig)?;
    }
    if let Some(c) = &summary.c {
        let fig = TransferFigure {
            dmp: &c.dmp,
            viapoint: &c.viapoint,
        };
        write_svg_png(out.join("fig10_experiment_c"), (900, 800), &fig)?;
    }
    if let Some(d) = &summary.d {
        let fig = PresentationFigure {
            families: &d.analysis.families,
        };
        write_svg_png(out.join("fig11_experiment_d"), (800, 800), &fig)?;
    }
    let mut curves: Vec<(&str, &LearningAnalysis)> = Vec::new();
    if let Some(a) = &summary.a {
        curves.push(("A (DMP)", a));
    }
    if let Some(b) = &summary.b {
        curves.push(("B (viapoint)", b));
    }
    if let Some(c) = &summary.c {
        curves.push(("C (DMP)", &c.dmp));
        curves.push(("C (viapoint)", &c.viapoint));
    }
    if !curves.is_empty() {
        let fig = LearningCurves {
            curves,
            habituation,
        };
        write_svg_png(out.join("learning_curve"), (1100, 600), &fig)?;
    }
    paths_figures(out, summary, world)?;
    Ok(())
}
