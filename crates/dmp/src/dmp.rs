//! The DMP itself (Busch Eq. 2): D transformation systems sharing one phase.
//!
//! Each dimension d is the first-order system (dmpbbo's form of Eq. 2)
//!
//! ```text
//! τ ẏ = z,     τ ż = α(β(g − y) − z) + s·f(s),     s = exp(−α_s t/τ),
//! ```
//!
//! i.e. τ²ÿ = α(β(g − y) − τẏ) + s f(s). For τ = 1 this is exactly Busch Eq. 2; for other τ it is the
//! standard time-scaled form, so a DMP with duration τ is the τ = 1 DMP slowed down by τ.
//! Movements start at rest (ẏ(0) = 0) at y0.

use serde::{Deserialize, Serialize};

use crate::config::{DmpConfig, Integrator};
use crate::error::{Error, Result, check_positive, check_vector};
use crate::phase::{phase, phase_at_tau};
use crate::rbfn::Rbfn;
use crate::rollout::RolloutPlan;
use crate::trajectory::Trajectory;

/// A D-dimensional discrete DMP with B Gaussian kernels per dimension.
///
/// The optimisation parameters are the D×B kernel weights θ, as one flat slice, dimension-major:
/// weight `b` of dimension `d` is at index `d * B + b` (Busch: 7 joints × 3 = 21). Kernel `b = 0`
/// is centred at the end of the movement (s = e^{−α_s}), kernel `B − 1` at its start (s = 1); see
/// [`Rbfn`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(try_from = "DmpData", into = "DmpData")]
pub struct Dmp {
    config: DmpConfig,
    tau: f64,
    start: Vec<f64>,
    goal: Vec<f64>,
    weights: Vec<f64>,
    rbfn: Rbfn,
}

/// Serialised form of a [`Dmp`]; validated when deserialised.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DmpData {
    config: DmpConfig,
    tau: f64,
    start: Vec<f64>,
    goal: Vec<f64>,
    weights: Vec<f64>,
}

impl TryFrom<DmpData> for Dmp {
    type Error = Error;
    fn try_from(d: DmpData) -> Result<Self> {
        let mut dmp = Dmp::new(d.config, &d.start, &d.goal, d.tau)?;
        dmp.set_weights(&d.weights)?;
        Ok(dmp)
    }
}

impl From<Dmp> for DmpData {
    fn from(d: Dmp) -> Self {
        Self {
            config: d.config,
            tau: d.tau,
            start: d.start,
            goal: d.goal,
            weights: d.weights,
        }
    }
}

impl Dmp {
    /// A DMP from `start` y0 to `goal` g (both length D ≥ 1) with duration `tau` and zero weights
    /// (a critically damped spring for the default config).
    pub fn new(config: DmpConfig, start: &[f64], goal: &[f64], tau: f64) -> Result<Self> {
        config.validate()?;
        if start.is_empty() {
            return Err(Error::WrongLength {
                field: "start".into(),
                expected: 1,
                got: 0,
            });
        }
        check_vector("start", start, start.len())?;
        check_vector("goal", goal, start.len())?;
        check_positive("tau", tau)?;
        let rbfn = Rbfn::new(
            config.n_basis,
            phase_at_tau(config.alpha_s),
            1.0,
            config.intersection_height,
        )?;
        Ok(Self {
            weights: vec![0.0; start.len() * config.n_basis],
            tau,
            start: start.to_vec(),
            goal: goal.to_vec(),
            rbfn,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }

    /// Number of dimensions D.
    pub fn n_dims(&self) -> usize {
        self.start.len()
    }

    /// Number of kernels per dimension B.
    pub fn n_basis(&self) -> usize {
        self.config.n_basis
    }

    /// Number of weights D × B.
    pub fn n_weights(&self) -> usize {
        self.weights.len()
    }

    /// The kernel network (centres and widths, shared by all dimensions).
    pub fn rbfn(&self) -> &Rbfn {
        &self.rbfn
    }

    /// Duration τ.
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// Sets the duration τ (finite, > 0). Rollout plans built before become stale.
    pub fn set_tau(&mut self, tau: f64) -> Result<()> {
        check_positive("tau", tau)?;
        self.tau = tau;
        Ok(())
    }

    /// Start position y0.
    pub fn start(&self) -> &[f64] {
        &self.start
    }

    /// Sets the start y0 (length D, finite).
    pub fn set_start(&mut self, start: &[f64]) -> Result<()> {
        check_vector("start", start, self.n_dims())?;
        self.start.copy_from_slice(start);
        Ok(())
    }

    /// Goal g.
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// Sets the goal g (length D, finite).
    pub fn set_goal(&mut self, goal: &[f64]) -> Result<()> {
        check_vector("goal", goal, self.n_dims())?;
        self.goal.copy_from_slice(goal);
        Ok(())
    }

    /// The weights θ, flat D×B, dimension-major.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Sets the weights θ (length D×B, finite); on error the DMP is unchanged.
    pub fn set_weights(&mut self, weights: &[f64]) -> Result<()> {
        check_vector("weights", weights, self.weights.len())?;
        self.weights.copy_from_slice(weights);
        Ok(())
    }

    /// The phase s(t) = exp(−α_s t/τ).
    pub fn phase(&self, t: f64) -> f64 {
        phase(self.config.alpha_s, self.tau, t)
    }

    /// The forcing function f_d(s) = Σ_b g_b(s) θ_{d,b} of every dimension (Eq. 4), without the
    /// gating factor s.
    pub fn forcing(&self, s: f64) -> Vec<f64> {
        let g = self.rbfn.activations(s);
        self.weights
            .chunks_exact(self.n_basis())
            .map(|w| w.iter().zip(&g).map(|(a, b)| a * b).sum())
            .collect()
    }

    /// A rollout plan (cached basis activations) for `n_samples` samples at spacing `dt`.
    /// See [`RolloutPlan`].
    pub fn plan(&self, dt: f64, n_samples: usize, integrator: Integrator) -> Result<RolloutPlan> {
        RolloutPlan::new(self, dt, n_samples, integrator)
    }

    /// Integrates `n_samples` samples (t = 0, dt, …, (n_samples − 1)·dt; may extend beyond τ).
    /// Convenience for one-off rollouts; repeated rollouts should reuse a [`RolloutPlan`] and a
    /// [`Trajectory`] with [`Dmp::integrate_into`].
    pub fn integrate(
        &self,
        dt: f64,
        n_samples: usize,
        integrator: Integrator,
    ) -> Result<Trajectory> {
        let plan = self.plan(dt, n_samples, integrator)?;
        let mut traj = Trajectory::new();
        self.integrate_into(&plan, &mut traj)?;
        Ok(traj)
    }

    /// Integrates from t = 0 to `duration` (≥ 0) at spacing `dt`: round(duration/dt) + 1 samples.
    pub fn integrate_duration(
        &self,
        duration: f64,
        dt: f64,
        integrator: Integrator,
    ) -> Result<Trajectory> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(Error::InvalidParameter {
                field: "duration",
                value: duration,
                reason: "must be finite and >= 0",
            });
        }
        check_positive("dt", dt)?;
        let steps = (duration / dt).round();
        if steps >= crate::rollout::MAX_SAMPLES as f64 {
            return Err(Error::InvalidParameter {
                field: "duration",
                value: duration,
                reason: "duration / dt exceeds the sample limit (rollout::MAX_SAMPLES)",
            });
        }
        self.integrate(dt, steps as usize + 1, integrator)
    }
}
