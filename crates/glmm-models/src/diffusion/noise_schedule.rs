//! The cosine noise schedule of Nichol & Dhariwal (2021, Eq. 17) and the closed forms of DDPM
//! (Ho et al. 2020) and DDIM (Song et al. 2021) built on it, in f64.
//!
//! Steps are indexed `k = 0 … K−1` (diffusers' and diffusion_policy's convention; the papers'
//! `t = k + 1`): with `f(t) = cos²(((t/K + s)/(1 + s)) · π/2)`,
//! `β_k = min(1 − f(k+1)/f(k), max_beta)` and `ᾱ_k = Π_{i ≤ k} (1 − β_i)` (the cumulative
//! product of the clipped betas, as diffusers' `squaredcos_cap_v2`, so that β and ᾱ stay
//! consistent where the clip binds, i.e. at the last step); `ᾱ_{−1} = 1`.
//!
//! * forward process `q(x_k | x_0) = N(√ᾱ_k x_0, (1 − ᾱ_k) I)`;
//! * posterior `q(x_{k−1} | x_k, x_0) = N(c0_k x_0 + ck_k x_k, β̃_k I)` with
//!   `c0_k = β_k √ᾱ_{k−1} / (1 − ᾱ_k)`, `ck_k = (1 − ᾱ_{k−1}) √α_k / (1 − ᾱ_k)`,
//!   `β̃_k = β_k (1 − ᾱ_{k−1}) / (1 − ᾱ_k)`;
//! * the ε-parameterised estimate `x̂_0 = (x_k − √(1 − ᾱ_k) ε) / √ᾱ_k`;
//! * the DDIM step from `k` to an earlier `p` (Song et al. Eq. 12):
//!   `x_p = √ᾱ_p x̂_0 + √(1 − ᾱ_p − σ²) ε + σ z`,
//!   `σ = η √((1 − ᾱ_p)/(1 − ᾱ_k)) √(1 − ᾱ_k/ᾱ_p)`; η = 0 is deterministic DDIM, η = 1 with
//!   `p = k − 1` is DDPM's ancestral step (its mean is the posterior mean above).

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config};

/// Parameters of the cosine schedule.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseScheduleConfig {
    /// Number of diffusion steps K (100, as diffusion_policy).
    pub steps: usize,
    /// Offset s of the cosine (0.008, Nichol & Dhariwal).
    pub offset: f64,
    /// Upper clip of β_k (0.999, Nichol & Dhariwal).
    pub max_beta: f64,
}

impl Default for NoiseScheduleConfig {
    fn default() -> Self {
        Self {
            steps: 100,
            offset: 0.008,
            max_beta: 0.999,
        }
    }
}

impl NoiseScheduleConfig {
    /// Checks every field (`prefix` is prepended to the field names in errors).
    pub fn validate_as(&self, prefix: &str) -> Result<()> {
        if self.steps < 2 {
            return Err(invalid_config(
                format!("{prefix}steps"),
                format!("must be ≥ 2, got {}", self.steps),
            ));
        }
        if !(self.offset.is_finite() && self.offset >= 0.0) {
            return Err(invalid_config(
                format!("{prefix}offset"),
                format!("must be finite ≥ 0, got {}", self.offset),
            ));
        }
        if !(self.max_beta > 0.0 && self.max_beta < 1.0) {
            return Err(invalid_config(
                format!("{prefix}max_beta"),
                format!("must be in (0, 1), got {}", self.max_beta),
            ));
        }
        Ok(())
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.validate_as("schedule.")
    }
}

/// The tabulated schedule: β_k and ᾱ_k for k = 0 … K−1.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseSchedule {
    cfg: NoiseScheduleConfig,
    betas: Vec<f64>,
    alphas_cumprod: Vec<f64>,
}

impl NoiseSchedule {
    /// Tabulates the schedule (validating `cfg`).
    pub fn new(cfg: &NoiseScheduleConfig) -> Result<Self> {
        cfg.validate()?;
        let k = cfg.steps as f64;
        let f = |t: f64| {
            let c = ((t / k + cfg.offset) / (1.0 + cfg.offset) * std::f64::consts::FRAC_PI_2).cos();
            c * c
        };
        let betas: Vec<f64> = (0..cfg.steps)
            .map(|i| (1.0 - f(i as f64 + 1.0) / f(i as f64)).min(cfg.max_beta))
            .collect();
        let mut acc = 1.0;
        let alphas_cumprod = betas
            .iter()
            .map(|b| {
                acc *= 1.0 - b;
                acc
            })
            .collect();
        Ok(Self {
            cfg: cfg.clone(),
            betas,
            alphas_cumprod,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NoiseScheduleConfig {
        &self.cfg
    }

    /// K.
    pub fn steps(&self) -> usize {
        self.betas.len()
    }

    /// β_k.
    pub fn beta(&self, k: usize) -> f64 {
        self.betas[k]
    }

    /// ᾱ_k; `None` stands for k = −1 (ᾱ = 1).
    pub fn alpha_bar(&self, k: Option<usize>) -> f64 {
        k.map_or(1.0, |k| self.alphas_cumprod[k])
    }

    /// All β_k.
    pub fn betas(&self) -> &[f64] {
        &self.betas
    }

    /// All ᾱ_k.
    pub fn alphas_cumprod(&self) -> &[f64] {
        &self.alphas_cumprod
    }

    /// (mean coefficient √ᾱ_k, variance 1 − ᾱ_k) of q(x_k | x_0).
    pub fn q_sample_coefficients(&self, k: usize) -> (f64, f64) {
        let a = self.alphas_cumprod[k];
        (a.sqrt(), 1.0 - a)
    }

    /// (c0_k, ck_k, β̃_k) of the posterior q(x_{k−1} | x_k, x_0) (module docs).
    pub fn posterior_coefficients(&self, k: usize) -> (f64, f64, f64) {
        let a = self.alphas_cumprod[k];
        let a_prev = self.alpha_bar(k.checked_sub(1));
        let b = self.betas[k];
        (
            b * a_prev.sqrt() / (1.0 - a),
            (1.0 - a_prev) * (1.0 - b).sqrt() / (1.0 - a),
            b * (1.0 - a_prev) / (1.0 - a),
        )
    }

    /// x̂_0 from x_k and a predicted ε.
    pub fn predict_x0(&self, k: usize, x: f64, eps: f64) -> f64 {
        let a = self.alphas_cumprod[k];
        (x - (1.0 - a).sqrt() * eps) / a.sqrt()
    }

    /// σ of the DDIM step from `k` to `prev` (`None` = to x_0's ᾱ = 1) for a given η.
    pub fn ddim_sigma(&self, k: usize, prev: Option<usize>, eta: f64) -> f64 {
        let a = self.alphas_cumprod[k];
        let ap = self.alpha_bar(prev);
        let v = ((1.0 - ap) / (1.0 - a)) * (1.0 - a / ap);
        eta * v.max(0.0).sqrt()
    }

    /// The deterministic part of the DDIM step from `k` to `prev`: the coefficients
    /// (on x̂_0, on ε) of `√ᾱ_p x̂_0 + √(1 − ᾱ_p − σ²) ε`, with σ = [`Self::ddim_sigma`].
    pub fn ddim_coefficients(&self, k: usize, prev: Option<usize>, eta: f64) -> (f64, f64) {
        let ap = self.alpha_bar(prev);
        let s = self.ddim_sigma(k, prev, eta);
        (ap.sqrt(), (1.0 - ap - s * s).max(0.0).sqrt())
    }
}

/// The sinusoidal embedding of step `k` (Vaswani et al.; diffusion_policy's
/// `SinusoidalPosEmb`): `[sin(k ω_i)…, cos(k ω_i)…]`, `ω_i = exp(−ln(10⁴) · i / (d/2 − 1))`,
/// `i < d/2`, written into `out` (`d` = `out.len()`, even, ≥ 4).
pub(crate) fn timestep_embedding(k: usize, out: &mut [f32]) {
    let half = out.len() / 2;
    let scale = (10_000f64).ln() / (half as f64 - 1.0);
    for i in 0..half {
        let a = k as f64 * (-(i as f64) * scale).exp();
        out[i] = a.sin() as f32;
        out[half + i] = a.cos() as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    // Reference values (K = 10, s = 0.008, max_beta = 0.999) from numpy:
    //
    // python3 -c "
    // import numpy as np
    // K=10; s=0.008
    // f=lambda t: np.cos((t/K+s)/(1+s)*np.pi/2)**2
    // betas=np.array([min(1-f(i+1)/f(i),0.999) for i in range(K)])
    // ab=np.cumprod(1-betas)
    // abp=np.concatenate([[1.0],ab[:-1]])
    // c0=betas*np.sqrt(abp)/(1-ab); ck=(1-abp)*np.sqrt(1-betas)/(1-ab); var=betas*(1-abp)/(1-ab)
    // for n,v in [('betas',betas),('alphas_cumprod',ab),('c0',c0),('ck',ck),('var',var)]:
    //     print(n, repr(v.tolist()))"
    const BETAS: [f64; 10] = [
        0.02790726288603096,
        0.07549363729672243,
        0.12439598636904847,
        0.17718952540157384,
        0.23728153019052478,
        0.30988344010857216,
        0.40400314303967555,
        0.5369981776428854,
        0.743829366895427,
        0.999,
    ];
    const ALPHAS_CUMPROD: [f64; 10] = [
        0.972092737113969,
        0.8987059205995089,
        0.7869105111508292,
        0.647478211146504,
        0.4938435904406378,
        0.34080963975932416,
        0.2031214741183376,
        0.0940456126766538,
        0.02409172414008586,
        2.4091724140085884e-05,
    ];
    const C0: [f64; 10] = [
        1.0,
        0.7348185947295883,
        0.5534178233034053,
        0.4458766739852088,
        0.37721744808828983,
        0.33035602475631093,
        0.2959705879541504,
        0.2671433693437312,
        0.2337402960341272,
        0.15506361058371124,
    ];
    const CK: [f64; 10] = [
        0.0,
        0.2649037668698122,
        0.44481139669517944,
        0.5483097496131267,
        0.6082517346152159,
        0.6378743185684941,
        0.6386173433675618,
        0.5985178971145977,
        0.4698529981125298,
        0.03086167290216254,
    ];
    const VAR: [f64; 10] = [
        0.0,
        0.02079905158062072,
        0.05913279434110311,
        0.10710607568413308,
        0.16525901461462866,
        0.23794263218593106,
        0.3341977086206953,
        0.47234421753340533,
        0.6905110808339839,
        0.9749558559515845,
    ];

    #[test]
    fn cosine_schedule_matches_numpy() {
        let s = NoiseSchedule::new(&NoiseScheduleConfig {
            steps: 10,
            ..Default::default()
        })
        .unwrap();
        for k in 0..10 {
            assert_relative_eq!(s.beta(k), BETAS[k], max_relative = 1e-12);
            assert_relative_eq!(
                s.alpha_bar(Some(k)),
                ALPHAS_CUMPROD[k],
                max_relative = 1e-12
            );
            let (c0, ck, var) = s.posterior_coefficients(k);
            assert_relative_eq!(c0, C0[k], max_relative = 1e-12);
            assert_relative_eq!(ck, CK[k], epsilon = 1e-15, max_relative = 1e-12);
            assert_relative_eq!(var, VAR[k], epsilon = 1e-15, max_relative = 1e-12);
            let (m, v) = s.q_sample_coefficients(k);
            assert_relative_eq!(m * m, ALPHAS_CUMPROD[k], max_relative = 1e-12);
            assert_relative_eq!(v, 1.0 - ALPHAS_CUMPROD[k], max_relative = 1e-12);
        }
        // The clip binds only at the last step.
        assert_eq!(s.beta(9), 0.999);
        assert!(s.betas()[..9].iter().all(|&b| b < 0.999));
        assert_eq!(s.alpha_bar(None), 1.0);
    }

    #[test]
    fn predict_x0_inverts_the_forward_process() {
        let s = NoiseSchedule::new(&NoiseScheduleConfig::default()).unwrap();
        for k in [0, 17, 50, 99] {
            let (m, v) = s.q_sample_coefficients(k);
            let (x0, eps) = (0.37, -1.3);
            let xk = m * x0 + v.sqrt() * eps;
            assert_relative_eq!(s.predict_x0(k, xk, eps), x0, epsilon = 1e-9);
        }
    }

    /// DDIM with η = 1 between consecutive steps is DDPM's ancestral step: the same mean (the
    /// posterior mean at x̂_0) and σ² = β̃_k (Song et al. 2021, §4.1).
    #[test]
    fn ddim_eta_one_consecutive_is_the_ddpm_posterior() {
        let s = NoiseSchedule::new(&NoiseScheduleConfig::default()).unwrap();
        for k in 0..s.steps() {
            let prev = k.checked_sub(1);
            let (x, eps) = (0.8, -0.4);
            let x0 = s.predict_x0(k, x, eps);
            let (c0, ck, var) = s.posterior_coefficients(k);
            let (a, b) = s.ddim_coefficients(k, prev, 1.0);
            assert_relative_eq!(a * x0 + b * eps, c0 * x0 + ck * x, epsilon = 1e-9);
            let sig = s.ddim_sigma(k, prev, 1.0);
            assert_relative_eq!(sig * sig, var, epsilon = 1e-12, max_relative = 1e-9);
        }
    }

    #[test]
    fn bad_schedules_are_typed_errors() {
        for (cfg, field) in [
            (
                NoiseScheduleConfig {
                    steps: 1,
                    ..Default::default()
                },
                "schedule.steps",
            ),
            (
                NoiseScheduleConfig {
                    offset: f64::NAN,
                    ..Default::default()
                },
                "schedule.offset",
            ),
            (
                NoiseScheduleConfig {
                    max_beta: 1.0,
                    ..Default::default()
                },
                "schedule.max_beta",
            ),
        ] {
            match NoiseSchedule::new(&cfg) {
                Err(crate::Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn timestep_embedding_is_diffusion_policys() {
        // SinusoidalPosEmb(8)(tensor([3.])): half 4, ω = exp(-ln(1e4) i / 3).
        let mut e = [0f32; 8];
        timestep_embedding(3, &mut e);
        for i in 0..4 {
            let w = (-(10_000f64).ln() * i as f64 / 3.0).exp();
            assert_relative_eq!(e[i] as f64, (3.0 * w).sin(), epsilon = 1e-6);
            assert_relative_eq!(e[4 + i] as f64, (3.0 * w).cos(), epsilon = 1e-6);
        }
    }
}
