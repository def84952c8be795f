//! The one svg+png figure writer: a figure is drawn twice, once per backend, and each file is
//! written atomically.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::fonts::register_fonts;

/// A figure that can draw itself on any plotters backend (the SVG and the bitmap one).
pub trait Draw {
    /// Draws the whole figure on `root`; the error is the backend's message.
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>;
}

/// A plotters backend error as the [`Draw`] trait's message (the charts' one conversion).
pub(crate) fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(ext);
    PathBuf::from(s)
}

fn plot_err(file: &Path, reason: impl std::fmt::Display) -> Error {
    Error::Plot {
        file: file.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// Draws `figure` into `<stem>.svg` and `<stem>.png` of `size` pixels, each written atomically
/// (a failed drawing leaves any earlier file untouched). Returns the two paths.
pub fn write_svg_png(
    stem: impl AsRef<Path>,
    size: (u32, u32),
    figure: &impl Draw,
) -> Result<(PathBuf, PathBuf)> {
    let stem = stem.as_ref();
    if !register_fonts() {
        return Err(plot_err(stem, "bundled font could not be registered"));
    }
    let svg = with_ext(stem, ".svg");
    let png = with_ext(stem, ".png");
    study_kit::fs::write_atomic_with(&svg, |tmp| {
        let root = SVGBackend::new(tmp, size).into_drawing_area();
        figure.draw(root).map_err(|e| plot_err(&svg, e))
    })?;
    study_kit::fs::write_atomic_with(&png, |tmp| {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        figure.draw(root).map_err(|e| plot_err(&png, e))
    })?;
    Ok((svg, png))
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Cross(bool);
    impl Draw for Cross {
        fn draw<DB: DrawingBackend>(
            &self,
            root: DrawingArea<DB, Shift>,
        ) -> std::result::Result<(), String> {
            if self.0 {
                return Err("refused".into());
            }
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            root.draw(&PathElement::new(vec![(0, 0), (40, 30)], BLACK))
                .map_err(|e| e.to_string())?;
            root.draw_text("x", &("sans-serif", 12).into_font().color(&BLACK), (5, 5))
                .map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())
        }
    }

    #[test]
    fn writes_both_files_and_a_failure_keeps_the_old_ones() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("fig");
        let (svg, png) = write_svg_png(&stem, (40, 30), &Cross(false)).unwrap();
        let svg_text = std::fs::read_to_string(&svg).unwrap();
        assert!(svg_text.starts_with("<svg"), "{svg_text}");
        let png_bytes = std::fs::read(&png).unwrap();
        assert_eq!(&png_bytes[1..4], b"PNG");
        let e = write_svg_png(&stem, (40, 30), &Cross(true)).unwrap_err();
        assert!(e.to_string().contains("fig.svg"), "{e}");
        assert_eq!(std::fs::read_to_string(&svg).unwrap(), svg_text);
        assert_eq!(std::fs::read(&png).unwrap(), png_bytes);
        let n = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(n, 2, "no temporary files left");
    }
}
