//! CPU control state the trainer sets around its steps.

pub(crate) mod mxcsr;
