//! The study as a one-way pipeline: [`run_study`] calls one phase function after the other, each
//! given the parts of the [`StudyConfig`] it uses, and each file imports only the files of the
//! phases before it.
//!
//! | phase | function | file |
//! |---|---|---|
//! | 0. check the config, the instruction set and the folder's fingerprint | [`open_output`] | `config.rs`, `resume.rs` |
//! | 1. demonstrations and the Eq. 8 normaliser | [`demos::obtain_from`] | `demos.rs` |
//! | 2. windows of the models (widths from the demos) and the classifier's hold-out | [`windows`], [`classifier_holdout::classifier_data`] | `classifier_holdout.rs` |
//! | 3. training: VAE, G-VAE, classifier, then the other algorithm families (the diffusion actor) | [`train`] | `training.rs` (the loop), `evaluation.rs` (checkpoint selection, the trainer's evaluation hook), `diffusion_actor.rs` |
//! | 4. test rollouts of every family's algorithms and the proposal diagnostics | [`test_rollouts`] | `policies.rs` (algorithms, [`AlgorithmFamily`]), `rollouts.rs` |
//! | 5. tables and diagnostics | [`analyse`] | `tables.rs`, `diagnostics.rs`, `posterior_legibility.rs` |
//! | 6. `tables.txt`, `rollouts.json`, `replays.safetensors`, figures | [`write_outputs`] | `figures.rs`, `legible-replay` |
//! | 7. `summary.json`, `failure_anatomy.json`, `timings.json`, `provenance.json` | [`run_study`] | `summary.rs`, `failure_anatomy.rs` |
//!
//! Before phase 0, a fresh output folder may be given another finished run's checkpoints
//! (`checkpoints_from.rs`, [`crate::CheckpointSource`]); the phases then resume every model at its
//! last epoch.
//!
//! The algorithm families: the paper's ([`PaperAlgorithms`]: VAE, G-VAE, GLMM and its variants on
//! [`TrainedModels`]) and, with [`StudyConfig::diffusion`], the diffusion actor's
//! ([`DiffusionAlgorithms`]). Their algorithms are listed in that order, so an algorithm's index
//! (its policy stream) does not depend on the families after it.

use std::path::Path;
use std::time::Instant;

use glmm_models::{GlmmConfig, TrainingSet, VaeConfig, WindowConfig};
use glmm_sim::TwoBlockConfig;
use serde::Serialize;
use study_kit::progress::Bars;

use crate::classifier_holdout::{self, ClassifierData, WindowAccuracy};
use crate::config::{DiffusionStudyConfig, ModelTraining, StudyConfig};
use crate::demos::{self, DemoSource, StudyDemos};
use crate::diagnostics::{self, Diagnostics, ProposalDiversity};
use crate::diffusion_actor::{self, DiffusionAlgorithms, DiffusionModels};
use crate::error::{Error, Result};
use crate::evaluation::{self, EvalSettings};
use crate::failure_anatomy;
use crate::figures::{self, slug};
use crate::policies::{Algorithm, AlgorithmFamily, PaperAlgorithms};
use crate::posterior_legibility;
use crate::resume::Resume;
use crate::rollouts::{self, Rollout, RolloutSeeds, Runs};
use crate::seeds::{self, Stream};
use crate::summary::Summary;
use crate::tables::{self, Tables};
use crate::training::{self, ObserverFactory, TrainedModels, TrainingContext, TrainingSummary};

/// Wall times of the phases, seconds (written to `timings.json`, kept out of the summary so the
/// summary is bit-identical for a seed).
#[derive(Serialize, Clone, Debug, Default)]
pub struct Timings {
    /// Phase → seconds, in the order they ran.
    pub phases: Vec<(String, f64)>,
    /// Total.
    pub total_s: f64,
}

/// Run the whole study with `jobs` concurrent jobs (≥ 1), reporting each model's training to an
/// observer `observers` makes for it; see the crate docs for what is written where.
pub fn run_study(
    cfg: &StudyConfig,
    jobs: usize,
    observers: &ObserverFactory<'_>,
) -> Result<Summary> {
    let mut resume = open_output(cfg)?;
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
    let bars = Bars::new(cfg.quiet);

    // 1. Demonstrations and the Eq. 8 normaliser.
    let demos = demos::obtain_from(
        &DemoSource::of(cfg),
        &bars.bar(cfg.n_demos as u64, "demos"),
        &mut resume,
    )?;
    lap("demos", &mut timings);

    // 2. The models' windows, the classifier's data.
    let windows = windows(&demos, cfg.vae_model.horizon);
    let set = TrainingSet::from_demos(&demos.model_demos, &demos.layout, &windows)?;
    let classifier_data =
        classifier_holdout::classifier_data(cfg.classifier_holdout, &demos, &windows)?;

    // 3. Training.
    let glmm = GlmmConfig {
        n_proposals: cfg.n_proposals,
        action_horizon: cfg.action_horizon,
        ..Default::default()
    };
    let ckpt_dir = cfg.out_dir.join("checkpoints");
    let ctx = TrainingContext {
        seed: cfg.seed,
        quiet: cfg.quiet,
        ckpt_dir: &ckpt_dir,
        bars: &bars,
        observers,
    };
    let (models, training) = train(
        &ctx,
        &TrainingPlan::of(cfg),
        &glmm,
        &EvalSettings::of(cfg),
        &set,
        &classifier_data,
        &mut resume,
        jobs,
    )?;
    lap("training", &mut timings);

    // 4. Test rollouts of every family, and the proposal diagnostics, `jobs` at a time.
    let paper = PaperAlgorithms::new(
        &models.paper,
        glmm.clone(),
        Algorithm::study_list(
            cfg.nth_best,
            cfg.ood_drop_fraction,
            &cfg.other_proposal_counts,
        )?,
    );
    let diffusion = match (&cfg.diffusion, &models.diffusion) {
        (Some(d), Some(m)) => Some(DiffusionAlgorithms::new(
            m,
            &models.paper.classifier,
            d,
            cfg.action_horizon,
        )?),
        _ => None,
    };
    let mut families: Vec<&dyn AlgorithmFamily> = vec![&paper];
    if let Some(d) = &diffusion {
        families.push(d);
    }
    let phase = test_rollouts(
        &families,
        &TestRollouts::of(cfg),
        &models.paper,
        &glmm,
        jobs,
        &bars,
    )?;
    for (name, secs) in phase.times {
        timings.phases.push((format!("rollouts {name}"), secs));
    }
    lap("rollouts (wall)", &mut timings);
    let runs = phase.runs;

    // 5–6. Tables, diagnostics, figures.
    let (tables, diagnostics) =
        analyse(&runs, &demos, phase.proposals, cfg.scene.control.period())?;
    let held_out = training.iter().find_map(|t| t.held_out.clone());
    write_outputs(
        &Outputs::of(cfg),
        &runs,
        &tables,
        &diagnostics,
        &demos,
        held_out.as_ref(),
    )?;
    lap("tables and figures", &mut timings);

    // 7. The summary and the record of the run.
    let summary = Summary::new(&tables, demos.summary.clone(), training, diagnostics, cfg);
    summary.write(&cfg.out_dir.join("summary.json"))?;
    // How each failed rollout failed, read back from the records just written.
    failure_anatomy::write(&cfg.out_dir)?;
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

/// Phase 0: check `cfg` and the `LEGIBLE_ISA` switch, compare the output folder's fingerprint
/// with `cfg` (before anything is written), create the folder and remove what a killed run left
/// mid-write.
///
/// # Errors
/// A bad field, a bad `LEGIBLE_ISA`, a folder produced with another configuration, an I/O
/// error.
pub(crate) fn open_output(cfg: &StudyConfig) -> Result<Resume> {
    cfg.validate()?;
    // A bad `LEGIBLE_ISA` stops the run here, before any work (the kernels would ignore it).
    kernels::isa::from_env()?;
    // A demos file of another cube count than `goals` is refused before the folder is touched
    // (robomimic's `CubeCount` names the file, the first demo of another count and both counts).
    if let Some(p) = &cfg.demos_path {
        robomimic::Dataset::read_n_cubes(p, cfg.goals)?;
    }
    let resume = Resume::open(cfg)?;
    create_dir(&cfg.out_dir, "create output folder")?;
    // What a killed run left mid-write (its destinations are whole: the writes are atomic).
    for dir in [cfg.out_dir.clone(), cfg.out_dir.join("checkpoints")] {
        study_kit::fs::remove_stale_temporaries(&dir)?;
    }
    Ok(resume)
}

fn create_dir(dir: &Path, action: &str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Io {
        file: dir.to_path_buf(),
        action: action.into(),
        source: e,
    })
}

/// Phase 2: the windows of every model: the prediction horizon T_p, the demonstrations' action
/// width and number of goals.
pub(crate) fn windows(demos: &StudyDemos, horizon: usize) -> WindowConfig {
    WindowConfig {
        horizon,
        action_dim: demos.action_dim,
        n_goals: demos.n_goals,
        ..Default::default()
    }
}

/// The models the training phase trains: the parts of a [`StudyConfig`] it reads besides the
/// evaluation settings.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TrainingPlan<'a> {
    /// Both VAEs' model.
    pub vae_model: &'a VaeConfig,
    /// The VAE's training.
    pub vae: &'a ModelTraining,
    /// The G-VAE's training.
    pub gvae: &'a ModelTraining,
    /// The classifier's training.
    pub classifier: &'a ModelTraining,
    /// The action horizon of the evaluation policies.
    pub action_horizon: usize,
    /// The diffusion actor, when it runs.
    pub diffusion: Option<&'a DiffusionStudyConfig>,
}

impl<'a> TrainingPlan<'a> {
    /// The models part of `cfg`.
    pub(crate) fn of(cfg: &'a StudyConfig) -> Self {
        Self {
            vae_model: &cfg.vae_model,
            vae: &cfg.vae,
            gvae: &cfg.gvae,
            classifier: &cfg.classifier,
            action_horizon: cfg.action_horizon,
            diffusion: cfg.diffusion.as_ref(),
        }
    }
}

/// Every trained network of the study.
#[derive(Debug)]
pub struct StudyModels {
    /// The paper's VAE, G-VAE and legibility classifier.
    pub paper: TrainedModels,
    /// The diffusion actor's networks, when [`StudyConfig::diffusion`] is set.
    pub diffusion: Option<DiffusionModels>,
}

/// Phase 3: train VAE, G-VAE and the classifier, then the diffusion actor (when `models.diffusion`
/// is set); checkpoints go to `ctx.ckpt_dir`, each model's checkpoint selection is its hook from
/// [`crate::evaluation`] on `eval`'s rollouts. With `jobs ≥ 2` the G-VAE and then the diffusion
/// actor train on their own thread while the VAE and then the classifier (whose checkpoint
/// selection needs the VAE: GLMM with `glmm`) train on the calling thread; with `jobs = 1` they
/// train one after the other: VAE, G-VAE, classifier, diffusion actor. Every model has its own
/// seeded trainer and its own environment for its evaluation rollouts, so the results do not
/// depend on `jobs`. Before the classifier trains, the VAE checkpoint it is selected with is
/// checked against the folder's fingerprint ([`Resume::check_classifier_parent`], when
/// `classifier.selection.eval_every_epochs > 0`). The summaries come in the order VAE, G-VAE,
/// classifier, denoiser, noise-aware classifier.
///
/// # Errors
/// `vae_model.obs_dim` or `action_dim` other than the widths of `set`;
/// [`Error::ResumeMismatch`] for a changed classifier parent; any training, checkpoint or
/// evaluation error (with `jobs ≥ 2` the G-VAE's (and the diffusion actor's) training finishes
/// before an error of the VAE or the classifier is returned; the VAE's error wins when both
/// fail).
#[allow(clippy::too_many_arguments)]
pub(crate) fn train(
    ctx: &TrainingContext<'_, '_>,
    models: &TrainingPlan<'_>,
    glmm: &GlmmConfig,
    eval: &EvalSettings<'_>,
    set: &TrainingSet,
    classifier_data: &ClassifierData,
    resume: &mut Resume,
    jobs: usize,
) -> Result<(StudyModels, Vec<TrainingSummary>)> {
    training::check_widths(models.vae_model, set)?;
    create_dir(ctx.ckpt_dir, "create checkpoint folder")?;
    let h = models.action_horizon;
    let vae = || {
        let selection = evaluation::vae_selection(eval.for_model(&models.vae.selection, 0)?, h);
        training::train_vae(ctx, models.vae_model, models.vae, false, set, selection)
    };
    let classifier = |vae: &_| {
        let selection = evaluation::glmm_selection(
            eval.for_model(&models.classifier.selection, 2)?,
            vae,
            glmm.clone(),
        );
        training::train_classifier(
            ctx,
            models.vae_model.horizon,
            models.classifier,
            classifier_data,
            selection,
        )
    };
    let check_parent = |resume: &mut Resume, vae_file: &Path| {
        if models.classifier.selection.eval_every_epochs > 0 {
            resume.check_classifier_parent(vae_file)?;
        }
        Ok::<_, Error>(())
    };
    let gvae = || {
        let selection = evaluation::vae_selection(eval.for_model(&models.gvae.selection, 1)?, h);
        training::train_vae(ctx, models.vae_model, models.gvae, true, set, selection)
    };
    let diffusion = || match models.diffusion {
        Some(d) => {
            diffusion_actor::train(ctx, d, eval, h, set, classifier_data).map(|(m, s)| (Some(m), s))
        }
        None => Ok((None, Vec::new())),
    };
    let ((vae, s_vae, classifier, s_clf), (gvae, s_gvae, _), (diffusion, s_diffusion)) =
        if jobs >= 2 {
            // The diffusion actor trains after the G-VAE on its thread (it needs neither VAE).
            std::thread::scope(|s| {
                let g = s.spawn(|| Ok::<_, Error>((gvae()?, diffusion()?)));
                let first = (|| {
                    let (vae, s_vae, vae_file) = vae()?;
                    check_parent(resume, &vae_file)?;
                    let (clf, s_clf) = classifier(&vae)?;
                    Ok::<_, Error>((vae, s_vae, clf, s_clf))
                })();
                let second = g.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
                let first = first?;
                let (g, d) = second?;
                Ok::<_, Error>((first, g, d))
            })?
        } else {
            // The order of the sequential study: VAE, G-VAE, classifier, diffusion actor.
            let (vae, s_vae, vae_file) = vae()?;
            check_parent(resume, &vae_file)?;
            let g = gvae()?;
            let (clf, s_clf) = classifier(&vae)?;
            ((vae, s_vae, clf, s_clf), g, diffusion()?)
        };
    let mut summaries = vec![s_vae, s_gvae, s_clf];
    summaries.extend(s_diffusion);
    Ok((
        StudyModels {
            paper: TrainedModels {
                vae,
                gvae,
                classifier,
            },
            diffusion,
        },
        summaries,
    ))
}

/// The training phase (the paper's models, then the diffusion actor's) with the parts taken from `cfg`, checkpoints in `cfg.out_dir/checkpoints` (the
/// training phase of [`run_study`] on its own, e.g. for a benchmark).
///
/// # Errors
/// A model's training or checkpoint failing, or the demos' widths disagreeing with the config.
pub fn train_all(
    cfg: &StudyConfig,
    set: &TrainingSet,
    classifier_data: &ClassifierData,
    resume: &mut Resume,
    jobs: usize,
    bars: &Bars,
    observers: &ObserverFactory<'_>,
) -> Result<(StudyModels, Vec<TrainingSummary>)> {
    let ckpt_dir = cfg.out_dir.join("checkpoints");
    let ctx = TrainingContext {
        seed: cfg.seed,
        quiet: cfg.quiet,
        ckpt_dir: &ckpt_dir,
        bars,
        observers,
    };
    let glmm = GlmmConfig {
        n_proposals: cfg.n_proposals,
        action_horizon: cfg.action_horizon,
        ..Default::default()
    };
    train(
        &ctx,
        &TrainingPlan::of(cfg),
        &glmm,
        &EvalSettings::of(cfg),
        set,
        classifier_data,
        resume,
        jobs,
    )
}

/// The test rollouts' part of a [`StudyConfig`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct TestRollouts<'a> {
    /// The scene.
    pub scene: &'a TwoBlockConfig,
    /// Episode horizon.
    pub horizon: usize,
    /// Master seed (resets and policy streams).
    pub seed: u64,
    /// Rollouts per algorithm.
    pub n_rollouts: usize,
}

impl<'a> TestRollouts<'a> {
    /// The test rollouts' part of `cfg`.
    pub(crate) fn of(cfg: &'a StudyConfig) -> Self {
        Self {
            scene: &cfg.scene,
            horizon: cfg.horizon,
            seed: cfg.seed,
            n_rollouts: cfg.n_rollouts,
        }
    }
}

/// One job of the rollout phase.
enum RolloutJob<'f> {
    /// The test rollouts of the `k`-th algorithm of the study list (its policy sampling stream),
    /// from its family.
    Test(usize, Algorithm, &'f dyn AlgorithmFamily),
    /// [`diagnostics::proposal_diversity`].
    Proposals,
}

/// What a [`RolloutJob`] gave.
enum RolloutResult {
    Test(Algorithm, Vec<Rollout>, f64),
    Proposals(ProposalDiversity),
}

/// What the rollout phase gives: the runs, the proposal diagnostics and each algorithm's rollout
/// time (seconds, in the study list's order).
#[derive(Debug)]
pub(crate) struct RolloutPhase {
    /// Every algorithm's test rollouts.
    pub runs: Runs,
    /// GLMM's proposal diversity.
    pub proposals: ProposalDiversity,
    /// Wall time of each algorithm's rollouts.
    pub times: Vec<(String, f64)>,
}

/// Phase 4: the test rollouts of every algorithm of `families` (listed family by family, the
/// list index is the algorithm's policy stream) and the proposal diagnostics of GLMM (`glmm` on
/// the paper's models) on `jobs` workers (each with its own environment), the costliest first;
/// results in a fixed order, so they do not depend on `jobs`.
///
/// # Errors
/// A policy's or the environment's errors.
pub(crate) fn test_rollouts(
    families: &[&dyn AlgorithmFamily],
    spec: &TestRollouts<'_>,
    paper: &TrainedModels,
    glmm: &GlmmConfig,
    jobs: usize,
    bars: &Bars,
) -> Result<RolloutPhase> {
    let mut todo: Vec<RolloutJob<'_>> = families
        .iter()
        .flat_map(|&f| f.algorithms().iter().map(move |&alg| (alg, f)))
        .enumerate()
        .map(|(k, (alg, f))| RolloutJob::Test(k, alg, f))
        .collect();
    let list: Vec<Algorithm> = todo
        .iter()
        .filter_map(|j| match j {
            RolloutJob::Test(_, alg, _) => Some(*alg),
            RolloutJob::Proposals => None,
        })
        .collect();
    todo.push(RolloutJob::Proposals);
    // Costliest first ([`Algorithm::cost_rank`]; the diagnostics between GLMM and the VAEs):
    // only the wall time depends on this order.
    todo.sort_by_key(|j| match j {
        RolloutJob::Test(k, alg, _) => (alg.cost_rank(), *k),
        RolloutJob::Proposals => (3, 0),
    });
    let results = study_kit::pool::run_ordered(
        jobs,
        todo.len(),
        || rollouts::env(spec.scene, spec.horizon),
        |i, env| -> Result<RolloutResult> {
            let t = Instant::now();
            match todo[i] {
                RolloutJob::Test(k, alg, family) => {
                    let mut policy = family.policy(alg)?;
                    let name = alg.name();
                    let pb = bars.bar(spec.n_rollouts as u64, &name);
                    let rs = rollouts::run_rollouts(
                        env,
                        policy.as_mut(),
                        spec.n_rollouts,
                        spec.horizon,
                        RolloutSeeds::test(spec.seed, k as u64),
                        Some(&pb),
                    )?;
                    pb.finish_and_clear();
                    Ok(RolloutResult::Test(alg, rs, t.elapsed().as_secs_f64()))
                }
                RolloutJob::Proposals => {
                    Ok(RolloutResult::Proposals(diagnostics::proposal_diversity(
                        env,
                        &paper.vae,
                        &paper.classifier,
                        glmm.clone(),
                        spec.seed,
                        10.min(spec.n_rollouts),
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

/// Phase 5: Tables 1–2 and the diagnostics of `runs` against the demos (`period`: the control
/// period, for the posterior legibility's calibration), the posterior legibility filled into the
/// tables.
///
/// # Errors
/// A table's or a diagnostic's computation.
pub(crate) fn analyse(
    runs: &Runs,
    demos: &StudyDemos,
    proposals: ProposalDiversity,
    period: f64,
) -> Result<(Tables, Diagnostics)> {
    let mut tables = tables::build(runs, &demos.normaliser)?;
    let legibility: Vec<Vec<f64>> = tables
        .algorithms
        .iter()
        .map(|a| a.legibility.clone())
        .collect();
    let posterior = posterior_legibility::measure(
        runs,
        &posterior_legibility::calibrate(&demos.paths, &demos.goals, &demos.targets, period)?,
    )?;
    posterior.fill(&mut tables);
    let diagnostics = Diagnostics {
        proposals,
        demo_distance: diagnostics::demo_distance(runs, &demos.paths),
        length_confound: diagnostics::length_confound(runs, &legibility),
        target_choice: diagnostics::target_choice(runs, &demos.normaliser)?,
        paired: diagnostics::paired_comparisons(
            runs,
            &demos.normaliser,
            Algorithm::GLMM,
            &tables::BASELINES,
        )?,
        posterior_legibility: Some(posterior),
    };
    Ok((tables, diagnostics))
}

/// The outputs' part of a [`StudyConfig`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Outputs<'a> {
    /// The output folder.
    pub out_dir: &'a Path,
    /// Print nothing.
    pub quiet: bool,
    /// The scene Fig. 3 sketches.
    pub scene: &'a TwoBlockConfig,
    /// Episode horizon (of the sketch's environment).
    pub horizon: usize,
    /// Master seed (the sketch's start state is the first test reset).
    pub seed: u64,
}

impl<'a> Outputs<'a> {
    /// The outputs' part of `cfg`.
    pub(crate) fn of(cfg: &'a StudyConfig) -> Self {
        Self {
            out_dir: &cfg.out_dir,
            quiet: cfg.quiet,
            scene: &cfg.scene,
            horizon: cfg.horizon,
            seed: cfg.seed,
        }
    }
}

/// Phase 6: `tables.txt` (also printed unless quiet), `rollouts.json`, Fig. 3 per algorithm,
/// Fig. 4 and, with a hold-out, the classifier's reliability diagram.
///
/// # Errors
/// A write or a figure's error.
pub(crate) fn write_outputs(
    out: &Outputs<'_>,
    runs: &Runs,
    tables: &Tables,
    diagnostics: &Diagnostics,
    demos: &StudyDemos,
    held_out: Option<&WindowAccuracy>,
) -> Result<()> {
    let text = format!(
        "{}\n{}\n{}\n{}{}{}",
        tables.table1(),
        tables.table2(),
        tables.extras(),
        diagnostics.text(),
        demos.summary.modes_text(),
        held_out
            .map(|h| h.text("held-out demos (mask/valid)"))
            .unwrap_or_default()
    );
    if !out.quiet {
        println!("\n{text}");
    }
    study_kit::fs::write_atomic(&out.out_dir.join("tables.txt"), text.as_bytes())?;
    let all: Vec<AlgorithmRollouts<'_>> = runs
        .iter()
        .map(|(&name, rollouts)| AlgorithmRollouts { name, rollouts })
        .collect();
    study_kit::fs::write_json_atomic(&out.out_dir.join("rollouts.json"), &all)?;
    write_replays(
        out.out_dir,
        runs,
        1.0 / out.scene.control.control_hz,
        out.scene.n_cubes(),
    )?;
    let mut env = rollouts::env(out.scene, out.horizon)?;
    env.reset(seeds::derive(out.seed, Stream::TestReset, 0, 0));
    let sketch = legible_figures::pictures::SceneSketch {
        side: legible_figures::pictures::SideAxis::YZ,
        ..legible_figures::pictures::SceneSketch::two_block(&env)
    };
    for (alg, rs) in runs {
        figures::fig3_paths(
            alg,
            rs,
            &sketch,
            &out.out_dir.join(format!("fig3_{}", slug(&alg.name()))),
        )?;
    }
    figures::fig4_box_plot(tables, &out.out_dir.join("fig4_legibility"))?;
    if let Some(h) = held_out {
        figures::reliability_diagram(
            h,
            "held-out demos (mask/valid)",
            &out.out_dir.join("classifier_reliability"),
        )?;
    }
    Ok(())
}

/// All rollouts of one algorithm (for `rollouts.json`).
#[derive(Serialize)]
struct AlgorithmRollouts<'a> {
    name: Algorithm,
    rollouts: &'a [Rollout],
}

/// `replays.safetensors` in `out_dir` (`legible_replay`): every rollout's frames, `steps + 1` of
/// them, under the algorithm's file-name slug.
fn write_replays(out_dir: &std::path::Path, runs: &Runs, dt: f64, n_cubes: usize) -> Result<()> {
    let width = legible_replay::columns(n_cubes).len();
    let names: Vec<(String, String)> = runs.keys().map(|a| (a.name(), slug(&a.name()))).collect();
    let mut algorithms = Vec::new();
    for ((alg, rollouts), (name, prefix)) in runs.iter().zip(&names) {
        for r in rollouts {
            if r.frames.len() != (r.steps + 1) * width {
                return Err(Error::ReplayFrames {
                    algorithm: alg.name(),
                    index: r.index,
                    frames: r.frames.len() / width,
                    steps: r.steps,
                });
            }
        }
        algorithms.push(legible_replay::AlgorithmFrames {
            name,
            prefix,
            rollouts: rollouts.iter().map(|r| &r.frames[..]).collect(),
        });
    }
    Ok(legible_replay::write_replays(
        &out_dir.join(legible_replay::REPLAYS_FILE),
        dt,
        n_cubes,
        &algorithms,
    )?)
}
