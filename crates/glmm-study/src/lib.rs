#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod classifier_holdout;
pub mod config;
pub mod demos;
pub mod diagnostics;
pub mod diffusion_actor;
pub mod error;
pub mod figures;
pub mod policies;
pub mod posterior_legibility;
pub mod progress;
pub mod resume;
pub mod rollouts;
pub mod seeds;
pub mod summary;
pub mod tables;
pub mod training;

use std::time::Instant;

use glmm_models::{TrainingSet, WindowConfig};
use serde::Serialize;

pub use config::{ModelTraining, Profile, SelectionConfig, StudyConfig};
pub use policies::{Algorithm, GlmmVariant, Quantile};
pub use resume::{Fingerprint, Resume};
pub use rollouts::{Rollout, Runs};
pub use summary::Summary;
pub use tables::Tables;

pub use error::{Error, Result};

/// Wall times of the phases, seconds (written to `timings.json`, kept out of the summary so the
/// summary is bit-identical for a seed).
#[derive(Serialize, Clone, Debug, Default)]
pub struct Timings {
    /// Phase → seconds, in the order they ran.
    pub phases: Vec<(String, f64)>,
    /// Total.
    pub total_s: f64,
}

/// All rollouts of one algorithm (for `rollouts.json`).
#[derive(Serialize)]
struct AlgorithmRollouts<'a> {
    name: Algorithm,
    rollouts: &'a [Rollout],
}

/// A file-name slug of an algorithm name ("GLMM n-th best (n=2)" → "glmm_n_th_best_n_2").
pub fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('_') {
            s.push('_');
        }
    }
    s.trim_matches('_').to_string()
}

/// How a run uses the machine. No field changes a result: the output files are bit-identical
/// for any `jobs` (only `timings.json` and `provenance.json` differ).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunOptions {
    /// Jobs that run at the same time (each on one core, candle on one compute thread): the
    /// G-VAE trains beside the VAE → classifier chain, and the test rollouts of the algorithms
    /// (and the proposal diagnostics) run `jobs` at a time. 0 means one per available core
    /// ([`study_kit::pool::available_jobs`]).
    pub jobs: usize,
}

impl Default for RunOptions {
    /// One job: everything in order on the calling thread.
    fn default() -> Self {
        Self { jobs: 1 }
    }
}

impl RunOptions {
    /// `jobs`, with 0 resolved to the number of available cores.
    pub fn resolved_jobs(&self) -> usize {
        if self.jobs == 0 {
            study_kit::pool::available_jobs()
        } else {
            self.jobs
        }
    }
}

/// Run the whole study with one job; see the module docs for what is written where, and
/// Resuming for what a run into a folder that holds a previous run's checkpoints checks.
pub fn run(cfg: &StudyConfig) -> Result<Summary> {
    run_with(cfg, &RunOptions::default(), &|_| Box::new(()))
}

/// [`run`] with `opts.jobs` concurrent jobs, reporting each model's training progress to an
/// observer that `observers` makes for it ([`training::ObserverFactory`]: called with "VAE",
/// "G-VAE", "classifier") as well as to the progress bars.
pub fn run_with(
    cfg: &StudyConfig,
    opts: &RunOptions,
    observers: &training::ObserverFactory<'_>,
) -> Result<Summary> {
    cfg.validate()?;
    // A bad `LEGIBLE_ISA` stops the run here, before any work (the kernels would ignore it).
    kernels::isa::from_env()?;
    let jobs = opts.resolved_jobs();
    // Before anything is written: the folder's fingerprint against this configuration.
    let mut resume = Resume::open(cfg)?;
    let t_start = Instant::now();
    let mut timings = Timings::default();
    let mut lap = {
        let mut t = Instant::now();
        move |name: &str, timings: &mut Timings| {
            timings
                .phases
                .push((name.to_string(), t.elapsed().as_secs_f64()));
            t = Instant::now();
        }
    };
    std::fs::create_dir_all(&cfg.out_dir).map_err(|e| crate::error::Error::Io {
        file: cfg.out_dir.clone(),
        action: "create output folder".into(),
        source: e,
    })?;
    // What a killed run left mid-write (its destinations are whole: the writes are atomic).
    for dir in [cfg.out_dir.clone(), cfg.out_dir.join("checkpoints")] {
        study_kit::fs::remove_stale_temporaries(&dir)?;
    }
    let bars = study_kit::progress::Bars::new(cfg.quiet);

    // 1. Demonstrations and the Eq. 8 normaliser.
    let demos = demos::obtain(cfg, &bars.bar(cfg.n_demos as u64, "demos"), &mut resume)?;
    lap("demos", &mut timings);

    // 2. Training.
    let windows = WindowConfig {
        horizon: cfg.vae_model.horizon,
        action_dim: 4,
        n_goals: 2,
    };
    let set = TrainingSet::from_demos(&demos.model_demos, &demos.layout, &windows)?;
    let classifier_data =
        classifier_holdout::classifier_data(cfg.classifier_holdout, &demos, &windows)?;
    let (models, training) = training::train_all(
        cfg,
        &set,
        &classifier_data,
        &mut resume,
        jobs,
        &bars,
        observers,
    )?;
    lap("training", &mut timings);

    // 3. Test rollouts, and the proposal diagnostics, `jobs` at a time.
    let glmm = glmm_models::GlmmConfig {
        n_proposals: cfg.n_proposals,
        action_horizon: cfg.action_horizon,
        ..Default::default()
    };
    let RolloutPhase {
        runs,
        proposals,
        times,
    } = test_rollouts(cfg, &models, &glmm, jobs, &bars)?;
    for (name, secs) in times {
        timings.phases.push((format!("rollouts {name}"), secs));
    }
    lap("rollouts (wall)", &mut timings);

    // 4. Diagnostics, tables, figures, summary.
    let diagnostics = diagnostics::Diagnostics {
        proposals,
        demo_distance: diagnostics::demo_distance(&runs, &demos.paths),
        length_confound: Vec::new(),
        target_choice: Vec::new(),
        paired: Vec::new(),
        posterior_legibility: None,
    };
    let mut tables = tables::build(&runs, &demos.normaliser)?;
    let legibility: Vec<Vec<f64>> = tables
        .algorithms
        .iter()
        .map(|a| a.legibility.clone())
        .collect();
    let diagnostics = diagnostics::Diagnostics {
        length_confound: diagnostics::length_confound(&runs, &legibility),
        target_choice: diagnostics::target_choice(&runs, &demos.normaliser)?,
        paired: diagnostics::paired_comparisons(
            &runs,
            &demos.normaliser,
            Algorithm::GLMM,
            &tables::BASELINES,
        )?,
        posterior_legibility: Some(posterior_legibility::measure(
            &runs,
            &posterior_legibility::calibrate(
                &demos.paths,
                &demos.goals,
                &demos.targets,
                cfg.scene.control.period(),
            )?,
        )?),
        ..diagnostics
    };
    if let Some(p) = &diagnostics.posterior_legibility {
        p.fill(&mut tables);
    }
    let held_out = training.iter().find_map(|t| t.held_out.clone());
    let text = format!(
        "{}\n{}\n{}\n{}{}{}",
        tables.table1(),
        tables.table2(),
        tables.extras(),
        diagnostics.text(),
        demos.summary.modes_text(),
        held_out
            .as_ref()
            .map(|h| h.text("held-out demos (mask/valid)"))
            .unwrap_or_default()
    );
    if !cfg.quiet {
        println!("\n{text}");
    }
    study_kit::fs::write_atomic(&cfg.out_dir.join("tables.txt"), text.as_bytes())?;
    let all: Vec<AlgorithmRollouts<'_>> = runs
        .iter()
        .map(|(&name, rollouts)| AlgorithmRollouts { name, rollouts })
        .collect();
    study_kit::fs::write_json_atomic(&cfg.out_dir.join("rollouts.json"), &all)?;
    let mut env = rollouts::study_env(cfg)?;
    env.reset(seeds::derive(cfg.seed, seeds::Stream::TestReset, 0, 0));
    let sketch = legible_figures::pictures::SceneSketch {
        side: legible_figures::pictures::SideAxis::YZ,
        ..legible_figures::pictures::SceneSketch::two_block(&env)
    };
    for (alg, rs) in &runs {
        figures::fig3_paths(
            alg,
            rs,
            &sketch,
            &cfg.out_dir.join(format!("fig3_{}", slug(&alg.name()))),
        )?;
    }
    figures::fig4_box_plot(&tables, &cfg.out_dir.join("fig4_legibility"))?;
    if let Some(h) = &held_out {
        figures::reliability_diagram(
            h,
            "held-out demos (mask/valid)",
            &cfg.out_dir.join("classifier_reliability"),
        )?;
    }
    lap("tables and figures", &mut timings);

    let summary = Summary::new(&tables, demos.summary.clone(), training, diagnostics, cfg);
    summary.write(&cfg.out_dir.join("summary.json"))?;
    timings.total_s = t_start.elapsed().as_secs_f64();
    study_kit::fs::write_json_atomic(&cfg.out_dir.join("timings.json"), &timings)?;
    // What made the record (commit, build, CPU, instruction set, jobs, wall time): beside
    // summary.json, which stays the same bits on any machine.
    study_kit::Provenance::collect(jobs, timings.total_s).write(&cfg.out_dir)?;
    if !cfg.quiet {
        for (p, s) in &timings.phases {
            println!("{p:<40} {s:8.1} s");
        }
        println!("{:<40} {:8.1} s", "total", timings.total_s);
    }
    Ok(summary)
}

/// One job of the rollout phase.
enum RolloutJob {
    /// The test rollouts of the `k`-th algorithm of the study list (its policy sampling stream).
    Test(usize, Algorithm),
    /// [`diagnostics::proposal_diversity`].
    Proposals,
}

/// What a [`RolloutJob`] gave.
enum RolloutResult {
    Test(Algorithm, Vec<Rollout>, f64),
    Proposals(diagnostics::ProposalDiversity),
}

/// What the rollout phase gives: the runs, the proposal diagnostics and each algorithm's rollout
/// time (seconds, in the study list's order).
struct RolloutPhase {
    runs: Runs,
    proposals: diagnostics::ProposalDiversity,
    times: Vec<(String, f64)>,
}

/// The test rollouts of every algorithm and the proposal diagnostics on `jobs` workers (each with
/// its own environment), the costliest first; results in a fixed order, so they do not depend on
/// `jobs`.
fn test_rollouts(
    cfg: &StudyConfig,
    models: &training::TrainedModels,
    glmm: &glmm_models::GlmmConfig,
    jobs: usize,
    bars: &study_kit::progress::Bars,
) -> Result<RolloutPhase> {
    let mut list = Algorithm::study_list(
        cfg.nth_best,
        cfg.ood_drop_fraction,
        &cfg.other_proposal_counts,
    )?;
    if let Some(d) = &cfg.diffusion {
        list.extend(Algorithm::diffusion_list(d)?);
    }
    let mut todo: Vec<RolloutJob> = list
        .iter()
        .enumerate()
        .map(|(k, &alg)| RolloutJob::Test(k, alg))
        .collect();
    todo.push(RolloutJob::Proposals);
    // Costliest first ([`Algorithm::cost_rank`]; the diagnostics between GLMM and the VAEs):
    // only the wall time depends on this order.
    todo.sort_by_key(|j| match j {
        RolloutJob::Test(k, alg) => (alg.cost_rank(), *k),
        RolloutJob::Proposals => (3, 0),
    });
    let results = study_kit::pool::run_ordered(
        jobs,
        todo.len(),
        || rollouts::study_env(cfg),
        |i, env| -> Result<RolloutResult> {
            let t = Instant::now();
            match todo[i] {
                RolloutJob::Test(k, alg) => {
                    let mut policy = alg.policy(models, glmm, cfg.diffusion.as_ref())?;
                    let name = alg.name();
                    let pb = bars.bar(cfg.n_rollouts as u64, &name);
                    let rs = rollouts::run_rollouts(
                        env,
                        policy.as_mut(),
                        cfg.n_rollouts,
                        cfg.horizon,
                        rollouts::RolloutSeeds::test(cfg.seed, k as u64),
                        Some(&pb),
                    )?;
                    pb.finish_and_clear();
                    Ok(RolloutResult::Test(alg, rs, t.elapsed().as_secs_f64()))
                }
                RolloutJob::Proposals => {
                    Ok(RolloutResult::Proposals(diagnostics::proposal_diversity(
                        env,
                        &models.vae,
                        &models.classifier,
                        glmm.clone(),
                        cfg.seed,
                        10.min(cfg.n_rollouts),
                    )?))
                }
            }
        },
    )?;
    let mut runs = Runs::new();
    let mut times = std::collections::BTreeMap::new();
    let mut proposals = None;
    for r in results {
        match r {
            RolloutResult::Test(alg, rs, secs) => {
                times.insert(alg, secs);
                runs.insert(alg, rs);
            }
            RolloutResult::Proposals(p) => proposals = Some(p),
        }
    }
    let times = list
        .iter()
        .map(|alg| (alg.name(), times.get(alg).copied().unwrap_or(f64::NAN)))
        .collect();
    let proposals = proposals.unwrap_or_else(|| unreachable!("the proposal job always runs"));
    Ok(RolloutPhase {
        runs,
        proposals,
        times,
    })
}
