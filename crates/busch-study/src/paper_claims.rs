//! The paper's claims (Busch et al. §5, Experiments A–D) as signed figures of one study run, and
//! the robustness table that reads them across observer models, sensitivity variants and seeds.
//!
//! Every claim is a *size in the paper's direction* (positive = as the paper reports) with the
//! p-value of the test the study already computes for it:
//!
//! | id | claim | size | test |
//! |---|---|---|---|
//! | A1 | T_subject falls (DMP) | − change of normalised T_subject, habituation end → optimisation end (%) | Wilcoxon |
//! | A2 | completion falls (DMP) | completion at habituation end − at optimisation end (points) | Wilcoxon |
//! | A3 | errors do not rise (DMP) | errors per block at habituation end − at optimisation end | Wilcoxon |
//! | B1–B3 | the same for the viapoint policy | | |
//! | C1 | optimised DMP motions are less legible to new observers | C-DMP − A mean T_subject in block 1 (s) | Mann–Whitney |
//! | C2 | optimised viapoint motions are *not* less legible to new observers (the paper: no significant difference, p = .23) | B − C-VP mean T_subject in block 1 (s) | Mann–Whitney |
//! | D1 | viapoint motions give fewer errors than straight ones | S − VP error rate | Welch |
//! | D2 | viapoint motions give fewer errors than DMP ones | DMP − VP error rate | Welch |
//!
//! A claim whose experiment did not run is absent. [`claim_figures`] is stored in every
//! `summary.json` (`claims`), so `sweep aggregate` gives each figure's mean ± 95 % CI over seeds;
//! [`robustness_table`] counts, per configuration, the seeds with the paper's sign and the
//! seeds significant for or against it.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::analysis::{KeyBlock, LearningAnalysis, Test};
use crate::summary::StudySummary;

/// One claim's figure in one run.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct ClaimFigure {
    /// Size in the paper's direction (positive = as the paper reports).
    pub size: f64,
    /// Two-sided p-value of the claim's test (`None` if it could not be computed).
    pub p: Option<f64>,
}

/// The claims, in table order: id and wording.
pub const CLAIMS: [(&str, &str); 10] = [
    (
        "A1",
        "A: T_subject falls (drop %, hab. end → opt. end; Wilcoxon)",
    ),
    (
        "A2",
        "A: completion falls (points, hab. end → opt. end; Wilcoxon)",
    ),
    ("A3", "A: errors do not rise (− Δ errors/block; Wilcoxon)"),
    ("B1", "B: T_subject falls (drop %; Wilcoxon)"),
    ("B2", "B: completion falls (points; Wilcoxon)"),
    ("B3", "B: errors do not rise (− Δ errors/block; Wilcoxon)"),
    (
        "C1",
        "C: optimised DMP less legible to new observers (C − A T_subject, block 1, s; Mann–Whitney)",
    ),
    (
        "C2",
        "C: optimised VP not less legible to new observers (B − C T_subject, block 1, s; Mann–Whitney; paper: no difference, p = .23)",
    ),
    ("D1", "D: VP fewer errors than S (S − VP error rate; Welch)"),
    (
        "D2",
        "D: VP fewer errors than DMP (DMP − VP error rate; Welch)",
    ),
];

/// Claims that hold unless a seed is significant *against* them ("errors do not rise"; C2: the
/// paper found no difference between optimised viapoint motions and straight ones, p = .23).
const NON_INFERIORITY: [&str; 3] = ["A3", "B3", "C2"];

fn p(t: Option<&Option<Test>>) -> Option<f64> {
    t.and_then(|t| t.as_ref()).map(|t| t.p_value)
}

/// The habituation-end and optimisation-end key blocks (the last habituation block and the last
/// block), if the schedule has an optimisation phase.
fn ends(a: &LearningAnalysis) -> Option<(&KeyBlock, &KeyBlock)> {
    let h = a
        .key_blocks
        .iter()
        .find(|k| k.block == a.habituation_end_block)?;
    let e = a.key_blocks.last()?;
    (e.block > h.block).then_some((h, e))
}

fn learning(prefix: &str, a: &LearningAnalysis, out: &mut BTreeMap<String, ClaimFigure>) {
    let Some((h, e)) = ends(a) else {
        return;
    };
    let test = |name: &str| p(a.tests.get(name));
    out.insert(
        format!("{prefix}1"),
        ClaimFigure {
            size: -a.optimisation_change_percent,
            p: test("wilcoxon_t_subject_habituation_end_vs_optimisation_end"),
        },
    );
    out.insert(
        format!("{prefix}2"),
        ClaimFigure {
            size: h.completion - e.completion,
            p: test("wilcoxon_completion_habituation_end_vs_optimisation_end"),
        },
    );
    out.insert(
        format!("{prefix}3"),
        ClaimFigure {
            size: h.errors - e.errors,
            p: test("wilcoxon_errors_habituation_end_vs_optimisation_end"),
        },
    );
}

/// The figures of every claim whose experiments ran (see the module docs).
pub fn claim_figures(s: &StudySummary) -> BTreeMap<String, ClaimFigure> {
    let mut out = BTreeMap::new();
    if let Some(a) = &s.a {
        learning("A", a, &mut out);
    }
    if let Some(b) = &s.b {
        learning("B", b, &mut out);
    }
    if let Some(c) = &s.c {
        let first = |x: &LearningAnalysis| x.blocks.t_subject.first().copied();
        // C1: C − A (the paper: the optimised DMP motions are slower to read, p < .03);
        // C2: B − C (the paper: no difference for the viapoint motions, p = .23).
        for (id, arm, base, tests, sign) in [
            ("C1", &c.dmp, s.a.as_ref(), &c.dmp_vs_a, 1.0),
            ("C2", &c.viapoint, s.b.as_ref(), &c.viapoint_vs_b, -1.0),
        ] {
            if let (Some(x), Some(y)) = (first(arm), base.and_then(first)) {
                out.insert(
                    id.to_string(),
                    ClaimFigure {
                        size: sign * (x - y),
                        p: p(tests.get("mann_whitney_t_subject_first_block")),
                    },
                );
            }
        }
    }
    if let Some(d) = &s.d {
        let d = &d.analysis;
        let err = |fam: &str| {
            d.families
                .iter()
                .find(|x| x.family == fam)
                .map(|x| x.error_rate)
        };
        let welch = |a: &str, b: &str| {
            p(d.tests
                .get(&format!("welch_errors_{a}_vs_{b}"))
                .or_else(|| d.tests.get(&format!("welch_errors_{b}_vs_{a}"))))
        };
        for (id, other) in [("D1", "S"), ("D2", "DMP")] {
            if let (Some(o), Some(vp)) = (err(other), err("VP")) {
                out.insert(
                    id.to_string(),
                    ClaimFigure {
                        size: o - vp,
                        p: welch("VP", other),
                    },
                );
            }
        }
    }
    out
}

/// One run of a robustness comparison: which observer model and variant, the seed, its summary.
#[derive(Clone, Copy, Debug)]
pub struct ClaimRun<'a> {
    /// Observer model (a column group).
    pub model: &'a str,
    /// Variant of the configuration (`"default"` for the model's default row).
    pub variant: &'a str,
    /// The run's summary.
    pub summary: &'a StudySummary,
}

fn unique<'a>(it: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut v: Vec<&str> = Vec::new();
    for x in it {
        if !v.contains(&x) {
            v.push(x);
        }
    }
    v
}

/// One cell: mean size over seeds · seeds with the paper's sign / seeds · seeds with p < 0.05 in
/// the paper's direction / against it (median p).
fn cell(runs: &[&ClaimRun<'_>], id: &str) -> String {
    let figs: Vec<ClaimFigure> = runs
        .iter()
        .filter_map(|r| r.summary.claims.get(id).copied())
        .collect();
    if figs.is_empty() {
        return "—".into();
    }
    let mean = figs.iter().map(|f| f.size).sum::<f64>() / figs.len() as f64;
    let sign = figs.iter().filter(|f| f.size > 0.0).count();
    let sig = |dir: f64| {
        figs.iter()
            .filter(|f| f.size * dir > 0.0 && f.p.is_some_and(|p| p < 0.05))
            .count()
    };
    let mut ps: Vec<f64> = figs.iter().filter_map(|f| f.p).collect();
    ps.sort_by(f64::total_cmp);
    let med = ps
        .get(ps.len() / 2)
        .map_or("—".to_string(), |p| format!("{p:.1e}"));
    format!(
        "{mean:+.3} · {sign}/{} · {}/{} ({med})",
        figs.len(),
        sig(1.0),
        sig(-1.0)
    )
}

/// Robot misses per block of eight at the optimisation end of A and of B (mean over seeds), the
/// part of A3's and B3's errors that is the robot's.
fn misses(runs: &[&ClaimRun<'_>]) -> String {
    let at = |pick: fn(&StudySummary) -> Option<&LearningAnalysis>| {
        let v: Vec<f64> = runs
            .iter()
            .filter_map(|r| pick(r.summary).and_then(|a| ends(a).map(|(_, e)| e.robot_misses)))
            .collect();
        if v.is_empty() {
            "—".to_string()
        } else {
            format!("{:.2}", v.iter().sum::<f64>() / v.len() as f64)
        }
    };
    format!("{} / {}", at(|s| s.a.as_ref()), at(|s| s.b.as_ref()))
}

/// Completion in the first block of A (mean over seeds; the calibration's target for the
/// calibrated models, so ≈ 70 % there by construction).
fn baseline(runs: &[&ClaimRun<'_>]) -> String {
    let v: Vec<f64> = runs
        .iter()
        .filter_map(|r| {
            r.summary
                .a
                .as_ref()
                .and_then(|a| a.blocks.completion.first().copied())
        })
        .collect();
    if v.is_empty() {
        "—".into()
    } else {
        format!("{:.1} %", v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// The robustness table (Markdown): one column per observer model at its `"default"` variant,
/// then per model one table over its variants. `source` names the command that made the runs.
pub fn robustness_table(runs: &[ClaimRun<'_>], source: &str) -> String {
    let mut md = String::new();
    let seeds = runs
        .iter()
        .map(|r| r.summary.seed)
        .collect::<std::collections::BTreeSet<_>>();
    let _ = writeln!(
        md,
        "Generated from {source} over seeds {:?}. Each cell: mean size over seeds (positive = the \
         paper's direction) · seeds with the paper's sign / seeds · seeds with p < 0.05 in the \
         paper's direction / against it (median p). For {} (errors do not rise; no difference \
         for C2) the claim fails only where a seed is significant against it.\n",
        seeds,
        NON_INFERIORITY.join(", ")
    );
    let models = unique(runs.iter().map(|r| r.model));
    let select = |model: &str, variant: &str| -> Vec<&ClaimRun<'_>> {
        runs.iter()
            .filter(|r| r.model == model && r.variant == variant)
            .collect()
    };
    let header = |cols: &[String]| {
        format!(
            "| claim | {} |\n|---|{}",
            cols.join(" | "),
            "---|".repeat(cols.len())
        )
    };
    let _ = writeln!(
        md,
        "{}",
        header(
            &models
                .iter()
                .map(|m| format!("{m} (default)"))
                .collect::<Vec<_>>()
        )
    );
    // Only the claims whose experiments ran in some run.
    let claims: Vec<(&str, &str)> = CLAIMS
        .into_iter()
        .filter(|(id, _)| runs.iter().any(|r| r.summary.claims.contains_key(*id)))
        .collect();
    for &(id, text) in &claims {
        let cells: Vec<String> = models
            .iter()
            .map(|m| cell(&select(m, "default"), id))
            .collect();
        let _ = writeln!(md, "| {id} {text} | {} |", cells.join(" | "));
    }
    let row = |label: &str, f: &dyn Fn(&[&ClaimRun<'_>]) -> String| {
        let cells: Vec<String> = models.iter().map(|m| f(&select(m, "default"))).collect();
        format!("| {label} | {} |", cells.join(" | "))
    };
    let _ = writeln!(
        md,
        "{}",
        row(
            "A / B: robot misses per block at the optimisation end (part of A3's / B3's errors)",
            &misses
        )
    );
    let _ = writeln!(
        md,
        "{}",
        row(
            "A: completion in block 1–8 (the calibration target: ≈ 70 % by construction for the calibrated models)",
            &baseline
        )
    );
    for m in &models {
        let variants = unique(runs.iter().filter(|r| r.model == *m).map(|r| r.variant));
        if variants.len() < 2 {
            continue;
        }
        let _ = writeln!(md, "\n### {m}: sensitivity\n");
        let _ = writeln!(
            md,
            "{}",
            header(&variants.iter().map(|v| v.to_string()).collect::<Vec<_>>())
        );
        for &(id, _) in &claims {
            let cells: Vec<String> = variants.iter().map(|v| cell(&select(m, v), id)).collect();
            let _ = writeln!(md, "| {id} | {} |", cells.join(" | "));
        }
        let cells: Vec<String> = variants.iter().map(|v| misses(&select(m, v))).collect();
        let _ = writeln!(md, "| robot misses A / B | {} |", cells.join(" | "));
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn claims_table_has_ten_distinct_ids() {
        let ids = unique(CLAIMS.iter().map(|(id, _)| *id));
        assert_eq!(ids.len(), 10);
        for n in NON_INFERIORITY {
            assert!(ids.contains(&n));
        }
    }
}
