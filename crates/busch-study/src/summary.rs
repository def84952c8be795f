//! The study's results ([`StudySummary`], written to summary.json; the raw sessions to
//! trials.json) and their printed tables ([`StudySummary::tables`], tables.txt).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::analysis::{LearningAnalysis, PresentationAnalysis, Test};
use crate::paper_claims::{CLAIMS, ClaimFigure};
use crate::protocol::Session;

/// Experiment C: both arms and their comparison with A and B.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TransferSummary {
    /// C with the optimised DMP policies of A.
    pub dmp: LearningAnalysis,
    /// C with the optimised viapoint policies of B.
    pub viapoint: LearningAnalysis,
    /// Index (in A) of the observer whose policies C-DMP starts from.
    pub dmp_source_observer: usize,
    /// Index (in B) of the observer whose policies C-VP starts from.
    pub viapoint_source_observer: usize,
    /// Mann–Whitney U: C-DMP against A.
    pub dmp_vs_a: BTreeMap<String, Option<Test>>,
    /// Mann–Whitney U: C-VP against B.
    pub viapoint_vs_b: BTreeMap<String, Option<Test>>,
}

/// Experiment D and where its trajectories came from.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PresentationSummary {
    /// The analysis.
    #[serde(flatten)]
    pub analysis: PresentationAnalysis,
    /// Label → index of the source observer in A or B (S has none).
    pub sources: BTreeMap<String, usize>,
}

/// Raw sessions of every experiment (written to trials.json, not to summary.json).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct StudySessions {
    /// Experiment A.
    pub a: Vec<Session>,
    /// Experiment B.
    pub b: Vec<Session>,
    /// Experiment C with DMP policies.
    pub c_dmp: Vec<Session>,
    /// Experiment C with viapoint policies.
    pub c_viapoint: Vec<Session>,
    /// Experiment D.
    pub d: Vec<Session>,
}

/// A TCP path to draw (figures 5 and 8).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct LabelledPath {
    /// Label.
    pub label: String,
    /// Button (0 red, 1 yellow).
    pub button: usize,
    /// TCP positions (m).
    pub tcp: Vec<[f64; 3]>,
}

/// The study's results.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StudySummary {
    /// Master seed.
    pub seed: u64,
    /// Experiment A (DMP).
    #[serde(rename = "A")]
    pub a: Option<LearningAnalysis>,
    /// Experiment B (viapoint).
    #[serde(rename = "B")]
    pub b: Option<LearningAnalysis>,
    /// Experiment C.
    #[serde(rename = "C")]
    pub c: Option<TransferSummary>,
    /// Experiment D.
    #[serde(rename = "D")]
    pub d: Option<PresentationSummary>,
    /// The paper's claims as signed figures with their p-values
    /// ([`CLAIMS`](crate::CLAIMS), `paper_claims.rs`); absent for experiments that did not run.
    #[serde(default)]
    pub claims: BTreeMap<String, ClaimFigure>,
    /// Trials in which the robot did not press its button.
    pub robot_misses: usize,
    /// Trials in which IK did not converge (viapoint policy).
    pub ik_failures: usize,
    /// Total trials run.
    pub n_trials: usize,
    /// Wall time of the run (s); not part of the reproducible result.
    pub wall_time_s: f64,
    /// Straight, initial and optimised paths (figures 5 and 8).
    pub paths: Vec<LabelledPath>,
    /// Button centres.
    pub buttons: [[f64; 3]; 2],
    /// Home TCP position.
    pub home_tcp: [f64; 3],
    /// Raw sessions.
    #[serde(skip)]
    pub sessions: StudySessions,
}

fn fmt_test(t: &Option<Test>) -> String {
    match t {
        Some(t) => format!("p = {:.2e}", t.p_value),
        None => "n/a".into(),
    }
}

fn learning_table(out: &mut String, name: &str, a: &LearningAnalysis) {
    let _ = writeln!(out, "{name} ({} observers)", a.n_observers);
    let _ = writeln!(
        out,
        "  {:>9} {:>12} {:>10} {:>12} {:>8} {:>8}",
        "trials", "norm T_subj", "T_subj(s)", "completion%", "errors", "(robot)"
    );
    for k in &a.key_blocks {
        let _ = writeln!(
            out,
            "  {:>9} {:>7.1} ±{:<4.1} {:>10.2} {:>7.1} ±{:<4.1} {:>8.2} {:>8.2}",
            k.label,
            k.normalised_t_subject,
            k.normalised_t_subject_std,
            k.t_subject,
            k.completion,
            k.completion_std,
            k.errors,
            k.robot_misses
        );
    }
    let _ = writeln!(
        out,
        "  habituation change {:+.1} %, optimisation change {:+.1} %",
        a.habituation_change_percent, a.optimisation_change_percent
    );
    for (k, t) in &a.tests {
        let _ = writeln!(out, "  {k}: {}", fmt_test(t));
    }
}

impl StudySummary {
    /// The printed tables (also written to tables.txt).
    pub fn tables(&self) -> String {
        let mut out = String::new();
        if let Some(a) = &self.a {
            learning_table(&mut out, "Experiment A (DMP)", a);
        }
        if let Some(b) = &self.b {
            learning_table(&mut out, "Experiment B (viapoint)", b);
        }
        if let Some(c) = &self.c {
            learning_table(
                &mut out,
                &format!(
                    "Experiment C, DMP from A's observer {}",
                    c.dmp_source_observer
                ),
                &c.dmp,
            );
            for (k, t) in &c.dmp_vs_a {
                let _ = writeln!(out, "  C-DMP vs A {k}: {}", fmt_test(t));
            }
            learning_table(
                &mut out,
                &format!(
                    "Experiment C, viapoint from B's observer {}",
                    c.viapoint_source_observer
                ),
                &c.viapoint,
            );
            for (k, t) in &c.viapoint_vs_b {
                let _ = writeln!(out, "  C-VP vs B {k}: {}", fmt_test(t));
            }
        }
        if let Some(d) = &self.d {
            let _ = writeln!(out, "Experiment D ({} observers)", d.analysis.n_observers);
            let _ = writeln!(
                out,
                "  {:>6} {:>7} {:>14} {:>12} {:>11}",
                "type", "trials", "T_subject(s)", "completion%", "error rate"
            );
            for f in &d.analysis.families {
                let _ = writeln!(
                    out,
                    "  {:>6} {:>7} {:>8.2} ±{:<4.2} {:>12.1} {:>11.3}",
                    f.family, f.n_trials, f.t_subject, f.t_subject_std, f.completion, f.error_rate
                );
            }
            for (l, (t, e)) in &d.analysis.labels {
                let _ = writeln!(out, "  {l:>6}: T_subject {t:.2} s, error rate {e:.3}");
            }
            for (k, t) in &d.analysis.tests {
                let _ = writeln!(out, "  {k}: {}", fmt_test(t));
            }
        }
        if !self.claims.is_empty() {
            let _ = writeln!(
                out,
                "The paper's claims (size in the paper's direction, positive = as the paper; p)"
            );
            for (id, text) in CLAIMS {
                if let Some(c) = self.claims.get(id) {
                    let p = c.p.map_or("n/a".to_string(), |p| format!("{p:.2e}"));
                    let _ = writeln!(out, "  {id} {:>+9.3}  p = {p:<9} {text}", c.size);
                }
            }
        }
        let _ = writeln!(
            out,
            "{} trials, robot missed its button in {}, IK not converged in {}; wall time {:.2} s",
            self.n_trials, self.robot_misses, self.ik_failures, self.wall_time_s
        );
        out
    }
}
