//! legible studies
