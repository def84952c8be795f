#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod button_scene;
mod dmp;
mod envs;
mod error;
mod metrics;
mod pibb;
mod robomimic;
mod vec_env;
mod viapoint;

use pyo3::prelude::*;

pub use error::{Error, Result};

/// The native part of the `legible` Python package (import `legible`, not this module).
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("LegibleError", m.py().get_type::<error::LegibleError>())?;
    metrics::register(m)?;
    envs::register(m)?;
    button_scene::register(m)?;
    crate::pibb::register(m)?;
    crate::viapoint::register(m)?;
    crate::dmp::register(m)?;
    crate::robomimic::register(m)?;
    vec_env::register(m)?;
    Ok(())
}
