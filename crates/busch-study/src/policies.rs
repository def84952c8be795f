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

use dmp::{Dmp, DmpConfig, Integrator, RolloutPlan, Trajectory};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config_error;
use crate::error::Result;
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
    /// Metres per unit of the viapoint parameter h. The paper does not give units; with 5 cm,
    /// PI^BB's Σ₀ = 5 I explores h with a standard deviation of √5 · 5 cm ≈ 11 cm, about the
    /// buttons' separation. (With 3 cm Experiment B barely improves; with 10 cm a third of the
    /// optimisation trials are errors.)
    pub viapoint_h_unit: f64,
    /// Forcing-term units per unit of a DMP parameter (θ = weight / unit). The paper does not
    /// give units either; a raw weight moves a joint by only ≈ w/(αβ) = w/100 rad, so with
    /// unit 1 Σ₀ = 5 I explores TCP deviations of ≈ 1 cm. With 5 the exploration is a few cm,
    /// the order of the buttons' separation, as for the viapoint policy.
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
                return Err(config_error(f, v, "must be finite and > 0"));
            }
        }
        if self.dt * 4.0 > self.duration {
            return Err(config_error(
                "policy.dt",
                self.dt,
                "must be much shorter than the duration",
            ));
        }
        if !(self.hold.is_finite() && self.hold >= 0.0) {
            return Err(config_error(
                "policy.hold",
                self.hold,
                "must be finite and >= 0",
            ));
        }
        if !(self.dmp_regularisation.is_finite() && self.dmp_regularisation >= 0.0) {
            return Err(config_error(
                "policy.dmp_regularisation",
                self.dmp_regularisation,
                "must be finite and >= 0",
            ));
        }
        self.dmp.validate()?;
        Ok(())
    }

    fn n_motion(&self) -> usize {
        (self.duration / self.dt).round() as usize + 1
    }
}

/// One executed trial motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Execution {
    /// Times of the executed motion (s).
    pub times: Vec<f64>,
    /// TCP positions of the executed motion (m).
    pub tcp: Vec<[f64; 3]>,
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

/// Straight minimum-jerk TCP path from `a` to `b` over `n` samples at `dt`.
pub fn min_jerk_line(a: [f64; 3], b: [f64; 3], n: usize, dt: f64) -> (Vec<f64>, Vec<[f64; 3]>) {
    let duration = (n - 1) as f64 * dt;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let path = times
        .iter()
        .map(|&t| {
            let u = (t / duration).clamp(0.0, 1.0);
            let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
            [
                a[0] + s * (b[0] - a[0]),
                a[1] + s * (b[1] - a[1]),
                a[2] + s * (b[2] - a[2]),
            ]
        })
        .collect();
    (times, path)
}

/// The robot: a button world and, per button, the initial DMP, the viapoint policy and S.
pub struct Robot {
    world: Box<dyn ButtonWorld>,
    cfg: PolicyConfig,
    dmps: Vec<Dmp>,
    plan: RolloutPlan,
    traj: Trajectory,
    viapoints: Vec<viapoint::ViapointPolicy>,
    straight: Vec<StraightLine>,
}

/// The straight minimum-jerk line to one button: times, TCP path and its IK joint angles.
#[derive(Clone, Debug)]
struct StraightLine {
    times: Vec<f64>,
    tcp: Vec<[f64; 3]>,
    q: Vec<[f64; 7]>,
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
    pub fn new(cfg: PolicyConfig, mut world: Box<dyn ButtonWorld>) -> Result<Self> {
        cfg.validate()?;
        let n = cfg.n_motion();
        let home = world.home_tcp();
        let mut dmps = Vec::new();
        let mut straight = Vec::new();
        let mut viapoints = Vec::new();
        for b in 0..2 {
            let goal = world.press_point(b);
            let (times, path) = min_jerk_line(home, goal, n, cfg.dt);
            let (q, _converged) = world.task_to_joints(&times, &path)?;
            let rows: Vec<Vec<f64>> = q.iter().map(|r| r.to_vec()).collect();
            let dmp = Dmp::train(&cfg.dmp, &times, &rows, cfg.dmp_regularisation)?;
            dmps.push(dmp);
            straight.push(StraightLine {
                times,
                tcp: path,
                q,
            });
            viapoints.push(viapoint::ViapointPolicy::new(
                Vector3::from(home),
                Vector3::from(goal),
                cfg.duration,
            )?);
        }
        // The DMP keeps integrating (converging on its goal) through the hold period.
        let n_hold = (cfg.hold / cfg.dt).round() as usize;
        let plan = dmps[0].plan(cfg.dt, n + n_hold, Integrator::Rk4)?;
        Ok(Self {
            world,
            cfg,
            dmps,
            plan,
            traj: Trajectory::new(),
            viapoints,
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

    /// Initial parameters of `kind` for `button` (DMP weights fitted to the demonstration,
    /// the viapoint policy's straight-line θ, nothing for S).
    pub fn theta0(&self, kind: PolicyKind, button: usize) -> Vec<f64> {
        match kind {
            PolicyKind::Dmp => self.dmps[button]
                .weights()
                .iter()
                .map(|w| w / self.cfg.dmp_weight_unit)
                .collect(),
            PolicyKind::Viapoint => vec![0.0, 0.0],
            PolicyKind::Straight => Vec::new(),
        }
    }

    /// Initial parameters for both buttons.
    pub fn theta0_pair(&self, kind: PolicyKind) -> [Vec<f64>; 2] {
        [self.theta0(kind, 0), self.theta0(kind, 1)]
    }

    fn with_hold(&self, times: &mut Vec<f64>, q: &mut Vec<[f64; 7]>) {
        let n_hold = (self.cfg.hold / self.cfg.dt).round() as usize;
        let last_q = *q.last().expect("non-empty");
        let last_t = *times.last().expect("non-empty");
        for i in 1..=n_hold {
            times.push(last_t + i as f64 * self.cfg.dt);
            q.push(last_q);
        }
    }

    /// Σ|jerk| at Δt of a sampled trajectory (viapoint's jerk cost).
    fn jerk<P: AsRef<[f64]>>(&self, rows: &[P]) -> Result<f64> {
        let cfg = viapoint::JerkCostConfig {
            delta_t: self.cfg.jerk_delta_t,
            norm: viapoint::JerkNorm::Abs,
        };
        Ok(viapoint::jerk_cost_rows(rows, self.cfg.dt, &cfg)?)
    }

    /// θ of the policy (h in units of `viapoint_h_unit`) → viapoint crate's (h in m, α in rad).
    fn viapoint_theta(&self, theta: &[f64]) -> Result<[f64; 2]> {
        if theta.len() != 2 {
            return Err(config_error(
                "theta",
                theta.len(),
                "the viapoint policy has 2 parameters (h, alpha)",
            ));
        }
        Ok([theta[0] * self.cfg.viapoint_h_unit, theta[1]])
    }

    /// Executes `kind` with parameters `theta` towards `button`.
    pub fn execute(&mut self, kind: PolicyKind, button: usize, theta: &[f64]) -> Result<Execution> {
        if button > 1 {
            return Err(config_error(
                "button",
                button,
                "must be 0 (red) or 1 (yellow)",
            ));
        }
        if let Some(v) = theta.iter().find(|v| !v.is_finite()) {
            return Err(config_error("theta", v, "policy parameters must be finite"));
        }
        let (mut times, mut q, jerk, ik_converged, planned_tcp) = match kind {
            PolicyKind::Dmp => {
                let dmp = &mut self.dmps[button];
                let saved = dmp.weights().to_vec();
                let w: Vec<f64> = theta.iter().map(|t| t * self.cfg.dmp_weight_unit).collect();
                dmp.set_weights(&w)?;
                let r = dmp.integrate_into(&self.plan, &mut self.traj);
                dmp.set_weights(&saved)?;
                r?;
                let n = self.traj.len();
                let mut q = Vec::with_capacity(n);
                for i in 0..n {
                    let p = self.traj.position(i);
                    let mut row = [0.0; 7];
                    for (j, r) in row.iter_mut().enumerate() {
                        *r = p[j].clamp(glmm_sim::Q_MIN[j], glmm_sim::Q_MAX[j]);
                    }
                    q.push(row);
                }
                let jerk = self.jerk(&q)?;
                let planned = q
                    .iter()
                    .map(|r| {
                        let p = glmm_sim::tcp_position(r);
                        [p.x, p.y, p.z]
                    })
                    .collect();
                (self.traj.times().to_vec(), q, jerk, true, planned)
            }
            PolicyKind::Viapoint => {
                let th = self.viapoint_theta(theta)?;
                let tt = self.viapoints[button].sample(&th, self.cfg.dt)?;
                let path = tt.position_arrays();
                let times = tt.times;
                let jerk = self.jerk(&path)?;
                let (q, ok) = self.world.task_to_joints(&times, &path)?;
                (times, q, jerk, ok, path)
            }
            PolicyKind::Straight => {
                let StraightLine {
                    times,
                    tcp: path,
                    q,
                } = self.straight[button].clone();
                let jerk = self.jerk(&path)?;
                (times, q, jerk, true, path)
            }
        };
        if kind != PolicyKind::Dmp {
            self.with_hold(&mut times, &mut q);
        }
        let played = self.world.play(&times, &q)?;
        let t_end = played.times.last().copied().unwrap_or(self.cfg.duration);
        Ok(Execution {
            t_robot: played.t_robot.unwrap_or(t_end),
            robot_pressed: played.pressed,
            times: played.times,
            tcp: played.tcp,
            jerk,
            ik_converged,
            planned_tcp,
        })
    }
}
