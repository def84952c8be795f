#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod error;
mod replays;

pub use error::{Error, Result};
pub use replays::{
    AlgorithmFrames, AlgorithmReplays, FRAME_ARM_COLUMNS, REPLAYS_FILE, Replay, Replays, columns,
    read_replays, write_replays,
};
