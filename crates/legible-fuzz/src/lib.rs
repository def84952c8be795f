#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod alloc;
pub mod corpus;
mod error;
pub mod mutate;
pub mod runner;
pub mod targets;

pub use error::{Error, Result};
pub use runner::{Finding, FindingKind, Options, TargetReport, run_target};
pub use targets::{Outcome, Target};

/// The targets named `name` (`all` for every target).
pub fn targets_named(name: &str) -> Result<Vec<std::sync::Arc<dyn Target>>> {
    let all: Vec<std::sync::Arc<dyn Target>> = targets::all()
        .into_iter()
        .map(std::sync::Arc::from)
        .collect();
    if name == "all" {
        return Ok(all);
    }
    let names: Vec<&str> = all.iter().map(|t| t.name()).collect();
    let expected = format!("all, {}", names.join(", "));
    let picked: Vec<_> = all.into_iter().filter(|t| t.name() == name).collect();
    if picked.is_empty() {
        return Err(Error::UnknownTarget {
            expected,
            found: name.to_string(),
        });
    }
    Ok(picked)
}
