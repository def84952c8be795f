//! The diffusion actor behind the [`Policy`] trait: DDIM samples of the 40-d action window given
//! s_t, made legible in one of three ways (or not at all), executing the first T_a actions of
//! the chosen window open loop, like the VAE policies.
//!
//! * [`Guidance::None`] — the unconditional model (the "no goal" token);
//! * [`Guidance::Classifier`] — explicit classifier guidance with weight w
//!   ([`super::classifier_guidance`]) on the unconditional model;
//! * [`Guidance::ClassifierFree`] — `ε = ε_u + γ (ε_c − ε_u)` with the commanded goal;
//! * best-of-N ([`DiffusionPolicyConfig::n_samples`] > 1): N samples (of any of the above)
//!   scored by the legibility classifier's `log P(g* | s_t, τ)`, the best executed (GLMM's
//!   implicit guidance, §3.3, for a like-for-like comparison with the VAE proposals).
//!
//! Random draws per planning step: those of [`super::ddim_sampler`] for N rows; nothing else
//! (selection is deterministic; ties go to the lower index).

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::classifier_guidance::ClassifierGuidance;
use super::ddim_sampler::{DdimConfig, DdimSampler, cfg_combine};
use super::denoiser::{Denoiser, DenoiserWork, HostDenoiser};
use super::noise_aware_classifier::NoiseAwareClassifier;
use crate::error::{Error, Result, invalid_config, invalid_input};
use crate::legibility_classifier::{HostClassifier, LegibilityClassifier};
use crate::policy::action_queue::{ActionQueue, first_actions};
use crate::policy::{Policy, goal_check};
use crate::training::Trained;
use crate::windows::ObsNormaliser;

/// How the samples are steered towards the commanded goal.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Guidance {
    /// Unconditional samples.
    #[default]
    None,
    /// Classifier guidance with weight w ≥ 0 (needs a [`NoiseAwareClassifier`]).
    Classifier {
        /// w.
        weight: f64,
    },
    /// Classifier-free guidance with scale γ ≥ 0 (0 = unconditional, 1 = conditional).
    ClassifierFree {
        /// γ.
        scale: f64,
    },
}

/// Diffusion policy configuration.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DiffusionPolicyConfig {
    /// The DDIM sampler (10 steps, η = 0, clipped).
    pub sampler: DdimConfig,
    /// The guidance (none).
    pub guidance: Guidance,
    /// Samples per planning step N (1); N > 1 selects the best by the legibility classifier.
    pub n_samples: usize,
    /// Actions executed per planned window T_a (1).
    pub action_horizon: usize,
}

impl Default for DiffusionPolicyConfig {
    fn default() -> Self {
        Self {
            sampler: DdimConfig::default(),
            guidance: Guidance::None,
            n_samples: 1,
            action_horizon: 1,
        }
    }
}

/// What one planning step produced.
#[derive(Clone, Debug, PartialEq)]
pub struct DiffusionPlan {
    /// The first T_a actions of the chosen window.
    pub actions: Vec<Vec<f64>>,
    /// Index of the chosen sample.
    pub chosen: usize,
    /// The N samples (N × window, f32).
    pub samples: Vec<f32>,
    /// The legibility classifier's log P(g* | s, τ) per sample (empty without selection).
    pub scores: Vec<f32>,
}

/// The diffusion actor (module docs).
#[derive(Clone, Debug)]
pub struct DiffusionPolicy {
    denoiser: HostDenoiser,
    norm: ObsNormaliser,
    sampler: DdimSampler,
    guide: Option<(ClassifierGuidance, ObsNormaliser)>,
    selector: Option<(HostClassifier, ObsNormaliser)>,
    cfg: DiffusionPolicyConfig,
    queue: ActionQueue,
    work: DenoiserWork,
    obs_d: Vec<f32>,
    obs_g: Vec<f32>,
    eps_c: Vec<f32>,
    eps_u: Vec<f32>,
}

fn dims(what: &str, expected: usize, found: usize) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what: what.into(),
            expected,
            found,
        })
    }
}

impl DiffusionPolicy {
    /// Builds the policy. `guide` is required by [`Guidance::Classifier`] (and must have the
    /// denoiser's [`DiffusionShape`](super::DiffusionShape): dimensions, schedule and action
    /// scaling; else [`Error::ShapeMismatch`]), `selector` by `n_samples > 1`; unused models are
    /// ignored. Every mismatch is a typed error naming the field.
    pub fn new(
        denoiser: &Trained<Denoiser>,
        guide: Option<&Trained<NoiseAwareClassifier>>,
        selector: Option<&Trained<LegibilityClassifier>>,
        cfg: DiffusionPolicyConfig,
    ) -> Result<Self> {
        let dc = denoiser.model.config();
        let sampler = DdimSampler::new(denoiser.model.schedule(), cfg.sampler.clone())?;
        if cfg.action_horizon == 0 || cfg.action_horizon > dc.horizon {
            return Err(invalid_config(
                "diffusion_policy.action_horizon",
                format!("must be in 1..={}, got {}", dc.horizon, cfg.action_horizon),
            ));
        }
        if cfg.n_samples == 0 {
            return Err(invalid_config("diffusion_policy.n_samples", "must be ≥ 1"));
        }
        let uses_uncond = !matches!(cfg.guidance, Guidance::ClassifierFree { .. });
        if uses_uncond && dc.p_uncond == 0.0 {
            return Err(invalid_config(
                "denoiser.p_uncond",
                "0: the unconditional model (\"no goal\" token) was never trained",
            ));
        }
        let guide = match &cfg.guidance {
            Guidance::None => None,
            Guidance::Classifier { weight } => {
                if !(weight.is_finite() && *weight >= 0.0) {
                    return Err(invalid_config(
                        "diffusion_policy.guidance.weight",
                        format!("must be finite ≥ 0, got {weight}"),
                    ));
                }
                let g = guide.ok_or_else(|| {
                    invalid_config(
                        "diffusion_policy.guidance",
                        "classifier guidance needs a noise-aware classifier",
                    )
                })?;
                dc.shape()
                    .check_agrees("noise_aware_classifier", &g.model.config().shape())?;
                Some((
                    ClassifierGuidance::new(g.model.host()?, *weight),
                    g.normaliser.clone(),
                ))
            }
            Guidance::ClassifierFree { scale } => {
                if !(scale.is_finite() && *scale >= 0.0) {
                    return Err(invalid_config(
                        "diffusion_policy.guidance.scale",
                        format!("must be finite ≥ 0, got {scale}"),
                    ));
                }
                if !(dc.p_uncond > 0.0 && dc.p_uncond < 1.0) {
                    return Err(invalid_config(
                        "denoiser.p_uncond",
                        format!(
                            "{}: classifier-free guidance needs both the conditional and the \
                             unconditional model trained (0 < p_uncond < 1)",
                            dc.p_uncond
                        ),
                    ));
                }
                None
            }
        };
        let selector = if cfg.n_samples > 1 {
            let s = selector.ok_or_else(|| {
                invalid_config(
                    "diffusion_policy.n_samples",
                    "best-of-N (n_samples > 1) needs a legibility classifier",
                )
            })?;
            let sc = s.model.config();
            dims("legibility classifier obs_dim", dc.obs_dim, sc.obs_dim)?;
            dims(
                "legibility classifier window",
                dc.window_dim(),
                sc.horizon * sc.action_dim,
            )?;
            dims("legibility classifier n_goals", dc.n_goals, sc.n_goals)?;
            Some((s.model.host()?, s.normaliser.clone()))
        } else {
            None
        };
        Ok(Self {
            denoiser: denoiser.model.host()?,
            norm: denoiser.normaliser.clone(),
            sampler,
            guide,
            selector,
            cfg,
            queue: ActionQueue::new("diffusion_policy"),
            work: DenoiserWork::default(),
            obs_d: Vec::new(),
            obs_g: Vec::new(),
            eps_c: Vec::new(),
            eps_u: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DiffusionPolicyConfig {
        &self.cfg
    }

    /// Number of goals.
    pub fn n_goals(&self) -> usize {
        self.denoiser.cfg.n_goals
    }

    /// `n` guided samples (n × window, f32, in the demos' units: unscaled when the denoiser has
    /// an [`super::ActionScaling`]) for raw observation `obs` and goal `goal`, without
    /// selection.
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        obs: &[f64],
        goal: usize,
        n: usize,
        rng: &mut R,
    ) -> Result<Vec<f32>> {
        let n_goals = self.n_goals();
        goal_check(goal, n_goals)?;
        if n == 0 {
            return Err(invalid_input("diffusion samples", "n must be ≥ 1"));
        }
        let Self {
            denoiser,
            norm,
            sampler,
            guide,
            cfg,
            work,
            obs_d,
            obs_g,
            eps_c,
            eps_u,
            ..
        } = self;
        norm.normalise_into(obs, obs_d)?;
        if let Some((_, gn)) = guide {
            gn.normalise_into(obs, obs_g)?;
        }
        let w = denoiser.cfg.window_dim();
        let sampler: &DdimSampler = sampler;
        let mut samples = sampler.sample(n, w, rng, |k, x, out| {
            match &cfg.guidance {
                Guidance::None => denoiser.eps_into(x, n, k, obs_d, n_goals, work, out),
                Guidance::ClassifierFree { scale } => {
                    // both predictions into the policy's own buffers (no allocation per step
                    // once they have grown), combined into `out`
                    denoiser.eps_into(x, n, k, obs_d, goal, work, eps_c);
                    denoiser.eps_into(x, n, k, obs_d, n_goals, work, eps_u);
                    out.clear();
                    out.resize(eps_u.len(), 0.0);
                    cfg_combine(eps_u, eps_c, *scale, out);
                }
                Guidance::Classifier { .. } => {
                    denoiser.eps_into(x, n, k, obs_d, n_goals, work, out);
                    let (g, _) = guide.as_mut().expect("checked in new");
                    g.apply(sampler.schedule(), obs_g, x, n, k, goal, out)?;
                }
            }
            Ok(())
        })?;
        if let Some(a) = &denoiser.cfg.action_scaling {
            a.unscale(&mut samples)?;
        }
        Ok(samples)
    }

    /// One planning step: N samples, the best by the legibility classifier when N > 1.
    pub fn plan<R: Rng + ?Sized>(
        &mut self,
        obs: &[f64],
        goal: usize,
        rng: &mut R,
    ) -> Result<DiffusionPlan> {
        let n = self.cfg.n_samples;
        let samples = self.sample(obs, goal, n, rng)?;
        let w = self.denoiser.cfg.window_dim();
        let (chosen, scores) = match &self.selector {
            Some((clf, cn)) => {
                let mut o = Vec::new();
                cn.normalise_into(obs, &mut o)?;
                let mut rows = Vec::with_capacity(n * (o.len() + w));
                for i in 0..n {
                    rows.extend_from_slice(&o);
                    rows.extend_from_slice(&samples[i * w..(i + 1) * w]);
                }
                let lp = clf.log_probs(&rows, n);
                let ng = clf.config().n_goals;
                let scores: Vec<f32> = (0..n).map(|i| lp[i * ng + goal]).collect();
                let best = (0..n)
                    .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
                    .unwrap_or(0);
                (best, scores)
            }
            None => (0, Vec::new()),
        };
        let actions = first_actions(
            &samples[chosen * w..(chosen + 1) * w],
            self.denoiser.cfg.action_dim,
            self.cfg.action_horizon,
        );
        Ok(DiffusionPlan {
            actions,
            chosen,
            samples,
            scores,
        })
    }
}

impl Policy for DiffusionPolicy {
    fn reset(&mut self) {
        self.queue.clear();
    }

    /// Plans when the open-loop queue of T_a actions is empty.
    fn act(&mut self, obs: &[f64], goal: usize, rng: &mut dyn RngCore) -> Result<Vec<f64>> {
        if self.queue.is_empty() {
            let plan = self.plan(obs, goal, rng)?;
            self.queue.refill(plan.actions);
        }
        self.queue.pop()
    }
}
