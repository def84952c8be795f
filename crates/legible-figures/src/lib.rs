#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod error;
mod fonts;
pub mod pictures;
mod svg_png;

pub use error::{Error, Result};
pub use fonts::{DEJAVU_SANS, register_fonts};
pub use svg_png::{Draw, write_svg_png};
