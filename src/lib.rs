//! `legible`: every library crate of the workspace under one dependency.
//!
//! The top-level examples (`glmm_two_blocks`, `pibb_button_press`, `make_demos`,
//! `busch_study_server`, `sweep`) and the study benches use the workspace through this crate
//! only, as a user who adds one dependency would:
//!
//! ```toml
//! [dependencies]
//! legible = { git = "…" }   # or path = "…/legible"
//! ```
//!
//! Each crate keeps its own name here (`legible::glmm_study`, `legible::busch_study`, …), so the
//! paths in every crate's own documentation work after a `legible::` prefix; the figures and the
//! statistics and replay crates drop their `legible-` prefix (`legible::figures`, `legible::stats`,
//! `legible::replay`).
//!
//! A library that needs one part should depend on that crate instead: `busch-study` builds
//! without candle or HDF5, `glmm-metrics` with nalgebra only. The layers, lowest first:
//!
//! | layer | crates |
//! |---|---|
//! | maths and plumbing | [`dmp`], [`viapoint`], [`glmm_metrics`], [`stats`], [`study_kit`], [`kernels`], [`lockstep`] |
//! | simulator, optimiser, models, data | [`glmm_sim`], [`pibb`], [`glmm_models`], [`robomimic`] |
//! | figures, demonstrations, replays | [`figures`], [`demonstrator`], [`replay`] |
//! | the studies | [`busch_study`], [`glmm_study`] |
//! | people judging motion, the browser studies | [`watch_predict`], [`busch_web`] |
//! | seeds × configurations | [`sweep`] |
//!
//! ```
//! // Eq. 8 of the GLMM paper on a three-state path towards the first of two goals.
//! use legible::glmm_metrics::distance_legibility;
//! let path = [[0.0, 0.0, 0.0], [0.1, -0.05, 0.0], [0.2, -0.1, 0.0]];
//! let goals = [[0.3, -0.1, 0.0], [0.3, 0.1, 0.0]];
//! let score = distance_legibility(&path, &goals, 0)?;
//! assert!(score.is_finite() && score > 0.0);
//! # Ok::<(), legible::glmm_metrics::Error>(())
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub use busch_study;
pub use busch_web;
pub use demonstrator;
pub use dmp;
pub use glmm_metrics;
pub use glmm_models;
pub use glmm_sim;
pub use glmm_study;
pub use kernels;
pub use legible_figures as figures;
pub use legible_replay as replay;
pub use legible_stats as stats;
pub use lockstep;
pub use pibb;
pub use robomimic;
pub use study_kit;
pub use sweep;
pub use viapoint;
pub use watch_predict;
