//! The one line chart: a metric against a swept value, one line per series (e.g. per algorithm),
//! each point a mean with an optional band (e.g. its 95 % confidence interval) drawn as a
//! translucent area. Used by the sweeps' aggregate figures.
//!
//! Like [`crate::box_plot()`], [`line_chart()`] draws on an area and neither fills nor presents it.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::box_plot::{padded_range, palette99};
use crate::svg_png::err;
use crate::{Draw, write_svg_png};

/// A whole figure of one `line_chart.rs` on a white background.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    /// The lines.
    pub lines: Vec<Line>,
    /// Their look.
    pub style: LineChartStyle,
}

impl Draw for LineChart {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(err)?;
        line_chart(&root, &self.lines, &self.style)?;
        root.present().map_err(err)
    }
}

/// Draws `chart` into `<stem>.svg` and `<stem>.png` (through [`write_svg_png`]).
pub fn write_line_chart(
    stem: impl AsRef<std::path::Path>,
    size: (u32, u32),
    chart: &LineChart,
) -> crate::Result<(std::path::PathBuf, std::path::PathBuf)> {
    write_svg_png(stem, size, chart)
}

/// One point of a line: the mean at `x` and its band.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinePoint {
    /// Position on the x axis.
    pub x: f64,
    /// The value.
    pub y: f64,
    /// Lower and upper edge of the band around `y` (None: no band at this point).
    pub band: Option<(f64, f64)>,
}

/// One line with its legend label.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// Legend label.
    pub label: String,
    /// Points in drawing order (sorted by x for a readable line).
    pub points: Vec<LinePoint>,
}

/// How a line chart looks.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChartStyle {
    /// Chart caption.
    pub title: String,
    /// X-axis description.
    pub x_desc: String,
    /// Y-axis description.
    pub y_desc: String,
    /// Categorical x axis: the tick label of each integer x (None: numeric ticks).
    pub x_labels: Option<Vec<String>>,
    /// Line colours, `colours[i % len]` (empty: plotters' `Palette99`).
    pub colours: Vec<[u8; 3]>,
    /// Opacity of the bands.
    pub band_alpha: f64,
}

impl Default for LineChartStyle {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_desc: String::new(),
            y_desc: String::new(),
            x_labels: None,
            colours: Vec::new(),
            band_alpha: 0.2,
        }
    }
}

/// Draws `lines` with their bands and a legend. The axes cover every point and band edge. A
/// non-finite coordinate is an error naming the line.
pub fn line_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lines: &[Line],
    style: &LineChartStyle,
) -> Result<(), String> {
    for l in lines {
        for p in &l.points {
            let band_ok = p.band.is_none_or(|(a, b)| a.is_finite() && b.is_finite());
            if !(p.x.is_finite() && p.y.is_finite() && band_ok) {
                return Err(format!("line {:?}: non-finite point {p:?}", l.label));
            }
        }
    }
    let pts = || lines.iter().flat_map(|l| l.points.iter());
    let (x_lo, x_hi) = match &style.x_labels {
        Some(labels) => (-0.5, labels.len().max(1) as f64 - 0.5),
        None => padded_range(pts().map(|p| p.x), 0.05),
    };
    let (y_lo, y_hi) = padded_range(
        pts().flat_map(|p| {
            let (a, b) = p.band.unwrap_or((p.y, p.y));
            [p.y, a, b]
        }),
        0.08,
    );
    let mut chart = ChartBuilder::on(area)
        .caption(&style.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
        .map_err(err)?;
    let names = style.x_labels.clone().unwrap_or_default();
    let categorical = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            names[i as usize].clone()
        } else {
            String::new()
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(&style.x_desc).y_desc(&style.y_desc);
    if style.x_labels.is_some() {
        mesh.x_labels(names.len().max(1))
            .x_label_formatter(&categorical);
    }
    mesh.draw().map_err(err)?;
    let colours = if style.colours.is_empty() {
        palette99(lines.len())
    } else {
        style.colours.clone()
    };
    for (i, l) in lines.iter().enumerate() {
        let [r, g, b] = colours[i % colours.len()];
        let c = RGBColor(r, g, b);
        // the band as one polygon: upper edge forwards, lower edge backwards
        let banded: Vec<&LinePoint> = l.points.iter().filter(|p| p.band.is_some()).collect();
        if banded.len() >= 2 {
            let mut poly: Vec<(f64, f64)> = banded
                .iter()
                .filter_map(|p| p.band.map(|(_, hi)| (p.x, hi)))
                .collect();
            poly.extend(
                banded
                    .iter()
                    .rev()
                    .filter_map(|p| p.band.map(|(lo, _)| (p.x, lo))),
            );
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    c.mix(style.band_alpha).filled(),
                )))
                .map_err(err)?;
        }
        for p in &banded {
            if let Some((lo, hi)) = p.band {
                chart
                    .draw_series(LineSeries::new(
                        [(p.x, lo), (p.x, hi)],
                        c.mix(0.6).stroke_width(1),
                    ))
                    .map_err(err)?;
            }
        }
        chart
            .draw_series(LineSeries::new(
                l.points.iter().map(|p| (p.x, p.y)),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(l.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        chart
            .draw_series(
                l.points
                    .iter()
                    .map(|p| Circle::new((p.x, p.y), 3, c.filled())),
            )
            .map_err(err)?;
    }
    if !lines.is_empty() {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines() -> Vec<Line> {
        let pt = |x: f64, y: f64| LinePoint {
            x,
            y,
            band: Some((y - 0.05, y + 0.1)),
        };
        vec![
            Line {
                label: "GLMM".into(),
                points: vec![pt(0.0, 0.4), pt(1.0, 0.45), pt(2.0, 0.5)],
            },
            Line {
                label: "VAE".into(),
                points: vec![
                    pt(0.0, 0.2),
                    LinePoint {
                        x: 1.0,
                        y: 0.25,
                        band: None,
                    },
                    pt(2.0, 0.3),
                ],
            },
        ]
    }

    #[test]
    fn draws_lines_bands_legend_and_categorical_labels() {
        let dir = tempfile::tempdir().unwrap();
        let style = LineChartStyle {
            title: "legibility vs kl_weight".into(),
            x_desc: "vae_model.kl_weight".into(),
            y_desc: "legibility".into(),
            x_labels: Some(vec!["1".into(), "0.01".into(), "0.001".into()]),
            ..Default::default()
        };
        let (svg, png) = write_line_chart(
            dir.path().join("l"),
            (640, 420),
            &LineChart {
                lines: lines(),
                style,
            },
        )
        .unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        for label in [
            "GLMM",
            "VAE",
            "0.01",
            "0.001",
            "vae_model.kl_weight",
            "legibility vs kl_weight",
        ] {
            assert!(text.contains(label), "{label} missing");
        }
        assert!(text.contains("<polygon"), "bands are polygons");
        assert!(text.contains("opacity=\"0.2"), "translucent bands");
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        // numeric axis
        let style = LineChartStyle::default();
        write_line_chart(
            dir.path().join("n"),
            (400, 300),
            &LineChart {
                lines: lines(),
                style,
            },
        )
        .unwrap();
    }

    #[test]
    fn non_finite_points_are_errors_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let mut l = lines();
        l[1].points[2].band = Some((0.0, f64::NAN));
        let e = write_line_chart(
            dir.path().join("bad"),
            (400, 300),
            &LineChart {
                lines: l,
                style: LineChartStyle::default(),
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("VAE"), "{e}");
    }
}
