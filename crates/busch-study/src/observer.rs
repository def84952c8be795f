//! The observer: who watches the robot and presses a button (Busch et al. §3.1.1).
//!
//! The protocol talks to an observer only through the [`Evaluator`] trait: it hands over one
//! [`Trial`] (the robot's motion as a timed TCP path, the button the robot is going to press and
//! the time it pressed it) and gets back a [`Response`] (T_subject and the button pressed).
//! [`SimulatedObserver`] implements it with a model of a person; a real person behind a GUI or a
//! button box can implement the same trait, with no change to the protocol.
//!
//! # The simulated observer (a stand-in for the paper's human subjects)
//!
//! It watches the TCP path frame by frame (every `frame_dt` seconds) and keeps, for each button
//! `b`, a log-score
//!
//! ```text
//! score_b(t) = log P_Dragan(b | ξ_0→t)  +  w · log L_memory(ξ_0→t | b)  +  ν_b(t)
//! ```
//!
//! * `P_Dragan` is the goal posterior of Dragan et al. (glmm-metrics' [`GoalPosterior`]): the
//!   observer's prior model of how robots move (efficiently, towards their goal).
//! * `L_memory` is its learned model of *this* robot: for every button a running mean of the TCP
//!   paths it has seen for that button, aligned in time from motion onset. The log-likelihood of
//!   the path seen so far is `−∫ ‖x(t) − M_b(t)‖² / (2 σ_m²) dt` (evidence per second).
//! * `w = w_max · (1 − (1 − η)^n)` is its trust in that memory; `n` is the number of trials it has
//!   seen of the less-often seen button (0 until it has seen both), `η` its learning rate, which
//!   is also the step of the running mean (`M_b ← M_b + η (x − M_b)`, the first path is copied).
//! * `ν_b` is a random walk with `noise` · √Δt steps: noisy evidence accumulation.
//!
//! The posterior is the softmax of the scores. The observer commits at the first frame where the
//! leading posterior reaches its `threshold`, and presses that button `reaction_time` seconds
//! later (it can be the wrong one: δ = 1). If it has not committed when the robot presses its
//! button, it presses the same button one reaction time after the robot. After the trial it learns
//! the whole path under the robot's button.
//!
//! The consequence that Experiments C and D measure: a path that deviates from the others in a
//! direction the Dragan model ignores (an *idiosyncratic* motion, e.g. an upward swing when both
//! buttons lie on the table) becomes readable to the observer that has learnt it, but not to a
//! new one, whereas a lateral exaggeration towards the button (a *universally* legible motion) is
//! readable to both.
//!
//! Because every score depends only on the path up to the current frame, the observer evaluates
//! the whole path at once and scans it for the first crossing: this equals watching it unfold.

use glmm_metrics::{GoalPosterior, GoalPosteriorConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::drift_diffusion_observer::DriftDiffusionParams;
use crate::error::{Error, Result};
use crate::learning_only_observer::LearningOnlyParams;
use crate::observer_model::ObserverModel;

/// One trial as the observer experiences it.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial<'a> {
    /// Index of the trial in the observer's session (0-based).
    pub index: usize,
    /// Sample times of the robot motion, from motion onset (s, increasing, first = 0).
    pub times: &'a [f64],
    /// TCP positions at `times` (m, world frame).
    pub tcp: &'a [[f64; 3]],
    /// Time at which the robot pressed its button (s); the end of the motion if it pressed none.
    pub t_robot: f64,
    /// The button the robot moves to (index into the observer's goals). A person learns it when
    /// the robot presses; the simulated observer uses it only after `t_robot` and for learning.
    pub robot_button: usize,
}

/// What the observer did.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Response {
    /// T_subject: time from motion onset to the observer's button press (s).
    pub t_subject: f64,
    /// Button the observer pressed (index into the goals).
    pub pressed: usize,
    /// Time at which the observer committed (T_subject − reaction time) (s).
    pub t_decision: f64,
    /// `true` if the observer committed before the robot pressed.
    pub predicted: bool,
}

/// Anything that watches a trial and presses a button: a simulated observer or a person.
pub trait Evaluator {
    /// Shows `trial` to the evaluator and returns its press. Called once per trial, in order;
    /// an evaluator may learn from every trial it is shown.
    fn evaluate(&mut self, trial: &Trial<'_>) -> Result<Response>;
}

/// Parameters of one simulated observer. [`Default`] is a typical observer of the population.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverParams {
    /// Posterior the leading button must reach before the observer commits, in (0.5, 1).
    pub threshold: f64,
    /// Reaction time between commitment and press (s), ≥ 0 (two-choice: 0.25–0.45 s).
    pub reaction_time: f64,
    /// η in (0, 1]: running-mean step of the path memory and rate at which trust in it grows.
    pub learning_rate: f64,
    /// Evidence noise: standard deviation of the per-button random walk per √s (≥ 0).
    pub noise: f64,
    /// β of the Dragan goal posterior (≥ 0), with V_g(X) = ½‖g − X‖² / (1 s): the log-odds of
    /// two goals are β (Q − S)·(g₁ − g₂) (1/m²).
    pub beta: f64,
    /// σ_m: spatial tolerance of the path memory (m, > 0).
    pub memory_sigma: f64,
    /// w_max ≥ 0: trust in the memory after many trials.
    pub memory_trust: f64,
    /// Perception frame period (s, > 0).
    pub frame_dt: f64,
    /// Seed of the observer's noise.
    pub seed: u64,
    /// Which model of a person this observer is ([`ObserverModel`]; default the Dragan + memory
    /// model described above). [`new_observer`](crate::new_observer) builds the matching
    /// [`Evaluator`]; [`SimulatedObserver`] is always the Dragan + memory model.
    pub model: ObserverModel,
    /// Parameters of the learning-only model (used when `model` is `LearningOnly`).
    pub learning_only: LearningOnlyParams,
    /// Parameters of the drift-diffusion model (used when `model` is `DriftDiffusion`).
    pub drift_diffusion: DriftDiffusionParams,
}

impl Default for ObserverParams {
    fn default() -> Self {
        Self {
            threshold: 0.9,
            reaction_time: 0.35,
            learning_rate: 0.15,
            noise: 0.6,
            beta: 540.0,
            memory_sigma: 0.027,
            memory_trust: 1.0,
            frame_dt: 0.05,
            seed: 0,
            model: ObserverModel::default(),
            learning_only: LearningOnlyParams::default(),
            drift_diffusion: DriftDiffusionParams::default(),
        }
    }
}

impl ObserverParams {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let finite = |f: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(Error::config(f, v, "must be finite"))
            }
        };
        finite("threshold", self.threshold)?;
        if !(self.threshold > 0.5 && self.threshold < 1.0) {
            return Err(Error::config(
                "threshold",
                self.threshold,
                "must lie in (0.5, 1)",
            ));
        }
        finite("reaction_time", self.reaction_time)?;
        if self.reaction_time < 0.0 {
            return Err(Error::config(
                "reaction_time",
                self.reaction_time,
                "must be >= 0",
            ));
        }
        finite("learning_rate", self.learning_rate)?;
        if !(self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(Error::config(
                "learning_rate",
                self.learning_rate,
                "must lie in (0, 1]",
            ));
        }
        finite("noise", self.noise)?;
        if self.noise < 0.0 {
            return Err(Error::config("noise", self.noise, "must be >= 0"));
        }
        finite("beta", self.beta)?;
        if self.beta < 0.0 {
            return Err(Error::config("beta", self.beta, "must be >= 0"));
        }
        finite("memory_sigma", self.memory_sigma)?;
        if self.memory_sigma <= 0.0 {
            return Err(Error::config(
                "memory_sigma",
                self.memory_sigma,
                "must be > 0",
            ));
        }
        finite("memory_trust", self.memory_trust)?;
        if self.memory_trust < 0.0 {
            return Err(Error::config(
                "memory_trust",
                self.memory_trust,
                "must be >= 0",
            ));
        }
        finite("frame_dt", self.frame_dt)?;
        if self.frame_dt <= 0.0 {
            return Err(Error::config("frame_dt", self.frame_dt, "must be > 0"));
        }
        self.learning_only.validate()?;
        self.drift_diffusion.validate()
    }
}

/// Time-aligned running mean of the paths seen for one button.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct PathMemory {
    /// Mean TCP position at frame k (time k · frame_dt).
    pub frames: Vec<[f64; 3]>,
    /// Number of paths learnt.
    pub count: usize,
}

/// A simulated observer: parameters, goals, path memories and its own random stream.
#[derive(Clone, Debug)]
pub struct SimulatedObserver {
    params: ObserverParams,
    goals: Vec<[f64; 3]>,
    prior_model: GoalPosterior,
    memory: Vec<PathMemory>,
    rng: ChaCha8Rng,
    frames: Vec<[f64; 3]>,
}

impl SimulatedObserver {
    /// A fresh observer (no memory) of a scene with the given goal (button) positions.
    pub fn new(params: ObserverParams, goals: &[[f64; 3]]) -> Result<Self> {
        params.validate()?;
        check_goals(goals)?;
        let rng = ChaCha8Rng::seed_from_u64(params.seed);
        let prior_model = GoalPosterior::uniform(
            goals.to_vec(),
            GoalPosteriorConfig {
                beta: params.beta,
                ..Default::default()
            },
        )?;
        Ok(Self {
            prior_model,
            memory: vec![PathMemory::default(); goals.len()],
            goals: goals.to_vec(),
            params,
            rng,
            frames: Vec::new(),
        })
    }

    /// The observer's parameters.
    pub fn params(&self) -> &ObserverParams {
        &self.params
    }

    /// The path memory for every button.
    pub fn memory(&self) -> &[PathMemory] {
        &self.memory
    }

    /// Current trust `w` in the path memory (0 for a fresh observer).
    pub fn memory_weight(&self) -> f64 {
        memory_weight(
            &self.memory,
            self.params.memory_trust,
            self.params.learning_rate,
        )
    }

    /// Resamples the path on the perception frames (linear interpolation, the last position held).
    fn resample(&mut self, times: &[f64], tcp: &[[f64; 3]], until: f64) {
        resample_frames(&mut self.frames, self.params.frame_dt, times, tcp, until);
    }

    /// Learns a path under `button` (after the trial).
    fn learn(&mut self, button: usize) {
        learn_path(
            &mut self.memory[button],
            &self.frames,
            self.params.learning_rate,
        );
    }
}

/// Trust `w = w_max (1 − (1 − η)^n)` in path memories, `n` the fewest paths learnt for a button.
pub(crate) fn memory_weight(memory: &[PathMemory], trust: f64, eta: f64) -> f64 {
    let n = memory.iter().map(|m| m.count).min().unwrap_or(0);
    if n == 0 {
        return 0.0;
    }
    trust * (1.0 - (1.0 - eta).powi(n.min(i32::MAX as usize) as i32))
}

/// Resamples a timed path on frames `k · dt`, `k` up to `until` (linear interpolation, the
/// last position held), into `frames`.
pub(crate) fn resample_frames(
    frames: &mut Vec<[f64; 3]>,
    dt: f64,
    times: &[f64],
    tcp: &[[f64; 3]],
    until: f64,
) {
    let n = (until / dt).floor() as usize + 1;
    frames.clear();
    let mut j = 0;
    for k in 0..n {
        let t = k as f64 * dt;
        while j + 1 < times.len() && times[j + 1] <= t {
            j += 1;
        }
        let p = if j + 1 < times.len() && t > times[j] {
            let u = (t - times[j]) / (times[j + 1] - times[j]);
            let (a, b) = (tcp[j], tcp[j + 1]);
            [
                a[0] + u * (b[0] - a[0]),
                a[1] + u * (b[1] - a[1]),
                a[2] + u * (b[2] - a[2]),
            ]
        } else {
            tcp[j]
        };
        frames.push(p);
    }
}

/// Learns the framed path `frames` into `mem` (running mean with step `eta`; the first path
/// is copied).
pub(crate) fn learn_path(mem: &mut PathMemory, frames: &[[f64; 3]], eta: f64) {
    if mem.count == 0 {
        mem.frames = frames.to_vec();
    } else {
        let last_seen = *frames.last().expect("at least one frame");
        if mem.frames.len() < frames.len() {
            let last = *mem.frames.last().expect("non-empty memory");
            mem.frames.resize(frames.len(), last);
        }
        for (k, m) in mem.frames.iter_mut().enumerate() {
            let x = frames.get(k).copied().unwrap_or(last_seen);
            for d in 0..3 {
                m[d] += eta * (x[d] - m[d]);
            }
        }
    }
    mem.count += 1;
}

/// Checks that the goals are at least two and finite.
pub(crate) fn check_goals(goals: &[[f64; 3]]) -> Result<()> {
    if goals.len() < 2 {
        return Err(Error::config(
            "goals",
            goals.len(),
            "an observer needs at least two buttons",
        ));
    }
    if let Some(g) = goals.iter().flatten().find(|v| !v.is_finite()) {
        return Err(Error::config(
            "goals",
            *g,
            "goal coordinates must be finite",
        ));
    }
    Ok(())
}

/// The press when the observer committed to `decision = (button, time)`, or, if it did not,
/// the robot's button one `reaction_time` after the robot pressed.
pub(crate) fn respond(
    decision: Option<(usize, f64)>,
    reaction_time: f64,
    trial: &Trial<'_>,
) -> Response {
    match decision {
        Some((b, t)) => Response {
            t_subject: t + reaction_time,
            pressed: b,
            t_decision: t,
            predicted: true,
        },
        None => Response {
            t_subject: trial.t_robot + reaction_time,
            pressed: trial.robot_button,
            t_decision: trial.t_robot,
            predicted: false,
        },
    }
}

pub(crate) fn check_trial(trial: &Trial<'_>, n_goals: usize) -> Result<()> {
    let bad_trial = |field: &'static str, value: String, reason: &'static str| {
        Error::trial(trial.index, field, value, reason)
    };
    if trial.times.is_empty() || trial.times.len() != trial.tcp.len() {
        return Err(bad_trial(
            "tcp",
            format!(
                "{} positions for {} times",
                trial.tcp.len(),
                trial.times.len()
            ),
            "needs one TCP position per time, at least one",
        ));
    }
    if let Some(t) = trial.times.iter().find(|t| !t.is_finite()) {
        return Err(bad_trial("times", t.to_string(), "must be finite"));
    }
    if trial.times.windows(2).any(|w| w[1] <= w[0]) {
        return Err(bad_trial(
            "times",
            "not increasing".into(),
            "must be strictly increasing",
        ));
    }
    if let Some(v) = trial.tcp.iter().flatten().find(|v| !v.is_finite()) {
        return Err(bad_trial("tcp", v.to_string(), "must be finite"));
    }
    if !(trial.t_robot.is_finite() && trial.t_robot >= 0.0) {
        return Err(bad_trial(
            "t_robot",
            trial.t_robot.to_string(),
            "must be finite and >= 0",
        ));
    }
    if trial.robot_button >= n_goals {
        return Err(bad_trial(
            "robot_button",
            trial.robot_button.to_string(),
            "not one of the observer's buttons",
        ));
    }
    Ok(())
}

impl Evaluator for SimulatedObserver {
    fn evaluate(&mut self, trial: &Trial<'_>) -> Result<Response> {
        check_trial(trial, self.goals.len())?;
        let p = self.params.clone();
        let t_end = trial.t_robot.max(*trial.times.last().expect("checked"));
        self.resample(trial.times, trial.tcp, t_end);
        let n_goals = self.goals.len();
        let frame_times: Vec<f64> = (0..self.frames.len())
            .map(|k| k as f64 * p.frame_dt)
            .collect();
        let prior = prior_log_posteriors(&self.prior_model, &frame_times, &self.frames)?;
        let w = self.memory_weight();
        let mut mem_ll = vec![0.0; n_goals];
        let mut walk = vec![0.0; n_goals];
        let step_sd = p.noise * p.frame_dt.sqrt();
        let inv2s2 = 1.0 / (2.0 * p.memory_sigma * p.memory_sigma);
        let mut scores = vec![0.0; n_goals];
        let mut decision: Option<(usize, f64)> = None;
        for k in 0..self.frames.len() {
            let t = frame_times[k];
            if t > trial.t_robot {
                break;
            }
            let x = self.frames[k];
            if k > 0 {
                for (b, wb) in walk.iter_mut().enumerate() {
                    let z: f64 = StandardNormal.sample(&mut self.rng);
                    *wb += step_sd * z;
                    if w > 0.0 {
                        let m = &self.memory[b].frames;
                        let mk = m.get(k).or(m.last()).copied().unwrap_or(x);
                        let d2 = (x[0] - mk[0]).powi(2)
                            + (x[1] - mk[1]).powi(2)
                            + (x[2] - mk[2]).powi(2);
                        mem_ll[b] -= d2 * inv2s2 * p.frame_dt;
                    }
                }
            }
            for b in 0..n_goals {
                scores[b] = prior[k * n_goals + b] + w * mem_ll[b] + walk[b];
            }
            let (lead, lead_p) = softmax_max(&scores);
            if lead_p >= p.threshold {
                decision = Some((lead, t));
                break;
            }
        }
        let response = respond(decision, p.reaction_time, trial);
        self.learn(trial.robot_button);
        Ok(response)
    }
}

/// log P_Dragan(goal | path up to frame k) for every frame k and goal (flat, frame-major).
fn prior_log_posteriors(
    model: &GoalPosterior,
    times: &[f64],
    frames: &[[f64; 3]],
) -> Result<Vec<f64>> {
    let n_goals = model.goals().len();
    if frames.len() < 2 {
        // A single frame: the posterior is the prior.
        return Ok(model.prior().iter().map(|p| p.max(1e-300).ln()).collect());
    }
    let curves = model.curves(times, frames)?;
    let mut out = Vec::with_capacity(frames.len() * n_goals);
    for p in &curves.probabilities {
        out.extend(p.iter().map(|p| p.max(1e-300).ln()));
    }
    Ok(out)
}

/// Index and probability of the largest softmax component.
pub(crate) fn softmax_max(scores: &[f64]) -> (usize, f64) {
    let (mut lead, mut max) = (0, f64::NEG_INFINITY);
    for (i, &s) in scores.iter().enumerate() {
        if s > max {
            lead = i;
            max = s;
        }
    }
    let z: f64 = scores.iter().map(|s| (s - max).exp()).sum();
    (lead, 1.0 / z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn softmax_max_of_equal_scores_is_uniform() {
        let (i, p) = softmax_max(&[1.0, 1.0]);
        assert_eq!(i, 0);
        assert_relative_eq!(p, 0.5, epsilon = 1e-12);
        let (i, p) = softmax_max(&[0.0, 9f64.ln()]);
        assert_eq!(i, 1);
        assert_relative_eq!(p, 0.9, epsilon = 1e-12);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let d = ObserverParams::default;
        for (p, f) in [
            (
                ObserverParams {
                    threshold: 0.4,
                    ..d()
                },
                "threshold",
            ),
            (
                ObserverParams {
                    threshold: f64::NAN,
                    ..d()
                },
                "threshold",
            ),
            (
                ObserverParams {
                    reaction_time: -1.0,
                    ..d()
                },
                "reaction_time",
            ),
            (
                ObserverParams {
                    learning_rate: 0.0,
                    ..d()
                },
                "learning_rate",
            ),
            (ObserverParams { noise: -0.1, ..d() }, "noise"),
            (
                ObserverParams {
                    memory_sigma: 0.0,
                    ..d()
                },
                "memory_sigma",
            ),
            (
                ObserverParams {
                    frame_dt: f64::INFINITY,
                    ..d()
                },
                "frame_dt",
            ),
        ] {
            match p.validate() {
                Err(crate::Error::InvalidConfig { field, .. }) => assert_eq!(field, f),
                other => panic!("expected InvalidConfig({f}), got {other:?}"),
            }
        }
        d().validate().unwrap();
    }
}
