//! The one box-plot drawer: boxes over [`BoxStats`] (matplotlib's convention: box q1–q3, median
//! line, whiskers with caps, outliers as circles), one per group at integer x positions, on a
//! chart in a plotters drawing area. Used by the Busch figures (normalised T_subject at the key
//! blocks, Figs. 4, 7, 10) and the GLMM Fig. 4 (legibility per algorithm).
//!
//! `box_plot.rs` draws on an area and neither fills its background nor presents it: a figure
//! implementing [`crate::Draw`] fills, splits, calls it and presents.

use legible_stats::BoxStats;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::svg_png::err;

/// Where the group labels go.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelPlacement {
    /// Inside the chart, at its bottom left of each box (Busch figures), `label_size` px.
    InsideBottom,
    /// As the x-axis tick labels under each box (GLMM Fig. 4).
    Axis,
}

/// How a box plot looks. [`Default`] is the Busch figures' style (one blue, labels inside);
/// [`BoxPlotStyle::glmm`] is the GLMM Fig. 4 style.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxPlotStyle {
    /// Chart caption.
    pub title: String,
    /// Caption font size (px).
    pub title_size: u32,
    /// Y-axis description.
    pub y_desc: String,
    /// Chart margin (px).
    pub margin: u32,
    /// Height of the x label area (px).
    pub x_label_area: u32,
    /// Width of the y label area (px).
    pub y_label_area: u32,
    /// Box colours: group `i` uses `colours[i % len]` (empty: black).
    pub colours: Vec<[u8; 3]>,
    /// Colour of the median and whisker lines; `None`: the box's colour.
    pub line_colour: Option<[u8; 3]>,
    /// Half the box width (x units; groups are 1 apart). Whisker caps are half as wide.
    pub half_width: f64,
    /// Where the group labels go.
    pub labels: LabelPlacement,
    /// Font size of [`LabelPlacement::InsideBottom`] labels (px).
    pub label_size: u32,
    /// Outliers as filled circles (else stroked).
    pub outliers_filled: bool,
    /// Mark each box's mean ([`BoxStats::mean`]) with a black cross.
    pub show_mean: bool,
    /// Grey horizontal reference lines (also kept inside the y range).
    pub references: Vec<f64>,
    /// Values the y range must include besides the data and the references.
    pub y_include: Vec<f64>,
    /// Padding of the y range on each side, as a fraction of the data span.
    pub y_pad: f64,
}

/// The Busch figures' blue (matplotlib's C0).
const BLUE: [u8; 3] = [31, 119, 180];
const GREY: RGBColor = RGBColor(120, 120, 120);

impl Default for BoxPlotStyle {
    fn default() -> Self {
        Self {
            title: String::new(),
            title_size: 18,
            y_desc: String::new(),
            margin: 10,
            x_label_area: 25,
            y_label_area: 45,
            colours: vec![BLUE],
            line_colour: None,
            half_width: 0.3,
            labels: LabelPlacement::InsideBottom,
            label_size: 13,
            outliers_filled: false,
            show_mean: false,
            references: Vec::new(),
            y_include: Vec::new(),
            y_pad: 0.08,
        }
    }
}

impl BoxPlotStyle {
    /// The GLMM Fig. 4 style for `n` groups: one `Palette99` colour per box, black median and
    /// whiskers, filled outliers, mean crosses, labels on the axis, y range including 0 and 1.
    pub fn glmm(title: impl Into<String>, y_desc: impl Into<String>, n: usize) -> Self {
        Self {
            title: title.into(),
            y_desc: y_desc.into(),
            margin: 12,
            x_label_area: 40,
            y_label_area: 55,
            colours: palette99(n),
            line_colour: Some([0, 0, 0]),
            labels: LabelPlacement::Axis,
            outliers_filled: true,
            show_mean: true,
            y_include: vec![0.0, 1.0],
            y_pad: 0.05,
            ..Self::default()
        }
    }
}

/// The first `n` colours of plotters' `Palette99`.
pub fn palette99(n: usize) -> Vec<[u8; 3]> {
    (0..n)
        .map(|i| {
            let c = Palette99::pick(i).to_rgba();
            [c.0, c.1, c.2]
        })
        .collect()
}

/// The y range covering `values` (non-finite ones ignored), padded by `pad` × span on each side
/// (span at least 1e-6); (0, 1) when there is no finite value.
pub fn padded_range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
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

fn rgb([r, g, b]: [u8; 3]) -> RGBColor {
    RGBColor(r, g, b)
}

/// Draws one box per group (label, statistics) at x = 0, 1, …; a group without statistics keeps
/// its place and label but draws no box. The y range covers every whisker and outlier, the
/// references and `style.y_include`. The error is the backend's message.
pub fn box_plot<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    groups: &[(String, Option<BoxStats>)],
    style: &BoxPlotStyle,
) -> Result<(), String> {
    let data = groups.iter().filter_map(|(_, b)| b.as_ref()).flat_map(|b| {
        let mut v = vec![b.whisker_low, b.whisker_high];
        v.extend(b.outliers.iter().copied());
        v
    });
    let (lo, hi) = padded_range(
        data.chain(style.references.iter().copied())
            .chain(style.y_include.iter().copied()),
        style.y_pad,
    );
    let n = groups.len().max(1);
    let x_max = n as f64 - 0.5;
    let mut chart = ChartBuilder::on(area)
        .caption(&style.title, ("sans-serif", style.title_size))
        .margin(style.margin)
        .x_label_area_size(style.x_label_area)
        .y_label_area_size(style.y_label_area)
        .build_cartesian_2d(-0.5f64..x_max, lo..hi)
        .map_err(err)?;
    let names: Vec<&str> = groups.iter().map(|(l, _)| l.as_str()).collect();
    let axis_label = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            names[i as usize].to_string()
        } else {
            String::new()
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.disable_x_mesh().y_desc(&style.y_desc);
    match style.labels {
        LabelPlacement::InsideBottom => mesh.x_labels(0),
        LabelPlacement::Axis => mesh.x_labels(n).x_label_formatter(&axis_label),
    };
    mesh.draw().map_err(err)?;
    for &r in &style.references {
        chart
            .draw_series(LineSeries::new(
                [(-0.5, r), (x_max, r)],
                GREY.stroke_width(1),
            ))
            .map_err(err)?;
    }
    let w = style.half_width;
    for (i, (label, b)) in groups.iter().enumerate() {
        let x = i as f64;
        if style.labels == LabelPlacement::InsideBottom {
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (x - 0.25, lo + 0.01 * (hi - lo)),
                    ("sans-serif", style.label_size),
                )))
                .map_err(err)?;
        }
        let Some(b) = b else { continue };
        let colour = match style.colours.len() {
            0 => BLACK,
            len => rgb(style.colours[i % len]),
        };
        let line = style.line_colour.map_or(colour, rgb).stroke_width(2);
        chart
            .draw_series([
                Rectangle::new([(x - w, b.q1), (x + w, b.q3)], colour.mix(0.25).filled()),
                Rectangle::new([(x - w, b.q1), (x + w, b.q3)], colour.stroke_width(2)),
            ])
            .map_err(err)?;
        for seg in [
            [(x - w, b.median), (x + w, b.median)],
            [(x, b.q3), (x, b.whisker_high)],
            [(x, b.q1), (x, b.whisker_low)],
            [(x - w / 2.0, b.whisker_high), (x + w / 2.0, b.whisker_high)],
            [(x - w / 2.0, b.whisker_low), (x + w / 2.0, b.whisker_low)],
        ] {
            chart.draw_series(LineSeries::new(seg, line)).map_err(err)?;
        }
        let outlier = if style.outliers_filled {
            colour.filled()
        } else {
            colour.stroke_width(1)
        };
        chart
            .draw_series(b.outliers.iter().map(|&o| Circle::new((x, o), 3, outlier)))
            .map_err(err)?;
        if style.show_mean {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (x, b.mean),
                    5,
                    BLACK.stroke_width(2),
                )))
                .map_err(err)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Draw, write_svg_png};
    use legible_stats::box_stats;

    struct Boxes(Vec<(String, Option<BoxStats>)>, BoxPlotStyle);

    impl Draw for Boxes {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            root.fill(&WHITE).map_err(err)?;
            box_plot(&root, &self.0, &self.1)?;
            root.present().map_err(err)
        }
    }

    fn groups() -> Vec<(String, Option<BoxStats>)> {
        let a: Vec<f64> = (0..20).map(|i| 90.0 + i as f64).chain([150.0]).collect();
        let b: Vec<f64> = (0..9).map(|i| 60.0 + 3.0 * i as f64).collect();
        vec![
            ("block 1-8".into(), Some(box_stats(&a).unwrap())),
            ("block 25-32".into(), Some(box_stats(&b).unwrap())),
            ("empty block".into(), None),
        ]
    }

    #[test]
    fn both_styles_write_the_labels() {
        let dir = tempfile::tempdir().unwrap();
        let busch = BoxPlotStyle {
            title: "normalised T_subject".into(),
            references: vec![100.0],
            ..Default::default()
        };
        let glmm = BoxPlotStyle::glmm("legibility", "legibility", 3);
        for (name, style) in [("busch", busch), ("glmm", glmm)] {
            let (svg, png) =
                write_svg_png(dir.path().join(name), (600, 400), &Boxes(groups(), style)).unwrap();
            let text = std::fs::read_to_string(&svg).unwrap();
            for label in ["block 1-8", "block 25-32", "empty block"] {
                assert!(text.contains(label), "{name}: {label} missing");
            }
            assert!(text.contains("<rect"), "{name}: no boxes");
            assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        }
    }

    #[test]
    fn range_covers_outliers_references_and_includes() {
        let g = groups();
        let (lo, hi) = padded_range([60.0, 150.0, 100.0].into_iter(), 0.0);
        assert_eq!((lo, hi), (60.0, 150.0));
        assert_eq!(padded_range(std::iter::empty(), 0.1), (0.0, 1.0));
        assert_eq!(padded_range([f64::NAN, 2.0].into_iter(), 0.0), (2.0, 2.0));
        assert_eq!(g[0].1.as_ref().unwrap().outliers, vec![150.0]);
    }
}
