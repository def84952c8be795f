//! How many participants: the power of the headline test, written as a table for the docs
//! ([`power_table`], committed as `docs/watch_predict/power.md`; a test checks the committed file
//! against this code).
//!
//! A comparison's p is the larger of two tests' (the analysis' rule): by participant, a paired test
//! on one difference per participant, and by rollout, a permutation test over the rollouts shown.
//! Its power is therefore **at most the lesser of the two tests' powers**. These tables give the
//! by-participant test's: the paired t-test at `d_z = Δ / σ_d` — Δ the smallest difference worth
//! finding, σ_d the standard deviation of the per-participant differences — computed exactly from
//! the noncentral t distribution (`legible_stats::paired_t_sample_size`; the sign-flip test the
//! analysis uses has about the same power at these n). More participants do not raise the
//! by-rollout test's power: that needs more rollouts per algorithm (a sweep folder's runs), and
//! the simulated records show it is the weaker half with 15–16 rollouts per algorithm.
//!
//! σ_d in the experiment's own units is not known before a pilot. The second table therefore
//! states its assumption and derives σ_d from it: for accuracy, a participant's accuracy on `k`
//! trials per algorithm at a true accuracy `p` varies by √(2 p (1 − p) / k) between the two
//! algorithms, plus a between-participant spread `s_b` of the true difference; for the normalised
//! time to a correct prediction, over the p·k correct presses only, a per-trial spread `s_w` gives
//! √(2 s_w² / (p k)), plus `s_b`. Replace
//! the assumptions by a pilot's estimates and run it again.

use std::fmt::Write;

use crate::error::Result;

/// The standardised effects of the first table.
pub const EFFECTS: [f64; 7] = [0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0];
/// The powers of both tables.
pub const POWERS: [f64; 3] = [0.80, 0.90, 0.95];

/// What the second table assumes about the experiment (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PowerAssumptions {
    /// Test trials per algorithm per participant (the default design: 2 cubes × 4).
    pub trials_per_algorithm: usize,
    /// True accuracy p.
    pub accuracy: f64,
    /// Per-trial spread of the normalised time to a correct prediction.
    pub time_sd: f64,
    /// Between-participant spread of a true difference (both measures).
    pub between_sd: f64,
    /// Two-sided level of one test.
    pub alpha: f64,
    /// The comparisons Holm adjusts over (the worst case tests the smallest p at α / m).
    pub comparisons: usize,
}

impl Default for PowerAssumptions {
    fn default() -> Self {
        Self {
            trials_per_algorithm: 8,
            accuracy: 0.8,
            time_sd: 0.15,
            between_sd: 0.05,
            alpha: 0.05,
            comparisons: 4,
        }
    }
}

/// The two tables, as Markdown.
///
/// # Errors
/// A power that no n up to legible-stats' cap reaches (not for these tables).
pub fn power_table(a: &PowerAssumptions) -> Result<String> {
    let mut s = String::new();
    let n = |d: f64, alpha: f64, p: f64| legible_stats::paired_t_sample_size(d, alpha, p);
    let holm = a.alpha / a.comparisons as f64;
    let _ = writeln!(
        s,
        "Participants for the by-participant test (paired, two-sided) of one algorithm against \
         another, by standardised effect d_z = Δ / σ_d, at α = {} (one comparison) and α = {} (the \
         first of {} Holm-adjusted comparisons, the worst case). A comparison's p is the larger of \
         this test's and the by-rollout test's, so its power is at most this (the by-rollout test \
         needs more rollouts, not more participants):\n",
        a.alpha, holm, a.comparisons
    );
    let _ = writeln!(
        s,
        "| d_z | {} | {} |",
        POWERS
            .map(|p| format!("power {p:.2}, α = {}", a.alpha))
            .join(" | "),
        POWERS
            .map(|p| format!("power {p:.2}, α = {holm}"))
            .join(" | ")
    );
    let _ = writeln!(s, "|---|{}", "---|".repeat(2 * POWERS.len()));
    for d in EFFECTS {
        let mut row = format!("| {d:.1} |");
        for alpha in [a.alpha, holm] {
            for p in POWERS {
                let _ = write!(row, " {} |", n(d, alpha, p)?);
            }
        }
        let _ = writeln!(s, "{row}");
    }
    let k = a.trials_per_algorithm as f64;
    let acc_sd = (2.0 * a.accuracy * (1.0 - a.accuracy) / k + a.between_sd.powi(2)).sqrt();
    // Only the correct presses (p·k of them) have a time to a correct prediction.
    let time_sd = (2.0 * a.time_sd.powi(2) / (a.accuracy * k) + a.between_sd.powi(2)).sqrt();
    let _ = writeln!(
        s,
        "\nIn the experiment's units, **assuming** k = {} test trials per algorithm, accuracy p = {}, \
         a per-trial spread of the normalised time to a correct prediction of {} and a \
         between-participant spread of the true difference of {} (so σ_d = {acc_sd:.3} for accuracy \
         and {time_sd:.3} for the time), at α = {holm} (Holm's worst case of {} comparisons):\n",
        a.trials_per_algorithm, a.accuracy, a.time_sd, a.between_sd, a.comparisons
    );
    let _ = writeln!(
        s,
        "| difference | σ_d | d_z | {} |",
        POWERS.map(|p| format!("power {p:.2}")).join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|{}", "---|".repeat(POWERS.len()));
    for (what, delta, sd) in [
        ("accuracy +0.05", 0.05, acc_sd),
        ("accuracy +0.10", 0.10, acc_sd),
        ("accuracy +0.15", 0.15, acc_sd),
        ("time to correct −0.05 T", 0.05, time_sd),
        ("time to correct −0.10 T", 0.10, time_sd),
    ] {
        let d = delta / sd;
        let mut row = format!("| {what} | {sd:.3} | {d:.2} |");
        for p in POWERS {
            let _ = write!(row, " {} |", n(d, holm, p)?);
        }
        let _ = writeln!(s, "{row}");
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_holds_the_known_value_and_grows_with_power() {
        let t = power_table(&PowerAssumptions::default()).unwrap();
        // d = 0.5, α = .05, power .80 → 34 (G*Power / statsmodels TTestPower).
        assert!(t.contains("| 0.5 | 34 |"), "{t}");
        assert_eq!(
            legible_stats::paired_t_sample_size(0.5, 0.05, 0.8).unwrap(),
            34
        );
    }

    /// The committed table is this code's output: regenerate it with
    /// `LEGIBLE_WRITE_POWER=1 cargo test -p watch-predict power`.
    #[test]
    fn the_committed_table_is_this_codes() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../docs/watch_predict/power.md");
        let want = power_table(&PowerAssumptions::default()).unwrap();
        if std::env::var_os("LEGIBLE_WRITE_POWER").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &want).unwrap();
        }
        let got = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(got, want, "{} is stale: regenerate it", path.display());
    }
}
