#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod aggregate;
pub mod cli;
pub mod docs;
mod error;
pub mod exec;
pub mod goal;
pub mod headline;
pub mod local;
pub mod plan;
pub mod provenance;
pub mod slurm;
pub mod spec;

pub use aggregate::{SweepSummary, aggregate};
pub use error::{Error, Result};
pub use local::{LocalOptions, run_local};
pub use plan::Plan;
pub use spec::{Run, StudyKind, Sweep, SweepFile};
