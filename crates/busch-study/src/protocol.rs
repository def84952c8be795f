//! The experimental protocols of Busch et al.: Experiments A and B (habituation, then PI^BB
//! optimisation with one observer), C (the same, starting from previously optimised policies)
//! and D (presentation of previously optimised and straight trajectories, no optimisation).
//!
//! A session is one observer going through one protocol. The protocol owns the loop and talks to
//! the observer only through [`Evaluator`], and to the optimisers only through ask/tell, so a
//! person could sit in the observer's seat.
//!
//! Button order: trials come in chunks of 2K (K = PI^BB samples per update); each chunk holds K
//! trials per button in seeded random order, so both optimisers complete an update every chunk.

use pibb::{PiBB, PiBBConfig};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::cost::{CostConfig, TrialCost};
use crate::error::{Error, Result};
use crate::observer::{Evaluator, ObserverParams, Response, Trial};
use crate::policies::{Execution, PolicyKind, Robot};
use crate::seeds::BuschStream;

/// Schedule and optimiser of the learning protocols (A, B, C).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ProtocolConfig {
    /// Habituation trials with the initial policies (paper: 32).
    pub habituation_trials: usize,
    /// Optimisation trials (paper: 96).
    pub optimisation_trials: usize,
    /// Trials per analysis block (paper: 8).
    pub block_size: usize,
    /// PI^BB (paper: K = 8, Σ₀ = 5 I, λ = 0.9); its seed is replaced per session and button
    /// ([`BuschStream::Optimiser`]).
    pub pibb: PiBBConfig,
    /// Eq. 1.
    pub cost: CostConfig,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        Self {
            habituation_trials: 32,
            optimisation_trials: 96,
            block_size: 8,
            pibb: PiBBConfig::default(),
            cost: CostConfig::default(),
        }
    }
}

impl ProtocolConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if self.block_size == 0 {
            return Err(Error::config("protocol.block_size", 0, "must be >= 1"));
        }
        if self.habituation_trials < self.block_size {
            return Err(Error::config(
                "protocol.habituation_trials",
                self.habituation_trials,
                "needs at least one block (normalisation uses the last habituation block)",
            ));
        }
        if !self.habituation_trials.is_multiple_of(self.block_size)
            || !self.optimisation_trials.is_multiple_of(self.block_size)
        {
            return Err(Error::config(
                "protocol.optimisation_trials",
                format!("{} + {}", self.habituation_trials, self.optimisation_trials),
                "habituation and optimisation must be whole blocks",
            ));
        }
        self.pibb.validate()?;
        self.cost.validate()
    }

    /// Total trials of a learning session.
    pub fn n_trials(&self) -> usize {
        self.habituation_trials + self.optimisation_trials
    }
}

/// Phase of a trial.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The initial policies, unchanged.
    Habituation,
    /// PI^BB samples.
    Optimisation,
    /// Experiment D: fixed trajectories shown in random order.
    Presentation,
}

/// Everything recorded about one trial.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrialRecord {
    /// Trial index in the session (0-based).
    pub trial: usize,
    /// Phase.
    pub phase: Phase,
    /// Button the robot moved to (0 = red, 1 = yellow).
    pub button: usize,
    /// Trajectory label ("DMP", "VP", "S", "DMP_1", ...).
    pub label: String,
    /// T_robot (s): when the robot pressed (end of motion if it pressed none).
    pub t_robot: f64,
    /// `false` if the robot did not press its button.
    pub robot_ok: bool,
    /// T_subject (s).
    pub t_subject: f64,
    /// Button the observer pressed.
    pub pressed: usize,
    /// δ_buttons: the observer pressed a different button from the robot's target, or the robot
    /// missed its button.
    pub error: bool,
    /// The observer committed before the robot pressed.
    pub predicted: bool,
    /// Σ|jerk| of the executed trajectory (unscaled).
    pub jerk: f64,
    /// IK converged along the whole path (always true for the DMP).
    pub ik_converged: bool,
    /// Eq. 1 (optimisation trials only).
    pub cost: Option<TrialCost>,
}

/// One observer's session.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Session {
    /// The observer.
    pub observer: ObserverParams,
    /// Policy type (None for Experiment D).
    pub kind: Option<PolicyKind>,
    /// Every trial.
    pub trials: Vec<TrialRecord>,
    /// Policy parameters at the start, per button.
    pub initial_theta: Vec<Vec<f64>>,
    /// PI^BB mean at the end, per button (the optimised policies).
    pub final_theta: Vec<Vec<f64>>,
    /// α of Eq. 1 per button (calibrated on the habituation trials).
    pub alpha: Vec<f64>,
}

/// Seeded balanced random button order: chunks of `chunk` trials, half per button, shuffled.
pub fn button_order(n: usize, chunk: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let chunk = chunk.max(2);
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let len = chunk.min(n - order.len());
        let mut c: Vec<usize> = (0..len).map(|i| i % 2).collect();
        c.shuffle(rng);
        order.extend(c);
    }
    order
}

fn observe(
    observer: &mut dyn Evaluator,
    trial: usize,
    button: usize,
    exec: &Execution,
) -> Result<Outcome> {
    let response = observer.evaluate(&Trial {
        index: trial,
        times: &exec.times,
        tcp: &exec.tcp,
        t_robot: exec.t_robot,
        robot_button: button,
    })?;
    let robot_ok = exec.robot_pressed == Some(button);
    Ok(Outcome {
        error: response.pressed != button || !robot_ok,
        response,
    })
}

/// The observer's response and δ_buttons.
struct Outcome {
    response: Response,
    error: bool,
}

fn record(
    trial: usize,
    phase: Phase,
    button: usize,
    label: &str,
    exec: &Execution,
    outcome: Outcome,
    cost: Option<TrialCost>,
) -> TrialRecord {
    let Outcome { response, error } = outcome;
    TrialRecord {
        trial,
        phase,
        button,
        label: label.to_string(),
        t_robot: exec.t_robot,
        robot_ok: exec.robot_pressed == Some(button),
        t_subject: response.t_subject,
        pressed: response.pressed,
        error,
        predicted: response.predicted,
        jerk: exec.jerk,
        ik_converged: exec.ik_converged,
        cost,
    }
}

/// The next trial of a step-able session: what the robot will show.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrialPlan {
    /// Trial index in the session (0-based).
    pub trial: usize,
    /// Phase.
    pub phase: Phase,
    /// Button the robot moves to (0 = red, 1 = yellow).
    pub button: usize,
    /// Trajectory label ("DMP", "VP", "S", "DMP_1", ...).
    pub label: String,
    /// What to execute.
    pub motion: PlannedMotion,
}

/// The motion of a [`TrialPlan`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub enum PlannedMotion {
    /// Policy `kind` with parameters `theta` (learning sessions: θ₀ in habituation, a PI^BB
    /// sample in optimisation).
    Policy {
        /// Policy representation.
        kind: PolicyKind,
        /// Parameters for the trial's button.
        theta: Vec<f64>,
    },
    /// Trajectory type `index` of the presentation session's list (Experiment D).
    Presented {
        /// Index into the [`Presented`] list.
        index: usize,
    },
}

/// Experiments A, B and C for one observer as a step-able ask/tell session: the caller owns the
/// loop, so a person can sit between [`next_trial`](LearningSession::next_trial) and
/// [`tell`](LearningSession::tell) for as long as it takes, and the whole state (PI^BB included)
/// is a plain serialisable value that survives a restart.
///
/// [`learning_session`] is this loop with an in-process [`Evaluator`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct LearningSession {
    kind: PolicyKind,
    cfg: ProtocolConfig,
    observer: ObserverParams,
    theta0: [Vec<f64>; 2],
    order: Vec<usize>,
    trials: Vec<TrialRecord>,
    alpha: Vec<f64>,
    optimisers: Vec<PiBB>,
    pending: Vec<Vec<Vec<f64>>>,
    costs: Vec<Vec<f64>>,
}

impl LearningSession {
    /// A session of policy `kind` from `theta0` (one per button) for the observer described by
    /// `observer_params` (recorded in the [`Session`]; a person's may be the default).
    pub fn new(
        kind: PolicyKind,
        theta0: &[Vec<f64>; 2],
        observer_params: ObserverParams,
        cfg: &ProtocolConfig,
        seed: u64,
    ) -> Result<Self> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let k = cfg.pibb.n_samples;
        let order = button_order(cfg.n_trials(), 2 * k, &mut rng);
        // PI^BB draws only from its own seeded generator, so building it now or after the
        // habituation trials gives the same samples.
        let optimisers = (0..2)
            .map(|b| {
                PiBB::new(
                    PiBBConfig {
                        seed: study_kit::seeds::derive(seed, BuschStream::Optimiser, b as u64, 0),
                        ..cfg.pibb.clone()
                    },
                    theta0[b].clone(),
                )
                .map_err(crate::Error::from)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            kind,
            cfg: cfg.clone(),
            observer: observer_params,
            theta0: theta0.clone(),
            order,
            trials: Vec::with_capacity(cfg.n_trials()),
            alpha: Vec::new(),
            optimisers,
            pending: vec![Vec::new(), Vec::new()],
            costs: vec![Vec::new(), Vec::new()],
        })
    }

    /// Policy representation.
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }

    /// The protocol.
    pub fn config(&self) -> &ProtocolConfig {
        &self.cfg
    }

    /// Trials recorded so far.
    pub fn trials(&self) -> &[TrialRecord] {
        &self.trials
    }

    /// Total trials of the session.
    pub fn n_trials(&self) -> usize {
        self.order.len()
    }

    /// `true` when every trial is recorded.
    pub fn is_done(&self) -> bool {
        self.trials.len() >= self.order.len()
    }

    /// PI^BB updates completed per button.
    pub fn n_updates(&self) -> [usize; 2] {
        [
            self.optimisers[0].n_updates(),
            self.optimisers[1].n_updates(),
        ]
    }

    /// The optimiser of `button` (its mean, covariance and update history).
    pub fn optimiser(&self, button: usize) -> Option<&PiBB> {
        self.optimisers.get(button)
    }

    /// The next trial, `None` when the session is done. Calling it again before
    /// [`tell`](Self::tell) returns the same trial (PI^BB's pending samples are kept).
    pub fn next_trial(&mut self) -> Option<TrialPlan> {
        let t = self.trials.len();
        let &b = self.order.get(t)?;
        let (phase, theta) = if t < self.cfg.habituation_trials {
            (Phase::Habituation, self.theta0[b].clone())
        } else {
            if self.costs[b].len() == self.pending[b].len() {
                self.pending[b] = self.optimisers[b].ask();
                self.costs[b].clear();
            }
            (
                Phase::Optimisation,
                self.pending[b][self.costs[b].len()].clone(),
            )
        };
        Some(TrialPlan {
            trial: t,
            phase,
            button: b,
            label: self.kind.label().to_string(),
            motion: PlannedMotion::Policy {
                kind: self.kind,
                theta,
            },
        })
    }

    /// Shows the current trial's executed motion `exec` (the [`Robot`]'s execution of
    /// [`next_trial`](Self::next_trial)'s plan) to `observer` and records the response: the
    /// cost, the PI^BB update after every K samples of a button, α at the end of habituation.
    /// On any error the session is unchanged.
    pub fn tell(&mut self, exec: &Execution, observer: &mut dyn Evaluator) -> Result<&TrialRecord> {
        let plan = self.next_trial().ok_or(Error::trial(
            self.trials.len(),
            "trial",
            self.trials.len(),
            "the session is complete",
        ))?;
        let (t, b) = (plan.trial, plan.button);
        let outcome = observe(observer, t, b, exec)?;
        let label = self.kind.label();
        if plan.phase == Phase::Habituation {
            let rec = record(t, Phase::Habituation, b, label, exec, outcome, None);
            if t + 1 == self.cfg.habituation_trials {
                let mut trials = self.trials.clone();
                trials.push(rec.clone());
                self.alpha = calibrate(&trials, &self.cfg)?;
            }
            self.trials.push(rec);
        } else {
            let cost = self.cfg.cost.evaluate(
                exec.t_robot,
                outcome.response.t_subject,
                outcome.error,
                exec.jerk,
                self.alpha[b],
            );
            let mut costs = self.costs[b].clone();
            costs.push(cost.total);
            if costs.len() == self.pending[b].len() {
                self.optimisers[b].tell(&costs)?;
            }
            self.costs[b] = costs;
            self.trials.push(record(
                t,
                Phase::Optimisation,
                b,
                label,
                exec,
                outcome,
                Some(cost),
            ));
        }
        Ok(self.trials.last().expect("just pushed"))
    }

    /// Runs the session's remaining trials in process with `observer`, executing each trial's
    /// motion with `robot` (the habituation motions once per button), and returns the finished
    /// session.
    pub fn run(mut self, robot: &mut Robot, observer: &mut dyn Evaluator) -> Result<Session> {
        let initial: Vec<Execution> = (0..2)
            .map(|b| robot.execute(self.kind, b, &self.theta0[b]))
            .collect::<Result<_>>()?;
        while let Some(plan) = self.next_trial() {
            if plan.phase == Phase::Habituation {
                self.tell(&initial[plan.button], observer)?;
            } else {
                let exec = robot.execute_plan(&plan)?;
                self.tell(&exec, observer)?;
            }
        }
        Ok(self.into_session())
    }

    /// The finished (or partial) session.
    pub fn into_session(self) -> Session {
        Session {
            observer: self.observer,
            kind: Some(self.kind),
            trials: self.trials,
            initial_theta: self.theta0.to_vec(),
            final_theta: self.optimisers.iter().map(|o| o.mean().to_vec()).collect(),
            alpha: self.alpha,
        }
    }
}

/// α per button from the habituation trials of that button.
fn calibrate(trials: &[TrialRecord], cfg: &ProtocolConfig) -> Result<Vec<f64>> {
    let mut alpha = Vec::with_capacity(2);
    for b in 0..2 {
        let init: Vec<(f64, f64)> = trials
            .iter()
            .filter(|r| r.button == b)
            .map(|r| {
                let c = cfg
                    .cost
                    .evaluate(r.t_robot, r.t_subject, r.error, r.jerk, 0.0);
                (c.total, r.jerk)
            })
            .collect();
        alpha.push(if init.is_empty() {
            0.0
        } else {
            cfg.cost.calibrate_alpha(&init)?
        });
    }
    Ok(alpha)
}

/// Experiments A, B and C for one observer: habituation with `theta0` (one per button), then
/// PI^BB optimisation of each button's policy on Eq. 1 ([`LearningSession::run`]).
pub fn learning_session(
    robot: &mut Robot,
    kind: PolicyKind,
    theta0: &[Vec<f64>; 2],
    observer: &mut dyn Evaluator,
    observer_params: ObserverParams,
    cfg: &ProtocolConfig,
    seed: u64,
) -> Result<Session> {
    LearningSession::new(kind, theta0, observer_params, cfg, seed)?.run(robot, observer)
}

/// A fixed trajectory shown in Experiment D.
#[derive(Clone, Debug)]
pub struct Presented {
    /// Label ("DMP_1", "DMP_2", "VP_1", "VP_2", "S").
    pub label: String,
    /// The executed motion per button.
    pub executions: [Execution; 2],
}

/// Experiment D for one observer as a step-able session: `sequences` random sequences, each
/// presenting every trajectory type for both buttons once in random order (the order is drawn
/// up front; nothing else draws from the session's generator).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PresentationSession {
    observer: ObserverParams,
    labels: Vec<String>,
    order: Vec<(usize, usize)>,
    trials: Vec<TrialRecord>,
}

impl PresentationSession {
    /// A session over trajectory types `labels` (the [`Presented`] list's labels, in order).
    pub fn new(
        labels: Vec<String>,
        sequences: usize,
        observer_params: ObserverParams,
        seed: u64,
    ) -> Result<Self> {
        if labels.is_empty() {
            return Err(Error::config(
                "experiment_d.trajectories",
                0,
                "needs at least one trajectory type",
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut order = Vec::with_capacity(sequences * 2 * labels.len());
        for _ in 0..sequences {
            let mut seq: Vec<(usize, usize)> =
                (0..labels.len()).flat_map(|p| [(p, 0), (p, 1)]).collect();
            seq.shuffle(&mut rng);
            order.extend(seq);
        }
        Ok(Self {
            observer: observer_params,
            labels,
            order,
            trials: Vec::new(),
        })
    }

    /// Trials recorded so far.
    pub fn trials(&self) -> &[TrialRecord] {
        &self.trials
    }

    /// Total trials of the session.
    pub fn n_trials(&self) -> usize {
        self.order.len()
    }

    /// `true` when every trial is recorded.
    pub fn is_done(&self) -> bool {
        self.trials.len() >= self.order.len()
    }

    /// The next trial, `None` when the session is done.
    pub fn next_trial(&self) -> Option<TrialPlan> {
        let t = self.trials.len();
        let &(p, b) = self.order.get(t)?;
        Some(TrialPlan {
            trial: t,
            phase: Phase::Presentation,
            button: b,
            label: self.labels[p].clone(),
            motion: PlannedMotion::Presented { index: p },
        })
    }

    /// Shows the current trial's motion `exec` to `observer` and records the response; on error
    /// the session is unchanged.
    pub fn tell(&mut self, exec: &Execution, observer: &mut dyn Evaluator) -> Result<&TrialRecord> {
        let plan = self.next_trial().ok_or(Error::trial(
            self.trials.len(),
            "trial",
            self.trials.len(),
            "the session is complete",
        ))?;
        let outcome = observe(observer, plan.trial, plan.button, exec)?;
        self.trials.push(record(
            plan.trial,
            Phase::Presentation,
            plan.button,
            &plan.label,
            exec,
            outcome,
            None,
        ));
        Ok(self.trials.last().expect("just pushed"))
    }

    /// Runs the session's remaining trials in process with `observer`, showing the motions of
    /// `presented` (the list whose labels the session was made with), and returns the finished
    /// session.
    pub fn run(mut self, presented: &[Presented], observer: &mut dyn Evaluator) -> Result<Session> {
        while let Some(plan) = self.next_trial() {
            let PlannedMotion::Presented { index } = plan.motion else {
                return Err(Error::trial(
                    plan.trial,
                    "motion",
                    "policy",
                    "expected a presented trajectory",
                ));
            };
            let p = presented.get(index).ok_or(Error::trial(
                plan.trial,
                "motion",
                index,
                "no such presented trajectory",
            ))?;
            self.tell(&p.executions[plan.button], observer)?;
        }
        Ok(self.into_session())
    }

    /// The finished (or partial) session.
    pub fn into_session(self) -> Session {
        Session {
            observer: self.observer,
            kind: None,
            trials: self.trials,
            initial_theta: Vec::new(),
            final_theta: Vec::new(),
            alpha: Vec::new(),
        }
    }
}

/// Experiment D for one observer: `sequences` random sequences, each presenting every
/// trajectory type for both buttons once in random order ([`PresentationSession::run`]).
pub fn presentation_session(
    presented: &[Presented],
    sequences: usize,
    observer: &mut dyn Evaluator,
    observer_params: ObserverParams,
    seed: u64,
) -> Result<Session> {
    let labels = presented.iter().map(|p| p.label.clone()).collect();
    PresentationSession::new(labels, sequences, observer_params, seed)?.run(presented, observer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn button_order_is_balanced_per_chunk() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let o = button_order(128, 16, &mut rng);
        assert_eq!(o.len(), 128);
        for c in o.chunks(16) {
            assert_eq!(c.iter().filter(|&&b| b == 0).count(), 8);
        }
        let mut rng2 = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(o, button_order(128, 16, &mut rng2));
        assert_ne!(o[..16], o[16..32]);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let c = ProtocolConfig {
            block_size: 0,
            ..Default::default()
        };
        assert!(
            matches!(c.validate(), Err(crate::Error::InvalidConfig { field, .. }) if field == "protocol.block_size")
        );
        let c = ProtocolConfig {
            optimisation_trials: 13,
            ..Default::default()
        };
        assert!(c.validate().is_err());
        ProtocolConfig::default().validate().unwrap();
    }
}
