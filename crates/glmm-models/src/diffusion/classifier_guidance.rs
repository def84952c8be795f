//! Explicit classifier guidance (Dhariwal & Nichol 2021; the GLMM paper's Eq. 6): sample from
//! `p(x) · P(g* | x)^w` by adding `w ∇_x log P(g* | s, x_k, k)` to the score.
//!
//! In DDPM form the guided posterior mean is `μ + w Σ ∇_x log P` (Σ the step's variance);
//! for DDIM (and any ε-parameterised sampler) Dhariwal & Nichol's Algorithm 2 shifts the
//! predicted noise instead, since `∇ log p(x_k) = −ε / √(1 − ᾱ_k)`:
//! `ε̂ = ε − √(1 − ᾱ_k) · w · ∇_x log P(g* | s, x_k, k)`. This module applies that shift with
//! the gradient of the noise-aware classifier ([`HostGuide`]: the MLP or the U-Net one; each
//! hand-written backward pass is checked against candle's autograd in its module).

use super::eps_model::HostGuide;
use super::noise_schedule::NoiseSchedule;
use crate::error::Result;

/// `eps ← eps − √(1 − ᾱ_k) · weight · grad` (element-wise, f64 arithmetic).
pub(crate) fn guide_eps(
    schedule: &NoiseSchedule,
    k: usize,
    weight: f64,
    grad: &[f32],
    eps: &mut [f32],
) {
    let c = (1.0 - schedule.alpha_bar(Some(k))).sqrt() * weight;
    for (e, &g) in eps.iter_mut().zip(grad) {
        *e = (*e as f64 - c * g as f64) as f32;
    }
}

/// A noise-aware classifier and its guidance weight w, with reusable buffers.
#[derive(Clone, Debug)]
pub(crate) struct ClassifierGuidance {
    classifier: HostGuide,
    weight: f64,
    grad: Vec<f32>,
}

impl ClassifierGuidance {
    /// Guidance by `classifier` with weight `weight` (finite, ≥ 0; checked by the policy).
    pub(crate) fn new(classifier: HostGuide, weight: f64) -> Self {
        Self {
            classifier,
            weight,
            grad: Vec::new(),
        }
    }

    /// Shifts `eps` (rows × window) of the windows `x` at step `k` towards `goal`, given the
    /// classifier's normalised observation history `obs`; returns log P(goal | s, x_k, k) per row.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn apply(
        &mut self,
        schedule: &NoiseSchedule,
        obs: &[f32],
        x: &[f32],
        rows: usize,
        k: usize,
        goal: usize,
        eps: &mut [f32],
    ) -> Result<Vec<f32>> {
        let logp = self
            .classifier
            .log_prob_and_grad(obs, x, rows, k, goal, &mut self.grad)?;
        guide_eps(schedule, k, self.weight, &self.grad, eps);
        Ok(logp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diffusion::noise_schedule::NoiseScheduleConfig;

    #[test]
    fn the_shift_is_the_score_shift() {
        // ε̂ = ε − √(1−ᾱ) w ∇  ⇔  score −ε̂/√(1−ᾱ) = −ε/√(1−ᾱ) + w ∇.
        let s = NoiseSchedule::new(&NoiseScheduleConfig::default()).unwrap();
        let k = 40;
        let sd = (1.0 - s.alpha_bar(Some(k))).sqrt();
        let (eps0, g, w) = (0.3f32, -1.7f32, 4.0);
        let mut eps = [eps0];
        guide_eps(&s, k, w, &[g], &mut eps);
        let score = |e: f32| -(e as f64) / sd;
        approx::assert_relative_eq!(score(eps[0]), score(eps0) + w * g as f64, epsilon = 1e-5);
        let mut same = [eps0];
        guide_eps(&s, k, 0.0, &[g], &mut same);
        assert_eq!(
            same[0].to_bits(),
            eps0.to_bits(),
            "w = 0 leaves ε unchanged"
        );
    }
}
