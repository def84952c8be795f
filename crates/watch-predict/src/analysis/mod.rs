//! The analysis of the answers (to be written).
