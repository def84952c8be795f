//! The robot's policies (Busch et al. §3.1.4 and §4.1): a DMP in joint space, a viapoint policy in
//! task space, and the straight minimum-jerk baseline S of Experiment D.
//!
//! * DMP: 7 joints × 3 Gaussian basis functions = 21 parameters θ (the forcing-term weights),
//!   trained on a straight-line minimum-jerk demonstration to each button (task-space line from
//!   the home TCP to the button's press point → IK → joint angles). Start = home pose, goal = the
//!   demonstration's last joint configuration, τ = the motion duration.
//! * Viapoint: θ = (h, α) (viapoint crate), a task-space path through a viapoint at distance h
//!   from the straight line, rotated by α about it; mapped to joints with the scene's IK.
//! * S: the minimum-jerk straight line itself (the DMP demonstration), no parameters.
//!
//! Every motion lasts `duration` seconds, sampled every `dt`, then holds its last configuration
//! for `hold` seconds so that the press registers. Σ|jerk| (Eq. 1's energy term, viapoint's
//! `jerk_cost` at Δt = 0.2 s) is taken on the joint angles for the DMP and on the TCP for the
//! viapoint policy and S.
//!
//! Each is a [`ButtonPolicy`] (dmpbbo's `TaskSolver`): initial parameters per button and a plan
//! (the joint trajectory to play) for parameters θ. [`Robot`] holds a [`ButtonWorld`] and the three
//! policies and executes a plan in the world.

mod dmp_policy;
mod straight_line;
mod viapoint_policy;

pub use dmp_policy::DmpPolicy;
pub use straight_line::StraightLine;
pub use viapoint_policy::ViapointPolicy;

use dmp::DmpConfig;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::scene::ButtonWorld;

/// Policy representation.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PolicyKind {
    /// Joint-space DMP, 21 parameters (Experiment A).
    Dmp,
    /// Task-space viapoint policy, 2 parameters (Experiment B).
    Viapoint,
    /// Straight minimum-jerk line, no parameters (baseline S of Experiment D).
    Straight,
}

impl PolicyKind {
    /// Short label used in tables and figures: "DMP", "VP", "S".
    pub fn label(&self) -> &'static str {
        match self {
            PolicyKind::Dmp => "DMP",
            PolicyKind::Viapoint => "VP",
            PolicyKind::Straight => "S",
        }
    }
}

/// Policy settings.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// Motion duration (s); also the DMP's τ.
    pub duration: f64,
    /// Sample period of the trajectories sent to the robot (s).
    pub dt: f64,
    /// Time the final configuration is held after the motion (s).
    pub hold: f64,
    /// DMP constants (3 basis functions per joint, as in the paper).
    pub dmp: DmpConfig,
    /// Ridge regularisation of the DMP fit to the demonstration.
    pub dmp_regularisation: f64,
    /// Jerk Δt (s), Busch's 0.2.
    pub jerk_delta_t: f64,
    /// The θ units rule (geometry only, the same for both policies): `Some(f)` makes one
    /// standard-normal sample of θ (unit variance in every coordinate) move the TCP by `f` ×
    /// the distance between the buttons, measured as the largest TCP displacement over the
    /// motion. For the viapoint policy that is h's unit (the path passes through the
    /// viapoint, and α, the rotation about S–G, leaves the distance to S–G unchanged:
    /// `viapoint_h_unit = f · separation`); for the DMP it is the root of the sum over its 21
    /// weights of the squared displacement a unit change of one weight causes (finite
    /// difference through the forward kinematics, averaged over both buttons;
    /// `dmp_weight_unit = f · separation / that`, [`DmpPolicy::tcp_per_weight_sample`]). So
    /// PI^BB's Σ₀ explores the same distance in the task for both policies. [`Robot::new`]
    /// resolves the rule into `viapoint_h_unit` and `dmp_weight_unit` ([`Robot::config`] shows
    /// the resolved values); `None` uses the two fields as given.
    ///
    /// Default `Some(0.5)`: one θ sample moves the hand by half the buttons' separation (5 cm
    /// in the default scene), Σ₀ = 5 I by ≈ √5 × 5 cm ≈ 11 cm, about the separation (DMP weight
    /// unit 12.4, h unit 5 cm). An earlier form of the rule matched one *coordinate* instead
    /// of one sample (DMP weight unit 56.9): with 21 coordinates the DMP then explored √21 ×
    /// as far as the viapoint and the robot pressed no button in 76 % of Experiment A's
    /// optimisation trials (seed 0), so the rule was changed (docs/BUSCH_STUDY.md).
    pub theta_unit_fraction: Option<f64>,
    /// Metres per unit of the viapoint parameter h (overwritten by `theta_unit_fraction`).
    /// The paper does not give units.
    pub viapoint_h_unit: f64,
    /// Forcing-term units per unit of a DMP parameter, θ = weight / unit (overwritten by
    /// `theta_unit_fraction`). The paper does not give units either.
    pub dmp_weight_unit: f64,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            duration: 3.0,
            dt: 0.01,
            hold: 0.4,
            dmp: DmpConfig::default(),
            dmp_regularisation: 1e-8,
            jerk_delta_t: 0.2,
            theta_unit_fraction: Some(0.5),
            viapoint_h_unit: 0.05,
            dmp_weight_unit: 5.0,
        }
    }
}

impl PolicyConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        for (f, v) in [
            ("policy.duration", self.duration),
            ("policy.dt", self.dt),
            ("policy.jerk_delta_t", self.jerk_delta_t),
            ("policy.viapoint_h_unit", self.viapoint_h_unit),
            ("policy.dmp_weight_unit", self.dmp_weight_unit),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::config(f, v, "must be finite and > 0"));
            }
        }
        if self.dt * 4.0 > self.duration {
            return Err(Error::config(
                "policy.dt",
                self.dt,
                "must be much shorter than the duration",
            ));
        }
        if !(self.hold.is_finite() && self.hold >= 0.0) {
            return Err(Error::config(
                "policy.hold",
                self.hold,
                "must be finite and >= 0",
            ));
        }
        if !(self.dmp_regularisation.is_finite() && self.dmp_regularisation >= 0.0) {
            return Err(Error::config(
                "policy.dmp_regularisation",
                self.dmp_regularisation,
                "must be finite and >= 0",
            ));
        }
        if let Some(f) = self.theta_unit_fraction
            && !(f.is_finite() && f > 0.0)
        {
            return Err(Error::config(
                "policy.theta_unit_fraction",
                f,
                "must be finite and > 0",
            ));
        }
        self.dmp.validate()?;
        Ok(())
    }

    /// Samples of the motion itself, (duration / dt) + 1.
    fn n_motion(&self) -> usize {
        (self.duration / self.dt).round() as usize + 1
    }

    /// Samples of the hold after the motion.
    fn n_hold(&self) -> usize {
        (self.hold / self.dt).round() as usize
    }

    /// Σ|jerk| at Δt of a sampled trajectory (viapoint's jerk cost).
    fn jerk<P: AsRef<[f64]>>(&self, rows: &[P]) -> Result<f64> {
        let cfg = viapoint::JerkCostConfig {
            delta_t: self.jerk_delta_t,
            norm: viapoint::JerkNorm::Abs,
        };
        Ok(viapoint::jerk_cost_rows(rows, self.dt, &cfg)?)
    }

    /// Appends the hold: the last configuration repeated every `dt` for `hold` seconds.
    fn append_hold(&self, times: &mut Vec<f64>, q: &mut Vec<[f64; 7]>) {
        let (Some(&last_t), Some(&last_q)) = (times.last(), q.last()) else {
            return;
        };
        for i in 1..=self.n_hold() {
            times.push(last_t + i as f64 * self.dt);
            q.push(last_q);
        }
    }
}

/// A button index and policy parameters as every policy accepts them: button 0 (red) or 1
/// (yellow), finite θ.
fn check_request(button: usize, theta: &[f64]) -> Result<()> {
    if button > 1 {
        return Err(Error::config(
            "button",
            button,
            "must be 0 (red) or 1 (yellow)",
        ));
    }
    if let Some(v) = theta.iter().find(|v| !v.is_finite()) {
        return Err(Error::config(
            "theta",
            v,
            "policy parameters must be finite",
        ));
    }
    Ok(())
}

/// A planned motion: the joint trajectory to play (hold included) and what Eq. 1 and the trial
/// records need from the plan.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPlan {
    /// Sample times (s from motion onset), hold included.
    pub times: Vec<f64>,
    /// Joint angles at `times` (rad).
    pub q: Vec<[f64; 7]>,
    /// Σ|jerk| at Δt (joint space for the DMP, task space otherwise), unscaled.
    pub jerk: f64,
    /// `false` if IK did not converge somewhere along the path.
    pub ik_converged: bool,
    /// Planned (commanded) TCP path: for the DMP the FK of its joint trajectory, otherwise the
    /// task-space path given to IK.
    pub planned_tcp: Vec<[f64; 3]>,
}

/// A parametrised policy reaching for one of the two buttons (dmpbbo's `TaskSolver`): PI^BB
/// optimises θ per button, the protocol plays [`ButtonPolicy::plan`].
///
/// ```
/// use busch_study::{ButtonPolicy, ButtonWorld, JointPlan, PolicyConfig, Robot, WorldConfig};
///
/// /// Stays at the home pose: presses nothing.
/// struct Stay;
///
/// impl ButtonPolicy for Stay {
///     fn theta0(&self, _button: usize) -> Vec<f64> {
///         Vec::new()
///     }
///     fn plan(
///         &mut self,
///         world: &mut dyn ButtonWorld,
///         _button: usize,
///         _theta: &[f64],
///     ) -> busch_study::Result<JointPlan> {
///         Ok(JointPlan {
///             times: vec![0.0, 0.5],
///             q: vec![world.home_q(); 2],
///             jerk: 0.0,
///             ik_converged: true,
///             planned_tcp: vec![world.home_tcp(); 2],
///         })
///     }
/// }
///
/// let mut robot = Robot::new(PolicyConfig::default(), WorldConfig::default().build()?)?;
/// let stay = robot.execute_with(&mut Stay, 0, &[])?;
/// assert_eq!(stay.robot_pressed, None);
/// let straight = robot.execute(busch_study::PolicyKind::Straight, 0, &[])?;
/// assert_eq!(straight.robot_pressed, Some(0));
/// # Ok::<(), busch_study::Error>(())
/// ```
pub trait ButtonPolicy: Send {
    /// Initial parameters for `button` (0 red, 1 yellow; the built-in policies panic on another
    /// index, like slice indexing).
    fn theta0(&self, button: usize) -> Vec<f64>;
    /// The motion towards `button` with parameters `theta`; `world` provides IK for task-space
    /// policies. Errors name a bad button or θ.
    fn plan(
        &mut self,
        world: &mut dyn ButtonWorld,
        button: usize,
        theta: &[f64],
    ) -> Result<JointPlan>;
}

/// One executed trial motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Execution {
    /// Times of the executed motion (s).
    pub times: Vec<f64>,
    /// TCP positions of the executed motion (m).
    pub tcp: Vec<[f64; 3]>,
    /// Joint angles of the executed motion (rad), what a display of the arm draws.
    pub q: Vec<[f64; 7]>,
    /// T_robot (s): when the robot pressed, else the end of the motion.
    pub t_robot: f64,
    /// Button the robot pressed, if any.
    pub robot_pressed: Option<usize>,
    /// Σ|jerk| at Δt (joint space for the DMP, task space otherwise), unscaled.
    pub jerk: f64,
    /// `false` if IK did not converge somewhere along the path.
    pub ik_converged: bool,
    /// Planned (commanded) TCP path: for the DMP the FK of its joint trajectory, otherwise the
    /// task-space path given to IK.
    pub planned_tcp: Vec<[f64; 3]>,
}

/// The robot: a button world and, per button, the initial DMP, the viapoint policy and S.
pub struct Robot {
    world: Box<dyn ButtonWorld>,
    cfg: PolicyConfig,
    dmp: DmpPolicy,
    viapoint: ViapointPolicy,
    straight: StraightLine,
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Robot")
            .field("cfg", &self.cfg)
            .finish_non_exhaustive()
    }
}

impl Robot {
    /// Builds the policies for both buttons of `world`.
    /// `cfg.theta_unit_fraction` is resolved here into `viapoint_h_unit` and `dmp_weight_unit`
    /// (see [`PolicyConfig::theta_unit_fraction`]).
    pub fn new(cfg: PolicyConfig, mut world: Box<dyn ButtonWorld>) -> Result<Self> {
        cfg.validate()?;
        let mut cfg = cfg;
        let straight = StraightLine::new(&cfg, world.as_mut())?;
        if let Some(f) = cfg.theta_unit_fraction {
            let [b0, b1] = world.buttons();
            let separation =
                ((b0[0] - b1[0]).powi(2) + (b0[1] - b1[1]).powi(2) + (b0[2] - b1[2]).powi(2))
                    .sqrt();
            let unit = f * separation;
            let mut probe = DmpPolicy::new(
                &PolicyConfig {
                    dmp_weight_unit: 1.0,
                    ..cfg.clone()
                },
                &straight,
            )?;
            let per_sample = probe.tcp_per_weight_sample(world.as_mut())?;
            cfg.viapoint_h_unit = unit;
            cfg.dmp_weight_unit = unit / per_sample;
        }
        let dmp = DmpPolicy::new(&cfg, &straight)?;
        let viapoint = ViapointPolicy::new(&cfg, world.as_ref())?;
        Ok(Self {
            world,
            cfg,
            dmp,
            viapoint,
            straight,
        })
    }

    /// The policy settings.
    pub fn config(&self) -> &PolicyConfig {
        &self.cfg
    }

    /// TCP position at the home pose.
    pub fn home_tcp(&self) -> [f64; 3] {
        self.world.home_tcp()
    }

    /// The button centres (goals for the observers).
    pub fn buttons(&self) -> [[f64; 3]; 2] {
        self.world.buttons()
    }

    /// The policy of `kind`.
    pub fn policy(&self, kind: PolicyKind) -> &dyn ButtonPolicy {
        match kind {
            PolicyKind::Dmp => &self.dmp,
            PolicyKind::Viapoint => &self.viapoint,
            PolicyKind::Straight => &self.straight,
        }
    }

    /// Initial parameters of `kind` for `button` (DMP weights fitted to the demonstration,
    /// the viapoint policy's straight-line θ, nothing for S).
    pub fn theta0(&self, kind: PolicyKind, button: usize) -> Vec<f64> {
        self.policy(kind).theta0(button)
    }

    /// Initial parameters for both buttons.
    pub fn theta0_pair(&self, kind: PolicyKind) -> [Vec<f64>; 2] {
        [self.theta0(kind, 0), self.theta0(kind, 1)]
    }

    /// Executes `kind` with parameters `theta` towards `button`.
    pub fn execute(&mut self, kind: PolicyKind, button: usize, theta: &[f64]) -> Result<Execution> {
        let policy: &mut dyn ButtonPolicy = match kind {
            PolicyKind::Dmp => &mut self.dmp,
            PolicyKind::Viapoint => &mut self.viapoint,
            PolicyKind::Straight => &mut self.straight,
        };
        let plan = policy.plan(self.world.as_mut(), button, theta)?;
        play(self.world.as_mut(), plan, self.cfg.duration)
    }

    /// Executes a learning session's [`TrialPlan`](crate::protocol::TrialPlan) (its policy and θ
    /// towards its button); a presented trajectory (Experiment D) has no policy here and is an
    /// error naming the trial.
    pub fn execute_plan(&mut self, plan: &crate::protocol::TrialPlan) -> Result<Execution> {
        match &plan.motion {
            crate::protocol::PlannedMotion::Policy { kind, theta } => {
                self.execute(*kind, plan.button, theta)
            }
            crate::protocol::PlannedMotion::Presented { index } => Err(Error::trial(
                plan.trial,
                "motion",
                index,
                "a presented trajectory is executed by the caller's list",
            )),
        }
    }

    /// Executes any [`ButtonPolicy`] with parameters `theta` towards `button` in this robot's
    /// world.
    pub fn execute_with(
        &mut self,
        policy: &mut dyn ButtonPolicy,
        button: usize,
        theta: &[f64],
    ) -> Result<Execution> {
        let plan = policy.plan(self.world.as_mut(), button, theta)?;
        play(self.world.as_mut(), plan, self.cfg.duration)
    }
}

/// Plays `plan` in `world`; T_robot is the end of the motion (or `duration` if it has no
/// samples) when the robot pressed nothing.
fn play(world: &mut dyn ButtonWorld, plan: JointPlan, duration: f64) -> Result<Execution> {
    let played = world.play(&plan.times, &plan.q)?;
    let t_end = played.times.last().copied().unwrap_or(duration);
    Ok(Execution {
        t_robot: played.t_robot.unwrap_or(t_end),
        robot_pressed: played.pressed,
        times: played.times,
        tcp: played.tcp,
        q: played.q,
        jerk: plan.jerk,
        ik_converged: plan.ik_converged,
        planned_tcp: plan.planned_tcp,
    })
}
