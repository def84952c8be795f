//! Writing the analysis: `summary.json`, `tables.txt` and, on request, the figures, every file
//! atomically.

use std::path::Path;

use crate::error::Result;

use super::WatchSummary;
use super::figures::write_figures;

/// The analysis' summary file ([`WatchSummary`] as pretty JSON).
pub const ANALYSIS_SUMMARY_FILE: &str = "summary.json";
/// The analysis' tables ([`WatchSummary::tables`]).
pub const TABLES_FILE: &str = "tables.txt";

/// Writes `summary` into `dir` (created if missing): [`ANALYSIS_SUMMARY_FILE`] and
/// [`TABLES_FILE`], and with `figures` [`FRACTION_CORRECT_FIGURE`](super::FRACTION_CORRECT_FIGURE)
/// and [`HUMAN_VS_METRICS_FIGURE`](super::HUMAN_VS_METRICS_FIGURE) as `.svg` and `.png`. Each file
/// is written atomically (a failure leaves any earlier file whole).
///
/// # Errors
/// [`Error::Analysis`](crate::Error::Analysis): a non-finite number in `summary` (checked
/// before anything is written); [`Error::Write`](crate::Error::Write) and
/// [`Error::Figure`](crate::Error::Figure): a file that cannot be written or drawn.
pub fn write_outputs(dir: &Path, summary: &WatchSummary, figures: bool) -> Result<()> {
    summary.check_finite()?;
    study_kit::fs::write_json_atomic(&dir.join(ANALYSIS_SUMMARY_FILE), summary)?;
    study_kit::fs::write_atomic(&dir.join(TABLES_FILE), summary.tables().as_bytes())?;
    if figures {
        write_figures(dir, summary)?;
    }
    Ok(())
}
