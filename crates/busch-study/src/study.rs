//! The whole study: Experiments A–D chained as in the paper, run in parallel over observers,
//! analysed, written to disk ([`run_study`]).
//!
//! C starts from the most legible optimised policies of A (DMP) and B (viapoint): those of the
//! observer whose normalised T_subject dropped most between habituation end and optimisation end.
//! D presents the optimised policies of the two observers with the largest drop in A (DMP_1,
//! DMP_2) and in B (VP_1, VP_2), and the straight line S. Asking for C or D therefore runs A and B.
//!
//! Observers are independent, so sessions run on `threads` worker threads; each session's result
//! depends only on its seeds, so the output is the same for any number of threads.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::analysis::{self, LearningAnalysis, PresentationAnalysis, Test};
use crate::config_error;
use crate::error::Result;
use crate::observer::{ObserverParams, SimulatedObserver};
use crate::policies::{PolicyConfig, PolicyKind, Robot};
use crate::population::PopulationConfig;
use crate::protocol::{self, Presented, ProtocolConfig, Session};
use crate::scene::ButtonWorld;

/// Which robot world the study runs in.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum WorldConfig {
    /// glmm-sim's button-press scene (Panda, red and yellow button a hand-width apart).
    ButtonScene(glmm_sim::ButtonSceneConfig),
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self::ButtonScene(glmm_sim::ButtonSceneConfig::default())
    }
}

impl WorldConfig {
    /// Creates the world.
    pub fn build(&self) -> Result<Box<dyn ButtonWorld>> {
        match self {
            WorldConfig::ButtonScene(c) => Ok(Box::new(glmm_sim::ButtonScene::new(c.clone())?)),
        }
    }
}

/// One of the paper's experiments.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Experiment {
    /// DMP policy learning (§3).
    A,
    /// Viapoint policy learning (§4).
    B,
    /// Learning from previously optimised policies (§5, Fig. 10).
    C,
    /// Presentation of optimised and straight trajectories to new observers (§5, Fig. 11).
    D,
}

impl std::str::FromStr for Experiment {
    type Err = crate::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "A" | "a" => Ok(Self::A),
            "B" | "b" => Ok(Self::B),
            "C" | "c" => Ok(Self::C),
            "D" | "d" => Ok(Self::D),
            other => Err(config_error("experiments", other, "expected A, B, C or D")),
        }
    }
}

/// Configuration of the study. [`Default`] is the paper's design.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    /// Master seed: observers, button orders and PI^BB samples derive from it.
    pub seed: u64,
    /// Experiments to run (C and D also run A and B).
    pub experiments: Vec<Experiment>,
    /// Observers in A and in B (paper: 9 each).
    pub observers_ab: usize,
    /// Observers per policy type in C (paper: 4).
    pub observers_c: usize,
    /// Observers in D (paper: 16).
    pub observers_d: usize,
    /// Random sequences of the 10 (type, button) pairs in D (paper: 4 → 40 trials).
    pub d_sequences: usize,
    /// Schedule, PI^BB, Eq. 1.
    pub protocol: ProtocolConfig,
    /// How observers differ.
    pub population: PopulationConfig,
    /// Policies.
    pub policy: PolicyConfig,
    /// The robot and buttons.
    pub world: WorldConfig,
    /// Worker threads (0: all available cores).
    pub threads: usize,
    /// Output directory for summary.json, trials.json and the figures (None: write nothing).
    pub out: Option<PathBuf>,
    /// Write figures (SVG + PNG) into `out`.
    pub figures: bool,
    /// No progress bar.
    pub quiet: bool,
}

impl Default for StudyConfig {
    fn default() -> Self {
        Self {
            seed: 2016,
            experiments: vec![Experiment::A, Experiment::B, Experiment::C, Experiment::D],
            observers_ab: 9,
            observers_c: 4,
            observers_d: 16,
            d_sequences: 4,
            protocol: ProtocolConfig::default(),
            population: PopulationConfig::default(),
            policy: PolicyConfig::default(),
            world: WorldConfig::default(),
            threads: 0,
            out: Some(PathBuf::from("results/pibb_button_press")),
            figures: true,
            quiet: false,
        }
    }
}

impl StudyConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if self.experiments.is_empty() {
            return Err(config_error(
                "experiments",
                "[]",
                "name at least one of A, B, C, D",
            ));
        }
        let needs_ab = self.runs(Experiment::A) || self.runs(Experiment::B);
        if needs_ab && self.observers_ab == 0 {
            return Err(config_error("observers_ab", 0, "must be >= 1"));
        }
        if self.runs(Experiment::C) && self.observers_c == 0 {
            return Err(config_error("observers_c", 0, "must be >= 1"));
        }
        if self.runs(Experiment::D) && (self.observers_d == 0 || self.d_sequences == 0) {
            return Err(config_error(
                "observers_d",
                format!(
                    "{} observers, {} sequences",
                    self.observers_d, self.d_sequences
                ),
                "both must be >= 1",
            ));
        }
        self.protocol.validate()?;
        self.population.validate()?;
        self.policy.validate()
    }

    /// Whether experiment `e` runs (asked for, or needed by C or D).
    pub fn runs(&self, e: Experiment) -> bool {
        let asked = |x| self.experiments.contains(&x);
        match e {
            Experiment::A | Experiment::B => {
                asked(e) || asked(Experiment::C) || asked(Experiment::D)
            }
            _ => asked(e),
        }
    }
}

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

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A seed derived from the master seed, a tag and an index.
fn derive(seed: u64, tag: u64, i: u64) -> u64 {
    splitmix(splitmix(seed ^ splitmix(tag)) ^ i)
}

/// Creates the robot world for one worker.
pub type WorldFactory<'a> = dyn Fn() -> Result<Box<dyn ButtonWorld>> + Sync + 'a;

enum Job {
    Learn {
        kind: PolicyKind,
        theta0: [Vec<f64>; 2],
        observer: ObserverParams,
        seed: u64,
    },
    Present {
        observer: ObserverParams,
        seed: u64,
    },
}

struct Runner<'a> {
    cfg: &'a StudyConfig,
    factory: &'a WorldFactory<'a>,
    threads: usize,
    bar: ProgressBar,
    buttons: [[f64; 3]; 2],
}

impl Runner<'_> {
    fn run(&self, jobs: &[Job], presented: &[Presented]) -> Result<Vec<Session>> {
        let results: Mutex<Vec<Option<Result<Session>>>> =
            Mutex::new((0..jobs.len()).map(|_| None).collect());
        let next = AtomicUsize::new(0);
        let worker = || -> Result<()> {
            let mut robot: Option<Robot> = None;
            loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= jobs.len() {
                    return Ok(());
                }
                let r = (|| -> Result<Session> {
                    match &jobs[i] {
                        Job::Learn {
                            kind,
                            theta0,
                            observer,
                            seed,
                        } => {
                            if robot.is_none() {
                                robot =
                                    Some(Robot::new(self.cfg.policy.clone(), (self.factory)()?)?);
                            }
                            let robot = robot.as_mut().expect("just built");
                            let mut obs =
                                SimulatedObserver::new(observer.clone(), &robot.buttons())?;
                            protocol::learning_session(
                                robot,
                                *kind,
                                theta0,
                                &mut obs,
                                observer.clone(),
                                &self.cfg.protocol,
                                *seed,
                            )
                        }
                        Job::Present { observer, seed } => {
                            let mut obs = SimulatedObserver::new(observer.clone(), &self.buttons)?;
                            protocol::presentation_session(
                                presented,
                                self.cfg.d_sequences,
                                &mut obs,
                                observer.clone(),
                                *seed,
                            )
                        }
                    }
                })();
                self.bar.inc(1);
                results.lock().expect("poisoned")[i] = Some(r);
            }
        };
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..self.threads.min(jobs.len()).max(1))
                .map(|_| s.spawn(worker))
                .collect();
            for h in handles {
                h.join().expect("worker panicked")?;
            }
            Ok::<(), crate::Error>(())
        })?;
        results
            .into_inner()
            .expect("poisoned")
            .into_iter()
            .map(|r| r.expect("every job ran"))
            .collect()
    }
}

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

/// Runs the study in any [`ButtonWorld`] (one is created per worker thread).
pub fn run_study_with(cfg: &StudyConfig, factory: &WorldFactory<'_>) -> Result<StudySummary> {
    cfg.validate()?;
    let start = Instant::now();
    let threads = if cfg.threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        cfg.threads
    };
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
    let bar = if cfg.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(total_jobs as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{msg:>14} [{bar:40}] {pos}/{len} sessions {elapsed_precise}",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        b
    };
    let mut main_robot = Robot::new(cfg.policy.clone(), factory()?)?;
    let buttons = main_robot.buttons();
    let home_tcp = main_robot.home_tcp();
    let runner = Runner {
        cfg,
        factory,
        threads,
        bar,
        buttons,
    };
    let p = &cfg.protocol;
    let mut sessions = StudySessions::default();
    let learn_jobs =
        |kind: PolicyKind, theta0: &[Vec<f64>; 2], n: usize, tag: u64| -> Result<Vec<Job>> {
            let pop = cfg.population.sample(n, derive(cfg.seed, tag, 0))?;
            Ok(pop
                .into_iter()
                .enumerate()
                .map(|(i, observer)| Job::Learn {
                    kind,
                    theta0: theta0.clone(),
                    observer,
                    seed: derive(cfg.seed, tag + 100, i as u64),
                })
                .collect())
        };
    let mut summary = StudySummary {
        seed: cfg.seed,
        a: None,
        b: None,
        c: None,
        d: None,
        robot_misses: 0,
        ik_failures: 0,
        n_trials: 0,
        wall_time_s: 0.0,
        paths: Vec::new(),
        buttons,
        home_tcp,
        sessions: StudySessions::default(),
    };
    for b in 0..2 {
        let s = main_robot.execute(PolicyKind::Straight, b, &[])?;
        summary.paths.push(LabelledPath {
            label: "S".into(),
            button: b,
            tcp: s.tcp,
        });
    }
    if cfg.runs(Experiment::A) {
        runner.bar.set_message("Experiment A");
        let theta0 = main_robot.theta0_pair(PolicyKind::Dmp);
        sessions.a = runner.run(
            &learn_jobs(PolicyKind::Dmp, &theta0, cfg.observers_ab, 1)?,
            &[],
        )?;
        summary.a = Some(analysis::analyse_learning(
            &sessions.a,
            p.block_size,
            p.habituation_trials,
        ));
    }
    if cfg.runs(Experiment::B) {
        runner.bar.set_message("Experiment B");
        let theta0 = main_robot.theta0_pair(PolicyKind::Viapoint);
        sessions.b = runner.run(
            &learn_jobs(PolicyKind::Viapoint, &theta0, cfg.observers_ab, 2)?,
            &[],
        )?;
        summary.b = Some(analysis::analyse_learning(
            &sessions.b,
            p.block_size,
            p.habituation_trials,
        ));
    }
    let rank_a = summary
        .a
        .as_ref()
        .map(|a| by_drop(&a.observer_drop_percent))
        .unwrap_or_default();
    let rank_b = summary
        .b
        .as_ref()
        .map(|b| by_drop(&b.observer_drop_percent))
        .unwrap_or_default();
    let final_pair =
        |s: &Session| -> [Vec<f64>; 2] { [s.final_theta[0].clone(), s.final_theta[1].clone()] };
    // Optimised paths of the most legible observers (figures 5 and 8).
    for (label, kind, rank, ss) in [
        ("DMP", PolicyKind::Dmp, &rank_a, &sessions.a),
        ("VP", PolicyKind::Viapoint, &rank_b, &sessions.b),
    ] {
        if let Some(&best) = rank.first() {
            for b in 0..2 {
                let init = main_robot.execute(kind, b, &ss[best].initial_theta[b])?;
                summary.paths.push(LabelledPath {
                    label: format!("{label} initial"),
                    button: b,
                    tcp: init.tcp,
                });
                let opt = main_robot.execute(kind, b, &ss[best].final_theta[b])?;
                summary.paths.push(LabelledPath {
                    label: format!("{label} optimised"),
                    button: b,
                    tcp: opt.tcp,
                });
            }
        }
    }
    if cfg.runs(Experiment::C) {
        runner.bar.set_message("Experiment C");
        let (ba, bb) = (rank_a[0], rank_b[0]);
        let mut jobs = learn_jobs(
            PolicyKind::Dmp,
            &final_pair(&sessions.a[ba]),
            cfg.observers_c,
            3,
        )?;
        jobs.extend(learn_jobs(
            PolicyKind::Viapoint,
            &final_pair(&sessions.b[bb]),
            cfg.observers_c,
            4,
        )?);
        let mut c = runner.run(&jobs, &[])?;
        sessions.c_viapoint = c.split_off(cfg.observers_c);
        sessions.c_dmp = c;
        summary.c = Some(TransferSummary {
            dmp: analysis::analyse_learning(&sessions.c_dmp, p.block_size, p.habituation_trials),
            viapoint: analysis::analyse_learning(
                &sessions.c_viapoint,
                p.block_size,
                p.habituation_trials,
            ),
            dmp_source_observer: ba,
            viapoint_source_observer: bb,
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
    }
    if cfg.runs(Experiment::D) {
        runner.bar.set_message("Experiment D");
        let mut presented = Vec::new();
        let mut sources = BTreeMap::new();
        for (fam, kind, rank, ss) in [
            ("DMP", PolicyKind::Dmp, &rank_a, &sessions.a),
            ("VP", PolicyKind::Viapoint, &rank_b, &sessions.b),
        ] {
            for (j, &o) in rank.iter().take(2).enumerate() {
                let label = format!("{fam}_{}", j + 1);
                let th = final_pair(&ss[o]);
                presented.push(Presented {
                    label: label.clone(),
                    executions: [
                        main_robot.execute(kind, 0, &th[0])?,
                        main_robot.execute(kind, 1, &th[1])?,
                    ],
                });
                sources.insert(label, o);
            }
        }
        presented.push(Presented {
            label: "S".into(),
            executions: [
                main_robot.execute(PolicyKind::Straight, 0, &[])?,
                main_robot.execute(PolicyKind::Straight, 1, &[])?,
            ],
        });
        let pop = cfg
            .population
            .sample(cfg.observers_d, derive(cfg.seed, 5, 0))?;
        let jobs: Vec<Job> = pop
            .into_iter()
            .enumerate()
            .map(|(i, observer)| Job::Present {
                observer,
                seed: derive(cfg.seed, 105, i as u64),
            })
            .collect();
        sessions.d = runner.run(&jobs, &presented)?;
        summary.d = Some(PresentationSummary {
            analysis: analysis::analyse_presentation(&sessions.d),
            sources,
        });
    }
    runner.bar.finish_and_clear();
    let all = || {
        sessions
            .a
            .iter()
            .chain(&sessions.b)
            .chain(&sessions.c_dmp)
            .chain(&sessions.c_viapoint)
            .chain(&sessions.d)
            .flat_map(|s| &s.trials)
    };
    summary.n_trials = all().count();
    summary.robot_misses = all().filter(|r| !r.robot_ok).count();
    summary.ik_failures = all().filter(|r| !r.ik_converged).count();
    summary.sessions = sessions;
    summary.wall_time_s = start.elapsed().as_secs_f64();
    if let Some(out) = &cfg.out {
        write_outputs(out, cfg, &summary)?;
    }
    Ok(summary)
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    let io = |action: &str| {
        let file = path.to_path_buf();
        let action = action.to_string();
        move |source| crate::Error::Io {
            file,
            action,
            source,
        }
    };
    std::fs::write(&tmp, bytes).map_err(io("write temporary file"))?;
    std::fs::rename(&tmp, path).map_err(io("rename temporary file"))
}

fn write_outputs(out: &Path, cfg: &StudyConfig, summary: &StudySummary) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|source| crate::Error::Io {
        file: out.to_path_buf(),
        action: "create output directory".into(),
        source,
    })?;
    let json = |v: &dyn erased::Json| v.to_json();
    write_atomic(&out.join("summary.json"), json(summary)?.as_bytes())?;
    write_atomic(
        &out.join("trials.json"),
        json(&summary.sessions)?.as_bytes(),
    )?;
    write_atomic(&out.join("config.json"), json(cfg)?.as_bytes())?;
    write_atomic(&out.join("tables.txt"), summary.tables().as_bytes())?;
    if cfg.figures {
        crate::figures::write_all(out, summary, &cfg.world)?;
    }
    Ok(())
}

mod erased {
    use crate::error::Result;
    pub trait Json {
        fn to_json(&self) -> Result<String>;
    }
    impl<T: serde::Serialize> Json for T {
        fn to_json(&self) -> Result<String> {
            serde_json::to_string_pretty(self).map_err(|e| crate::Error::InvalidConfig {
                field: "summary",
                reason: format!("cannot serialise to JSON: {e}"),
            })
        }
    }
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
        "  {:>9} {:>12} {:>10} {:>12} {:>8}",
        "trials", "norm T_subj", "T_subj(s)", "completion%", "errors"
    );
    for k in &a.key_blocks {
        let _ = writeln!(
            out,
            "  {:>9} {:>7.1} ±{:<4.1} {:>10.2} {:>7.1} ±{:<4.1} {:>8.2}",
            k.label,
            k.normalised_t_subject,
            k.normalised_t_subject_std,
            k.t_subject,
            k.completion,
            k.completion_std,
            k.errors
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
        let _ = writeln!(
            out,
            "{} trials, robot missed its button in {}, IK not converged in {}; wall time {:.2} s",
            self.n_trials, self.robot_misses, self.ik_failures, self.wall_time_s
        );
        out
    }
}
