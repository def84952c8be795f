//! The one grouped bar chart: a value per category (e.g. per kind of failure), one bar per series
//! (e.g. per algorithm) side by side within each category, each bar a mean from zero with an
//! optional interval (e.g. its 95 % confidence interval) drawn as a capped whisker. For
//! categorical x axes, where [`crate::line_chart()`]'s lines would join categories that have no
//! order.
//!
//! Like [`crate::box_plot()`], [`bar_chart()`] draws on an area and neither fills nor presents it.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::box_plot::{padded_range, palette99};
use crate::svg_png::err;
use crate::{Draw, write_svg_png};

/// A whole figure of one `bar_chart.rs` on a white background.
#[derive(Clone, Debug, PartialEq)]
pub struct BarChart {
    /// The category labels along the x axis, in order.
    pub categories: Vec<String>,
    /// The series, each with one entry per category.
    pub series: Vec<BarSeries>,
    /// Their look.
    pub style: BarChartStyle,
}

impl Draw for BarChart {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(err)?;
        bar_chart(&root, &self.categories, &self.series, &self.style)?;
        root.present().map_err(err)
    }
}

/// Draws `chart` into `<stem>.svg` and `<stem>.png` (through [`write_svg_png`]).
pub fn write_bar_chart(
    stem: impl AsRef<std::path::Path>,
    size: (u32, u32),
    chart: &BarChart,
) -> crate::Result<(std::path::PathBuf, std::path::PathBuf)> {
    write_svg_png(stem, size, chart)
}

/// One bar: the value and its interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bar {
    /// The bar's height (from zero).
    pub value: f64,
    /// Lower and upper end of the whisker (None: no whisker).
    pub interval: Option<(f64, f64)>,
}

/// One series with its legend label: its bar in each category (None: no bar there, its slot
/// left empty so the other series keep their places).
#[derive(Clone, Debug, PartialEq)]
pub struct BarSeries {
    /// Legend label.
    pub label: String,
    /// One entry per category, in the categories' order.
    pub bars: Vec<Option<Bar>>,
}

/// How a bar chart looks.
#[derive(Clone, Debug, PartialEq)]
pub struct BarChartStyle {
    /// Chart caption.
    pub title: String,
    /// X-axis description.
    pub x_desc: String,
    /// Y-axis description.
    pub y_desc: String,
    /// Series colours, `colours[i % len]` (empty: plotters' `Palette99`).
    pub colours: Vec<[u8; 3]>,
    /// The share of each category's width the bars take together, in (0, 1].
    pub group_width: f64,
}

impl Default for BarChartStyle {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_desc: String::new(),
            y_desc: String::new(),
            colours: Vec::new(),
            group_width: 0.8,
        }
    }
}

/// The whiskers' colour (a dark grey, apart from the black axes).
const WHISKER: RGBColor = RGBColor(40, 40, 40);

/// The x extent `[left, right]` of series `k` of `n` in category `i` (module docs).
fn slot(i: usize, k: usize, n: usize, group_width: f64) -> (f64, f64) {
    let w = group_width / n.max(1) as f64;
    let left = i as f64 - group_width / 2.0 + k as f64 * w;
    (left + 0.1 * w, left + 0.9 * w)
}

/// Draws `series` as grouped bars over `categories`, with whiskers and a legend. The y axis covers
/// zero, every bar and every whisker end. A series whose entries are not one per category, a
/// non-finite value or interval end, or a `group_width` outside (0, 1] is an error naming it.
pub fn bar_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    categories: &[String],
    series: &[BarSeries],
    style: &BarChartStyle,
) -> Result<(), String> {
    if !(style.group_width > 0.0 && style.group_width <= 1.0) {
        return Err(format!(
            "group_width must be in (0, 1], got {}",
            style.group_width
        ));
    }
    for s in series {
        if s.bars.len() != categories.len() {
            return Err(format!(
                "series {:?}: {} bars for {} categories",
                s.label,
                s.bars.len(),
                categories.len()
            ));
        }
        for b in s.bars.iter().flatten() {
            let ok = b.value.is_finite()
                && b.interval
                    .is_none_or(|(lo, hi)| lo.is_finite() && hi.is_finite());
            if !ok {
                return Err(format!("series {:?}: non-finite bar {b:?}", s.label));
            }
        }
    }
    let bars = || series.iter().flat_map(|s| s.bars.iter().flatten());
    let (y_lo, y_hi) = padded_range(
        std::iter::once(0.0).chain(bars().flat_map(|b| {
            let (lo, hi) = b.interval.unwrap_or((b.value, b.value));
            [b.value, lo, hi]
        })),
        0.08,
    );
    let x_hi = categories.len().max(1) as f64 - 0.5;
    let mut chart = ChartBuilder::on(area)
        .caption(&style.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..x_hi, y_lo..y_hi)
        .map_err(err)?;
    let label = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < categories.len() {
            categories[i as usize].clone()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc(&style.x_desc)
        .y_desc(&style.y_desc)
        .x_labels(categories.len().max(1))
        .x_label_formatter(&label)
        .draw()
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(-0.5, 0.0), (x_hi, 0.0)],
            BLACK.stroke_width(1),
        )))
        .map_err(err)?;
    let colours = if style.colours.is_empty() {
        palette99(series.len())
    } else {
        style.colours.clone()
    };
    let n = series.len();
    for (k, s) in series.iter().enumerate() {
        let [r, g, b] = colours[k % colours.len()];
        let c = RGBColor(r, g, b);
        let placed = || {
            s.bars
                .iter()
                .enumerate()
                .filter_map(move |(i, b)| b.map(|b| (slot(i, k, n, style.group_width), b)))
        };
        chart
            .draw_series(
                placed().map(|((l, r), b)| Rectangle::new([(l, 0.0), (r, b.value)], c.filled())),
            )
            .map_err(err)?
            .label(s.label.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        for ((l, r), b) in placed() {
            let Some((lo, hi)) = b.interval else {
                continue;
            };
            let mid = (l + r) / 2.0;
            let cap = (r - l) / 4.0;
            for seg in [
                vec![(mid, lo), (mid, hi)],
                vec![(mid - cap, lo), (mid + cap, lo)],
                vec![(mid - cap, hi), (mid + cap, hi)],
            ] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        seg,
                        WHISKER.stroke_width(1),
                    )))
                    .map_err(err)?;
            }
        }
    }
    if !series.is_empty() {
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

    fn chart() -> BarChart {
        let bar = |value: f64| {
            Some(Bar {
                value,
                interval: Some((value - 1.0, value + 2.0)),
            })
        };
        BarChart {
            categories: vec!["closed on nothing".into(), "never closed".into()],
            series: vec![
                BarSeries {
                    label: "Diffusion".into(),
                    bars: vec![bar(11.0), bar(4.0)],
                },
                BarSeries {
                    label: "VAE".into(),
                    bars: vec![
                        Some(Bar {
                            value: 0.5,
                            interval: None,
                        }),
                        None,
                    ],
                },
            ],
            style: BarChartStyle {
                title: "failed rollouts by kind".into(),
                x_desc: "kind".into(),
                y_desc: "failed rollouts per run".into(),
                ..Default::default()
            },
        }
    }

    #[test]
    fn slots_of_a_category_are_disjoint_and_inside_its_width() {
        for n in 1..6 {
            let mut last = -0.5;
            for k in 0..n {
                let (l, r) = slot(2, k, n, 0.8);
                assert!(l < r && l >= last, "n {n} k {k}: {l} {r} after {last}");
                assert!(l >= 1.6 - 1e-12 && r <= 2.4 + 1e-12, "n {n} k {k}: {l} {r}");
                last = r;
            }
        }
    }

    #[test]
    fn draws_bars_whiskers_legend_and_category_labels() {
        let dir = tempfile::tempdir().unwrap();
        let (svg, png) = write_bar_chart(dir.path().join("b"), (640, 420), &chart()).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        for label in [
            "Diffusion",
            "VAE",
            "closed on nothing",
            "never closed",
            "failed rollouts by kind",
            "failed rollouts per run",
        ] {
            assert!(text.contains(label), "{label} missing");
        }
        // per series its bars and one legend swatch in its colour; the empty slot draws nothing
        let palette = palette99(2);
        for (k, expected) in [(0, 2 + 1), (1, 1 + 1)] {
            let [r, g, b] = palette[k];
            let fill = format!("fill=\"#{r:02X}{g:02X}{b:02X}\"");
            let found = text
                .lines()
                .filter(|l| l.starts_with("<rect") && l.contains(&fill))
                .count();
            assert_eq!(found, expected, "series {k} ({fill}): {text}");
        }
        // a whisker of three segments in WHISKER's colour for each of the two bars with an interval
        let whisker = format!(
            "stroke=\"#{:02X}{:02X}{:02X}\"",
            WHISKER.0, WHISKER.1, WHISKER.2
        );
        let segments = text
            .lines()
            .filter(|l| l.starts_with("<polyline") && l.contains(&whisker))
            .count();
        assert_eq!(segments, 2 * 3, "{text}");
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    }

    #[test]
    fn bad_series_are_errors_naming_them() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = chart();
        c.series[1].bars.pop();
        let e = write_bar_chart(dir.path().join("short"), (400, 300), &c).unwrap_err();
        assert!(
            e.to_string().contains("VAE") && e.to_string().contains("1 bars"),
            "{e}"
        );
        let mut c = chart();
        c.series[0].bars[1] = Some(Bar {
            value: 1.0,
            interval: Some((0.0, f64::INFINITY)),
        });
        let e = write_bar_chart(dir.path().join("inf"), (400, 300), &c).unwrap_err();
        assert!(e.to_string().contains("Diffusion"), "{e}");
        let mut c = chart();
        c.style.group_width = 0.0;
        let e = write_bar_chart(dir.path().join("w"), (400, 300), &c).unwrap_err();
        assert!(e.to_string().contains("group_width"), "{e}");
    }
}
