//! DMP configuration ([`DmpConfig`]) and the choice of numerical integrator ([`Integrator`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_positive};

/// Constants of the DMP (Busch Eq. 2–5, Ijspeert 2002; dmpbbo's `IJSPEERT_2002_MOVEMENT` preset).
///
/// `Default` gives α = 20, β = α/4 = 5 (critically damped), α_s = 4, B = 3 kernels per dimension
/// (Busch §3.1.4) and neighbouring kernels intersecting at height 0.7. Note that `beta` does not follow
/// `alpha` automatically: if you change `alpha`, set `beta = alpha / 4` yourself to stay critically damped.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DmpConfig {
    /// Spring-damper gain α (> 0).
    pub alpha: f64,
    /// Spring constant factor β (> 0); α/4 is critical damping.
    pub beta: f64,
    /// Phase decay α_s (> 0): s(t) = exp(−α_s t / τ).
    pub alpha_s: f64,
    /// Number B of Gaussian kernels per dimension (≥ 1).
    pub n_basis: usize,
    /// Height at which neighbouring kernels intersect, in (0, 1).
    pub intersection_height: f64,
}

impl Default for DmpConfig {
    fn default() -> Self {
        Self {
            alpha: 20.0,
            beta: 5.0,
            alpha_s: 4.0,
            n_basis: 3,
            intersection_height: 0.7,
        }
    }
}

impl DmpConfig {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<()> {
        check_positive("alpha", self.alpha)?;
        check_positive("beta", self.beta)?;
        check_positive("alpha_s", self.alpha_s)?;
        if self.n_basis == 0 {
            return Err(Error::InvalidCount {
                field: "n_basis",
                value: 0,
                reason: "must be >= 1",
            });
        }
        let h = self.intersection_height;
        if !(h.is_finite() && h > 0.0 && h < 1.0) {
            return Err(Error::InvalidParameter {
                field: "intersection_height",
                value: h,
                reason: "must lie in (0, 1)",
            });
        }
        Ok(())
    }
}

/// Numerical integration scheme for rollouts.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Classical 4th-order Runge–Kutta (default). Global error O(dt⁴).
    #[default]
    Rk4,
    /// Explicit (forward) Euler, as dmpbbo integrates. Global error O(dt).
    Euler,
}
