//! DDIM sampling (Song et al. 2021) with a configurable number of steps S ≤ K, and the
//! classifier-free guidance combination (Ho & Salimans 2022, Eq. 6).
//!
//! * Steps: diffusers' "leading" spacing, as diffusion_policy's `DDIMScheduler`: with
//!   `r = ⌊K / S⌋` the sampler visits `k = (S−1)·r, …, r, 0`, each step going to the next
//!   visited step (the last one to ᾱ = 1, `set_alpha_to_one`). S = K visits every step.
//! * The step ([`NoiseSchedule`] for the closed forms): `x̂_0 = (x_k − √(1−ᾱ_k) ε̂) / √ᾱ_k`,
//!   optionally clipped to [−1, 1] (`clip_sample`, diffusion_policy's default; ε̂ is then
//!   recomputed from the clipped x̂_0, as diffusers does), then
//!   `x_p = √ᾱ_p x̂_0 + √(1 − ᾱ_p − σ²) ε̂ + σ z`. η = 0 (the default) is deterministic; η = 1
//!   with S = K is DDPM's ancestral sampler, whose mean is the DDPM posterior mean
//!   (`ddim_with_all_steps_and_eta_one_is_the_ddpm_posterior_mean`).
//! * Random draws, in this order, from the caller's RNG: the initial `x_K ~ N(0, I)` (rows ×
//!   window, f32), then per step with σ > 0 the noise z (rows × window). With η = 0 only the
//!   initial draw.
//! * The arithmetic of a step is f64 per element, rounded to f32 once (the networks' input).

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::noise_schedule::NoiseSchedule;
use crate::error::{Result, invalid_config};

/// DDIM sampler settings.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DdimConfig {
    /// Number of sampling steps S (10; 1 ≤ S ≤ K).
    pub steps: usize,
    /// η: 0 = deterministic DDIM, 1 = DDPM-like stochastic steps.
    pub eta: f64,
    /// Clip x̂_0 to [−1, 1] (true, as diffusion_policy; the actions live there).
    pub clip_sample: bool,
}

impl Default for DdimConfig {
    fn default() -> Self {
        Self {
            steps: 10,
            eta: 0.0,
            clip_sample: true,
        }
    }
}

impl DdimConfig {
    /// Checks the fields against a schedule of `k_train` steps.
    pub fn validate(&self, k_train: usize) -> Result<()> {
        if self.steps == 0 || self.steps > k_train {
            return Err(invalid_config(
                "sampler.steps",
                format!(
                    "must be in 1..={k_train} (the training steps), got {}",
                    self.steps
                ),
            ));
        }
        if !(self.eta.is_finite() && self.eta >= 0.0) {
            return Err(invalid_config(
                "sampler.eta",
                format!("must be finite ≥ 0, got {}", self.eta),
            ));
        }
        Ok(())
    }
}

/// The visited steps, from the noisiest down to 0 (module docs).
pub(crate) fn ddim_timesteps(k_train: usize, steps: usize) -> Vec<usize> {
    let r = k_train / steps.max(1);
    (0..steps).rev().map(|i| i * r).collect()
}

/// The ε of classifier-free guidance: `ε_u + γ (ε_c − ε_u)` into `out`.
pub(crate) fn cfg_combine(eps_uncond: &[f32], eps_cond: &[f32], scale: f64, out: &mut [f32]) {
    for ((o, &u), &c) in out.iter_mut().zip(eps_uncond).zip(eps_cond) {
        *o = (u as f64 + scale * (c as f64 - u as f64)) as f32;
    }
}

/// A DDIM sampler over one schedule.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct DdimSampler {
    schedule: NoiseSchedule,
    cfg: DdimConfig,
    timesteps: Vec<usize>,
}

impl DdimSampler {
    /// Validates `cfg` against the schedule.
    pub(crate) fn new(schedule: &NoiseSchedule, cfg: DdimConfig) -> Result<Self> {
        cfg.validate(schedule.steps())?;
        Ok(Self {
            timesteps: ddim_timesteps(schedule.steps(), cfg.steps),
            schedule: schedule.clone(),
            cfg,
        })
    }

    /// The visited steps.
    #[cfg(test)]
    fn timesteps(&self) -> &[usize] {
        &self.timesteps
    }

    /// The schedule.
    pub(crate) fn schedule(&self) -> &NoiseSchedule {
        &self.schedule
    }

    /// One step from `k` to `prev` of every element of `x` given ε̂ `eps`, adding `σ z` with
    /// `noise` = z when σ > 0.
    pub(crate) fn step(
        &self,
        k: usize,
        prev: Option<usize>,
        x: &mut [f32],
        eps: &[f32],
        noise: Option<&[f32]>,
    ) {
        let s = &self.schedule;
        let a = s.alpha_bar(Some(k));
        let (sa, s1a) = (a.sqrt(), (1.0 - a).sqrt());
        let (cx0, ceps) = s.ddim_coefficients(k, prev, self.cfg.eta);
        let sigma = s.ddim_sigma(k, prev, self.cfg.eta);
        for (i, (xi, &e)) in x.iter_mut().zip(eps).enumerate() {
            let (xv, mut ev) = (*xi as f64, e as f64);
            let mut x0 = (xv - s1a * ev) / sa;
            if self.cfg.clip_sample && !(-1.0..=1.0).contains(&x0) {
                x0 = x0.clamp(-1.0, 1.0);
                ev = (xv - sa * x0) / s1a;
            }
            let mut out = cx0 * x0 + ceps * ev;
            if let Some(z) = noise {
                out += sigma * z[i] as f64;
            }
            *xi = out as f32;
        }
    }

    /// Draws `rows` samples of width `w`: `eps(k, x, out)` must write ε̂ for the current
    /// `x` (rows × w) at step `k` into `out` (any guidance happens there).
    pub(crate) fn sample<R: Rng + ?Sized>(
        &self,
        rows: usize,
        w: usize,
        rng: &mut R,
        mut eps: impl FnMut(usize, &[f32], &mut Vec<f32>) -> Result<()>,
    ) -> Result<Vec<f32>> {
        let mut x: Vec<f32> = (0..rows * w)
            .map(|_| rng.sample::<f32, _>(StandardNormal))
            .collect();
        let mut e = Vec::with_capacity(rows * w);
        let mut z = Vec::new();
        for (i, &k) in self.timesteps.iter().enumerate() {
            let prev = self.timesteps.get(i + 1).copied();
            e.clear();
            eps(k, &x, &mut e)?;
            if e.len() != x.len() {
                return Err(crate::Error::DimensionMismatch {
                    what: "predicted noise".into(),
                    expected: x.len(),
                    found: e.len(),
                });
            }
            let noisy = self.schedule.ddim_sigma(k, prev, self.cfg.eta) > 0.0;
            if noisy {
                z.clear();
                z.extend((0..rows * w).map(|_| rng.sample::<f32, _>(StandardNormal)));
            }
            self.step(k, prev, &mut x, &e, noisy.then_some(z.as_slice()));
        }
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diffusion::noise_schedule::NoiseScheduleConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn schedule(k: usize) -> NoiseSchedule {
        NoiseSchedule::new(&NoiseScheduleConfig {
            steps: k,
            ..Default::default()
        })
        .unwrap()
    }

    #[test]
    fn timesteps_are_diffusers_leading_spacing() {
        assert_eq!(
            ddim_timesteps(100, 10),
            vec![90, 80, 70, 60, 50, 40, 30, 20, 10, 0]
        );
        assert_eq!(ddim_timesteps(100, 8), vec![84, 72, 60, 48, 36, 24, 12, 0]);
        assert_eq!(ddim_timesteps(5, 5), vec![4, 3, 2, 1, 0]);
        assert_eq!(ddim_timesteps(7, 1), vec![0]);
    }

    /// With S = K and η = 1, every DDIM step's deterministic part (noise 0) is the DDPM
    /// posterior mean `c0 x̂_0 + ck x_k` at the model's x̂_0, for any ε̂ (here an arbitrary
    /// "model"); the sampler's σ² is the posterior variance β̃_k.
    #[test]
    fn ddim_with_all_steps_and_eta_one_is_the_ddpm_posterior_mean() {
        let s = schedule(50);
        let sampler = DdimSampler::new(
            &s,
            DdimConfig {
                steps: 50,
                eta: 1.0,
                clip_sample: false,
            },
        )
        .unwrap();
        assert_eq!(sampler.timesteps(), (0..50).rev().collect::<Vec<_>>());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (i, &k) in sampler.timesteps().iter().enumerate() {
            let prev = sampler.timesteps().get(i + 1).copied();
            assert_eq!(prev, k.checked_sub(1));
            let x: Vec<f32> = (0..6).map(|_| rng.random_range(-2.0..2.0)).collect();
            let eps: Vec<f32> = (0..6).map(|_| rng.random_range(-2.0..2.0)).collect();
            let mut got = x.clone();
            sampler.step(k, prev, &mut got, &eps, Some(&[0.0; 6]));
            let (c0, ck, var) = s.posterior_coefficients(k);
            for j in 0..6 {
                let x0 = s.predict_x0(k, x[j] as f64, eps[j] as f64);
                let want = c0 * x0 + ck * x[j] as f64;
                approx::assert_abs_diff_eq!(
                    got[j] as f64,
                    want,
                    epsilon = 2e-6 * want.abs().max(1.0)
                );
            }
            let sig = s.ddim_sigma(k, prev, 1.0);
            approx::assert_relative_eq!(sig * sig, var, epsilon = 1e-12, max_relative = 1e-9);
        }
    }

    /// With a perfect ε (the noise that made x_k from x_0), deterministic DDIM recovers x_0
    /// from any visited step in one step to ᾱ = 1.
    #[test]
    fn ddim_recovers_x0_with_the_true_noise() {
        let s = schedule(100);
        let sampler = DdimSampler::new(
            &s,
            DdimConfig {
                clip_sample: false,
                ..Default::default()
            },
        )
        .unwrap();
        let (x0, eps) = (0.42f64, -0.7f64);
        for k in [0, 10, 90] {
            let (m, v) = s.q_sample_coefficients(k);
            let mut x = [(m * x0 + v.sqrt() * eps) as f32];
            sampler.step(k, None, &mut x, &[eps as f32], None);
            approx::assert_abs_diff_eq!(x[0] as f64, x0, epsilon = 1e-4);
        }
    }

    #[test]
    fn cfg_combination_interpolates_and_extrapolates() {
        let (u, c) = ([1.0f32, -2.0], [3.0f32, 0.0]);
        let mut o = [0f32; 2];
        cfg_combine(&u, &c, 0.0, &mut o);
        assert_eq!(o, u);
        cfg_combine(&u, &c, 1.0, &mut o);
        assert_eq!(o, c);
        cfg_combine(&u, &c, 2.0, &mut o);
        assert_eq!(o, [5.0, 2.0]);
    }

    #[test]
    fn bad_sampler_configs_are_typed_errors() {
        let s = schedule(20);
        for (cfg, field) in [
            (
                DdimConfig {
                    steps: 0,
                    ..Default::default()
                },
                "sampler.steps",
            ),
            (
                DdimConfig {
                    steps: 21,
                    ..Default::default()
                },
                "sampler.steps",
            ),
            (
                DdimConfig {
                    eta: -1.0,
                    ..Default::default()
                },
                "sampler.eta",
            ),
        ] {
            match DdimSampler::new(&s, cfg) {
                Err(crate::Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{other:?}"),
            }
        }
    }
}
