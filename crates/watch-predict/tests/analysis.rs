//! The analysis on the committed stimulus fixture (`tests/fixtures/seed0_trimmed`) answered by ten
//! simulated participants (the Dragan-posterior observer): every number of the summary against
//! an independent recomputation from the records, the exclusion rule, the outputs, the
//! configuration's errors and the same bits twice.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use watch_predict::{
    ANALYSIS_SUMMARY_FILE, AnalysisConfig, Design, Error, ExclusionReason, FRACTION_CORRECT_FIGURE,
    HUMAN_VS_METRICS_FIGURE, Measure, Metric, ParticipantTrials, StimulusSet, TABLES_FILE,
    TrialRecord, WatchSummary, analyse, dragan_posterior_observer, simulate_session, write_outputs,
};

const N_PARTICIPANTS: u64 = 10;
const TOL: f64 = 1e-12;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/seed0_trimmed")
}

/// The stimuli and ten simulated participants (`sim00` … `sim09`), made once.
fn data() -> &'static (StimulusSet, Vec<ParticipantTrials>) {
    static DATA: OnceLock<(StimulusSet, Vec<ParticipantTrials>)> = OnceLock::new();
    DATA.get_or_init(|| {
        let set = StimulusSet::load(&fixture()).unwrap();
        let design = Design {
            trials_per_cell: 2,
            catch_trials: 2,
            ..Default::default()
        };
        let dt = set.stimuli[0].dt;
        let observer = dragan_posterior_observer(140.0, dt);
        let participants = (0..N_PARTICIPANTS)
            .map(|p| ParticipantTrials {
                participant: format!("sim{p:02}"),
                records: simulate_session(&design, &set, p, &observer)
                    .unwrap()
                    .records,
            })
            .collect();
        (set, participants)
    })
}

/// Fewer resamples than the default, the same rules.
fn cfg() -> AnalysisConfig {
    AnalysisConfig {
        n_bootstrap: 500,
        ..Default::default()
    }
}

fn summary() -> &'static WatchSummary {
    static S: OnceLock<WatchSummary> = OnceLock::new();
    S.get_or_init(|| {
        let (set, ps) = data();
        analyse(ps, set, &cfg()).unwrap()
    })
}

fn tau(r: &TrialRecord) -> f64 {
    (r.t_press / r.duration).min(1.0)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Every test trial of every participant, by participant.
fn test_trials(ps: &[ParticipantTrials]) -> Vec<(&str, Vec<&TrialRecord>)> {
    ps.iter()
        .map(|p| {
            let t = p.records.iter().filter(|r| !r.catch).collect();
            (p.participant.as_str(), t)
        })
        .collect()
}

#[test]
fn the_simulated_data_are_a_real_test_of_the_analysis() {
    let (set, ps) = data();
    let s = summary();
    assert_eq!(s.counts.participants, 10);
    assert_eq!(s.counts.analysed, 10, "{:?}", s.excluded);
    assert!(s.excluded.is_empty());
    assert_eq!(s.counts.test_trials, 10 * 12);
    assert_eq!(s.counts.catch_trials, 10 * 2);
    assert_eq!(s.stimuli, set.stimuli.len());
    assert_eq!(s.counts.per_participant.len(), ps.len());
    for (pc, p) in s.counts.per_participant.iter().zip(ps) {
        assert_eq!(pc.participant, p.participant);
        assert_eq!(pc.test_trials + pc.catch_trials, p.records.len());
        assert_eq!(pc.excluded, None);
    }
    // the observer is neither always right nor always wrong, nor always at the same time
    let all: Vec<&TrialRecord> = ps.iter().flat_map(|p| &p.records).collect();
    assert!(all.iter().any(|r| !r.catch && !r.correct));
    assert!(all.iter().filter(|r| !r.catch && r.correct).count() > 60);
    let scores: Vec<f64> = s.rollouts.iter().map(|r| r.human_score).collect();
    assert!(scores.iter().any(|&x| (x - scores[0]).abs() > 0.05));
    assert_eq!(
        s.algorithms
            .iter()
            .map(|a| a.algorithm.as_str())
            .collect::<Vec<_>>(),
        ["VAE", "G-VAE", "GLMM"]
    );
    assert_eq!(s.time_grid.len(), 21);
}

#[test]
fn per_rollout_scores_are_the_means_of_their_trials() {
    let (set, ps) = data();
    let s = summary();
    let mut by: BTreeMap<String, Vec<&TrialRecord>> = BTreeMap::new();
    for (_, ts) in test_trials(ps) {
        for r in ts {
            by.entry(r.stimulus.to_string()).or_default().push(r);
        }
    }
    assert_eq!(s.rollouts.len(), by.len());
    assert_eq!(
        s.rollouts.iter().map(|r| r.views).sum::<usize>(),
        s.counts.test_trials
    );
    for r in &s.rollouts {
        let ts = &by[&r.id.to_string()];
        assert_eq!(r.views, ts.len());
        let score: Vec<f64> = ts.iter().map(|t| t.score).collect();
        // the score again from the press, not the stored one
        let rescored: Vec<f64> = ts
            .iter()
            .map(|t| if t.correct { 1.0 - tau(t) } else { 0.0 })
            .collect();
        assert!((r.human_score - mean(&score)).abs() < TOL, "{}", r.id);
        assert!((r.human_score - mean(&rescored)).abs() < TOL, "{}", r.id);
        let acc = ts.iter().filter(|t| t.correct).count() as f64 / ts.len() as f64;
        assert!((r.accuracy - acc).abs() < TOL);
        let taus: Vec<f64> = ts.iter().filter(|t| t.correct).map(|t| tau(t)).collect();
        match r.time_to_correct {
            Some(t) => assert!((t - mean(&taus)).abs() < TOL),
            None => assert!(taus.is_empty()),
        }
        for (g, f) in s.time_grid.iter().zip(&r.fraction_correct_by_time) {
            let n = ts.iter().filter(|t| t.correct && tau(t) <= *g).count();
            assert!((f - n as f64 / ts.len() as f64).abs() < TOL);
        }
        let stim = set.get(&r.id).unwrap();
        assert_eq!(
            (r.eq8, r.posterior, r.lifted),
            (stim.eq8, stim.posterior, stim.lifted)
        );
    }
}

#[test]
fn per_algorithm_intervals_bracket_the_mean_of_participant_means() {
    let (_, ps) = data();
    let s = summary();
    for a in &s.algorithms {
        let mut scores = Vec::new();
        let mut accs = Vec::new();
        let mut pooled = (0usize, 0usize);
        for (_, ts) in test_trials(ps) {
            let mine: Vec<&&TrialRecord> = ts
                .iter()
                .filter(|r| r.stimulus.algorithm == a.algorithm)
                .collect();
            if mine.is_empty() {
                continue;
            }
            scores.push(mean(&mine.iter().map(|r| r.score).collect::<Vec<_>>()));
            let correct = mine.iter().filter(|r| r.correct).count();
            accs.push(correct as f64 / mine.len() as f64);
            pooled = (pooled.0 + correct, pooled.1 + mine.len());
        }
        assert_eq!(a.participants, scores.len());
        assert_eq!(a.trials, pooled.1);
        for (ci, want) in [(&a.human_score, mean(&scores)), (&a.accuracy, mean(&accs))] {
            assert!((ci.mean - want).abs() < TOL, "{}", a.algorithm);
            assert!(ci.low <= ci.mean && ci.mean <= ci.high, "{ci:?}");
            assert_eq!(ci.n, scores.len());
            assert!((ci.high - ci.low - 2.0 * ci.half_width).abs() < TOL);
        }
        if let Some(t) = &a.time_to_correct {
            assert!(t.low <= t.mean && t.mean <= t.high && (0.0..=1.0).contains(&t.mean));
        }
        // the pooled curve rises and ends at the pooled accuracy
        let f = &a.fraction_correct_by_time;
        assert!(f.windows(2).all(|w| w[0] <= w[1]));
        assert!((f[f.len() - 1] - pooled.0 as f64 / pooled.1 as f64).abs() < TOL);
        assert_eq!(
            a.rollouts,
            s.rollouts
                .iter()
                .filter(|r| r.id.algorithm == a.algorithm)
                .count()
        );
    }
}

#[test]
fn comparisons_rest_on_per_participant_differences_recomputed_by_hand() {
    let (_, ps) = data();
    let s = summary();
    assert_eq!(s.comparisons.len(), 4, "two pairs × two measures");
    assert!(s.skipped_comparisons.is_empty());
    for c in &s.comparisons {
        let mut want = Vec::new();
        for (p, ts) in test_trials(ps) {
            let of = |alg: &str| -> Option<f64> {
                let mine: Vec<&&TrialRecord> =
                    ts.iter().filter(|r| r.stimulus.algorithm == alg).collect();
                (!mine.is_empty()).then(|| {
                    let v: Vec<f64> = mine
                        .iter()
                        .map(|r| match c.measure {
                            Measure::HumanScore => r.score,
                            _ => f64::from(u8::from(r.correct)),
                        })
                        .collect();
                    mean(&v)
                })
            };
            if let (Some(x), Some(y)) = (of(&c.a), of(&c.b)) {
                want.push((p.to_string(), x - y));
            }
        }
        assert_eq!(c.participants.len(), want.len());
        for ((p, d), (wp, wd)) in c.participants.iter().zip(&c.differences).zip(&want) {
            assert_eq!(p, wp);
            assert!((d - wd).abs() < TOL, "{p}: {d} vs {wd}");
        }
        let d: Vec<f64> = want.iter().map(|w| w.1).collect();
        assert!((c.difference.mean - mean(&d)).abs() < TOL);
        assert!(c.difference.low <= c.difference.mean && c.difference.mean <= c.difference.high);
        // by rollout: the difference of the mean per-rollout values
        let roll = |alg: &str| -> Vec<f64> {
            s.rollouts
                .iter()
                .filter(|r| r.id.algorithm == alg)
                .map(|r| match c.measure {
                    Measure::HumanScore => r.human_score,
                    _ => r.accuracy,
                })
                .collect()
        };
        let (ra, rb) = (roll(&c.a), roll(&c.b));
        assert_eq!((c.rollouts_a, c.rollouts_b), (ra.len(), rb.len()));
        assert!((c.rollout_difference - (mean(&ra) - mean(&rb))).abs() < TOL);
        // ten participants: every sign pattern; the labellings are enumerated up to 65 536
        assert!(c.p_participant_exact);
        let n = ra.len() + rb.len();
        let labellings = (0..ra.len()).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64);
        assert_eq!(c.p_rollout_exact, labellings <= 65_536.0, "{labellings}");
        for p in [c.p_participant, c.p_rollout] {
            assert!(p > 0.0 && p <= 1.0, "{p}");
        }
        assert_eq!(c.p, c.p_participant.max(c.p_rollout));
        assert!(c.p_holm >= c.p && c.p_holm <= 1.0);
    }
    // Holm by hand: sorted ascending, (m − k) · p, running maximum, capped at 1
    let p: Vec<f64> = s.comparisons.iter().map(|c| c.p).collect();
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut running = 0.0f64;
    for (k, &i) in order.iter().enumerate() {
        running = running.max((p.len() - k) as f64 * p[i]);
        assert!((s.comparisons[i].p_holm - running.min(1.0)).abs() < TOL);
    }
}

/// Average ranks (ties share the mean of the ranks they span), 1-based.
fn hand_ranks(x: &[f64]) -> Vec<f64> {
    x.iter()
        .map(|&v| {
            let below = x.iter().filter(|&&w| w < v).count() as f64;
            let equal = x.iter().filter(|&&w| w == v).count() as f64;
            below + (equal + 1.0) / 2.0
        })
        .collect()
}

#[test]
fn spearman_equals_a_hand_rank_computation() {
    let s = summary();
    assert_eq!(s.agreement.len(), 2);
    let human: Vec<f64> = s.rollouts.iter().map(|r| r.human_score).collect();
    let ties = human.len() - {
        let mut u = human.clone();
        u.sort_by(f64::total_cmp);
        u.dedup();
        u.len()
    };
    assert!(
        ties > 0,
        "the human scores tie (same observer, same rollout): ties are tested"
    );
    for a in &s.agreement {
        let m: Vec<f64> = s
            .rollouts
            .iter()
            .map(|r| match a.metric {
                Metric::Eq8 => r.eq8,
                _ => r.posterior,
            })
            .collect();
        let (rx, ry) = (hand_ranks(&human), hand_ranks(&m));
        let (mx, my) = (mean(&rx), mean(&ry));
        let sxy: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
        let sxx: f64 = rx.iter().map(|a| (a - mx).powi(2)).sum();
        let syy: f64 = ry.iter().map(|b| (b - my).powi(2)).sum();
        let rho = sxy / (sxx * syy).sqrt();
        let b = a.spearman.as_ref().expect("ρ is defined");
        assert!(
            (b.estimate - rho).abs() < 1e-12,
            "{:?}: {} vs {rho}",
            a.metric,
            b.estimate
        );
        assert_eq!(a.rollouts, s.rollouts.len());
        assert_eq!(b.n_resamples, cfg().n_bootstrap);
        assert!(b.n_degenerate < b.n_resamples);
        assert!(-1.0 <= b.lo && b.lo <= b.hi && b.hi <= 1.0, "{b:?}");
        assert!(a.undefined.is_none());
    }
}

/// `participants` with participant `who`'s first `n` catch trials answered wrongly.
fn forge_catches(ps: &[ParticipantTrials], who: usize, n: usize) -> Vec<ParticipantTrials> {
    let mut ps = ps.to_vec();
    for r in ps[who].records.iter_mut().filter(|r| r.catch).take(n) {
        r.choice = 1 - r.answer;
        r.correct = false;
        r.score = 0.0;
    }
    ps
}

#[test]
fn a_participant_with_forged_wrong_catch_answers_is_excluded_and_listed() {
    let (set, ps) = data();
    let who = 3;
    let id = ps[who].participant.clone();
    let n_test = ps[who].records.iter().filter(|r| !r.catch).count();
    let s = analyse(&forge_catches(ps, who, 2), set, &cfg()).unwrap();
    assert_eq!(s.counts.analysed, 9);
    assert_eq!(s.counts.excluded, 1);
    assert_eq!(s.excluded.len(), 1);
    let e = &s.excluded[0];
    assert_eq!((e.participant.as_str(), e.failed_catches), (id.as_str(), 2));
    assert_eq!(e.reason, ExclusionReason::FailedCatches);
    let pc = s
        .counts
        .per_participant
        .iter()
        .find(|p| p.participant == id)
        .unwrap();
    assert_eq!(pc.excluded, Some(ExclusionReason::FailedCatches));
    assert_eq!(pc.failed_catches, 2);
    // nothing of theirs is analysed
    assert_eq!(s.counts.test_trials, summary().counts.test_trials - n_test);
    assert_eq!(
        s.rollouts.iter().map(|r| r.views).sum::<usize>(),
        s.counts.test_trials
    );
    assert!(s.participants.iter().all(|p| p.participant != id));
    assert!(s.comparisons.iter().all(|c| !c.participants.contains(&id)));
    assert_eq!(s.counts.failed_catches, 0);
    // one failed catch trial is below the rule: analysed, counted
    let s = analyse(&forge_catches(ps, who, 1), set, &cfg()).unwrap();
    assert_eq!((s.counts.analysed, s.counts.failed_catches), (10, 1));
    assert!(s.excluded.is_empty());
    assert!(s.tables().contains("(1 failed)"));
    // a stricter rule excludes that one too
    let strict = AnalysisConfig {
        exclude_after_failed_catches: 1,
        ..cfg()
    };
    let s = analyse(&forge_catches(ps, who, 1), set, &strict).unwrap();
    assert_eq!(s.excluded[0].participant, id);
    assert!(s.tables().contains(&id));
    // attentive but screened out before any test trial: excluded for that reason
    let mut early = ps.to_vec();
    early[who].records.retain(|r| r.catch);
    let s = analyse(&early, set, &cfg()).unwrap();
    assert_eq!(s.excluded.len(), 1);
    assert_eq!(
        (s.excluded[0].reason, s.excluded[0].catch_trials),
        (ExclusionReason::NoTestTrials, 2)
    );
    assert_eq!(s.counts.analysed, 9);
}

/// A change to a record.
type Tamper = dyn Fn(&mut TrialRecord);

#[test]
fn records_the_session_could_not_have_written_are_refused() {
    let (set, ps) = data();
    let tamper = |f: &Tamper| {
        let mut ps = ps.to_vec();
        let r = ps[0].records.iter_mut().find(|r| !r.catch).unwrap();
        f(r);
        analyse(&ps, set, &cfg())
    };
    let cases: [(&Tamper, &str); 5] = [
        (&|r| r.score = (r.score + 0.1).min(1.0) + 0.01, "score"),
        (&|r| r.correct = !r.correct, "correct"),
        (&|r| r.t_press = f64::NAN, "t_press"),
        (&|r| r.answer = 1 - r.answer, "answer"),
        (&|r| r.stimulus.index = 999, "not in the stimuli"),
    ];
    for (f, want) in cases {
        match tamper(f) {
            Err(Error::Analysis(msg)) => {
                assert!(msg.contains(want) && msg.contains("sim00"), "{want}: {msg}")
            }
            other => panic!("{want}: {other:?}"),
        }
    }
    let mut twice = ps.to_vec();
    twice[1].participant = twice[0].participant.clone();
    assert!(matches!(analyse(&twice, set, &cfg()), Err(Error::Analysis(m)) if m.contains("twice")));
    assert!(matches!(analyse(&[], set, &cfg()), Err(Error::Analysis(_))));
}

#[test]
fn a_pair_with_an_algorithm_not_shown_is_skipped_and_listed() {
    let (set, ps) = data();
    let c = AnalysisConfig {
        comparisons: vec![
            ["GLMM".into(), "Diffusion".into()],
            ["G-VAE".into(), "VAE".into()],
        ],
        ..cfg()
    };
    let s = analyse(ps, set, &c).unwrap();
    assert_eq!(s.skipped_comparisons.len(), 1);
    assert_eq!(s.skipped_comparisons[0].b, "Diffusion");
    assert!(s.skipped_comparisons[0].reason.contains("Diffusion"));
    assert_eq!(s.comparisons.len(), 2);
    assert!(s.comparisons.iter().all(|k| k.a == "G-VAE" && k.b == "VAE"));
    // a family of two: Holm doubles the smaller p (or caps it)
    let pmin = s.comparisons.iter().map(|k| k.p).fold(1.0, f64::min);
    let hmin = s.comparisons.iter().map(|k| k.p_holm).fold(1.0, f64::min);
    assert!((hmin - (2.0 * pmin).min(1.0)).abs() < TOL);
    assert!(s.tables().contains("skipped"));
}

#[test]
fn tables_mention_every_algorithm_comparison_and_metric() {
    let s = summary();
    let t = s.tables();
    for a in &s.algorithms {
        let row = t
            .lines()
            .find(|l| l.starts_with(&format!("{} ", a.algorithm)))
            .unwrap_or_else(|| panic!("no row of {}:\n{t}", a.algorithm));
        assert!(row.contains(&format!("{:.3}", a.human_score.mean)), "{row}");
    }
    for want in [
        "HUMAN SCORE",
        "ACCURACY",
        "GLMM           vs VAE",
        "GLMM           vs G-VAE",
        "p_holm",
        "Eq. 8 (normalised)",
        "Dragan posterior",
        "./GLMM/0",
        "Excluded: none.",
    ] {
        assert!(t.contains(want), "{want} missing:\n{t}");
    }
    assert_eq!(
        t.lines().filter(|l| l.starts_with("./")).count(),
        s.rollouts.len()
    );
}

#[test]
fn write_outputs_writes_the_summary_tables_and_figures() {
    let s = summary();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("watch");
    write_outputs(&out, s, true).unwrap();
    let back: WatchSummary =
        serde_json::from_slice(&std::fs::read(out.join(ANALYSIS_SUMMARY_FILE)).unwrap()).unwrap();
    assert_eq!(&back, s);
    assert_eq!(
        std::fs::read_to_string(out.join(TABLES_FILE)).unwrap(),
        s.tables()
    );
    for stem in [FRACTION_CORRECT_FIGURE, HUMAN_VS_METRICS_FIGURE] {
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.len() > 2000, "{stem}");
        for a in &s.algorithms {
            assert!(
                svg.contains(&a.algorithm),
                "{stem}: no legend entry {}",
                a.algorithm
            );
        }
        let png = std::fs::read(out.join(format!("{stem}.png"))).unwrap();
        assert!(png.len() > 2000 && &png[1..4] == b"PNG", "{stem}");
    }
    // no figures asked: none written
    let bare = dir.path().join("bare");
    write_outputs(&bare, s, false).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(&bare)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, [ANALYSIS_SUMMARY_FILE, TABLES_FILE]);
}

#[test]
fn a_non_finite_summary_is_refused_before_anything_is_written() {
    let mut s = summary().clone();
    s.rollouts[2].human_score = f64::NAN;
    let dir = tempfile::tempdir().unwrap();
    match write_outputs(dir.path(), &s, true) {
        Err(Error::Analysis(m)) => assert!(m.contains("human_score"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn bad_config_fields_are_typed_errors_naming_the_field() {
    let (set, ps) = data();
    let cases: [(AnalysisConfig, &str); 5] = [
        (
            AnalysisConfig {
                n_permutations: 5,
                ..cfg()
            },
            "n_permutations",
        ),
        (
            AnalysisConfig {
                n_bootstrap: 0,
                ..cfg()
            },
            "n_bootstrap",
        ),
        (
            AnalysisConfig {
                level: 0.0,
                ..cfg()
            },
            "level",
        ),
        (
            AnalysisConfig {
                time_grid_points: 0,
                ..cfg()
            },
            "time_grid_points",
        ),
        (
            AnalysisConfig {
                comparisons: vec![["VAE".into(), "VAE".into()]],
                ..cfg()
            },
            "comparisons",
        ),
    ];
    for (c, want) in cases {
        match analyse(ps, set, &c) {
            Err(e @ Error::AnalysisConfig { field, .. }) => {
                assert_eq!(field, want);
                assert!(e.to_string().contains(want), "{e}");
            }
            other => panic!("{want}: {other:?}"),
        }
    }
}

#[test]
fn the_same_inputs_give_byte_identical_summary_json() {
    let (set, ps) = data();
    let json = |ps: &[ParticipantTrials], c: &AnalysisConfig| {
        serde_json::to_vec_pretty(&analyse(ps, set, c).unwrap()).unwrap()
    };
    let a = json(ps, &cfg());
    assert_eq!(a, json(ps, &cfg()));
    // the participants' order does not matter (they are analysed in id order)
    let mut reversed = ps.to_vec();
    reversed.reverse();
    assert_eq!(a, json(&reversed, &cfg()));
    // what is written is what is computed
    let dir = tempfile::tempdir().unwrap();
    write_outputs(dir.path(), summary(), false).unwrap();
    assert_eq!(
        std::fs::read(dir.path().join(ANALYSIS_SUMMARY_FILE)).unwrap(),
        a
    );
    // another seed: another bootstrap (the tests are exact here, so only the intervals move)
    let other = json(ps, &AnalysisConfig { seed: 1, ..cfg() });
    assert_ne!(a, other);
}
