//! The whole study: Experiments A–D chained as in the paper, run in parallel over observers,
//! analysed, written to disk ([`run_study`]).
//!
//! C starts from the most legible optimised policies of A (DMP) and B (viapoint): those of the
//! observer whose normalised T_subject dropped most between habituation end and optimisation end.
//! D presents the optimised policies of the two observers with the largest drop in A (DMP_1,
//! DMP_2) and in B (VP_1, VP_2), and the straight line S. Asking for C or D therefore runs A and B.
//!
//! Every observer's session is set up by [`ExperimentSession::new`] (the setup the browser
//! experiment uses too); C's and D's sources are [`SourceSession`]s of the ranked A and B sessions.
//!
//! Observers are independent, so sessions run on `threads` worker threads; each session's result
//! depends only on its seeds, so the output is the same for any number of threads.

use std::collections::BTreeMap;
use std::time::Instant;

use crate::analysis;
use crate::config::StudyConfig;
use crate::error::Result;
use crate::experiment::{Experiment, ExperimentSession, PresentedPolicy, SourceSession};
use crate::output::write_outputs;
use crate::policies::{PolicyKind, Robot};
use crate::protocol::Session;
use crate::runner::{Job, Runner, WorldFactory};
use crate::seeds::{BuschStream, seed};
use crate::summary::{
    LabelledPath, PresentationSummary, StudySessions, StudySummary, TransferSummary,
};

/// Indices of `drops` sorted by increasing value (largest drop first).
fn by_drop(drops: &[f64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..drops.len()).collect();
    idx.sort_by(|&a, &b| drops[a].total_cmp(&drops[b]).then(a.cmp(&b)));
    idx
}

/// Runs the study in the world of `cfg.world`.
pub fn run_study(cfg: &StudyConfig) -> Result<StudySummary> {
    let world = cfg.world.clone();
    let factory = move || world.build();
    run_study_with(cfg, &factory)
}

/// Runs the study in any [`ButtonWorld`](crate::ButtonWorld) (one is created per worker thread).
pub fn run_study_with(cfg: &StudyConfig, factory: &WorldFactory<'_>) -> Result<StudySummary> {
    cfg.validate()?;
    let start = Instant::now();
    let threads = cfg.resolved_threads();
    let total_jobs = if cfg.runs(Experiment::A) {
        cfg.observers_ab
    } else {
        0
    } + if cfg.runs(Experiment::B) {
        cfg.observers_ab
    } else {
        0
    } + if cfg.runs(Experiment::C) {
        2 * cfg.observers_c
    } else {
        0
    } + if cfg.runs(Experiment::D) {
        cfg.observers_d
    } else {
        0
    };
    let bar = study_kit::progress::bar(total_jobs as u64, "sessions", cfg.quiet);
    let mut main_robot = Robot::new(cfg.policy.clone(), factory()?)?;
    let buttons = main_robot.buttons();
    let runner = Runner {
        cfg,
        factory,
        threads,
        bar,
        buttons,
    };
    let p = &cfg.protocol;
    let mut sessions = StudySessions::default();
    // Observer i of a group: the group's population sample, its session from the one setup.
    let jobs =
        |experiment: Experiment, sources: &[SourceSession<'_>], n: usize| -> Result<Vec<Job>> {
            let group = experiment.group(sources)?;
            let pop = cfg
                .population
                .sample(n, seed(cfg.seed, BuschStream::Observers, group, 0))?;
            pop.into_iter()
                .enumerate()
                .map(|(i, observer)| {
                    let session = ExperimentSession::new(
                        cfg,
                        experiment,
                        i as u64,
                        sources,
                        &main_robot,
                        observer.clone(),
                    )?;
                    Ok(Job { session, observer })
                })
                .collect()
        };
    // A's and B's analyses rank their observers for C and D (summarise_sessions analyses all).
    let (mut analysis_a, mut analysis_b) = (None, None);
    if cfg.runs(Experiment::A) {
        runner.bar.set_prefix("Experiment A");
        sessions.a = runner.run(&jobs(Experiment::A, &[], cfg.observers_ab)?, &[])?;
        analysis_a = Some(analysis::analyse_learning(
            &sessions.a,
            p.block_size,
            p.habituation_trials,
        ));
    }
    if cfg.runs(Experiment::B) {
        runner.bar.set_prefix("Experiment B");
        sessions.b = runner.run(&jobs(Experiment::B, &[], cfg.observers_ab)?, &[])?;
        analysis_b = Some(analysis::analyse_learning(
            &sessions.b,
            p.block_size,
            p.habituation_trials,
        ));
    }
    let rank_a = analysis_a
        .as_ref()
        .map(|a| by_drop(&a.observer_drop_percent))
        .unwrap_or_default();
    let rank_b = analysis_b
        .as_ref()
        .map(|b| by_drop(&b.observer_drop_percent))
        .unwrap_or_default();
    let source = |experiment: Experiment, observer: usize| SourceSession {
        experiment,
        session: match experiment {
            Experiment::A => &sessions.a[observer],
            _ => &sessions.b[observer],
        },
    };
    if cfg.runs(Experiment::C) {
        runner.bar.set_prefix("Experiment C");
        let mut c_jobs = jobs(
            Experiment::C,
            &[source(Experiment::A, rank_a[0])],
            cfg.observers_c,
        )?;
        c_jobs.extend(jobs(
            Experiment::C,
            &[source(Experiment::B, rank_b[0])],
            cfg.observers_c,
        )?);
        let mut c = runner.run(&c_jobs, &[])?;
        sessions.c_viapoint = c.split_off(cfg.observers_c);
        sessions.c_dmp = c;
    }
    let mut d_sources = BTreeMap::new();
    if cfg.runs(Experiment::D) {
        runner.bar.set_prefix("Experiment D");
        // The two observers with the largest drop in A (DMP_1, DMP_2) and in B (VP_1, VP_2).
        let picks: Vec<(Experiment, usize)> = (rank_a.iter().take(2).map(|&o| (Experiment::A, o)))
            .chain(rank_b.iter().take(2).map(|&o| (Experiment::B, o)))
            .collect();
        let sources: Vec<SourceSession<'_>> = picks.iter().map(|&(e, o)| source(e, o)).collect();
        let d_jobs = jobs(Experiment::D, &sources, cfg.observers_d)?;
        let policies = PresentedPolicy::from_sources(&sources)?;
        let presented = policies
            .iter()
            .map(|p| p.execute_both(&mut main_robot))
            .collect::<Result<Vec<_>>>()?;
        for (p, &(_, o)) in policies.iter().zip(&picks) {
            d_sources.insert(p.label.clone(), o);
        }
        sessions.d = runner.run(&d_jobs, &presented)?;
    }
    runner.bar.finish_and_clear();
    // The summary of the sessions is the one a browser study's export computes: the same function.
    let c_sources = (
        rank_a.first().copied().unwrap_or(0),
        rank_b.first().copied().unwrap_or(0),
    );
    let mut summary = summarise_sessions(cfg, sessions, c_sources, d_sources, &mut main_robot)?;
    summary.wall_time_s = start.elapsed().as_secs_f64();
    if let Some(out) = &cfg.out {
        write_outputs(out, cfg, &summary)?;
    }
    Ok(summary)
}

/// Summarises sessions run elsewhere (people in a browser, through the same
/// [`LearningSession`](crate::LearningSession) / [`PresentationSession`](crate::PresentationSession))
/// with the analysis of [`run_study`]: A and B if they have sessions, C if both of its groups do
/// (`c_sources` = the A and B sessions whose policies C started from), D if it has sessions
/// (`d_sources`: label → source session). The paths of the figures are executed with `robot`.
/// Write the result with [`write_outputs`].
pub fn summarise_sessions(
    cfg: &StudyConfig,
    sessions: StudySessions,
    c_sources: (usize, usize),
    d_sources: BTreeMap<String, usize>,
    robot: &mut Robot,
) -> Result<StudySummary> {
    let p = &cfg.protocol;
    let learn = |s: &[Session]| analysis::analyse_learning(s, p.block_size, p.habituation_trials);
    let a = (!sessions.a.is_empty()).then(|| learn(&sessions.a));
    let b = (!sessions.b.is_empty()).then(|| learn(&sessions.b));
    let mut paths = Vec::new();
    for button in 0..2 {
        let s = robot.execute(PolicyKind::Straight, button, &[])?;
        paths.push(LabelledPath {
            label: "S".into(),
            button,
            tcp: s.tcp,
        });
    }
    for (label, kind, an, ss) in [
        ("DMP", PolicyKind::Dmp, &a, &sessions.a),
        ("VP", PolicyKind::Viapoint, &b, &sessions.b),
    ] {
        if let Some(&best) = an
            .as_ref()
            .and_then(|an| by_drop(&an.observer_drop_percent).first().copied())
            .as_ref()
        {
            for button in 0..2 {
                for (suffix, theta) in [
                    ("initial", &ss[best].initial_theta[button]),
                    ("optimised", &ss[best].final_theta[button]),
                ] {
                    let e = robot.execute(kind, button, theta)?;
                    paths.push(LabelledPath {
                        label: format!("{label} {suffix}"),
                        button,
                        tcp: e.tcp,
                    });
                }
            }
        }
    }
    let c =
        (!sessions.c_dmp.is_empty() && !sessions.c_viapoint.is_empty()).then(|| TransferSummary {
            dmp: learn(&sessions.c_dmp),
            viapoint: learn(&sessions.c_viapoint),
            dmp_source_observer: c_sources.0,
            viapoint_source_observer: c_sources.1,
            dmp_vs_a: analysis::compare_learning(
                &sessions.c_dmp,
                &sessions.a,
                p.block_size,
                p.habituation_trials,
            ),
            viapoint_vs_b: analysis::compare_learning(
                &sessions.c_viapoint,
                &sessions.b,
                p.block_size,
                p.habituation_trials,
            ),
        });
    let d = (!sessions.d.is_empty()).then(|| PresentationSummary {
        analysis: analysis::analyse_presentation(&sessions.d),
        sources: d_sources,
    });
    let all: Vec<&crate::protocol::TrialRecord> = sessions
        .a
        .iter()
        .chain(&sessions.b)
        .chain(&sessions.c_dmp)
        .chain(&sessions.c_viapoint)
        .chain(&sessions.d)
        .flat_map(|s| &s.trials)
        .collect();
    let mut summary = StudySummary {
        seed: cfg.seed,
        a,
        b,
        c,
        d,
        claims: BTreeMap::new(),
        robot_misses: all.iter().filter(|r| !r.robot_ok).count(),
        ik_failures: all.iter().filter(|r| !r.ik_converged).count(),
        n_trials: all.len(),
        wall_time_s: 0.0,
        paths,
        buttons: robot.buttons(),
        home_tcp: robot.home_tcp(),
        sessions,
    };
    summary.claims = crate::paper_claims::claim_figures(&summary);
    Ok(summary)
}
