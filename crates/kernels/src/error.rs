//! The error type of `kernels`.

/// What can go wrong when choosing an instruction set.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// `LEGIBLE_ISA` (or a program's own option passed to `Isa::parse`) names no known instruction set.
    #[error(
        "{source_name} = {value:?} is not an instruction set: use one of `scalar`, `avx2`, `avx512` or `best`"
    )]
    UnknownIsa {
        /// Where the value came from (`LEGIBLE_ISA`, or the option's name).
        source_name: String,
        /// The value given.
        value: String,
    },
    /// The instruction set asked for is not available on this CPU (the switch only lowers it).
    #[error(
        "{source_name} asks for {requested}, which this CPU does not have (the best it has is {available})"
    )]
    IsaUnavailable {
        /// Where the request came from.
        source_name: String,
        /// The instruction set asked for.
        requested: &'static str,
        /// The best one this CPU has.
        available: &'static str,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
