//! Cached rollouts: [`RolloutPlan`] and [`Dmp::integrate_into`].
//!
//! For a fixed (τ, α_s, kernels, dt, n_samples) the gated basis activations s(t)·g_b(s(t)) on the time
//! grid (and on the RK4 half-steps) are the same for every rollout. A plan stores them once, so a
//! rollout with new weights is a few length-B dot products per step plus the integration of a linear
//! ODE, without allocation. The phase is used in closed form (see [`crate::phase`]); only (y, z) are
//! integrated numerically.

use crate::config::Integrator;
use crate::dmp::Dmp;
use crate::error::{Error, Result, check_positive};
use crate::trajectory::Trajectory;

/// Largest number of samples a plan accepts (guards against absurd `duration / dt`).
pub const MAX_SAMPLES: usize = 50_000_000;

/// Pre-computed basis activations for rollouts of DMPs that share τ, α_s and the kernels.
#[derive(Clone, Debug, PartialEq)]
pub struct RolloutPlan {
    dt: f64,
    n_samples: usize,
    integrator: Integrator,
    tau: f64,
    alpha_s: f64,
    centres: Vec<f64>,
    widths: Vec<f64>,
    /// `act[k * B + b] = s_k g_b(s_k)` at t_k = k·dt/2, k = 0..2(n_samples − 1).
    act: Vec<f64>,
}

impl RolloutPlan {
    /// Builds the plan for `dmp`'s τ, phase and kernels (its weights, start and goal do not matter).
    pub fn new(dmp: &Dmp, dt: f64, n_samples: usize, integrator: Integrator) -> Result<Self> {
        check_positive("dt", dt)?;
        if n_samples == 0 || n_samples > MAX_SAMPLES {
            return Err(Error::InvalidCount {
                field: "n_samples",
                value: n_samples,
                reason: "must be in 1..=50_000_000",
            });
        }
        let b = dmp.n_basis();
        let n_points = 2 * (n_samples - 1) + 1;
        let mut act = vec![0.0; n_points * b];
        for (k, row) in act.chunks_exact_mut(b).enumerate() {
            let s = dmp.phase(k as f64 * 0.5 * dt);
            dmp.rbfn().activations_into(s, row);
            row.iter_mut().for_each(|a| *a *= s);
        }
        Ok(Self {
            dt,
            n_samples,
            integrator,
            tau: dmp.tau(),
            alpha_s: dmp.config().alpha_s,
            centres: dmp.rbfn().centres().to_vec(),
            widths: dmp.rbfn().widths().to_vec(),
            act,
        })
    }

    /// Sample spacing.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of samples per rollout.
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// The integrator this plan uses.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// Checks that this plan was built for a DMP with `dmp`'s τ, α_s and kernels.
    pub fn check_compatible(&self, dmp: &Dmp) -> Result<()> {
        if self.tau != dmp.tau() {
            return Err(Error::PlanMismatch { what: "tau" });
        }
        if self.alpha_s != dmp.config().alpha_s {
            return Err(Error::PlanMismatch { what: "alpha_s" });
        }
        if self.centres != dmp.rbfn().centres() || self.widths != dmp.rbfn().widths() {
            return Err(Error::PlanMismatch { what: "kernels" });
        }
        Ok(())
    }
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Dmp {
    /// Integrates this DMP on `plan`'s grid into `traj` (overwritten; no allocation once `traj`
    /// has the capacity). Errors only if the plan does not match (τ, α_s or kernels changed).
    pub fn integrate_into(&self, plan: &RolloutPlan, traj: &mut Trajectory) -> Result<()> {
        plan.check_compatible(self)?;
        let n = plan.n_samples;
        let dims = self.n_dims();
        let nb = self.n_basis();
        traj.resize(n, dims);
        for (i, t) in traj.times.iter_mut().enumerate() {
            *t = i as f64 * plan.dt;
        }
        let alpha = self.config().alpha;
        let ab = alpha * self.config().beta;
        let it = 1.0 / self.tau();
        let it2 = it * it;
        let h = plan.dt;
        let act = &plan.act;
        // Right-hand side of (ẏ, ż) for forcing value `f`.
        let rhs = |g: f64, y: f64, z: f64, f: f64| (z * it, (ab * (g - y) - alpha * z + f) * it);
        for d in 0..dims {
            let w = &self.weights()[d * nb..(d + 1) * nb];
            let g = self.goal()[d];
            let mut y = self.start()[d];
            let mut z = 0.0;
            let mut f0 = dot(&act[..nb], w);
            for i in 0..n {
                let idx = i * dims + d;
                traj.positions[idx] = y;
                traj.velocities[idx] = z * it;
                traj.accelerations[idx] = (ab * (g - y) - alpha * z + f0) * it2;
                if i + 1 == n {
                    break;
                }
                let k = 2 * (i + 1);
                let f1 = dot(&act[k * nb..(k + 1) * nb], w);
                match plan.integrator {
                    Integrator::Euler => {
                        let (dy, dz) = rhs(g, y, z, f0);
                        y += h * dy;
                        z += h * dz;
                    }
                    Integrator::Rk4 => {
                        let fh = dot(&act[(k - 1) * nb..k * nb], w);
                        let (k1y, k1z) = rhs(g, y, z, f0);
                        let (k2y, k2z) = rhs(g, y + 0.5 * h * k1y, z + 0.5 * h * k1z, fh);
                        let (k3y, k3z) = rhs(g, y + 0.5 * h * k2y, z + 0.5 * h * k2z, fh);
                        let (k4y, k4z) = rhs(g, y + h * k3y, z + h * k3z, f1);
                        y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
                        z += h / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z);
                    }
                }
                f0 = f1;
            }
        }
        Ok(())
    }
}
