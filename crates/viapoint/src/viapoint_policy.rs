//! The viapoint policy of Busch et al. §4.1 (Fig. 6): θ = (h, α).
//!
//! Geometry. Let d = G − S, e = d/‖d‖ (the S–G axis) and n₀ the unit vector of `up` (default world +z)
//! with its component along e removed: the "up" direction in the vertical plane containing S–G. The
//! offset direction is n₀ rotated by α about e (right-hand rule),
//!
//! ```text
//! n(α) = cos α · n₀ + sin α · (e × n₀).
//! ```
//!
//! So α = 0 puts the viapoint straight up, above the S–G line; for S→G along +x and `up` = +z, α = π/2
//! puts it on the −y side (e × n₀ = x × z = −y), α = −π/2 on the +y side. h is the signed
//! perpendicular distance of the viapoint from the S–G line (h < 0 is the same as α + π).
//!
//! Path and timing. With the minimum-jerk timing u(t) = 10s³ − 15s⁴ + 6s⁵, s = t/T,
//!
//! ```text
//! p(t) = S + u·d + 4u(1 − u)·h·n(α),
//! ```
//!
//! a parabola in the plane spanned by d and n(α), whose apex, the viapoint V = S + d/2 + h·n(α), is
//! reached at u = 1/2, i.e. t = T/2. p(0) = S, p(T) = G, and velocity and acceleration vanish at both
//! ends (u̇ = ü = 0 there). Velocity, acceleration and jerk are analytic (chain rule). After T the
//! policy holds G.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_finite, check_positive};
use crate::min_jerk::min_jerk_timing;
use crate::task_trajectory::TaskTrajectory;

/// Number of policy parameters: θ = (h, α).
pub const N_PARAMS: usize = 2;

fn default_up() -> Vector3<f64> {
    Vector3::z()
}

/// Start S, goal G, duration T (and the `up` reference that fixes α = 0) of a viapoint policy.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ViapointPolicy {
    /// Start point S (the robot's initial TCP position).
    pub start: Vector3<f64>,
    /// Goal G (the button).
    pub goal: Vector3<f64>,
    /// Movement duration T in seconds (> 0).
    pub duration: f64,
    /// Reference "up" direction that defines α = 0 (default world +z); must not be parallel to S–G.
    #[serde(default = "default_up")]
    pub up: Vector3<f64>,
}

/// Position and analytic derivatives at one time.
#[derive(Serialize, Clone, Copy, Debug, PartialEq)]
pub struct TaskState {
    /// p(t).
    pub position: Vector3<f64>,
    /// ṗ(t).
    pub velocity: Vector3<f64>,
    /// p̈(t).
    pub acceleration: Vector3<f64>,
    /// p⃛(t).
    pub jerk: Vector3<f64>,
}

/// The frame and parameters of one θ, validated once.
struct Geometry {
    start: Vector3<f64>,
    delta: Vector3<f64>,
    /// h · n(α).
    offset: Vector3<f64>,
    duration: f64,
}

impl Geometry {
    #[inline]
    fn state(&self, t: f64) -> TaskState {
        let [u, du, ddu, dddu] = min_jerk_timing(t, self.duration);
        let phi = 4.0 * u * (1.0 - u);
        let dphi = 4.0 - 8.0 * u;
        let ddphi = -8.0;
        let tangent = self.delta + self.offset * dphi;
        TaskState {
            position: self.start + self.delta * u + self.offset * phi,
            velocity: tangent * du,
            acceleration: tangent * ddu + self.offset * (du * du * ddphi),
            jerk: tangent * dddu + self.offset * (3.0 * du * ddu * ddphi),
        }
    }
}

impl ViapointPolicy {
    /// A policy from `start` to `goal` over `duration`, with `up` = +z; validated.
    pub fn new(start: Vector3<f64>, goal: Vector3<f64>, duration: f64) -> Result<Self> {
        let p = Self {
            start,
            goal,
            duration,
            up: default_up(),
        };
        p.validate()?;
        Ok(p)
    }

    /// Checks S, G, `up` (finite; S ≠ G; `up` not parallel to S–G) and T (finite, > 0).
    pub fn validate(&self) -> Result<()> {
        self.frame().map(|_| ())
    }

    /// The orthonormal frame (e, n₀, e × n₀): S–G axis, α = 0 direction, α = π/2 direction.
    pub fn frame(&self) -> Result<[Vector3<f64>; 3]> {
        check_finite("start", self.start.as_slice())?;
        check_finite("goal", self.goal.as_slice())?;
        check_finite("up", self.up.as_slice())?;
        check_positive("duration", self.duration)?;
        let d = self.goal - self.start;
        let len = d.norm();
        if len <= 1e-12 * (1.0 + self.start.norm()) {
            return Err(Error::DegenerateGeometry {
                reason: "start and goal coincide",
            });
        }
        let e = d / len;
        let up_perp = self.up - e * self.up.dot(&e);
        let un = up_perp.norm();
        if un <= 1e-9 * self.up.norm() || un == 0.0 {
            return Err(Error::DegenerateGeometry {
                reason: "`up` is zero or parallel to the start-goal axis; choose another `up`",
            });
        }
        let n0 = up_perp / un;
        Ok([e, n0, e.cross(&n0)])
    }

    fn check_theta(theta: &[f64]) -> Result<(f64, f64)> {
        if theta.len() != N_PARAMS {
            return Err(Error::WrongLength {
                field: "theta".into(),
                expected: N_PARAMS,
                got: theta.len(),
            });
        }
        check_finite("theta", theta)?;
        Ok((theta[0], theta[1]))
    }

    fn geometry(&self, theta: &[f64]) -> Result<Geometry> {
        let (h, alpha) = Self::check_theta(theta)?;
        let [_, n0, b0] = self.frame()?;
        Ok(Geometry {
            start: self.start,
            delta: self.goal - self.start,
            offset: (n0 * alpha.cos() + b0 * alpha.sin()) * h,
            duration: self.duration,
        })
    }

    /// The unit offset direction n(α) (for h > 0 the viapoint lies along it).
    pub fn offset_direction(&self, alpha: f64) -> Result<Vector3<f64>> {
        let g = self.geometry(&[1.0, alpha])?;
        Ok(g.offset)
    }

    /// The viapoint V = S + (G − S)/2 + h·n(α), reached at t = T/2.
    pub fn viapoint(&self, theta: &[f64]) -> Result<Vector3<f64>> {
        let g = self.geometry(theta)?;
        Ok(g.start + g.delta * 0.5 + g.offset)
    }

    /// Position and analytic derivatives at time `t` (finite; clamped to [0, T]).
    pub fn state_at(&self, theta: &[f64], t: f64) -> Result<TaskState> {
        if !t.is_finite() {
            return Err(Error::InvalidParameter {
                field: "t",
                value: t,
                reason: "must be finite",
            });
        }
        Ok(self.geometry(theta)?.state(t))
    }

    /// Number of samples [`ViapointPolicy::sample`] produces at spacing `dt`: ⌈T/dt⌉ + 1 (the last
    /// sample is at or just after T).
    pub fn n_samples(&self, dt: f64) -> Result<usize> {
        check_positive("dt", dt)?;
        check_positive("duration", self.duration)?;
        let ratio = self.duration / dt;
        if ratio > 5e7 {
            return Err(Error::InvalidParameter {
                field: "dt",
                value: dt,
                reason: "gives more than 5e7 samples",
            });
        }
        Ok((ratio - 1e-9 * ratio.max(1.0)).ceil().max(0.0) as usize + 1)
    }

    /// Samples the trajectory for θ = (h, α) at t = 0, dt, 2dt, … up to the first sample ≥ T.
    pub fn sample(&self, theta: &[f64], dt: f64) -> Result<TaskTrajectory> {
        let mut out = TaskTrajectory::default();
        self.sample_into(theta, dt, &mut out)?;
        Ok(out)
    }

    /// As [`ViapointPolicy::sample`], overwriting `out` (no allocation once it has the capacity).
    pub fn sample_into(&self, theta: &[f64], dt: f64, out: &mut TaskTrajectory) -> Result<()> {
        let g = self.geometry(theta)?;
        let n = self.n_samples(dt)?;
        let zero = Vector3::zeros();
        out.times.resize(n, 0.0);
        out.positions.resize(n, zero);
        out.velocities.resize(n, zero);
        out.accelerations.resize(n, zero);
        out.jerks.resize(n, zero);
        for i in 0..n {
            let t = i as f64 * dt;
            let s = g.state(t);
            out.times[i] = t;
            out.positions[i] = s.position;
            out.velocities[i] = s.velocity;
            out.accelerations[i] = s.acceleration;
            out.jerks[i] = s.jerk;
        }
        Ok(())
    }
}
