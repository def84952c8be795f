//! The summary as plain-text tables (the export's `tables.txt`), in the layout of the studies'
//! `tables.txt`: a caption line, a blank line, upper-case column heads, one row per algorithm.

use std::fmt::Write as _;

use legible_stats::MeanCi;

use super::WatchSummary;
use super::scores::ExclusionReason;

/// Column width of the algorithm names.
const NAME: usize = 14;

fn ci(c: &MeanCi) -> String {
    format!("{:.3} [{:.3}, {:.3}]", c.mean, c.low, c.high)
}

fn signed_ci(c: &MeanCi) -> String {
    format!("{:+.3} [{:+.3}, {:+.3}]", c.mean, c.low, c.high)
}

fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".into(), |x| format!("{x:.3}"))
}

/// Every `step`-th index of a grid of `n` points, the last one always included (at most 11
/// columns).
fn grid_columns(n: usize) -> Vec<usize> {
    let step = (n.saturating_sub(1)).div_ceil(10).max(1);
    let mut cols: Vec<usize> = (0..n).step_by(step).collect();
    if cols.last() != Some(&(n - 1)) {
        cols.push(n - 1);
    }
    cols
}

impl WatchSummary {
    /// The tables: participants and exclusions, per algorithm (human score, accuracy, time to a
    /// correct press, each a mean over participants with its interval), the fraction correct by
    /// normalised time, the comparisons with both tests and the Holm-adjusted p, the agreement of
    /// the study's metrics with people, and every shown rollout.
    pub fn tables(&self) -> String {
        let c = &self.counts;
        let lvl = format!("{:.0} %", 100.0 * self.config.level);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Watch and predict (Dragan et al. 2013): {} participants analysed of {}, {} test \
             trials, {} catch trials ({} failed), {} stimuli.",
            c.analysed,
            c.participants,
            c.test_trials,
            c.catch_trials,
            c.failed_catches,
            self.stimuli
        );
        if self.excluded.is_empty() {
            let _ = writeln!(s, "Excluded: none.");
        } else {
            let _ = writeln!(
                s,
                "Excluded ({} or more failed catch trials, or no test trial):",
                self.config.exclude_after_failed_catches
            );
            for e in &self.excluded {
                let why = match e.reason {
                    ExclusionReason::FailedCatches => "failed catch trials",
                    ExclusionReason::NoTestTrials => "no test trial",
                };
                let _ = writeln!(
                    s,
                    "  {:<24} {}/{} catch trials failed  ({why})",
                    e.participant, e.failed_catches, e.catch_trials
                );
            }
        }

        let _ = writeln!(
            s,
            "\nTable 1. Human legibility per algorithm: mean over participants of each one's mean \
             (score = correct · (1 − τ), τ = press time / motion length), {lvl} t interval.\n"
        );
        let _ = writeln!(
            s,
            "{:<NAME$}{:>6}{:>8}{:>10}   {:<26}{:<26}{:<26}",
            "ALGORITHM",
            "PART.",
            "TRIALS",
            "ROLLOUTS",
            "HUMAN SCORE",
            "ACCURACY",
            "TIME TO CORRECT (τ)"
        );
        for a in &self.algorithms {
            let _ = writeln!(
                s,
                "{:<NAME$}{:>6}{:>8}{:>10}   {:<26}{:<26}{:<26}",
                a.algorithm,
                a.participants,
                a.trials,
                a.rollouts,
                ci(&a.human_score),
                ci(&a.accuracy),
                a.time_to_correct.as_ref().map_or("-".into(), ci)
            );
        }

        let _ = writeln!(
            s,
            "\nTable 2. Fraction of trials answered correctly by normalised time τ (pooled over \
             each algorithm's trials).\n"
        );
        let cols = grid_columns(self.time_grid.len());
        let _ = write!(s, "{:<NAME$}", "τ");
        for &i in &cols {
            let _ = write!(s, "{:>7.2}", self.time_grid[i]);
        }
        let _ = writeln!(s);
        for a in &self.algorithms {
            let _ = write!(s, "{:<NAME$}", a.algorithm);
            for &i in &cols {
                let _ = write!(s, "{:>7.3}", a.fraction_correct_by_time[i]);
            }
            let _ = writeln!(s);
        }

        let _ = writeln!(
            s,
            "\nComparisons a − b: mean per-participant difference ({lvl} t interval); p by \
             participant = sign-flip test, p by rollout = label-permutation test of the rollouts' \
             means; p = the larger, Holm-adjusted over the {} tests.\n",
            self.comparisons.len()
        );
        if self.comparisons.is_empty() {
            let _ = writeln!(s, "  none made");
        }
        for k in &self.comparisons {
            let exact = |e: bool| if e { "exact" } else { "MC" };
            let _ = writeln!(
                s,
                "{:<NAME$} vs {:<NAME$} {:<12} Δ = {:<27} n = {:<4} p_part = {:.3e} ({})  \
                 Δroll = {:+.3} p_roll = {:.3e} ({})  p = {:.3e}  p_holm = {:.3e}",
                k.a,
                k.b,
                k.measure.label(),
                signed_ci(&k.difference),
                k.differences.len(),
                k.p_participant,
                exact(k.p_participant_exact),
                k.rollout_difference,
                k.p_rollout,
                exact(k.p_rollout_exact),
                k.p,
                k.p_holm
            );
        }
        for k in &self.skipped_comparisons {
            let _ = writeln!(s, "{:<NAME$} vs {:<NAME$} skipped: {}", k.a, k.b, k.reason);
        }

        let _ = writeln!(
            s,
            "\nAgreement of the study's metrics with people: Spearman ρ of the per-rollout human \
             score with each metric, percentile bootstrap over rollouts ({lvl}).\n"
        );
        for a in &self.agreement {
            match &a.spearman {
                Some(b) => {
                    let _ = writeln!(
                        s,
                        "{:<20} ρ = {:+.3} [{:+.3}, {:+.3}]  over {} rollouts, {} resamples ({} \
                         degenerate)",
                        a.metric.label(),
                        b.estimate,
                        b.lo,
                        b.hi,
                        a.rollouts,
                        b.n_resamples,
                        b.n_degenerate
                    );
                }
                None => {
                    let _ = writeln!(
                        s,
                        "{:<20} undefined over {} rollouts: {}",
                        a.metric.label(),
                        a.rollouts,
                        a.undefined.as_deref().unwrap_or("")
                    );
                }
            }
        }

        let _ = writeln!(s, "\nPer rollout (test trials).\n");
        let _ = writeln!(
            s,
            "{:<28}{:>7}{:>7}{:>13}{:>10}{:>10}{:>8}{:>11}",
            "ROLLOUT",
            "LIFTED",
            "VIEWS",
            "HUMAN SCORE",
            "ACCURACY",
            "τ CORR.",
            "EQ. 8",
            "POSTERIOR"
        );
        for r in &self.rollouts {
            let _ = writeln!(
                s,
                "{:<28}{:>7}{:>7}{:>13.3}{:>10.3}{:>10}{:>8.3}{:>11.3}",
                r.id.to_string(),
                r.lifted,
                r.views,
                r.human_score,
                r.accuracy,
                opt(r.time_to_correct),
                r.eq8,
                r.posterior
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_columns_keep_both_ends_and_at_most_eleven() {
        assert_eq!(grid_columns(21), (0..21).step_by(2).collect::<Vec<_>>());
        assert_eq!(grid_columns(2), [0, 1]);
        assert_eq!(grid_columns(5), [0, 1, 2, 3, 4]);
        let c = grid_columns(1001);
        assert_eq!((c[0], *c.last().unwrap(), c.len()), (0, 1000, 11));
        let c = grid_columns(14);
        assert_eq!((c[0], *c.last().unwrap()), (0, 13));
        assert!(c.len() <= 12);
    }
}
