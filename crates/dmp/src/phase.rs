//! The phase system (Busch Eq. 3): τṡ = −α_s s, s(0) = 1.
//!
//! Its solution is used in closed form, s(t) = exp(−α_s t / τ): it is exact, cheap, and lets the
//! transformation system be integrated as a linear ODE with a known time-dependent input. The phase
//! keeps decaying beyond t = τ (s(τ) = e^{−α_s} ≈ 0.018 for α_s = 4), so rollouts beyond τ are valid.

/// s(t) = exp(−α_s t / τ).
#[inline]
pub fn phase(alpha_s: f64, tau: f64, t: f64) -> f64 {
    (-alpha_s * t / tau).exp()
}

/// The phase at t = τ, s(τ) = exp(−α_s): the lower end of the phase range a movement of duration τ
/// covers (the upper end is s(0) = 1).
#[inline]
pub fn phase_at_tau(alpha_s: f64) -> f64 {
    (-alpha_s).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn phase_solves_its_ode() {
        // d/dt s = −α_s/τ · s, checked by a central difference.
        let (a, tau, t, h) = (4.0, 1.5, 0.7, 1e-6);
        let ds = (phase(a, tau, t + h) - phase(a, tau, t - h)) / (2.0 * h);
        assert_relative_eq!(ds, -a / tau * phase(a, tau, t), max_relative = 1e-8);
        assert_eq!(phase(a, tau, 0.0), 1.0);
        assert_relative_eq!(phase(a, tau, tau), phase_at_tau(a), max_relative = 1e-15);
    }
}
