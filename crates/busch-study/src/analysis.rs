//! The paper's measures (Busch et al. §3.2, §5.2): T_subject normalised by each observer's
//! habituation end, trajectory completion at prediction, errors per block of eight, their values at
//! the key blocks, and the significance tests.
//!
//! * Normalisation: 100 · T_subject / mean(T_subject of the last habituation block), per observer
//!   (so the last habituation block is 100 by definition).
//! * Completion: 100 (1 − (T_robot − T_subject)/T_robot) (glmm-metrics' `trajectory_completion`).
//! * Block values: the mean over observers of each observer's block mean; errors are the mean
//!   number of errors per block.
//! * Tests are two-sided with trial-level samples: the Wilcoxon signed-rank test pairs observer
//!   i's j-th trial of one block with its j-th trial of the other (9 observers × 8 trials = 72
//!   pairs in A and B; the paper's p = 5e-8 is only reachable with trial-level pairs); Mann–Whitney
//!   and Welch compare pooled trials. A test that cannot be computed (e.g. all differences zero)
//!   is reported as `None`.

use std::collections::BTreeMap;

use legible_stats::{self as stats, BoxStats};
use serde::{Deserialize, Serialize};

use crate::protocol::{Session, TrialRecord};

/// Per-observer derived series of one session.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SessionSeries {
    /// T_subject per trial (s).
    pub t_subject: Vec<f64>,
    /// T_robot per trial (s).
    pub t_robot: Vec<f64>,
    /// Normalised T_subject per trial (last habituation block = 100).
    pub normalised: Vec<f64>,
    /// Completion at prediction per trial (%).
    pub completion: Vec<f64>,
    /// Errors per trial (0 or 1): δ_buttons of Eq. 1, the observer's button differs from the one
    /// the robot pressed (a trial in which the robot pressed no button is an error).
    pub errors: Vec<f64>,
    /// Trials in which the robot pressed no button or the wrong one (0 or 1); part of `errors`.
    #[serde(default)]
    pub robot_misses: Vec<f64>,
}

/// Computes the series of one session; `norm_block` is the (0-based) block normalised to 100.
pub fn session_series(session: &Session, block: usize, norm_block: usize) -> SessionSeries {
    let t_subject: Vec<f64> = session.trials.iter().map(|r| r.t_subject).collect();
    let t_robot: Vec<f64> = session.trials.iter().map(|r| r.t_robot).collect();
    let lo = (norm_block * block).min(t_subject.len());
    let hi = ((norm_block + 1) * block).min(t_subject.len());
    let base = mean(&t_subject[lo..hi]);
    SessionSeries {
        normalised: t_subject.iter().map(|t| 100.0 * t / base).collect(),
        completion: session.trials.iter().map(completion).collect(),
        errors: session
            .trials
            .iter()
            .map(|r| f64::from(u8::from(r.error)))
            .collect(),
        robot_misses: session
            .trials
            .iter()
            .map(|r| f64::from(u8::from(!r.robot_ok)))
            .collect(),
        t_subject,
        t_robot,
    }
}

fn completion(r: &TrialRecord) -> f64 {
    // T_robot > 0 and T_subject >= 0 hold for every recorded trial; NaN marks a broken record.
    glmm_metrics::trajectory_completion(r.t_robot, r.t_subject).unwrap_or(f64::NAN)
}

/// Mean of `x` (glmm-metrics' `mean_std`); NaN when empty or when a value is not finite (a NaN
/// marks a broken record).
fn mean(x: &[f64]) -> f64 {
    glmm_metrics::mean_std(x, 0).map_or(f64::NAN, |m| m.mean)
}

/// Sample standard deviation (ddof = 1, glmm-metrics' `mean_std`); 0 for fewer than two values,
/// NaN when a value is not finite.
fn std(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    glmm_metrics::mean_std(x, 1).map_or(f64::NAN, |m| m.std)
}

/// A key block: its label ("1-8", …) and the measures there.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct KeyBlock {
    /// 1-based trial range, e.g. "25-32".
    pub label: String,
    /// 0-based block index.
    pub block: usize,
    /// Mean normalised T_subject.
    pub normalised_t_subject: f64,
    /// Standard deviation over observers of their block means.
    pub normalised_t_subject_std: f64,
    /// Mean T_subject (s).
    pub t_subject: f64,
    /// Mean completion at prediction (%).
    pub completion: f64,
    /// Standard deviation over observers of their block completion.
    pub completion_std: f64,
    /// Mean errors per block.
    pub errors: f64,
    /// Mean robot misses per block (trials in which the robot pressed no button or the wrong
    /// one; they are counted in `errors` too).
    #[serde(default)]
    pub robot_misses: f64,
    /// Box statistics of the trial-level normalised T_subject.
    pub boxplot: Option<BoxStats>,
}

/// A two-sided test result (`None` if it could not be computed).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Test {
    /// Test statistic.
    pub statistic: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

fn to_test(r: legible_stats::Result<stats::TestResult>) -> Option<Test> {
    r.ok().map(|t| Test {
        statistic: t.statistic,
        p_value: t.p_value,
    })
}

/// Analysis of one learning experiment (A, B or one arm of C).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct LearningAnalysis {
    /// Number of observers.
    pub n_observers: usize,
    /// Block means over observers (one value per block of eight).
    pub blocks: BlockMeans,
    /// Mean normalised T_subject per trial (learning curve), and its standard deviation.
    pub curve: Vec<f64>,
    /// Standard deviation of the learning curve over observers.
    pub curve_std: Vec<f64>,
    /// The key blocks 1–8, 25–32, 33–40, 81–88, 121–128 (for the default schedule).
    pub key_blocks: Vec<KeyBlock>,
    /// 0-based index of the last habituation block (the block normalised to 100).
    #[serde(default)]
    pub habituation_end_block: usize,
    /// Change of normalised T_subject from habituation end to optimisation end (%).
    pub optimisation_change_percent: f64,
    /// Change of normalised T_subject from the first block to habituation end (%).
    pub habituation_change_percent: f64,
    /// Named p-values.
    pub tests: BTreeMap<String, Option<Test>>,
    /// Per observer: change of normalised T_subject from habituation end to the last block.
    pub observer_drop_percent: Vec<f64>,
}

/// Block means of the measures.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct BlockMeans {
    /// Normalised T_subject.
    pub normalised_t_subject: Vec<f64>,
    /// T_subject (s).
    pub t_subject: Vec<f64>,
    /// T_robot (s).
    pub t_robot: Vec<f64>,
    /// Completion at prediction (%).
    pub completion: Vec<f64>,
    /// Errors per block.
    pub errors: Vec<f64>,
    /// Robot misses per block (part of `errors`).
    #[serde(default)]
    pub robot_misses: Vec<f64>,
}

fn block_slice(x: &[f64], block: usize, b: usize) -> &[f64] {
    let lo = (b * block).min(x.len());
    let hi = ((b + 1) * block).min(x.len());
    &x[lo..hi]
}

/// Pooled trial values of block `b` over all series.
fn pooled(
    series: &[SessionSeries],
    pick: fn(&SessionSeries) -> &Vec<f64>,
    block: usize,
    b: usize,
) -> Vec<f64> {
    series
        .iter()
        .flat_map(|s| block_slice(pick(s), block, b).iter().copied())
        .collect()
}

/// Key blocks of a schedule: first, last habituation, first optimisation, middle of the
/// optimisation (81–88 for the paper's schedule) and last.
pub fn key_block_indices(habituation_blocks: usize, n_blocks: usize) -> Vec<usize> {
    let opt = n_blocks.saturating_sub(habituation_blocks);
    let mut v = vec![0, habituation_blocks.saturating_sub(1)];
    if opt > 0 {
        v.push(habituation_blocks);
        v.push(habituation_blocks + opt / 2);
        v.push(n_blocks - 1);
    }
    v.dedup();
    v
}

/// Analyses the sessions of one learning experiment.
pub fn analyse_learning(
    sessions: &[Session],
    block: usize,
    habituation_trials: usize,
) -> LearningAnalysis {
    let hab_blocks = habituation_trials / block;
    let norm_block = hab_blocks - 1;
    let series: Vec<SessionSeries> = sessions
        .iter()
        .map(|s| session_series(s, block, norm_block))
        .collect();
    let n_trials = series.iter().map(|s| s.t_subject.len()).min().unwrap_or(0);
    let n_blocks = n_trials / block;
    let block_mean = |pick: fn(&SessionSeries) -> &Vec<f64>, b: usize, sum: bool| -> Vec<f64> {
        series
            .iter()
            .map(|s| {
                let x = block_slice(pick(s), block, b);
                if sum { x.iter().sum() } else { mean(x) }
            })
            .collect()
    };
    let mut blocks = BlockMeans::default();
    for b in 0..n_blocks {
        blocks
            .normalised_t_subject
            .push(mean(&block_mean(|s| &s.normalised, b, false)));
        blocks
            .t_subject
            .push(mean(&block_mean(|s| &s.t_subject, b, false)));
        blocks
            .t_robot
            .push(mean(&block_mean(|s| &s.t_robot, b, false)));
        blocks
            .completion
            .push(mean(&block_mean(|s| &s.completion, b, false)));
        blocks
            .errors
            .push(mean(&block_mean(|s| &s.errors, b, true)));
        blocks
            .robot_misses
            .push(mean(&block_mean(|s| &s.robot_misses, b, true)));
    }
    let curve_vals = |i: usize| -> Vec<f64> { series.iter().map(|s| s.normalised[i]).collect() };
    let curve = (0..n_trials).map(|i| mean(&curve_vals(i))).collect();
    let curve_std = (0..n_trials).map(|i| std(&curve_vals(i))).collect();
    let key_blocks = key_block_indices(hab_blocks, n_blocks)
        .into_iter()
        .filter(|&b| b < n_blocks)
        .map(|b| {
            let norm = block_mean(|s| &s.normalised, b, false);
            let comp = block_mean(|s| &s.completion, b, false);
            KeyBlock {
                label: format!("{}-{}", b * block + 1, (b + 1) * block),
                block: b,
                normalised_t_subject: mean(&norm),
                normalised_t_subject_std: std(&norm),
                t_subject: blocks.t_subject[b],
                completion: mean(&comp),
                completion_std: std(&comp),
                errors: blocks.errors[b],
                robot_misses: blocks.robot_misses[b],
                boxplot: stats::box_stats(&pooled(&series, |s| &s.normalised, block, b)).ok(),
            }
        })
        .collect();
    let mut tests = BTreeMap::new();
    let last = n_blocks.saturating_sub(1);
    let pair = |pick: fn(&SessionSeries) -> &Vec<f64>, a: usize, b: usize| -> Option<Test> {
        let x = pooled(&series, pick, block, a);
        let y = pooled(&series, pick, block, b);
        if x.len() != y.len() || x.is_empty() {
            return None;
        }
        to_test(stats::wilcoxon_signed_rank(&x, &y))
    };
    if n_blocks > hab_blocks {
        tests.insert(
            "wilcoxon_t_subject_habituation_end_vs_optimisation_end".into(),
            pair(|s| &s.normalised, norm_block, last),
        );
        tests.insert(
            "wilcoxon_completion_habituation_end_vs_optimisation_end".into(),
            pair(|s| &s.completion, norm_block, last),
        );
        tests.insert(
            "wilcoxon_errors_habituation_end_vs_optimisation_end".into(),
            pair(|s| &s.errors, norm_block, last),
        );
    }
    if norm_block > 0 {
        tests.insert(
            "wilcoxon_t_subject_start_vs_habituation_end".into(),
            pair(|s| &s.normalised, 0, norm_block),
        );
    }
    let at = |b: usize| {
        blocks
            .normalised_t_subject
            .get(b)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let observer_drop_percent = series
        .iter()
        .map(|s| mean(block_slice(&s.normalised, block, last)) - 100.0)
        .collect();
    LearningAnalysis {
        n_observers: sessions.len(),
        habituation_end_block: norm_block,
        optimisation_change_percent: at(last) - 100.0,
        habituation_change_percent: 100.0 * (at(norm_block) - at(0)) / at(0),
        blocks,
        curve,
        curve_std,
        key_blocks,
        tests,
        observer_drop_percent,
    }
}

/// Mann–Whitney U comparisons of two learning experiments (C against A or B) on the raw
/// T_subject and on completion, in the first and the last block (pooled trials).
pub fn compare_learning(
    new: &[Session],
    old: &[Session],
    block: usize,
    habituation_trials: usize,
) -> BTreeMap<String, Option<Test>> {
    let norm = habituation_trials / block - 1;
    let sn: Vec<SessionSeries> = new.iter().map(|s| session_series(s, block, norm)).collect();
    let so: Vec<SessionSeries> = old.iter().map(|s| session_series(s, block, norm)).collect();
    let n_blocks = sn
        .iter()
        .chain(&so)
        .map(|s| s.t_subject.len() / block)
        .min()
        .unwrap_or(0);
    let mut out = BTreeMap::new();
    if n_blocks == 0 {
        return out;
    }
    for (name, b) in [
        ("first_block", 0),
        ("habituation_end", norm),
        ("last_block", n_blocks - 1),
    ] {
        let tx = pooled(&sn, |s| &s.t_subject, block, b);
        let ty = pooled(&so, |s| &s.t_subject, block, b);
        out.insert(
            format!("mann_whitney_t_subject_{name}"),
            to_test(stats::mann_whitney_u(&tx, &ty)),
        );
        let cx = pooled(&sn, |s| &s.completion, block, b);
        let cy = pooled(&so, |s| &s.completion, block, b);
        out.insert(
            format!("mann_whitney_completion_{name}"),
            to_test(stats::mann_whitney_u(&cx, &cy)),
        );
    }
    out
}

/// Experiment D measures for one trajectory family (DMP, VP or S).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct FamilyStats {
    /// Family label.
    pub family: String,
    /// Number of trials pooled.
    pub n_trials: usize,
    /// Mean T_subject (s).
    pub t_subject: f64,
    /// Standard deviation of T_subject (s).
    pub t_subject_std: f64,
    /// Mean completion at prediction (%).
    pub completion: f64,
    /// Error rate (errors per trial).
    pub error_rate: f64,
    /// Box statistics of T_subject.
    pub boxplot: Option<BoxStats>,
}

/// Analysis of Experiment D.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PresentationAnalysis {
    /// Number of observers.
    pub n_observers: usize,
    /// Per family (trials of both buttons and both members pooled, e.g. DMP_1 and DMP_2).
    pub families: Vec<FamilyStats>,
    /// Per label (DMP_1, DMP_2, VP_1, VP_2, S): mean T_subject and error rate.
    pub labels: BTreeMap<String, (f64, f64)>,
    /// Welch tests between families on T_subject and errors, and Wilcoxon between buttons.
    pub tests: BTreeMap<String, Option<Test>>,
}

/// The family of a label: the part before `_` ("DMP_1" → "DMP").
pub(crate) fn family(label: &str) -> &str {
    label.split('_').next().unwrap_or(label)
}

/// Analyses Experiment D.
pub fn analyse_presentation(sessions: &[Session]) -> PresentationAnalysis {
    let mut fams: Vec<String> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    for r in sessions.iter().flat_map(|s| &s.trials) {
        if !fams.iter().any(|f| f == family(&r.label)) {
            fams.push(family(&r.label).to_string());
        }
        if !labels.contains(&r.label) {
            labels.push(r.label.clone());
        }
    }
    // A fixed order (the paper's: viapoint, DMP, straight; others after, by name), not the order
    // of first appearance, so the test names and table rows do not depend on the random schedule.
    let rank = |f: &str| match f {
        "VP" => 0,
        "DMP" => 1,
        "S" => 2,
        _ => 3,
    };
    fams.sort_by(|a, b| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
    let select = |pred: &dyn Fn(&TrialRecord) -> bool, val: fn(&TrialRecord) -> f64| -> Vec<f64> {
        sessions
            .iter()
            .flat_map(|s| &s.trials)
            .filter(|r| pred(r))
            .map(val)
            .collect()
    };
    let err = |r: &TrialRecord| f64::from(u8::from(r.error));
    let families = fams
        .iter()
        .map(|f| {
            let in_f = |r: &TrialRecord| family(&r.label) == f;
            let t = select(&in_f, |r| r.t_subject);
            FamilyStats {
                family: f.clone(),
                n_trials: t.len(),
                t_subject: mean(&t),
                t_subject_std: std(&t),
                completion: mean(&select(&in_f, completion)),
                error_rate: mean(&select(&in_f, err)),
                boxplot: stats::box_stats(&t).ok(),
            }
        })
        .collect();
    let labels_map = labels
        .iter()
        .map(|l| {
            let is_l = |r: &TrialRecord| &r.label == l;
            (
                l.clone(),
                (
                    mean(&select(&is_l, |r| r.t_subject)),
                    mean(&select(&is_l, err)),
                ),
            )
        })
        .collect();
    let mut tests = BTreeMap::new();
    for (i, a) in fams.iter().enumerate() {
        for b in &fams[i + 1..] {
            let fa = |r: &TrialRecord| family(&r.label) == a;
            let fb = |r: &TrialRecord| family(&r.label) == b;
            tests.insert(
                format!("welch_t_subject_{a}_vs_{b}"),
                to_test(stats::welch_t_test(
                    &select(&fa, |r| r.t_subject),
                    &select(&fb, |r| r.t_subject),
                )),
            );
            tests.insert(
                format!("welch_errors_{a}_vs_{b}"),
                to_test(stats::welch_t_test(&select(&fa, err), &select(&fb, err))),
            );
        }
    }
    // Buttons: per observer mean T_subject for each button, paired.
    let per_button = |b: usize| -> Vec<f64> {
        sessions
            .iter()
            .map(|s| {
                let v: Vec<f64> = s
                    .trials
                    .iter()
                    .filter(|r| r.button == b)
                    .map(|r| r.t_subject)
                    .collect();
                mean(&v)
            })
            .collect()
    };
    tests.insert(
        "wilcoxon_t_subject_red_vs_yellow".into(),
        to_test(stats::wilcoxon_signed_rank(&per_button(0), &per_button(1))),
    );
    PresentationAnalysis {
        n_observers: sessions.len(),
        families,
        labels: labels_map,
        tests,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_blocks_of_the_paper_schedule() {
        // 32 habituation + 96 optimisation trials in blocks of 8: 1-8, 25-32, 33-40, 81-88, 121-128.
        assert_eq!(key_block_indices(4, 16), vec![0, 3, 4, 10, 15]);
        assert_eq!(key_block_indices(1, 1), vec![0]);
    }

    #[test]
    fn presentation_families_are_in_a_fixed_order_whatever_comes_first() {
        use crate::observer::ObserverParams;
        use crate::protocol::{Phase, Session, TrialRecord};
        let rec = |trial: usize, label: &str, t_subject: f64| TrialRecord {
            trial,
            phase: Phase::Presentation,
            button: trial % 2,
            label: label.into(),
            t_robot: 2.0,
            robot_ok: true,
            t_subject,
            pressed: trial % 2,
            error: false,
            predicted: true,
            jerk: 0.0,
            ik_converged: true,
            cost: None,
        };
        let session = |labels: &[&str]| Session {
            observer: ObserverParams::default(),
            kind: None,
            trials: labels
                .iter()
                .enumerate()
                .map(|(i, l)| rec(i, l, 1.0 + i as f64 * 0.1))
                .collect(),
            initial_theta: vec![],
            final_theta: vec![],
            alpha: vec![],
        };
        let a = analyse_presentation(&[session(&["S", "DMP_1", "VP_2", "S", "DMP_2", "VP_1"])]);
        let b = analyse_presentation(&[session(&["VP_1", "S", "DMP_2", "VP_2", "DMP_1", "S"])]);
        let names = |p: &PresentationAnalysis| -> Vec<String> {
            p.families.iter().map(|f| f.family.clone()).collect()
        };
        assert_eq!(names(&a), ["VP", "DMP", "S"]);
        assert_eq!(names(&b), ["VP", "DMP", "S"]);
        let keys = |p: &PresentationAnalysis| -> Vec<String> { p.tests.keys().cloned().collect() };
        assert_eq!(keys(&a), keys(&b));
        assert!(a.tests.contains_key("welch_t_subject_DMP_vs_S"));
    }

    #[test]
    fn family_strips_the_index() {
        assert_eq!(family("DMP_1"), "DMP");
        assert_eq!(family("S"), "S");
    }
}
