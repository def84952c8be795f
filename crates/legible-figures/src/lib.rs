#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod bar_chart;
mod box_plot;
mod error;
mod fonts;
mod line_chart;
pub mod pictures;
mod scatter_chart;
mod svg_png;

pub use bar_chart::{Bar, BarChart, BarChartStyle, BarSeries, bar_chart, write_bar_chart};
pub use box_plot::{BoxPlotStyle, LabelPlacement, box_plot};
pub use box_plot::{padded_range, palette99};
pub use error::{Error, Result};
pub use fonts::{DEJAVU_SANS, register_fonts};
pub use line_chart::{Line, LineChart, LineChartStyle, LinePoint, line_chart, write_line_chart};
pub use scatter_chart::{
    ScatterChart, ScatterGroup, ScatterPoint, scatter_chart, write_scatter_chart,
};
pub use svg_png::{Draw, write_svg_png};
