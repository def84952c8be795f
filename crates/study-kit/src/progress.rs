//! The one progress-bar builder of the workspace (examples and studies; libraries report progress
//! through observers instead).

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar over `len` items labelled `prefix`, hidden when `quiet`.
pub fn bar(len: u64, prefix: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix:>24} [{elapsed_precise}] {wide_bar} {pos}/{len} {per_sec} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_prefix(prefix.to_string());
    pb
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quiet_bar_is_hidden() {
        assert!(bar(3, "x", true).is_hidden());
        let b = bar(3, "x", false);
        assert_eq!(b.length(), Some(3));
        assert_eq!(b.prefix(), "x");
    }
}
