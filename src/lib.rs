//! `legible`: the workspace's facade. It re-exports the two studies and the data crates so the
//! top-level examples and benches (`glmm_two_blocks`, `pibb_button_press`, `make_demos`) have one
//! dependency. Libraries should depend on the crate they need instead: `busch-study` builds
//! without candle or HDF5.
#![warn(missing_docs)]

pub use busch_study as busch;
pub use demonstrator;
pub use glmm_study;
pub use robomimic;
