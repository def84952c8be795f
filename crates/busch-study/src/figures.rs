//! Figures of the study, each as `<stem>.svg` and `<stem>.png` (plotters; paths via glmm-sim's
//! pictures module):
//!
//! * `fig4_experiment_a`, `fig7_experiment_b`: one observer's T_subject per trial (circles:
//!   correct, crosses: errors), completion at the key blocks (μ ± σ over observers), box plots of
//!   the normalised T_subject and the errors per block at the key blocks.
//! * `fig5_dmp_paths`, `fig8_viapoint_paths`: top and side (y–z) views of the straight, initial and
//!   optimised trajectories of the most legible observer (glmm-sim's pictures module).
//! * `fig10_experiment_c`: box plots of the normalised T_subject of C at the key blocks.
//! * `fig11_experiment_d`: T_subject (μ ± σ) and error rate per trajectory type.
//! * `learning_curve`: mean normalised T_subject over all trials (± σ band) for A, B and C.

use std::path::{Path, PathBuf};

use glmm_metrics::stats::BoxStats;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::analysis::{FamilyStats, KeyBlock, LearningAnalysis};
use crate::error::Result;
use crate::protocol::Session;
use crate::study::{StudySummary, WorldConfig};
use legible_figures::pictures::{PathStyle, SceneSketch, SideAxis, StyledPath, draw_scene};
use legible_figures::register_fonts;

type DrawResult = std::result::Result<(), String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draws `draw` into `<stem>.svg` and `<stem>.png`, each written to a temporary name first.
macro_rules! both {
    ($stem:expr, $size:expr, $draw:ident $(, $arg:expr)*) => {{
        let stem: &Path = $stem;
        for ext in ["svg", "png"] {
            let file = stem.with_extension(ext);
            let tmp = stem.with_extension(format!("partial.{ext}"));
            let r: DrawResult = if ext == "svg" {
                let root = SVGBackend::new(&tmp, $size).into_drawing_area();
                $draw(&root $(, $arg)*).and_then(|_| root.present().map_err(err))
            } else {
                let root = BitMapBackend::new(&tmp, $size).into_drawing_area();
                $draw(&root $(, $arg)*).and_then(|_| root.present().map_err(err))
            };
            r.map_err(|reason| crate::Error::Plot { file: file.clone(), reason })?;
            std::fs::rename(&tmp, &file).map_err(|source| crate::Error::Io {
                file: file.clone(),
                action: "rename temporary figure".into(),
                source,
            })?;
        }
        Ok::<(), crate::Error>(())
    }};
}

const BLUE_C: RGBColor = RGBColor(31, 119, 180);
const ORANGE_C: RGBColor = RGBColor(255, 127, 14);
const GREEN_C: RGBColor = RGBColor(44, 160, 44);
const RED_C: RGBColor = RGBColor(214, 39, 40);
const GREY_C: RGBColor = RGBColor(120, 120, 120);

fn range_of(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = (hi - lo).max(1e-6);
    (lo - pad * span, hi + pad * span)
}

/// Box plots at integer x positions with labels underneath.
fn draw_boxes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    boxes: &[(String, Option<BoxStats>)],
    reference: Option<f64>,
) -> DrawResult {
    let vals = boxes.iter().filter_map(|(_, b)| b.as_ref()).flat_map(|b| {
        let mut v = vec![b.whisker_low, b.whisker_high];
        v.extend(b.outliers.iter().copied());
        v
    });
    let (lo, hi) = range_of(vals.chain(reference), 0.08);
    let n = boxes.len().max(1) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(25)
        .y_label_area_size(45)
        .build_cartesian_2d(-0.5f64..n - 0.5, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    if let Some(r) = reference {
        chart
            .draw_series(LineSeries::new(
                [(-0.5, r), (n - 0.5, r)],
                GREY_C.stroke_width(1),
            ))
            .map_err(err)?;
    }
    for (i, (label, b)) in boxes.iter().enumerate() {
        let x = i as f64;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (x - 0.25, lo + 0.01 * (hi - lo)),
                ("sans-serif", 13),
            )))
            .map_err(err)?;
        let Some(b) = b else { continue };
        let style = BLUE_C.stroke_width(2);
        chart
            .draw_series([
                Rectangle::new(
                    [(x - 0.3, b.q1), (x + 0.3, b.q3)],
                    BLUE_C.mix(0.25).filled(),
                ),
                Rectangle::new([(x - 0.3, b.q1), (x + 0.3, b.q3)], style),
            ])
            .map_err(err)?;
        for seg in [
            [(x - 0.3, b.median), (x + 0.3, b.median)],
            [(x, b.q3), (x, b.whisker_high)],
            [(x, b.q1), (x, b.whisker_low)],
            [(x - 0.15, b.whisker_high), (x + 0.15, b.whisker_high)],
            [(x - 0.15, b.whisker_low), (x + 0.15, b.whisker_low)],
        ] {
            chart
                .draw_series(LineSeries::new(seg, style))
                .map_err(err)?;
        }
        chart
            .draw_series(
                b.outliers
                    .iter()
                    .map(|&o| Circle::new((x, o), 3, BLUE_C.stroke_width(1))),
            )
            .map_err(err)?;
    }
    Ok(())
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
        let (lo, hi) = range_of(s.trials.iter().map(|r| r.t_subject), 0.1);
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
    draw_boxes(
        &areas[2],
        "normalised T_subject",
        "normalised T_subject",
        &boxes,
        Some(100.0),
    )?;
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
        draw_boxes(area, name, "normalised T_subject", &boxes, Some(100.0))?;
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
    let (lo, hi) = range_of(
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
/// legible observer over the button scene (glmm-sim's pictures module).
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

/// Writes every figure the summary has data for into `out`.
pub fn write_all(out: &Path, summary: &StudySummary, world: &WorldConfig) -> Result<()> {
    if !register_fonts() {
        return Err(crate::Error::Plot {
            file: out.to_path_buf(),
            reason: "glmm-sim's bundled font could not be registered".into(),
        });
    }
    let stem = |s: &str| -> PathBuf { out.join(s) };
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
        both!(
            &stem("fig4_experiment_a"),
            (1200, 800),
            draw_learning,
            "A (DMP)",
            a,
            s.a.get(best)
        )?;
    }
    if let Some(b) = &summary.b {
        let best = summary
            .c
            .as_ref()
            .map(|c| c.viapoint_source_observer)
            .unwrap_or(0);
        both!(
            &stem("fig7_experiment_b"),
            (1200, 800),
            draw_learning,
            "B (viapoint)",
            b,
            s.b.get(best)
        )?;
    }
    if let Some(c) = &summary.c {
        both!(
            &stem("fig10_experiment_c"),
            (900, 800),
            draw_c,
            &c.dmp,
            &c.viapoint
        )?;
    }
    if let Some(d) = &summary.d {
        both!(
            &stem("fig11_experiment_d"),
            (800, 800),
            draw_d,
            &d.analysis.families
        )?;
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
        both!(
            &stem("learning_curve"),
            (1100, 600),
            draw_curve,
            &curves,
            habituation
        )?;
    }
    paths_figures(out, summary, world)?;
    Ok(())
}
