//! Writing a study's results: summary.json, trials.json, config.json, tables.txt, provenance.json
//! and the figures, each file atomically (study-kit).

use std::path::Path;

use study_kit::fs::{write_atomic, write_json_atomic};

use crate::config::StudyConfig;
use crate::error::Result;
use crate::summary::StudySummary;

/// Writes summary.json (the summary without the raw sessions), trials.json (the sessions),
/// config.json, tables.txt, provenance.json (what made it: [`study_kit::Provenance`], with the
/// config's worker threads as its jobs and the summary's wall time) and, if `cfg.figures`, the
/// figures into `out` (created if missing).
pub fn write_outputs(out: &Path, cfg: &StudyConfig, summary: &StudySummary) -> Result<()> {
    write_json_atomic(&out.join("summary.json"), summary)?;
    write_json_atomic(&out.join("trials.json"), &summary.sessions)?;
    write_json_atomic(&out.join("config.json"), cfg)?;
    write_atomic(&out.join("tables.txt"), summary.tables().as_bytes())?;
    study_kit::Provenance::collect(cfg.resolved_threads(), summary.wall_time_s).write(out)?;
    if cfg.figures {
        crate::figures::write_all(out, summary, &cfg.world)?;
    }
    Ok(())
}
