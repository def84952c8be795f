//! The bundled font. Text is rendered with plotters' pure-Rust `ab_glyph` backend and DejaVu Sans
//! (no system font libraries needed). [`register_fonts`] registers it for the families
//! `sans-serif`, `serif` and `monospace`; [`crate::write_svg_png`] calls it itself, other code that
//! draws text with plotters must call it once first.

use std::sync::OnceLock;

use plotters::style::FontStyle;

/// The bundled font (DejaVu Sans, Bitstream Vera licence: `assets/LICENSE-DejaVu.txt`).
pub static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the bundled font with plotters for `sans-serif`, `serif` and `monospace`
/// (normal, bold, italic, oblique). Idempotent; returns `false` if the font could not be parsed.
pub fn register_fonts() -> bool {
    static DONE: OnceLock<bool> = OnceLock::new();
    *DONE.get_or_init(|| {
        let mut ok = true;
        for family in ["sans-serif", "serif", "monospace"] {
            for style in [
                FontStyle::Normal,
                FontStyle::Bold,
                FontStyle::Italic,
                FontStyle::Oblique,
            ] {
                ok &= plotters::style::register_font(family, style, DEJAVU_SANS).is_ok();
            }
        }
        ok
    })
}
