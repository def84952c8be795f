//! [`DemoPlan`]: the per-demo random draws, and the shapes a plan's path is built from: the
//! minimum-jerk time scaling (`viapoint::min_jerk_scaling`), the warped phase, the bump and the
//! AR(1) hand noise.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::config::{ApproachMode, DemonstratorConfig};
use glmm_sim::Cube;

/// The per-demo random draws (kept for inspection; all derived from the demo's RNG).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DemoPlan {
    /// Commanded target.
    pub target: Cube,
    /// Approach mode.
    pub mode: ApproachMode,
    /// Seed passed to `TwoBlockEnv::reset`.
    pub reset_seed: u64,
    /// Approach duration (s).
    pub approach_duration: f64,
    /// Signed sideways offset amplitude (m; positive = away from the other cube).
    pub lateral_amplitude: f64,
    /// Upward offset amplitude (m).
    pub vertical_amplitude: f64,
    /// Phase of the bump's peak.
    pub bump_peak: f64,
    /// Speed-modulation frequency (cycles per approach) and phase (rad).
    pub wobble: [f64; 2],
    /// Descent and lift durations (s).
    pub descend_duration: f64,
    /// Lift duration (s).
    pub lift_duration: f64,
}

fn uniform(rng: &mut impl Rng, [lo, hi]: [f64; 2]) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}

pub(crate) fn gauss(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// A smooth bump on [0, 1]: 0 at both ends, 1 at `peak`.
pub(crate) fn bump(s: f64, peak: f64) -> f64 {
    let gamma = 0.5f64.ln() / peak.ln();
    (std::f64::consts::PI * s.clamp(0.0, 1.0).powf(gamma)).sin()
}

impl DemoPlan {
    /// Draws a plan for `target` and `mode` from `rng`.
    pub fn draw(
        cfg: &DemonstratorConfig,
        target: Cube,
        mode: ApproachMode,
        rng: &mut impl Rng,
    ) -> Self {
        let reset_seed = rng.next_u64();
        let approach_duration = uniform(rng, cfg.approach_duration);
        let bump_peak = uniform(rng, cfg.bump_peak);
        let (lateral_amplitude, vertical_amplitude) = match mode {
            ApproachMode::Legible => (uniform(rng, cfg.swerve_amplitude), 0.01 * gauss(rng)),
            ApproachMode::Deceptive => (-uniform(rng, cfg.swerve_amplitude), 0.01 * gauss(rng)),
            ApproachMode::Straight => (cfg.straight_wander * gauss(rng), 0.01 * gauss(rng)),
            ApproachMode::Arc => (
                cfg.straight_wander * gauss(rng),
                uniform(rng, cfg.arc_height),
            ),
        };
        let wobble = [
            rng.random_range(0.5..1.5),
            rng.random_range(0.0..std::f64::consts::TAU),
        ];
        Self {
            target,
            mode,
            reset_seed,
            approach_duration,
            lateral_amplitude,
            vertical_amplitude,
            bump_peak,
            wobble,
            descend_duration: uniform(rng, cfg.descend_duration),
            lift_duration: uniform(rng, cfg.lift_duration),
        }
    }
}

/// Warped phase: a slow speed modulation `1 + w sin(2π f τ + φ)`, integrated and normalised so
/// the phase still runs 0 → 1.
pub(crate) fn warped_phase(tau: f64, wobble: f64, [f, phi]: [f64; 2]) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    let w = 2.0 * std::f64::consts::PI * f;
    // ∫₀^τ (1 + a sin(w u + φ)) du = τ + a (cos φ − cos(w τ + φ)) / w
    let integral = |t: f64| t + wobble * (phi.cos() - (w * t + phi).cos()) / w;
    (integral(tau) / integral(1.0)).clamp(0.0, 1.0)
}

/// AR(1) noise per axis, stationary std `std`, coefficient `rho`: a hand that drifts rather than
/// jitters.
#[derive(Clone, Debug)]
pub(crate) struct Ar1 {
    state: Vector3<f64>,
    std: f64,
    rho: f64,
}

impl Ar1 {
    /// Starts from the stationary distribution (three draws from `rng`, x, y, z).
    pub(crate) fn new(std: f64, rho: f64, rng: &mut impl Rng) -> Self {
        let (x, y, z) = (gauss(rng) * std, gauss(rng) * std, gauss(rng) * std);
        Self {
            state: Vector3::new(x, y, z),
            std,
            rho,
        }
    }

    /// The next noise vector (three draws from `rng`, x, y, z).
    pub(crate) fn step(&mut self, rng: &mut impl Rng) -> Vector3<f64> {
        let k = (1.0 - self.rho * self.rho).sqrt() * self.std;
        for s in self.state.iter_mut() {
            *s = self.rho * *s + k * gauss(rng);
        }
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use viapoint::min_jerk_scaling;

    #[test]
    fn min_jerk_and_bump_shapes() {
        assert_eq!(min_jerk_scaling(0.0), 0.0);
        assert_relative_eq!(min_jerk_scaling(1.0), 1.0, epsilon = 1e-15);
        assert_relative_eq!(min_jerk_scaling(0.5), 0.5, epsilon = 1e-15);
        for peak in [0.3, 0.5, 0.55] {
            assert_relative_eq!(bump(peak, peak), 1.0, epsilon = 1e-12);
            assert!(bump(0.0, peak).abs() < 1e-12 && bump(1.0, peak).abs() < 1e-12);
        }
    }

    #[test]
    fn warped_phase_is_monotone_from_0_to_1() {
        for (w, f, phi) in [
            (0.3, 0.5, 0.0),
            (0.3, 1.5, 2.0),
            (0.9, 1.0, 4.0),
            (0.0, 1.0, 0.0),
        ] {
            assert_relative_eq!(warped_phase(0.0, w, [f, phi]), 0.0, epsilon = 1e-12);
            assert_relative_eq!(warped_phase(1.0, w, [f, phi]), 1.0, epsilon = 1e-12);
            let mut prev = 0.0;
            for i in 1..=100 {
                let p = warped_phase(i as f64 / 100.0, w, [f, phi]);
                assert!(p >= prev, "not monotone at {i}");
                prev = p;
            }
        }
    }

    #[test]
    fn ar1_has_the_requested_stationary_std() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut ar = Ar1::new(0.01, 0.9, &mut rng);
        let n = 200_000;
        let mut s2 = 0.0;
        let mut lag = 0.0;
        let mut prev = ar.state.x;
        for _ in 0..n {
            let x = ar.step(&mut rng).x;
            s2 += x * x;
            lag += x * prev;
            prev = x;
        }
        assert_relative_eq!((s2 / n as f64).sqrt(), 0.01, max_relative = 0.05);
        assert_relative_eq!(lag / s2, 0.9, epsilon = 0.02);
    }
}
