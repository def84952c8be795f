//! Cached rollouts: [`RolloutPlan`] and [`Dmp::integrate_into`].
//!
//! For a fixed (τ, α_s, kernels, dt, n_samples) the gated basis activations s(t)·g_b(s(t)) on the time
//! grid (and on the RK4 half-steps) are the same for every rollout. A plan stores them once, so a
//! rollout with new weights is a few length-B dot products per step plus the integration of a linear
//! ODE, without allocation. The phase is used in closed form (see `phase.rs`); only (y, z) are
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
    /// `act[b * n_points + k] = s_k g_b(s_k)` at t_k = k·dt/2, k = 0..n_points,
    /// n_points = 2(n_samples − 1) + 1 (kernel-major, so the forcing is a vectorised axpy over k).
    act: Vec<f64>,
    n_points: usize,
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
        let mut row = vec![0.0; b];
        for k in 0..n_points {
            let s = dmp.phase(k as f64 * 0.5 * dt);
            dmp.rbfn().activations_into(s, &mut row);
            for (j, g) in row.iter().enumerate() {
                act[j * n_points + k] = s * g;
            }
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
            n_points,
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

/// One explicit step of `integrator` for the 2-D linear system x' = A x + (0, q(t)), given
/// q at the step's start, middle and end. Written out literally; used to derive [`StepMap`].
fn explicit_step(
    integrator: Integrator,
    a: [[f64; 2]; 2],
    h: f64,
    x: [f64; 2],
    q: [f64; 3],
) -> [f64; 2] {
    let f = |x: [f64; 2], q: f64| {
        [
            a[0][0] * x[0] + a[0][1] * x[1],
            a[1][0] * x[0] + a[1][1] * x[1] + q,
        ]
    };
    let axpy = |x: [f64; 2], c: f64, k: [f64; 2]| [x[0] + c * k[0], x[1] + c * k[1]];
    match integrator {
        Integrator::Euler => axpy(x, h, f(x, q[0])),
        Integrator::Rk4 => {
            let k1 = f(x, q[0]);
            let k2 = f(axpy(x, 0.5 * h, k1), q[1]);
            let k3 = f(axpy(x, 0.5 * h, k2), q[1]);
            let k4 = f(axpy(x, h, k3), q[2]);
            [
                x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            ]
        }
    }
}

/// The integrator's step as an affine map. The transformation system in (y, v = ẏ) is linear and
/// time-invariant with input q(t) = (αβg + s f(s))/τ²:  ẏ = v,  v̇ = −αβ/τ² y − α/τ v + q(t).
/// Any explicit Runge–Kutta step of a linear system is exactly x⁺ = P x + c₀ q₀ + c_h q_h + c₁ q₁
/// (P = the method's stability polynomial of hA), so the columns are obtained by applying the
/// literal step to unit inputs; a rollout step is then 12 multiply-adds instead of four RHS
/// evaluations, with the same result up to rounding.
struct StepMap {
    p: [[f64; 2]; 2],
    c: [[f64; 2]; 3],
}

impl StepMap {
    fn new(integrator: Integrator, alpha: f64, beta: f64, tau: f64, h: f64) -> Self {
        let a = [[0.0, 1.0], [-alpha * beta / (tau * tau), -alpha / tau]];
        let col0 = explicit_step(integrator, a, h, [1.0, 0.0], [0.0; 3]);
        let col1 = explicit_step(integrator, a, h, [0.0, 1.0], [0.0; 3]);
        let c = [
            explicit_step(integrator, a, h, [0.0; 2], [1.0, 0.0, 0.0]),
            explicit_step(integrator, a, h, [0.0; 2], [0.0, 1.0, 0.0]),
            explicit_step(integrator, a, h, [0.0; 2], [0.0, 0.0, 1.0]),
        ];
        Self {
            p: [[col0[0], col1[0]], [col0[1], col1[1]]],
            c,
        }
    }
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
        let (alpha, beta, tau) = (self.config().alpha, self.config().beta, self.tau());
        let it2 = 1.0 / (tau * tau);
        let map = StepMap::new(plan.integrator, alpha, beta, tau, plan.dt);
        let [[p00, p01], [p10, p11]] = map.p;
        // Forcing enters q scaled by 1/τ²; the goal enters all three q's equally.
        let [c0, ch, c1] = map.c.map(|c| [c[0] * it2, c[1] * it2]);
        let cg = [
            (c0[0] + ch[0] + c1[0]) * alpha * beta,
            (c0[1] + ch[1] + c1[1]) * alpha * beta,
        ];
        // ÿ = a_y y + a_v v + αβ g/τ² + F/τ².
        let (a_y, a_v) = (-alpha * beta * it2, -alpha / tau);
        let np = plan.n_points;
        let weights = self.weights();
        let goal = self.goal();

        let Trajectory {
            positions,
            velocities,
            accelerations,
            scratch,
            ..
        } = traj;
        // Gated forcing s·f(s) of every dimension at every (half-)step: forcing[d * np + k].
        let forcing = &mut scratch.0;
        forcing.clear();
        forcing.resize(dims * np, 0.0);
        for (d, fd) in forcing.chunks_exact_mut(np).enumerate() {
            for (b, &w) in weights[d * nb..(d + 1) * nb].iter().enumerate() {
                let a = &plan.act[b * np..(b + 1) * np];
                for (f, &a) in fd.iter_mut().zip(a) {
                    *f += w * a;
                }
            }
        }
        // Row 0: at rest at the start.
        for d in 0..dims {
            let y = self.start()[d];
            positions[d] = y;
            velocities[d] = 0.0;
            accelerations[d] = a_y * y + (alpha * beta * goal[d] + forcing[d * np]) * it2;
        }
        for i in 0..n.saturating_sub(1) {
            let (pos_prev, pos_next) = positions.split_at_mut((i + 1) * dims);
            let (vel_prev, vel_next) = velocities.split_at_mut((i + 1) * dims);
            let pos_prev = &pos_prev[i * dims..];
            let vel_prev = &vel_prev[i * dims..];
            let pos_next = &mut pos_next[..dims];
            let vel_next = &mut vel_next[..dims];
            let acc_next = &mut accelerations[(i + 1) * dims..(i + 2) * dims];
            for d in 0..dims {
                let fk = &forcing[d * np + 2 * i..d * np + 2 * i + 3];
                let (f0, fh, f1) = (fk[0], fk[1], fk[2]);
                let (y, v, g) = (pos_prev[d], vel_prev[d], goal[d]);
                let y1 = p00 * y + p01 * v + cg[0] * g + c0[0] * f0 + ch[0] * fh + c1[0] * f1;
                let v1 = p10 * y + p11 * v + cg[1] * g + c0[1] * f0 + ch[1] * fh + c1[1] * f1;
                pos_next[d] = y1;
                vel_next[d] = v1;
                acc_next[d] = a_y * y1 + a_v * v1 + (alpha * beta * g + f1) * it2;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DmpConfig;
    use approx::assert_relative_eq;

    /// The affine step map reproduces literal RK4 / Euler stepping of the first-order system
    /// τẏ = z, τż = α(β(g − y) − z) + s f(s), with four RHS evaluations per step.
    #[test]
    fn step_map_equals_literal_stepping() {
        let mut dmp = Dmp::new(
            DmpConfig {
                n_basis: 4,
                ..Default::default()
            },
            &[0.2, -0.3],
            &[1.0, 0.5],
            0.8,
        )
        .unwrap();
        dmp.set_weights(&[30.0, -20.0, 50.0, 10.0, -40.0, 5.0, 0.0, 25.0])
            .unwrap();
        for integrator in [Integrator::Rk4, Integrator::Euler] {
            let (dt, n) = (0.01, 201);
            let traj = dmp.integrate(dt, n, integrator).unwrap();
            let (alpha, beta, tau) = (20.0, 5.0, 0.8);
            for d in 0..2 {
                let g = dmp.goal()[d];
                let sf = |t: f64| {
                    let s = dmp.phase(t);
                    s * dmp.forcing(s)[d]
                };
                let rhs = |t: f64, y: f64, z: f64| {
                    (z / tau, (alpha * (beta * (g - y) - z) + sf(t)) / tau)
                };
                let (mut y, mut z) = (dmp.start()[d], 0.0);
                for i in 0..n {
                    let t = i as f64 * dt;
                    assert_relative_eq!(
                        traj.position(i)[d],
                        y,
                        epsilon = 1e-12,
                        max_relative = 1e-12
                    );
                    assert_relative_eq!(
                        traj.velocity(i)[d],
                        z / tau,
                        epsilon = 1e-10,
                        max_relative = 1e-12
                    );
                    let acc = rhs(t, y, z).1 / tau;
                    assert_relative_eq!(
                        traj.acceleration(i)[d],
                        acc,
                        epsilon = 1e-9,
                        max_relative = 1e-12
                    );
                    let h = dt;
                    match integrator {
                        Integrator::Euler => {
                            let (dy, dz) = rhs(t, y, z);
                            y += h * dy;
                            z += h * dz;
                        }
                        Integrator::Rk4 => {
                            let (k1y, k1z) = rhs(t, y, z);
                            let (k2y, k2z) = rhs(t + h / 2.0, y + h / 2.0 * k1y, z + h / 2.0 * k1z);
                            let (k3y, k3z) = rhs(t + h / 2.0, y + h / 2.0 * k2y, z + h / 2.0 * k2z);
                            let (k4y, k4z) = rhs(t + h, y + h * k3y, z + h * k3z);
                            y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
                            z += h / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z);
                        }
                    }
                }
            }
        }
    }
}
