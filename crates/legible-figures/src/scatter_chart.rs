//! The one scatter chart: points with confidence bars on both axes, in coloured groups, each
//! point labelled; a group may be joined in its order (e.g. one guidance method over rising
//! weights). Used by the sweeps' legibility-against-success frontier figure.
//!
//! Like [`crate::line_chart()`], [`scatter_chart()`] draws on an area and neither fills nor
//! presents it.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::box_plot::padded_range;
use crate::svg_png::err;
use crate::{Draw, write_svg_png};

/// A whole figure of one `scatter_chart.rs` on a white background.
#[derive(Clone, Debug, PartialEq)]
pub struct ScatterChart {
    /// The groups of points.
    pub groups: Vec<ScatterGroup>,
    /// Caption and axis descriptions.
    pub title: String,
    /// X-axis description.
    pub x_desc: String,
    /// Y-axis description.
    pub y_desc: String,
}

impl Draw for ScatterChart {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(err)?;
        scatter_chart(&root, self)?;
        root.present().map_err(err)
    }
}

/// Draws `chart` into `<stem>.svg` and `<stem>.png` (through [`write_svg_png`]).
pub fn write_scatter_chart(
    stem: impl AsRef<std::path::Path>,
    size: (u32, u32),
    chart: &ScatterChart,
) -> crate::Result<(std::path::PathBuf, std::path::PathBuf)> {
    write_svg_png(stem, size, chart)
}

/// One point with its bars.
#[derive(Clone, Debug, PartialEq)]
pub struct ScatterPoint {
    /// Its label, drawn beside it (e.g. "w=2").
    pub label: String,
    /// Position on the x axis.
    pub x: f64,
    /// Position on the y axis.
    pub y: f64,
    /// Lower and upper end of the horizontal bar (None: no bar).
    pub x_bar: Option<(f64, f64)>,
    /// Lower and upper end of the vertical bar (None: no bar).
    pub y_bar: Option<(f64, f64)>,
}

/// Points of one colour with a legend label.
#[derive(Clone, Debug, PartialEq)]
pub struct ScatterGroup {
    /// Legend label.
    pub label: String,
    /// The points.
    pub points: Vec<ScatterPoint>,
    /// Join the points in their order with a thin line.
    pub joined: bool,
}

/// Group colours (Tableau 10's first six: distinct on white, unlike a palette's yellows).
const COLOURS: [[u8; 3]; 6] = [
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [31, 119, 180],
    [148, 103, 189],
    [140, 86, 75],
];

/// Draws the groups' points with their bars and labels, and a legend. The axes cover every
/// point and bar end. A non-finite coordinate is an error naming the group and the point.
pub fn scatter_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &ScatterChart,
) -> Result<(), String> {
    let finite = |b: Option<(f64, f64)>| b.is_none_or(|(a, b)| a.is_finite() && b.is_finite());
    for g in &chart.groups {
        for p in &g.points {
            if !(p.x.is_finite() && p.y.is_finite() && finite(p.x_bar) && finite(p.y_bar)) {
                return Err(format!(
                    "group {:?}, point {:?}: non-finite coordinate",
                    g.label, p.label
                ));
            }
        }
    }
    let pts = || chart.groups.iter().flat_map(|g| g.points.iter());
    let span = |v: f64, bar: Option<(f64, f64)>| {
        let (a, b) = bar.unwrap_or((v, v));
        [v, a, b]
    };
    let (x_lo, x_hi) = padded_range(pts().flat_map(|p| span(p.x, p.x_bar)), 0.06);
    let (y_lo, y_hi) = padded_range(pts().flat_map(|p| span(p.y, p.y_bar)), 0.06);
    let mut c = ChartBuilder::on(area)
        .caption(&chart.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc(&chart.x_desc)
        .y_desc(&chart.y_desc)
        .draw()
        .map_err(err)?;
    for (i, g) in chart.groups.iter().enumerate() {
        let [r, gr, b] = COLOURS[i % COLOURS.len()];
        let col = RGBColor(r, gr, b);
        if g.joined && g.points.len() >= 2 {
            c.draw_series(LineSeries::new(
                g.points.iter().map(|p| (p.x, p.y)),
                col.mix(0.5).stroke_width(1),
            ))
            .map_err(err)?;
        }
        for p in &g.points {
            for seg in [
                p.x_bar.map(|(a, b)| [(a, p.y), (b, p.y)]),
                p.y_bar.map(|(a, b)| [(p.x, a), (p.x, b)]),
            ]
            .into_iter()
            .flatten()
            {
                c.draw_series(LineSeries::new(seg, col.mix(0.7).stroke_width(1)))
                    .map_err(err)?;
            }
        }
        c.draw_series(
            g.points
                .iter()
                .map(|p| Circle::new((p.x, p.y), 4, col.filled())),
        )
        .map_err(err)?
        .label(g.label.clone())
        .legend(move |(x, y)| Circle::new((x + 6, y), 4, col.filled()));
        // the label a little above and right of its point, so that it does not cover it
        c.draw_series(g.points.iter().map(|p| {
            EmptyElement::at((p.x, p.y))
                + Text::new(
                    p.label.clone(),
                    (6, -14),
                    ("sans-serif", 11).into_font().color(&col),
                )
        }))
        .map_err(err)?;
    }
    if !chart.groups.is_empty() {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(label: &str, x: f64, y: f64) -> ScatterPoint {
        ScatterPoint {
            label: label.into(),
            x,
            y,
            x_bar: Some((x - 0.02, x + 0.02)),
            y_bar: Some((y - 0.05, y + 0.05)),
        }
    }

    #[test]
    fn draws_points_bars_labels_and_legend_and_refuses_nan() {
        let dir = tempfile::tempdir().unwrap();
        let mut chart = ScatterChart {
            groups: vec![
                ScatterGroup {
                    label: "CG".into(),
                    points: vec![point("w=0", 0.9, 0.5), point("w=8", 0.6, 0.8)],
                    joined: true,
                },
                ScatterGroup {
                    label: "paper".into(),
                    points: vec![point("GLMM", 0.92, 0.54)],
                    joined: false,
                },
            ],
            title: "legibility against success".into(),
            x_desc: "success rate".into(),
            y_desc: "Eq. 8 legibility".into(),
        };
        let (svg, png) = write_scatter_chart(dir.path().join("s"), (640, 480), &chart).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        for label in ["CG", "paper", "w=0", "w=8", "GLMM", "success rate"] {
            assert!(text.contains(label), "{label} missing from the svg");
        }
        assert!(std::fs::metadata(&png).unwrap().len() > 1000);
        chart.groups[1].points[0].y_bar = Some((f64::NAN, 1.0));
        let e = write_scatter_chart(dir.path().join("t"), (640, 480), &chart).unwrap_err();
        assert!(e.to_string().contains("GLMM"), "{e}");
    }
}
