//! `tables.txt` (the provenance, every metric of every configuration, the tests, the goal and
//! what was not aggregated) and `tables.md` (the headline columns of the study per side, the
//! tests with their caption, the goal).

use std::fmt::Write as _;

use legible_stats::{PMethod, TestResult};

use super::shape;
use super::summary::{Metric, SweepSummary, series};
use crate::goal::goal_md;

fn p_cell(t: &Option<TestResult>, note: &Option<String>) -> String {
    match (t, note) {
        (Some(t), _) if t.method == PMethod::Normal => {
            format!("{:.3e} (normal approx.)", t.p_value)
        }
        (Some(t), _) => format!("{:.3e}", t.p_value),
        (None, Some(n)) => format!("n/a ({n})"),
        _ => "n/a".into(),
    }
}

fn holm_cell(p: Option<f64>) -> String {
    p.map_or("n/a".into(), |p| format!("{p:.3e}"))
}

/// The provenance lines of the summary (a summary read back from a sweep aggregated before
/// provenance was compared says so).
pub fn provenance_lines(s: &SweepSummary) -> Vec<String> {
    match &s.provenance {
        Some(p) => p.lines(),
        None => vec![
            "provenance: not compared (this summary was aggregated before sweeps read the runs' provenance.json)"
                .to_string(),
        ],
    }
}

/// "6 tests per configuration", or each configuration's count when they differ.
fn family_sizes(s: &SweepSummary) -> String {
    let mut sizes: Vec<(String, usize)> = Vec::new();
    for t in &s.tests {
        match sizes.iter_mut().find(|(id, _)| *id == t.config_id) {
            Some((_, n)) => *n += 1,
            None => sizes.push((t.config_id.clone(), 1)),
        }
    }
    let word = |n: usize| if n == 1 { "test" } else { "tests" };
    match sizes.first() {
        Some((_, n)) if sizes.iter().all(|(_, m)| m == n) => {
            format!("{n} {} per configuration", word(*n))
        }
        _ => sizes
            .iter()
            .map(|(id, n)| format!("{n} {} in {id}", word(*n)))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// `tables.txt`: the provenance, every metric of every configuration, then the tests.
pub fn tables_txt(s: &SweepSummary) -> String {
    let mut t = String::new();
    for line in provenance_lines(s) {
        let _ = writeln!(t, "{line}");
    }
    t.push('\n');
    for c in &s.configurations {
        let seeds: Vec<String> = c.seeds.iter().map(u64::to_string).collect();
        let _ = writeln!(
            t,
            "== {} (seeds {}; mean ± {:.0} % CI half width)",
            c.id,
            seeds.join(", "),
            100.0 * s.level
        );
        let w = c.metrics.keys().map(String::len).max().unwrap_or(0);
        for (p, m) in &c.metrics {
            let range =
                m.ci.map(|ci| format!("[{:.4}, {:.4}]", ci.low, ci.high))
                    .unwrap_or_default();
            let _ = writeln!(t, "{p:<w$}  n={}  {}  {range}", m.n, m.cell());
        }
        t.push('\n');
    }
    if !s.tests.is_empty() {
        let _ = writeln!(
            t,
            "== tests across seeds (the seed is the unit; Holm-adjusted over the {})",
            family_sizes(s)
        );
        for x in &s.tests {
            let _ = writeln!(
                t,
                "{}: {} vs {} on {}: difference {} over {} seeds, positive on {} of {}; Wilcoxon p = {} (Holm {}); \
                 the paper's test (pooled rollouts; treats rollouts as independent): Welch on {} (n = {} vs {}) p = {} (Holm {})",
                x.config_id,
                x.a,
                x.b,
                x.metric,
                x.mean_difference.cell(),
                x.seeds.len(),
                x.n_positive,
                x.seeds.len(),
                p_cell(&x.wilcoxon, &x.wilcoxon_note),
                holm_cell(x.wilcoxon_holm),
                x.pooled_metric,
                x.pooled_n[0],
                x.pooled_n[1],
                p_cell(&x.pooled_welch, &x.pooled_note),
                holm_cell(x.pooled_welch_holm),
            );
        }
    }
    if !s.goal.is_empty() {
        let _ = writeln!(t, "\n== the goal of issue 15 (per diffusion setting)");
        t.push_str(&goal_md(&s.goal));
    }
    if !s.skipped.is_empty() {
        let _ = writeln!(t, "\n== not aggregated");
        for (p, why) in &s.skipped {
            let _ = writeln!(t, "{p}: {why}");
        }
    }
    t
}

/// The caption of the tests table in `tables.md`.
fn tests_caption(s: &SweepSummary) -> String {
    format!(
        "Tests across seeds (the seed is the unit; {}): the per-seed paired difference (mean ± half \
         width of the {:.0} % t interval over seeds), the seeds on which it is positive, the Wilcoxon \
         signed-rank p over seeds (exact, unless marked) and its Holm-adjusted p over the \
         configuration's tests. Beside them, the paper's test (pooled rollouts; treats rollouts as \
         independent): Welch's p over every rollout of every seed, Holm-adjusted over the same tests.",
        family_sizes(s),
        100.0 * s.level
    )
}

/// `tables.md`: the provenance line(s), the headline numbers per configuration (GLMM: per
/// algorithm success rate, legibility, goal accuracy; Busch: per experiment the T_subject
/// changes), then the tests.
pub fn tables_md(s: &SweepSummary) -> String {
    let mut t = String::new();
    for line in provenance_lines(s) {
        let _ = writeln!(t, "{line}\n");
    }
    let shape = shape(s.study);
    let (prefix, all_cols, head) = (shape.prefix, shape.table_columns, shape.side_heading);
    // a column no run has (a summary from before the posterior measure existed) is left out
    let cols: Vec<&str> = all_cols
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, m)| {
            *i == 0
                || s.configurations.iter().any(|c| {
                    c.metrics
                        .keys()
                        .any(|k| k.starts_with(prefix) && k.ends_with(&format!(".{m}")))
                })
        })
        .map(|(_, m)| m)
        .collect();
    let _ = writeln!(
        t,
        "| configuration | seeds | {head} | {} |",
        cols.join(" | ")
    );
    let _ = writeln!(t, "|---|---|---|{}", "---|".repeat(cols.len()));
    for c in &s.configurations {
        for (name, _) in series(s, cols[0]) {
            let cells: Vec<String> = cols
                .iter()
                .map(|m| {
                    c.metrics
                        .get(&format!("{prefix}{name}.{m}"))
                        .map_or("n/a".into(), Metric::cell)
                })
                .collect();
            let _ = writeln!(
                t,
                "| {} | {} | {name} | {} |",
                c.id,
                c.seeds.len(),
                cells.join(" | ")
            );
        }
    }
    if !s.tests.is_empty() {
        let _ = writeln!(t, "\n{}\n", tests_caption(s));
        let _ = writeln!(
            t,
            "| configuration | comparison | per-seed difference | seeds positive | Wilcoxon p (seeds) | Holm | the paper's test: pooled Welch p (n) | Holm |"
        );
        let _ = writeln!(t, "|---|---|---|---|---|---|---|---|");
        for x in &s.tests {
            let _ = writeln!(
                t,
                "| {} | {} − {} ({}) | {} | {}/{} | {} ({}) | {} | {} ({} vs {}) | {} |",
                x.config_id,
                x.a,
                x.b,
                x.metric,
                x.mean_difference.cell(),
                x.n_positive,
                x.seeds.len(),
                p_cell(&x.wilcoxon, &x.wilcoxon_note),
                x.seeds.len(),
                holm_cell(x.wilcoxon_holm),
                p_cell(&x.pooled_welch, &x.pooled_note),
                x.pooled_n[0],
                x.pooled_n[1],
                holm_cell(x.pooled_welch_holm),
            );
        }
    }
    t.push_str(&goal_md(&s.goal));
    let _ = writeln!(
        t,
        "\nmean ± half width of the {:.0} % Student-t interval over seeds; written by `sweep aggregate`.",
        100.0 * s.level
    );
    t
}
