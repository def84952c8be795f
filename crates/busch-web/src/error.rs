//! The error type of the browser experiment.

use std::path::PathBuf;

/// Errors of the browser experiment (server, store, participant sessions).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration field is out of range.
    #[error("invalid config: field `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: &'static str,
        /// The value and what is wrong with it.
        reason: String,
    },

    /// The SQLite database failed (open, schema, statement, transaction).
    #[error("database {}: {source}", path.display())]
    Db {
        /// The database file.
        path: PathBuf,
        /// The rusqlite error.
        #[source]
        source: rusqlite::Error,
    },

    /// A row of the database does not hold what the schema promises (e.g. a state that no
    /// longer parses): the database was edited by hand or written by another version.
    #[error("database: participant `{participant}`: {reason}")]
    CorruptRow {
        /// The participant whose row is bad.
        participant: String,
        /// What is wrong.
        reason: String,
    },

    /// A participant's stored session state does not parse as busch-study's
    /// `ExperimentSession` (edited by hand, or written by an incompatible version).
    #[error("database: participant `{participant}`: stored session state: {source}")]
    CorruptState {
        /// The participant whose state is bad.
        participant: String,
        /// The serde_json error.
        #[source]
        source: serde_json::Error,
    },

    /// An experiment name that is not "A", "B", "C", "D" or "W" (in a request, or in a stored row).
    #[error("`{found}` is not A, B, C, D or W")]
    UnknownExperiment {
        /// The name given.
        found: String,
    },

    /// The watch-and-predict experiment (stimuli, design, answers, analysis).
    #[error(transparent)]
    Watch(#[from] watch_predict::Error),

    /// An error of the Busch study (protocol, policies, analysis, output).
    #[error(transparent)]
    Study(#[from] busch_study::Error),

    /// The bundled robot description could not be turned into the page's arm model.
    #[error("robot description: {0}")]
    Robot(String),

    /// The TLS certificate or key (`online.tls`) cannot be used.
    #[error("TLS: {}: {reason}", file.display())]
    Tls {
        /// The certificate or key file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// Socket or file I/O (binding the server, reading the export folder).
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    /// [`Error::InvalidConfig`] for `field`.
    pub(crate) fn config(
        field: &'static str,
        value: impl std::fmt::Display,
        reason: &'static str,
    ) -> Self {
        Self::InvalidConfig {
            field,
            reason: format!("{value}: {reason}"),
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
