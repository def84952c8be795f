//! Golden files: a test's expected output kept in the repository and compared byte for byte,
//! rewritten on request. The Rust crates write the Python bindings' fixtures this way
//! (`crates/*/tests/python_fixtures.rs` → `crates/legible-py/tests/fixtures/`), so pytest can
//! compare the wheel's numbers with the Rust crates' bit for bit.
//!
//! ```no_run
//! # fn main() -> study_kit::Result<()> {
//! let text = "{\"x\": \"3ff0000000000000\"}\n";
//! let path = std::path::Path::new("tests/fixtures/example.json");
//! // Err(GoldenStale) unless the file holds `text`; with LEGIBLE_BLESS=1 it writes `text`.
//! study_kit::golden::check(path, text, "example")?;
//! # Ok(()) }
//! ```

use std::path::Path;

use crate::error::{Error, Result};

/// The environment variable that rewrites golden files instead of comparing them: `1` blesses.
pub const BLESS_VAR: &str = "LEGIBLE_BLESS";

/// What [`check`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The file holds exactly the text.
    Matches,
    /// `LEGIBLE_BLESS=1`: the file was (re)written with the text, atomically.
    Written,
}

/// Compares the golden file `path` with `text`, byte for byte, or writes it (atomically, its
/// folder created) when `LEGIBLE_BLESS=1`. `producer` names what computes `text` (a crate), for
/// the message of [`Error::GoldenStale`]: a missing file, one that differs, or one that cannot
/// be read.
pub fn check(path: &Path, text: &str, producer: &str) -> Result<Outcome> {
    check_with(path, text, producer, blessing())
}

/// Whether `LEGIBLE_BLESS=1` is set.
pub fn blessing() -> bool {
    std::env::var_os(BLESS_VAR).is_some_and(|v| v == "1")
}

/// [`check`] with the blessing given (tests of this module; no environment read).
fn check_with(path: &Path, text: &str, producer: &str, bless: bool) -> Result<Outcome> {
    if bless {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                file: dir.to_path_buf(),
                action: "create folder",
                source,
            })?;
        }
        crate::fs::write_atomic(path, text.as_bytes())?;
        return Ok(Outcome::Written);
    }
    match std::fs::read(path) {
        Ok(on_disk) if on_disk == text.as_bytes() => Ok(Outcome::Matches),
        _ => Err(Error::GoldenStale {
            file: path.to_path_buf(),
            producer: producer.to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compares_blesses_and_names_a_stale_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fixtures/a.json");
        let e = check_with(&path, "1\n", "dmp", false).unwrap_err();
        assert!(matches!(e, Error::GoldenStale { .. }));
        let message = e.to_string();
        assert!(
            message.contains("a.json is missing or stale (dmp's numbers"),
            "{message}"
        );
        assert!(message.contains("LEGIBLE_BLESS=1"), "{message}");
        assert_eq!(
            check_with(&path, "1\n", "dmp", true).unwrap(),
            Outcome::Written
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "1\n");
        assert_eq!(
            check_with(&path, "1\n", "dmp", false).unwrap(),
            Outcome::Matches
        );
        // One byte more is stale; the file is left as it was.
        assert!(check_with(&path, "1\n\n", "dmp", false).is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "1\n");
    }
}
