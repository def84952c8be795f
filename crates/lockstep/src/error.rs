//! The error type of `lockstep`.

/// What can go wrong when building a [`Pool`](crate::Pool).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The thread count is out of range.
    #[error("threads = {value}: must be in 1..={max}")]
    Threads {
        /// The count given.
        value: usize,
        /// The largest count accepted ([`MAX_THREADS`](crate::MAX_THREADS)).
        max: usize,
    },
    /// The spin budget is out of range.
    #[error("spin = {value:?}: must be at most {max:?}")]
    Spin {
        /// The budget given.
        value: std::time::Duration,
        /// The largest budget accepted ([`MAX_SPIN`](crate::MAX_SPIN)).
        max: std::time::Duration,
    },
    /// The operating system refused a worker thread.
    #[error("could not start worker thread {index} of {threads}: {source}")]
    Spawn {
        /// The worker's index (1-based: thread 0 is the caller).
        index: usize,
        /// The pool's thread count.
        threads: usize,
        /// The operating system's error.
        source: std::io::Error,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
