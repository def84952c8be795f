#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

// One path per public item: the subcommands' modules are namespaces (`sweep::aggregate::summarise`,
// `sweep::slurm::submit`), nothing of theirs is also at the root; the sweep file and the sweep folder,
// which every subcommand shares, are private modules re-exported here.
pub mod aggregate;
pub mod cli;
pub mod docs;
mod error;
pub mod exec;
pub mod failures;
pub mod goal;
pub mod headline;
pub mod local;
mod plan;
pub mod provenance;
pub mod slurm;
mod spec;
pub mod trend;

pub use error::{Error, Result};
pub use plan::{DoneMarker, Lock, Plan, RECORD_FILES, Taken};
pub use spec::{MAX_RUNS, Run, StudyKind, Sweep, SweepFile, config_id, run_id};
