#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod config;
pub mod demos;
pub mod diagnostics;
pub mod error;
pub mod figures;
pub mod policies;
pub mod progress;
pub mod resume;
pub mod rollouts;
pub mod seeds;
pub mod summary;
pub mod tables;
pub mod training;

use std::time::Instant;

use glmm_models::{TrainingSet, WindowConfig};
use glmm_sim::{TwoBlockConfig, TwoBlockEnv};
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

/// Run the whole study; see the module docs for what is written where, and Resuming for what a
/// run into a folder that holds a previous run's checkpoints checks.
pub fn run(cfg: &StudyConfig) -> Result<Summary> {
    run_with(cfg, &mut ())
}

/// [`run`], reporting the training progress of the VAE, the G-VAE and the classifier (in that
/// order, one [`glmm_models::FitObserver::on_start`] each) to `observer` as well as to the
/// progress bar.
pub fn run_with(cfg: &StudyConfig, observer: &mut dyn glmm_models::FitObserver) -> Result<Summary> {
    cfg.validate()?;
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

    // 1. Demonstrations and the Eq. 8 normaliser.
    let demos = demos::obtain(
        cfg,
        &study_kit::progress::bar(cfg.n_demos as u64, "demos", cfg.quiet),
        &mut resume,
    )?;
    lap("demos", &mut timings);

    // 2. Training.
    let windows = WindowConfig {
        horizon: cfg.vae_model.horizon,
        action_dim: 4,
        n_goals: 2,
    };
    let set = TrainingSet::from_demos(&demos.model_demos, &demos.layout, &windows)?;
    let mut env = TwoBlockEnv::new(TwoBlockConfig {
        horizon: cfg.horizon,
        ..TwoBlockConfig::default()
    })?;
    let (models, training) =
        training::train_all(cfg, &set, &demos.lengths(), &mut env, &mut resume, observer)?;
    lap("training", &mut timings);

    // 3. Test rollouts.
    let glmm = glmm_models::GlmmConfig {
        n_proposals: cfg.n_proposals,
        action_horizon: cfg.action_horizon,
        ..Default::default()
    };
    let mut runs = Runs::new();
    // The policy sampling stream of an algorithm is its index in the study list.
    for (k, alg) in Algorithm::study_list(cfg.nth_best, cfg.ood_drop_fraction)?
        .into_iter()
        .enumerate()
    {
        let mut policy = alg.policy(&models.vae, &models.gvae, &models.classifier, &glmm)?;
        let name = alg.name();
        let pb = study_kit::progress::bar(cfg.n_rollouts as u64, &name, cfg.quiet);
        let rs = rollouts::run_rollouts(
            &mut env,
            policy.as_mut(),
            cfg.n_rollouts,
            cfg.horizon,
            rollouts::RolloutSeeds::test(cfg.seed, k as u64),
            Some(&pb),
        )?;
        pb.finish_and_clear();
        runs.insert(alg, rs);
        lap(&format!("rollouts {name}"), &mut timings);
    }

    // 4. Diagnostics, tables, figures, summary.
    let diagnostics = diagnostics::Diagnostics {
        proposals: diagnostics::proposal_diversity(
            &mut env,
            &models.vae,
            &models.classifier,
            glmm.clone(),
            cfg.seed,
            10.min(cfg.n_rollouts),
        )?,
        demo_distance: diagnostics::demo_distance(&runs, &demos.paths),
        length_confound: Vec::new(),
        target_choice: Vec::new(),
        paired: Vec::new(),
    };
    let tables = tables::build(&runs, &demos.normaliser)?;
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
        ..diagnostics
    };
    let text = format!(
        "{}\n{}\n{}\n{}{}",
        tables.table1(),
        tables.table2(),
        tables.extras(),
        diagnostics.text(),
        demos.summary.modes_text()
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
    lap("tables and figures", &mut timings);

    let summary = Summary::new(&tables, demos.summary.clone(), training, diagnostics, cfg);
    summary.write(&cfg.out_dir.join("summary.json"))?;
    timings.total_s = t_start.elapsed().as_secs_f64();
    study_kit::fs::write_json_atomic(&cfg.out_dir.join("timings.json"), &timings)?;
    if !cfg.quiet {
        for (p, s) in &timings.phases {
            println!("{p:<40} {s:8.1} s");
        }
        println!("{:<40} {:8.1} s", "total", timings.total_s);
    }
    Ok(summary)
}
