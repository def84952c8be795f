//! Pictures of a scene seen from the top (x–y) and the side (x–z or y–z) with any number of
//! labelled, coloured TCP paths drawn over it, written as `<stem>.svg` and `<stem>.png`.
//!
//! Text uses the bundled font ([`crate::register_fonts`]); files are written by
//! [`crate::write_svg_png`].

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use glmm_sim::{Button, ButtonScene, TwoBlockEnv};

use crate::error::{Error, Result};
use crate::svg_png::{Draw, write_svg_png};

/// Shape of a scene object.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum SketchShape {
    /// Axis-aligned box.
    Box,
    /// Vertical cylinder (radius = `half_extents[0]`).
    Cylinder,
}

/// An object drawn in both views.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SketchObject {
    /// Legend label.
    pub label: String,
    /// Centre (world).
    pub center: [f64; 3],
    /// Half extents x, y, z.
    pub half_extents: [f64; 3],
    /// Shape.
    pub shape: SketchShape,
    /// RGB colour.
    pub color: [u8; 3],
}

/// Which plane the side view shows.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SideAxis {
    /// x horizontal, z vertical (seen from the robot's side).
    XZ,
    /// y horizontal, z vertical (seen from the front).
    YZ,
}

/// A scene to draw.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SceneSketch {
    /// Figure title.
    pub title: String,
    /// Table top: x range, y range, height.
    pub table: Option<([f64; 2], [f64; 2], f64)>,
    /// Objects.
    pub objects: Vec<SketchObject>,
    /// Robot base position (drawn as a dark marker).
    pub robot_base: Option<[f64; 3]>,
    /// Side-view plane.
    pub side: SideAxis,
}

/// How one path is drawn.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PathStyle {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// RGB colour.
    pub color: [u8; 3],
    /// Dashed line.
    pub dashed: bool,
}

/// A TCP path and its style.
#[derive(Clone, Debug, PartialEq)]
pub struct StyledPath<'a> {
    /// Points (world).
    pub points: &'a [[f64; 3]],
    /// Style.
    pub style: PathStyle,
}

impl SceneSketch {
    /// The two-block scene of `env` (table, cubes at their current poses, robot base).
    pub fn two_block(env: &TwoBlockEnv) -> Self {
        let cfg = env.config();
        let h = cfg.cube_half_size;
        let objects = env
            .cubes()
            .iter()
            .map(|&c| {
                let p = env.cube_pose(c).translation.vector;
                SketchObject {
                    label: format!("{} cube", c.colour_name()),
                    center: [p.x, p.y, p.z],
                    half_extents: [h, h, h],
                    shape: SketchShape::Box,
                    color: c.rgb(),
                }
            })
            .collect();
        let [sx, sy] = cfg.table_size;
        let b = env.robot_base().translation.vector;
        Self {
            title: "two-block pick".into(),
            table: Some((
                [-sx / 2.0, sx / 2.0],
                [-sy / 2.0, sy / 2.0],
                cfg.table_height,
            )),
            objects,
            robot_base: Some([b.x, b.y, b.z]),
            side: SideAxis::XZ,
        }
    }

    /// The button scene (table, buttons, robot base at the origin).
    pub fn buttons(scene: &ButtonScene) -> Self {
        let cfg = scene.config();
        let objects = Button::ALL
            .iter()
            .map(|&b| {
                let p = scene.button_position(b);
                SketchObject {
                    label: match b {
                        Button::Red => "red button".into(),
                        Button::Yellow => "yellow button".into(),
                    },
                    center: [p.x, p.y, p.z - cfg.button_height / 2.0],
                    half_extents: [
                        cfg.button_radius,
                        cfg.button_radius,
                        cfg.button_height / 2.0,
                    ],
                    shape: SketchShape::Cylinder,
                    color: match b {
                        Button::Red => [220, 40, 40],
                        Button::Yellow => [230, 190, 0],
                    },
                }
            })
            .collect();
        Self {
            title: "button press".into(),
            table: Some(([-0.2, 0.9], [-0.5, 0.5], cfg.table_height)),
            objects,
            robot_base: Some([0.0, 0.0, 0.0]),
            side: SideAxis::XZ,
        }
    }
}

fn pic_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Plot {
        file: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Bounds `[min, max]` of the two panels: top (x, y) and side (h, z).
fn bounds(sketch: &SceneSketch, paths: &[StyledPath]) -> ([f64; 4], [f64; 4]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut add = |p: [f64; 3]| {
        for d in 0..3 {
            if p[d].is_finite() {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
    };
    for o in &sketch.objects {
        let (c, e) = (o.center, o.half_extents);
        add([c[0] - e[0], c[1] - e[1], c[2] - e[2]]);
        add([c[0] + e[0], c[1] + e[1], c[2] + e[2]]);
    }
    if let Some(b) = sketch.robot_base {
        add(b);
    }
    for p in paths {
        for q in p.points {
            add(*q);
        }
    }
    if let Some((_, _, z)) = sketch.table {
        add([f64::NAN, f64::NAN, z]);
    }
    for d in 0..3 {
        if !lo[d].is_finite() {
            lo[d] = -0.5;
            hi[d] = 0.5;
        }
    }
    let square = |a: (f64, f64), b: (f64, f64)| -> [f64; 4] {
        let span = (a.1 - a.0).max(b.1 - b.0).max(0.05) * 1.15;
        let ca = (a.0 + a.1) / 2.0;
        let cb = (b.0 + b.1) / 2.0;
        [
            ca - span / 2.0,
            ca + span / 2.0,
            cb - span / 2.0,
            cb + span / 2.0,
        ]
    };
    let h = match sketch.side {
        SideAxis::XZ => 0,
        SideAxis::YZ => 1,
    };
    (
        square((lo[0], hi[0]), (lo[1], hi[1])),
        square((lo[h], hi[h]), (lo[2], hi[2])),
    )
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    sketch: &SceneSketch,
    paths: &[StyledPath],
    top: bool,
    r: [f64; 4],
) -> std::result::Result<(), String> {
    let h = match sketch.side {
        SideAxis::XZ => 0,
        SideAxis::YZ => 1,
    };
    let (caption, xl, yl) = if top {
        ("top view", "x (m)", "y (m)")
    } else if h == 0 {
        ("side view", "x (m)", "z (m)")
    } else {
        ("front view", "y (m)", "z (m)")
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(r[0]..r[1], r[2]..r[3])
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(xl)
        .y_desc(yl)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    let proj = |p: &[f64; 3]| -> (f64, f64) { if top { (p[0], p[1]) } else { (p[h], p[2]) } };
    if let Some((tx, ty, tz)) = sketch.table {
        let style = RGBColor(200, 180, 150).mix(0.35).filled();
        let rect = if top {
            [(tx[0], ty[0]), (tx[1], ty[1])]
        } else {
            let span = if h == 0 { tx } else { ty };
            [(span[0], tz - 0.05), (span[1], tz)]
        };
        chart
            .draw_series(std::iter::once(Rectangle::new(rect, style)))
            .map_err(|e| e.to_string())?;
    }
    for o in &sketch.objects {
        let c = rgb(o.color);
        let (cx, cy) = proj(&o.center);
        let (ex, ey) = if top {
            (o.half_extents[0], o.half_extents[1])
        } else {
            (o.half_extents[h], o.half_extents[2])
        };
        if top && o.shape == SketchShape::Cylinder {
            let n = 40;
            let pts: Vec<(f64, f64)> = (0..=n)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / n as f64;
                    (cx + ex * a.cos(), cy + ex * a.sin())
                })
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(pts, c.mix(0.8).filled())))
                .map_err(|e| e.to_string())?
                .label(o.label.clone())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
        } else {
            let s = chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(cx - ex, cy - ey), (cx + ex, cy + ey)],
                    c.mix(0.8).filled(),
                )))
                .map_err(|e| e.to_string())?;
            if top {
                s.label(o.label.clone()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled())
                });
            }
        }
    }
    if let Some(b) = sketch.robot_base {
        let p = proj(&b);
        chart
            .draw_series(std::iter::once(TriangleMarker::new(p, 8, BLACK.filled())))
            .map_err(|e| e.to_string())?;
    }
    for sp in paths {
        let c = rgb(sp.style.color);
        let pts: Vec<(f64, f64)> = sp.points.iter().map(proj).collect();
        let style = c.stroke_width(2);
        let series = if sp.style.dashed {
            chart.draw_series(DashedLineSeries::new(pts.iter().copied(), 6, 4, style))
        } else {
            chart.draw_series(LineSeries::new(pts.iter().copied(), style))
        }
        .map_err(|e| e.to_string())?;
        if top && !sp.style.label.is_empty() {
            let dashed = sp.style.dashed;
            series.label(sp.style.label.clone()).legend(move |(x, y)| {
                let seg = |a: i32, b: i32| {
                    PathElement::new(vec![(x + a, y), (x + b, y)], c.stroke_width(2))
                };
                if dashed {
                    EmptyElement::at((0, 0)) + seg(0, 5) + seg(9, 14) + seg(18, 20)
                } else {
                    EmptyElement::at((0, 0)) + seg(0, 20) + seg(0, 0) + seg(0, 0)
                }
            });
        }
        if let Some(first) = pts.first() {
            chart
                .draw_series(std::iter::once(Circle::new(*first, 3, c.filled())))
                .map_err(|e| e.to_string())?;
        }
    }
    if top {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

struct Scene<'a, 'b> {
    sketch: &'a SceneSketch,
    paths: &'a [StyledPath<'b>],
}

impl Draw for Scene<'_, '_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        draw_all(root, self.sketch, self.paths)
    }
}

fn draw_all<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    sketch: &SceneSketch,
    paths: &[StyledPath],
) -> std::result::Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(&sketch.title, ("sans-serif", 24))
        .map_err(|e| e.to_string())?;
    let (top_r, side_r) = bounds(sketch, paths);
    let panels = root.split_evenly((1, 2));
    draw_panel(&panels[0], sketch, paths, true, top_r)?;
    draw_panel(&panels[1], sketch, paths, false, side_r)?;
    root.present().map_err(|e| e.to_string())
}

/// Draws top and side views of `sketch` with `paths` into `<stem>.svg` and `<stem>.png`
/// (1200 × 640 px), each written atomically. Returns the two paths.
pub fn draw_scene(
    stem: impl AsRef<Path>,
    sketch: &SceneSketch,
    paths: &[StyledPath],
) -> Result<(PathBuf, PathBuf)> {
    let stem = stem.as_ref();
    for (i, p) in paths.iter().enumerate() {
        if p.points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(pic_err(
                stem,
                format!("path {i} ({}) has a non-finite point", p.style.label),
            ));
        }
    }
    write_svg_png(stem, (1200, 640), &Scene { sketch, paths })
}
