//! The crate's single error type.

use std::path::PathBuf;

/// Everything that can go wrong in a sweep. A bad sweep file names the file and the entry
/// (`grid."vae.kl_weight"`, `list[2]`, `seeds`, …).
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read, written or created.
    #[error("cannot {action} {}: {source}", file.display())]
    Io {
        /// The file or folder.
        file: PathBuf,
        /// What was being done ("read", "create folder", …).
        action: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The sweep file (or a base config) does not parse: syntax, an unknown field, a wrong type.
    #[error("{}: {reason}", file.display())]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message (with line and column where it gives them).
        reason: String,
    },
    /// An entry of the sweep file is invalid.
    #[error("{}: `{entry}`: {reason}", file.display())]
    InvalidEntry {
        /// The sweep file.
        file: PathBuf,
        /// The entry, e.g. `grid."vae.kl_weight"`, `list[1]."horizon"`, `seeds`, `slurm.time`.
        entry: String,
        /// Why.
        reason: String,
    },
    /// An override names no field of the serialised study config.
    #[error("{}: `{entry}` names no field of the {study} config (no `{missing}` in `{parent}`)", file.display())]
    UnknownPath {
        /// The sweep file.
        file: PathBuf,
        /// The entry that holds the path (its dotted path included: `grid."vae_model.kl_wieght"`).
        entry: String,
        /// The study.
        study: &'static str,
        /// The first segment that does not exist.
        missing: String,
        /// The part of the path that exists ("" for the root).
        parent: String,
    },
    /// An overridden config does not deserialise into the typed config or fails its `validate()`.
    #[error("{}: run `{run}` (from `{entry}`): the {study} config is invalid: {reason}", file.display())]
    BadValue {
        /// The sweep file.
        file: PathBuf,
        /// The entry whose value made it invalid (its overrides, `path=value,…`).
        entry: String,
        /// The run id.
        run: String,
        /// The study.
        study: &'static str,
        /// The config's own message (naming its field).
        reason: String,
    },
    /// The sweep folder holds another sweep's plan.
    #[error("{} holds a different sweep ({what} differs): use a fresh --out, or the sweep file it was planned from", dir.display())]
    PlanMismatch {
        /// The sweep folder.
        dir: PathBuf,
        /// What differs.
        what: String,
    },
    /// A run named on the command line is not in the manifest.
    #[error("{} has no run {run} (runs.json lists {n} runs)", dir.display())]
    NoSuchRun {
        /// The sweep folder.
        dir: PathBuf,
        /// The id or index asked for.
        run: String,
        /// Runs in the manifest.
        n: usize,
    },
    /// Another process holds the lock of a run or of the sweep.
    #[error("{} is locked by another process (a run or sweep still running?)", file.display())]
    Busy {
        /// The lock file.
        file: PathBuf,
    },
    /// The GLMM study failed.
    #[error("run {run}: {source}")]
    Glmm {
        /// The run id.
        run: String,
        /// The study's error.
        #[source]
        source: Box<glmm_study::Error>,
    },
    /// The Busch study failed.
    #[error("run {run}: {source}")]
    Busch {
        /// The run id.
        run: String,
        /// The study's error.
        #[source]
        source: Box<busch_study::Error>,
    },
    /// A child process (`sweep exec`, `sbatch`, `squeue`, …) could not be started or failed.
    #[error("`{command}`: {reason}")]
    Command {
        /// The command line.
        command: String,
        /// What happened (exit status and stderr tail, or the OS error).
        reason: String,
    },
    /// Some runs did not finish (their ids and where their logs are).
    #[error("{} of {total} runs failed: {}", failed.len(), failed.iter().map(|(id, why)| format!("{id} ({why})")).collect::<Vec<_>>().join("; "))]
    RunsFailed {
        /// Run id → reason (with the log file).
        failed: Vec<(String, String)>,
        /// Runs in the sweep.
        total: usize,
    },
    /// `aggregate` found runs without a completion marker.
    #[error("{} runs are not finished (no completion marker): {}", missing.len(), missing.join(", "))]
    Unfinished {
        /// Their ids.
        missing: Vec<String>,
    },
    /// A run's summary.json lacks what the aggregation needs or is malformed.
    #[error("{}: {reason}", file.display())]
    BadSummary {
        /// The summary file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// `wait` ran out of time.
    #[error("timed out after {seconds} s with {active} runs still queued or running")]
    Timeout {
        /// The limit.
        seconds: u64,
        /// Runs still active.
        active: usize,
    },
    /// A statistic failed on the runs' numbers.
    #[error("{what}: {source}")]
    Stats {
        /// Which statistic of which metric.
        what: String,
        /// The statistic's error.
        #[source]
        source: legible_stats::Error,
    },
    /// Writing a file atomically failed.
    #[error(transparent)]
    Write(#[from] study_kit::Error),
    /// A figure failed.
    #[error(transparent)]
    Figure(#[from] legible_figures::Error),
    /// JSON (de)serialisation of the sweep's own files failed.
    #[error("{}: {source}", file.display())]
    Json {
        /// The file.
        file: PathBuf,
        /// The error.
        #[source]
        source: serde_json::Error,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn io(
    file: impl Into<PathBuf>,
    action: &'static str,
) -> impl FnOnce(std::io::Error) -> Error {
    let file = file.into();
    move |source| Error::Io {
        file,
        action,
        source,
    }
}
