//! The ε-prediction network of the diffusion actor: an MLP of the VAE decoder's size
//! (hidden 300, 400, ReLU; [`crate::VaeConfig`]'s `decoder_hidden`) over
//! `x_k ⊕ emb(k) ⊕ s_t ⊕ goal`, where `x_k` is the noisy flattened action window
//! (T_p × action_dim = 40), `emb(k)` the sinusoidal embedding of the step
//! ([`super::noise_schedule::timestep_embedding`]), `s_t` the normalised observation and `goal` a
//! one-hot of width `n_goals + 1` whose last entry is the "no goal" token of classifier-free
//! guidance (the goal is replaced by it with probability [`DenoiserConfig::p_uncond`] in
//! training). Output: the predicted noise ε (40), linear head.

use candle_core::Tensor;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::action_scaling::ActionScaling;
use super::noise_schedule::{NoiseSchedule, NoiseScheduleConfig, timestep_embedding};
use super::shape::DiffusionShape;
use crate::error::{Result, invalid_config};
use crate::host::{Work, split_first_layer};
use crate::mlp::{HostMlp, Mlp, ParamSet, ParamSpec, mlp_specs};
use crate::vae::VaeConfig;

/// Denoiser configuration. Defaults: the two-block observation (29-d), T_p = 10 × 4 windows,
/// 2 goals, the VAE decoder's hidden widths (300, 400), a 32-d step embedding, the cosine
/// schedule with K = 100 and p_uncond = 0.2 (Ho & Salimans 2022 found 0.1–0.2 best).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DenoiserConfig {
    /// Observation width (29).
    pub obs_dim: usize,
    /// Action width (4).
    pub action_dim: usize,
    /// Window length T_p (10).
    pub horizon: usize,
    /// Number of goals (2); the goal input is `n_goals + 1` wide (last = "no goal").
    pub n_goals: usize,
    /// Hidden widths (the VAE decoder's: 300, 400).
    pub hidden: Vec<usize>,
    /// Width of the sinusoidal step embedding (32; even, ≥ 4).
    pub time_embedding_dim: usize,
    /// The noise schedule the model is trained for.
    pub schedule: NoiseScheduleConfig,
    /// Probability of replacing the goal by the "no goal" token in training (0.2). 1 trains
    /// an unconditional model only, 0 a conditional one only.
    pub p_uncond: f64,
    /// Min–max scaling of the actions to [−1, 1] ([`ActionScaling`]; none: raw actions, and
    /// omitted from the JSON). The study fits it on its demos when asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_scaling: Option<ActionScaling>,
}

impl Default for DenoiserConfig {
    fn default() -> Self {
        Self {
            obs_dim: 29,
            action_dim: 4,
            horizon: 10,
            n_goals: 2,
            hidden: VaeConfig::default().decoder_hidden,
            time_embedding_dim: 32,
            schedule: NoiseScheduleConfig::default(),
            p_uncond: 0.2,
            action_scaling: None,
        }
    }
}

impl DenoiserConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.shape().validate_as("denoiser")?;
        if self.hidden.contains(&0) {
            return Err(invalid_config("denoiser.hidden", "widths must be ≥ 1"));
        }
        check_embedding_dim("denoiser.time_embedding_dim", self.time_embedding_dim)?;
        if !(0.0..=1.0).contains(&self.p_uncond) {
            return Err(invalid_config(
                "denoiser.p_uncond",
                format!("must be in [0, 1], got {}", self.p_uncond),
            ));
        }
        Ok(())
    }

    /// The fields a guide must share with this denoiser ([`DiffusionShape`]).
    pub fn shape(&self) -> DiffusionShape {
        DiffusionShape {
            obs_dim: self.obs_dim,
            obs_horizon: 1,
            action_dim: self.action_dim,
            horizon: self.horizon,
            n_goals: self.n_goals,
            schedule: self.schedule.clone(),
            action_scaling: self.action_scaling.clone(),
        }
    }

    /// Flattened window width (horizon × action_dim).
    pub fn window_dim(&self) -> usize {
        self.horizon * self.action_dim
    }

    /// Width of the goal input (`n_goals + 1`).
    pub fn goal_dim(&self) -> usize {
        self.n_goals + 1
    }

    /// Input width: window + step embedding + observation + goal.
    pub fn input_dim(&self) -> usize {
        self.window_dim() + self.time_embedding_dim + self.obs_dim + self.goal_dim()
    }

    /// Parameter specs (prefix `denoiser`).
    pub fn specs(&self) -> Vec<ParamSpec> {
        mlp_specs(
            "denoiser",
            self.input_dim(),
            &self.hidden,
            self.window_dim(),
        )
    }
}

pub(crate) fn check_embedding_dim(field: &str, d: usize) -> Result<()> {
    if d < 4 || !d.is_multiple_of(2) {
        return Err(invalid_config(
            field,
            format!("must be even and ≥ 4, got {d}"),
        ));
    }
    Ok(())
}

/// Writes one denoiser input row `x ⊕ emb(k) ⊕ obs ⊕ one_hot(goal)` (goal = `n_goals` is "no
/// goal") into `out`.
pub(crate) fn push_input_row(
    cfg: &DenoiserConfig,
    x: &[f32],
    k: usize,
    obs: &[f32],
    goal: usize,
    out: &mut Vec<f32>,
) {
    out.extend_from_slice(x);
    push_shared_part(cfg, k, obs, goal, out);
}

/// The part of an input row shared by all samples of one step: `emb(k) ⊕ obs ⊕ one_hot(goal)`.
fn push_shared_part(cfg: &DenoiserConfig, k: usize, obs: &[f32], goal: usize, out: &mut Vec<f32>) {
    let at = out.len();
    out.resize(at + cfg.time_embedding_dim, 0.0);
    timestep_embedding(k, &mut out[at..]);
    out.extend_from_slice(obs);
    out.extend((0..cfg.goal_dim()).map(|g| if g == goal { 1.0 } else { 0.0 }));
}

/// The denoiser (candle, trainable).
#[derive(Clone, Debug)]
pub struct Denoiser {
    cfg: DenoiserConfig,
    params: ParamSet,
    mlp: Mlp,
    schedule: NoiseSchedule,
}

impl Denoiser {
    /// A freshly initialised denoiser (PyTorch-default init drawn from `rng`).
    pub fn new(cfg: DenoiserConfig, rng: &mut ChaCha8Rng) -> Result<Self> {
        cfg.validate()?;
        let params = ParamSet::init(&cfg.specs(), rng)?;
        Self::from_params(cfg, params)
    }

    /// Binds to existing parameters (names and shapes of `cfg.specs()`).
    pub fn from_params(cfg: DenoiserConfig, params: ParamSet) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            mlp: Mlp::bind(&params, "denoiser", cfg.hidden.len())?,
            schedule: NoiseSchedule::new(&cfg.schedule)?,
            cfg,
            params,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DenoiserConfig {
        &self.cfg
    }

    /// The parameters.
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// The noise schedule.
    pub fn schedule(&self) -> &NoiseSchedule {
        &self.schedule
    }

    /// Predicted ε (B, window) for input rows (B, input_dim) built as in the module docs.
    pub fn forward(&self, inputs: &Tensor) -> Result<Tensor> {
        self.mlp.forward(inputs)
    }

    /// An f32 host snapshot for sampling.
    pub(crate) fn host(&self) -> Result<HostDenoiser> {
        Ok(HostDenoiser {
            cfg: self.cfg.clone(),
            mlp: HostMlp::from_params(&self.params, "denoiser", self.cfg.hidden.len())?,
            schedule: self.schedule.clone(),
        })
    }
}

/// Host (f32, single-threaded gemm) snapshot of a denoiser.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HostDenoiser {
    pub(crate) cfg: DenoiserConfig,
    pub(crate) mlp: HostMlp,
    pub(crate) schedule: NoiseSchedule,
}

/// Reusable buffers of [`HostDenoiser::eps_into`].
#[derive(Clone, Debug, Default)]
pub(crate) struct DenoiserWork {
    shared: Vec<f32>,
    work: Work,
}

impl HostDenoiser {
    /// ε̂ for `rows` noisy windows `x` (rows × window) at step `k`, all with the same
    /// normalised observation `obs` and goal token `goal` (`n_goals` = "no goal"), into `out`.
    /// The first layer's shared part (`emb(k) ⊕ obs ⊕ goal`) is computed once.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn eps_into(
        &self,
        x: &[f32],
        rows: usize,
        k: usize,
        obs: &[f32],
        goal: usize,
        w: &mut DenoiserWork,
        out: &mut Vec<f32>,
    ) {
        let wd = self.cfg.window_dim();
        w.shared.clear();
        push_shared_part(&self.cfg, k, obs, goal, &mut w.shared);
        let wk = &mut w.work;
        split_first_layer(
            &self.mlp,
            &mut wk.pre,
            &mut wk.pre_row,
            rows,
            x,
            0..wd,
            &w.shared,
            wd..self.cfg.input_dim(),
        );
        self.mlp
            .forward_into(&[], rows, Some(&wk.pre), &mut wk.mlp, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use rand::{Rng, SeedableRng};

    #[test]
    fn defaults_are_the_vae_size_and_validate() {
        let c = DenoiserConfig::default();
        c.validate().unwrap();
        assert_eq!(c.hidden, vec![300, 400]);
        assert_eq!(c.window_dim(), 40);
        assert_eq!(c.input_dim(), 40 + 32 + 29 + 3);
        // no scaling by default, and then no key: configs and fingerprints from before it
        // existed are unchanged
        assert_eq!(c.action_scaling, None);
        assert!(
            !serde_json::to_string(&c)
                .unwrap()
                .contains("action_scaling")
        );
        let parsed: DenoiserConfig = serde_json::from_str(r#"{"p_uncond": 0.1}"#).unwrap();
        assert_eq!(parsed.p_uncond, 0.1);
        assert!(serde_json::from_str::<DenoiserConfig>(r#"{"p_uncnd": 0.1}"#).is_err());
    }

    #[test]
    fn bad_configs_name_their_field() {
        let cases: Vec<(DenoiserConfig, &str)> = vec![
            (
                DenoiserConfig {
                    p_uncond: 1.5,
                    ..Default::default()
                },
                "denoiser.p_uncond",
            ),
            (
                DenoiserConfig {
                    time_embedding_dim: 7,
                    ..Default::default()
                },
                "denoiser.time_embedding_dim",
            ),
            (
                DenoiserConfig {
                    n_goals: 1,
                    ..Default::default()
                },
                "denoiser.n_goals",
            ),
            (
                DenoiserConfig {
                    hidden: vec![8, 0],
                    ..Default::default()
                },
                "denoiser.hidden",
            ),
            (
                DenoiserConfig {
                    schedule: NoiseScheduleConfig {
                        steps: 0,
                        ..Default::default()
                    },
                    ..Default::default()
                },
                "denoiser.schedule.steps",
            ),
        ];
        for (c, field) in cases {
            match c.validate() {
                Err(crate::Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    #[test]
    fn host_eps_matches_candle_forward() {
        let cfg = DenoiserConfig {
            obs_dim: 3,
            action_dim: 2,
            horizon: 2,
            hidden: vec![8, 6],
            time_embedding_dim: 8,
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let d = Denoiser::new(cfg.clone(), &mut rng).unwrap();
        let rows = 5;
        let x: Vec<f32> = (0..rows * 4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let obs = [0.3f32, -0.2, 1.1];
        for goal in [0, 2] {
            let mut inputs = Vec::new();
            for r in 0..rows {
                push_input_row(&cfg, &x[r * 4..(r + 1) * 4], 17, &obs, goal, &mut inputs);
            }
            let t = Tensor::from_vec(inputs, (rows, cfg.input_dim()), &Device::Cpu).unwrap();
            let want = d.forward(&t).unwrap().flatten_all().unwrap();
            let want = want.to_vec1::<f32>().unwrap();
            let mut out = Vec::new();
            let h = d.host().unwrap();
            h.eps_into(
                &x,
                rows,
                17,
                &obs,
                goal,
                &mut DenoiserWork::default(),
                &mut out,
            );
            for (a, b) in out.iter().zip(&want) {
                approx::assert_abs_diff_eq!(a, b, epsilon = 1e-5);
            }
        }
    }
}
