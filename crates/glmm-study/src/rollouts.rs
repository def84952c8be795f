//! Rollouts (§5.3): each algorithm runs `n_rollouts` episodes of the two-block task with balanced
//! commanded goals (episode i commands cube i mod N, N the scene's cubes: 2 in the paper). All algorithms see the same start states
//! (paired design: episode i of every algorithm is reset with the same seed); each algorithm's own
//! sampling draws from its own seed stream.
//!
//! The recorded TCP path follows robomimic's convention for demonstrations: the observation
//! *before* each action, so a path has one point per executed action and ends with the state from
//! which the final (lifting) action was taken. The demonstrations' Eq. 8 scores are computed on the
//! same convention, so rollout and demo scores are comparable.

use std::collections::BTreeMap;

use glmm_metrics as eq8;
use glmm_sim::{TwoBlockConfig, TwoBlockEnv};
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};

use super::config::StudyConfig;
use super::policies::{Algorithm, RolloutPolicy};
use super::seeds::{self, Stream};
use crate::error::Result;

/// Why an episode did not lift a cube.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// The horizon (or the environment's own time limit) ended the episode.
    Timeout,
    /// A robot link sank into the table and the task ended the episode
    /// (`glmm_sim::TableContact::EndEpisode`).
    TablePenetration,
}

impl Failure {
    /// Every reason, in report order.
    pub const ALL: [Failure; 2] = [Failure::Timeout, Failure::TablePenetration];

    /// The reason as written in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Failure::Timeout => "timeout",
            Failure::TablePenetration => "table_penetration",
        }
    }
}

/// One episode.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Rollout {
    /// Episode index within the algorithm's rollouts.
    pub index: usize,
    /// Seed of the environment reset.
    pub env_seed: u64,
    /// Commanded goal (0 = red, 1 = green, 2 = blue, …). The unconditioned VAE ignores it.
    pub commanded: usize,
    /// Some cube was lifted (the paper counts either block as a success).
    pub success: bool,
    /// Which cube was lifted.
    pub lifted: Option<usize>,
    /// Executed control steps.
    pub steps: usize,
    /// TCP (end-effector) positions, one per executed action (the observation before it).
    pub tcp: Vec<[f64; 3]>,
    /// Cube start positions (the goals of Eq. 8), cube 0 (red) first.
    pub goals: Vec<[f64; 3]>,
    /// Eq. 8 score with g* = the lifted cube (successful episodes only), before normalisation.
    pub legibility_raw: Option<f64>,
    /// Why the episode failed (`None` exactly when it succeeded).
    #[serde(default)]
    pub failure: Option<Failure>,
    /// The replay: `steps + 1` frames (the state before each action, then after the last) of
    /// [`legible_replay::columns`]`(goals.len())` values each, frame after frame; written to
    /// `replays.safetensors` (`legible_replay`), not to `rollouts.json`.
    #[serde(skip)]
    pub frames: Vec<f64>,
}

impl Rollout {
    /// The lifted cube is the commanded one.
    pub fn goal_correct(&self) -> bool {
        self.success && self.lifted == Some(self.commanded)
    }

    /// This episode as `glmm-metrics` sees it, for [`eq8::summarise_rollouts`]: the TCP path, the
    /// cubes as goals, the lifted cube (only when the episode succeeded) and the commanded one
    /// (every algorithm is commanded, the unconditioned VAE ignores it).
    pub fn as_eq8(&self) -> eq8::Rollout<'_> {
        eq8::Rollout {
            path: &self.tcp,
            goals: &self.goals,
            lifted: if self.success { self.lifted } else { None },
            commanded: Some(self.commanded),
        }
    }
}

/// The test rollouts of every algorithm; iterates in display order (the order of
/// [`Algorithm`]).
pub type Runs = BTreeMap<Algorithm, Vec<Rollout>>;

/// A fresh two-block environment of the study: `scene` with the rollouts' `horizon`. Every job of
/// the study (a model's evaluation rollouts, an algorithm's test rollouts) runs in its own: a reset
/// restores the world completely, so which environment a batch runs in never changes its result.
pub(crate) fn env(scene: &TwoBlockConfig, horizon: usize) -> Result<TwoBlockEnv> {
    Ok(TwoBlockEnv::new(TwoBlockConfig {
        horizon,
        ..scene.clone()
    })?)
}

/// The two-block environment of `cfg.scene` with the episode length `cfg.horizon`.
pub fn study_env(cfg: &StudyConfig) -> Result<TwoBlockEnv> {
    env(&cfg.scene, cfg.horizon)
}

/// Where the seeds of a batch of rollouts come from.
#[derive(Clone, Copy, Debug)]
pub struct RolloutSeeds {
    /// Master seed.
    pub master: u64,
    /// Stream of the environment resets.
    pub reset: Stream,
    /// Stream of the policy's sampling.
    pub policy: Stream,
    /// Sub-stream of the policy (algorithm or model index).
    pub policy_sub: u64,
}

impl RolloutSeeds {
    /// Test rollouts of algorithm `algorithm`.
    pub fn test(master: u64, algorithm: u64) -> Self {
        Self {
            master,
            reset: Stream::TestReset,
            policy: Stream::TestPolicy,
            policy_sub: algorithm,
        }
    }

    /// Checkpoint-selection rollouts of model `model`.
    pub fn eval(master: u64, model: u64) -> Self {
        Self {
            master,
            reset: Stream::EvalReset,
            policy: Stream::EvalPolicy,
            policy_sub: model,
        }
    }
}

/// Run one episode from `env.reset(env_seed)` for at most `horizon` steps; it stops at the first
/// success or when the environment says it is done.
pub fn run_episode(
    env: &mut TwoBlockEnv,
    policy: &mut dyn RolloutPolicy,
    index: usize,
    env_seed: u64,
    commanded: usize,
    policy_seed: u64,
    horizon: usize,
) -> Result<Rollout> {
    let mut obs = env.reset(env_seed);
    let goals = env.cube_start_positions().to_vec();
    policy.begin(commanded, policy_seed)?;
    let mut tcp = Vec::with_capacity(horizon);
    let width = legible_replay::FRAME_ARM_COLUMNS + 7 * goals.len();
    let mut frames = Vec::with_capacity((horizon + 1) * width);
    let frame = |frames: &mut Vec<f64>, env: &TwoBlockEnv, obs: &glmm_sim::Obs| {
        frames.extend_from_slice(&env.q());
        frames.push(env.finger_opening());
        for c in obs.cubes.iter() {
            frames.extend_from_slice(&c.pos);
            frames.extend_from_slice(&c.quat);
        }
    };
    let mut success = false;
    let mut lifted = None;
    let mut failure = Some(Failure::Timeout);
    for _ in 0..horizon {
        let flat = obs.to_flat();
        tcp.push(obs.robot0_eef_pos);
        frame(&mut frames, env, &obs);
        let action = policy.act(&flat)?;
        let step = env.step(&action)?;
        obs = step.obs;
        if step.success {
            success = true;
            lifted = step.lifted.map(|c| c.index());
            failure = None;
            break;
        }
        if step.done {
            if let Some(glmm_sim::FailureReason::TablePenetration { .. }) = step.info.failure {
                failure = Some(Failure::TablePenetration);
            }
            break;
        }
    }
    frame(&mut frames, env, &obs);
    let legibility_raw = match lifted {
        Some(target) if success => Some(glmm_metrics::distance_legibility(&tcp, &goals, target)?),
        _ => None,
    };
    Ok(Rollout {
        index,
        env_seed,
        commanded,
        success,
        lifted,
        steps: tcp.len(),
        tcp,
        goals,
        legibility_raw,
        failure,
        frames,
    })
}

/// Run `n` episodes with balanced commanded goals (episode i commands cube `i % N`, N the
/// scene's cubes).
pub fn run_rollouts(
    env: &mut TwoBlockEnv,
    policy: &mut dyn RolloutPolicy,
    n: usize,
    horizon: usize,
    seeds: RolloutSeeds,
    progress: Option<&ProgressBar>,
) -> Result<Vec<Rollout>> {
    let mut out = Vec::with_capacity(n);
    let n_goals = env.n_cubes();
    for i in 0..n {
        let env_seed = seeds::derive(seeds.master, seeds.reset, 0, i as u64);
        let policy_seed = seeds::derive(seeds.master, seeds.policy, seeds.policy_sub, i as u64);
        out.push(run_episode(
            env,
            policy,
            i,
            env_seed,
            i % n_goals,
            policy_seed,
            horizon,
        )?);
        if let Some(pb) = progress {
            pb.inc(1);
        }
    }
    Ok(out)
}

/// Success rate of a batch (0 for an empty batch).
pub fn success_rate(rollouts: &[Rollout]) -> f64 {
    if rollouts.is_empty() {
        return 0.0;
    }
    rollouts.iter().filter(|r| r.success).count() as f64 / rollouts.len() as f64
}
