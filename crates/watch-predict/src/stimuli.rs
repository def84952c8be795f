//! The stimuli: the recorded rollouts of a `glmm_two_blocks` output folder (or of every run of a
//! sweep folder), each with its replay and the study's own legibility scores of it.
//!
//! From each run folder: `rollouts.json` (per algorithm, every rollout: commanded and lifted cube,
//! steps, TCP path, cube starts), `replays.safetensors` (every frame: joint angles, finger opening,
//! cube poses; `legible-replay`) and `summary.json` (the study's configuration — the scene's
//! geometry — and, per algorithm, the normalised Eq. 8 score and Dragan's posterior legibility of
//! every successful rollout, in rollout order). Only successful rollouts are stimuli: the correct
//! answer of a trial is the cube the robot lifted.
//!
//! A sweep folder (`runs/<run>/`) gives the stimuli of every run that holds the three files; a
//! stimulus is named `run/algorithm/index` (`.` for the run of a plain output folder).

use std::path::{Path, PathBuf};

use glmm_sim::TwoBlockConfig;
use legible_replay::{REPLAYS_FILE, Replay, read_replays};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// The file of the rollouts' records.
pub const ROLLOUTS_FILE: &str = "rollouts.json";
/// The study's summary (scene configuration and per-rollout scores).
pub const SUMMARY_FILE: &str = "summary.json";

/// Where a stimulus comes from: run folder, algorithm, rollout index.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct StimulusId {
    /// The run folder's name (`.` for a plain output folder).
    pub run: String,
    /// The algorithm, as the study names it ("GLMM", "VAE", …).
    pub algorithm: String,
    /// The rollout's index within the algorithm's rollouts.
    pub index: usize,
}

impl std::fmt::Display for StimulusId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}/{}", self.run, self.algorithm, self.index)
    }
}

/// One successful rollout, ready to be shown.
#[derive(Clone, Debug, PartialEq)]
pub struct Stimulus {
    /// Where it comes from.
    pub id: StimulusId,
    /// The cube the robot was commanded to (the unconditioned VAE ignores it).
    pub commanded: usize,
    /// The cube it lifted: the correct answer.
    pub lifted: usize,
    /// Control steps executed; the replay has `steps + 1` frames.
    pub steps: usize,
    /// Control period (s): frame `k` is shown `k · dt` after motion onset.
    pub dt: f64,
    /// The cubes' start positions (the goals of Eq. 8), cube 0 first.
    pub goals: [[f64; 3]; 2],
    /// The study's normalised Eq. 8 score of this rollout (on the study's normaliser, fitted to the
    /// demonstrations: a rollout more legible than every demo scores above 1; not clipped).
    pub eq8: f64,
    /// The study's Dragan posterior legibility of this rollout (in [0, 1]).
    pub posterior: f64,
    /// The recorded frames.
    pub replay: Replay,
    /// The TCP (world frame) at every frame: forward kinematics of the recorded joint angles,
    /// what the page shows (the study's own `tcp` record is the same points before each action).
    pub tcp: Vec<[f64; 3]>,
}

impl Stimulus {
    /// The motion's length (s): the last frame's time, `steps · dt`.
    pub fn duration(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// The first frame at which the TCP is within `distance` (m) of the lifted cube's start,
    /// `None` if it never is.
    pub fn first_frame_near_goal(&self, distance: f64) -> Option<usize> {
        let g = self.goals[self.lifted];
        self.tcp.iter().position(|p| {
            ((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2) + (p[2] - g[2]).powi(2)).sqrt()
                <= distance
        })
    }
}

/// The scene's geometry, as the page draws it (from the study's `TwoBlockConfig`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SceneGeometry {
    /// Table top height (m).
    pub table_height: f64,
    /// Table top size x, y (m), centred at the origin.
    pub table_size: [f64; 2],
    /// Robot base position (world, m).
    pub robot_base: [f64; 3],
    /// Cube half size (m).
    pub cube_half_size: f64,
}

/// Every stimulus of one or more runs of the study.
#[derive(Clone, Debug)]
pub struct StimulusSet {
    /// The folder they were loaded from.
    pub root: PathBuf,
    /// The scene every run shares.
    pub scene: SceneGeometry,
    /// Every successful rollout, in run, algorithm (as in `rollouts.json`), index order.
    pub stimuli: Vec<Stimulus>,
    /// The algorithms, in the order of the first run's `rollouts.json`.
    pub algorithms: Vec<String>,
    /// β of the study's posterior measure (its calibration from the demonstrations,
    /// `summary.json`'s `diagnostics.posterior_legibility.calibration.beta`), when every run
    /// records the same one: the Dragan observer of that β is the posterior measure's observer.
    pub posterior_beta: Option<f64>,
    /// SHA-256 (hex) of every run's name and its three files' bytes, in run order: a session
    /// stores it, so a session is never continued on other stimuli with the same names.
    pub fingerprint: String,
}

#[derive(Deserialize)]
struct AlgorithmRecord {
    name: String,
    rollouts: Vec<RolloutRecord>,
}

#[derive(Deserialize)]
struct RolloutRecord {
    index: usize,
    commanded: usize,
    success: bool,
    lifted: Option<usize>,
    steps: usize,
    goals: [[f64; 3]; 2],
}

#[derive(Deserialize)]
struct SummaryFile {
    config: SummaryConfig,
    algorithms: serde_json::Map<String, serde_json::Value>,
    #[serde(default)]
    diagnostics: serde_json::Value,
}

#[derive(Deserialize)]
struct SummaryConfig {
    scene: TwoBlockConfig,
    /// The study's number of goals (omitted at 2).
    #[serde(default = "two_goals")]
    goals: usize,
}

fn two_goals() -> usize {
    2
}

fn bad(path: &Path, reason: impl Into<String>) -> Error {
    Error::Stimuli {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|e| bad(path, e.to_string()))?;
    serde_json::from_slice(&bytes).map_err(|e| bad(path, e.to_string()))
}

/// The scores array `field` of algorithm `name` in `summary.json`.
fn scores(path: &Path, summary: &SummaryFile, name: &str, field: &str) -> Result<Vec<f64>> {
    let alg = summary.algorithms.get(name).ok_or_else(|| {
        bad(
            path,
            format!("no algorithm `{name}` (it is in rollouts.json)"),
        )
    })?;
    let v = alg
        .get(field)
        .and_then(|v| v.as_array())
        .ok_or_else(|| bad(path, format!("`algorithms.{name}.{field}` is not an array")))?;
    v.iter()
        .map(|x| {
            x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                bad(
                    path,
                    format!("`algorithms.{name}.{field}`: {x} is not a number"),
                )
            })
        })
        .collect()
}

/// The stimuli of one run folder.
type Run = (SceneGeometry, Vec<String>, Vec<Stimulus>, Option<f64>);

fn load_run(dir: &Path, run: &str) -> Result<Run> {
    let rpath = dir.join(ROLLOUTS_FILE);
    let spath = dir.join(SUMMARY_FILE);
    let summary: SummaryFile = read_json(&spath)?;
    // The experiment asks "red or green?": a study of more goals (issue 30) is not its stimulus.
    if summary.config.goals != 2 || summary.config.scene.n_cubes() != 2 {
        return Err(bad(
            &spath,
            format!(
                "`config.goals`: {} goals ({} cubes in the scene); this experiment shows two",
                summary.config.goals,
                summary.config.scene.n_cubes()
            ),
        ));
    }
    let records: Vec<AlgorithmRecord> = read_json(&rpath)?;
    let scene_cfg = &summary.config.scene;
    if scene_cfg.robot != glmm_sim::RobotConfig::default() {
        return Err(bad(
            &spath,
            "`config.scene.robot`: the replay draws the bundled Panda; this run used another robot",
        ));
    }
    let scene = SceneGeometry {
        table_height: scene_cfg.table_height,
        table_size: scene_cfg.table_size,
        robot_base: scene_cfg.robot_base,
        cube_half_size: scene_cfg.cube_half_size,
    };
    let base = nalgebra::Isometry3::translation(
        scene.robot_base[0],
        scene.robot_base[1],
        scene.robot_base[2],
    );
    let replays = read_replays(&dir.join(REPLAYS_FILE))?;
    if replays.n_cubes != 2 {
        return Err(bad(
            &dir.join(REPLAYS_FILE),
            format!("{} cubes; this experiment shows two", replays.n_cubes),
        ));
    }
    let mut out = Vec::new();
    let mut names = Vec::new();
    for rec in records {
        let eq8 = scores(&spath, &summary, &rec.name, "legibility")?;
        let post = scores(&spath, &summary, &rec.name, "posterior_legibility")?;
        let n_success = rec.rollouts.iter().filter(|r| r.success).count();
        if eq8.len() != n_success || post.len() != n_success {
            return Err(bad(
                &spath,
                format!(
                    "`algorithms.{}`: {} Eq. 8 and {} posterior scores for {n_success} successful rollouts",
                    rec.name,
                    eq8.len(),
                    post.len()
                ),
            ));
        }
        let rep = replays.algorithm(&rec.name).ok_or_else(|| {
            bad(
                &dir.join(REPLAYS_FILE),
                format!("no replays of `{}` (it is in rollouts.json)", rec.name),
            )
        })?;
        if rep.rollouts.len() != rec.rollouts.len() {
            return Err(bad(
                &dir.join(REPLAYS_FILE),
                format!(
                    "`{}`: {} replays for {} rollouts",
                    rec.name,
                    rep.rollouts.len(),
                    rec.rollouts.len()
                ),
            ));
        }
        let mut k = 0;
        for (r, replay) in rec.rollouts.iter().zip(&rep.rollouts) {
            if !r.success {
                continue;
            }
            let (e, p) = (eq8[k], post[k]);
            k += 1;
            let lifted = match r.lifted {
                Some(c @ (0 | 1)) => c,
                other => {
                    return Err(bad(
                        &rpath,
                        format!(
                            "`{}` rollout {}: success with lifted {other:?}",
                            rec.name, r.index
                        ),
                    ));
                }
            };
            if r.commanded > 1 {
                return Err(bad(
                    &rpath,
                    format!(
                        "`{}` rollout {}: commanded cube {}",
                        rec.name, r.index, r.commanded
                    ),
                ));
            }
            if replay.len() != r.steps + 1 {
                return Err(bad(
                    &dir.join(REPLAYS_FILE),
                    format!(
                        "`{}` rollout {}: {} frames for {} steps (expected steps + 1)",
                        rec.name,
                        r.index,
                        replay.len(),
                        r.steps
                    ),
                ));
            }
            // Every frame has its joint angles (the reader checked the width).
            let tcp = replay
                .frames()
                .map(|f| {
                    let q: [f64; 7] = std::array::from_fn(|j| f64::from(f[j]));
                    let w = base * nalgebra::Point3::from(glmm_sim::tcp_position(&q));
                    [w.x, w.y, w.z]
                })
                .collect();
            out.push(Stimulus {
                id: StimulusId {
                    run: run.to_string(),
                    algorithm: rec.name.clone(),
                    index: r.index,
                },
                commanded: r.commanded,
                lifted,
                steps: r.steps,
                dt: replays.dt,
                goals: r.goals,
                eq8: e,
                posterior: p,
                replay: replay.clone(),
                tcp,
            });
        }
        names.push(rec.name);
    }
    let beta = summary.diagnostics["posterior_legibility"]["calibration"]["beta"]
        .as_f64()
        .filter(|b| b.is_finite() && *b > 0.0);
    Ok((scene, names, out, beta))
}

impl StimulusSet {
    /// Loads a `glmm_two_blocks` output folder, or every run of a sweep folder (`runs/*/`).
    ///
    /// # Errors
    /// [`Error::Stimuli`] naming the file: a missing or malformed `rollouts.json`,
    /// `summary.json` or `replays.safetensors`, scores or replays that do not match the
    /// rollouts, a run with another robot or scene than the first, no successful rollout.
    pub fn load(root: &Path) -> Result<Self> {
        let mut runs: Vec<(PathBuf, String)> = Vec::new();
        if root.join(ROLLOUTS_FILE).is_file() {
            runs.push((root.to_path_buf(), ".".into()));
        } else if root.join("runs").is_dir() {
            let rd = std::fs::read_dir(root.join("runs")).map_err(|e| bad(root, e.to_string()))?;
            let mut dirs: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join(ROLLOUTS_FILE).is_file())
                .collect();
            dirs.sort();
            for d in dirs {
                let name = d
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                runs.push((d, name));
            }
        }
        if runs.is_empty() {
            return Err(bad(
                root,
                format!(
                    "neither `{ROLLOUTS_FILE}` nor `runs/*/{ROLLOUTS_FILE}`: not a study or sweep output folder"
                ),
            ));
        }
        let mut scene = None;
        let mut algorithms: Vec<String> = Vec::new();
        let mut stimuli = Vec::new();
        let mut betas = Vec::new();
        let mut fingerprint = Sha256::new();
        for (dir, run) in &runs {
            fingerprint.update(run.as_bytes());
            for f in [ROLLOUTS_FILE, SUMMARY_FILE, REPLAYS_FILE] {
                let p = dir.join(f);
                let bytes = std::fs::read(&p).map_err(|e| bad(&p, e.to_string()))?;
                fingerprint.update((bytes.len() as u64).to_le_bytes());
                fingerprint.update(&bytes);
            }
            let (s, names, st, beta) = load_run(dir, run)?;
            betas.push(beta);
            match &scene {
                None => scene = Some(s),
                Some(first) if *first != s => {
                    return Err(bad(
                        &dir.join(SUMMARY_FILE),
                        format!("scene {s:?} differs from the first run's {first:?}"),
                    ));
                }
                Some(_) => {}
            }
            for n in names {
                if !algorithms.contains(&n) {
                    algorithms.push(n);
                }
            }
            stimuli.extend(st);
        }
        let (Some(scene), false) = (scene, stimuli.is_empty()) else {
            return Err(bad(root, "no successful rollout to show"));
        };
        let posterior_beta = match betas.first() {
            Some(Some(b)) if betas.iter().all(|x| *x == Some(*b)) => Some(*b),
            _ => None,
        };
        Ok(Self {
            root: root.to_path_buf(),
            scene,
            stimuli,
            algorithms,
            posterior_beta,
            fingerprint: fingerprint
                .finalize()
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
        })
    }

    /// The stimulus `id`.
    pub fn get(&self, id: &StimulusId) -> Option<&Stimulus> {
        self.stimuli.iter().find(|s| &s.id == id)
    }
}
