//! The diffusion actor behind the [`Policy`] trait: DDIM samples of the action window given the
//! last To observations (To = 1 for the MLP denoiser, 2 for the U-Net's defaults), made legible
//! in one of three ways (or not at all), executing T_a actions of the chosen window open loop,
//! like the VAE policies. The denoiser is either network ([`DenoiserSource`]), the guide either
//! noise-aware classifier ([`GuideSource`]).
//!
//! * Observation history: the policy keeps the last To raw observations, pushed on **every**
//!   [`Policy::act`] call (not only when it plans); the first call after [`Policy::reset`] fills
//!   it with copies of s_0 (diffusion_policy's `MultiStepWrapper` padding). [`DiffusionPolicy::plan`]
//!   and [`DiffusionPolicy::sample`] take one observation and use it To times.
//! * The window starts at `t − To + 1` (the U-Net's training windows), so the executed actions
//!   are its entries `To − 1 … To − 2 + T_a` (diffusion_policy's `start = To − 1`); with To = 1
//!   the first T_a, as before.
//!
//! * [`Guidance::None`] — the unconditional model (the "no goal" token);
//! * [`Guidance::Classifier`] — explicit classifier guidance with weight w
//!   ([`super::classifier_guidance`]) on the unconditional model;
//! * [`Guidance::ClassifierFree`] — `ε = ε_u + γ (ε_c − ε_u)` with the commanded goal;
//! * best-of-N ([`DiffusionPolicyConfig::n_samples`] > 1): N samples (of any of the above)
//!   scored by the legibility classifier's `log P(g* | s_t, τ)`, the best executed (GLMM's
//!   implicit guidance, §3.3, for a like-for-like comparison with the VAE proposals); τ is the
//!   classifier's T_p actions of the window from the first executed one (the whole window for
//!   the MLP denoiser, whose T_p is the classifier's).
//!
//! Random draws per planning step: those of [`super::ddim_sampler`] for N rows; nothing else
//! (selection is deterministic; ties go to the lower index).

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::classifier_guidance::ClassifierGuidance;
use super::ddim_sampler::{DdimConfig, DdimSampler, cfg_combine};
use super::eps_model::{DenoiserSource, GuideSource, HostEps};
use super::shape::DiffusionShape;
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
    /// Classifier guidance with weight w ≥ 0 (needs a noise-aware classifier, [`GuideSource`]).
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
    denoiser: HostEps,
    shape: DiffusionShape,
    norm: ObsNormaliser,
    sampler: DdimSampler,
    guide: Option<(ClassifierGuidance, ObsNormaliser)>,
    selector: Option<(HostClassifier, ObsNormaliser)>,
    cfg: DiffusionPolicyConfig,
    queue: ActionQueue,
    /// The last To raw observations, oldest first (empty after a reset).
    history: Vec<Vec<f64>>,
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
    /// denoiser's [`DiffusionShape`]: dimensions, observation horizon, schedule and action
    /// scaling; else [`Error::ShapeMismatch`]), `selector` by `n_samples > 1`; unused models are
    /// ignored. Every mismatch is a typed error naming the field.
    pub fn new(
        denoiser: &dyn DenoiserSource,
        guide: Option<&dyn GuideSource>,
        selector: Option<&Trained<LegibilityClassifier>>,
        cfg: DiffusionPolicyConfig,
    ) -> Result<Self> {
        let dc = denoiser.shape();
        let p_uncond = denoiser.p_uncond();
        let host = denoiser.host_eps()?;
        let sampler = DdimSampler::new(host.schedule(), cfg.sampler.clone())?;
        // The executed actions start at window entry To − 1.
        let offset = dc.obs_horizon.saturating_sub(1);
        let room = dc.horizon.saturating_sub(offset);
        if cfg.action_horizon == 0 || cfg.action_horizon > room {
            return Err(invalid_config(
                "diffusion_policy.action_horizon",
                format!(
                    "must be in 1..={room} (the window of {} from observation step To − 1 = \
                     {offset}), got {}",
                    dc.horizon, cfg.action_horizon
                ),
            ));
        }
        if cfg.n_samples == 0 {
            return Err(invalid_config("diffusion_policy.n_samples", "must be ≥ 1"));
        }
        let uses_uncond = !matches!(cfg.guidance, Guidance::ClassifierFree { .. });
        if uses_uncond && p_uncond == 0.0 {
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
                dc.check_agrees("noise_aware_classifier", &g.shape())?;
                Some((g.host_guide()?.with_weight(*weight), g.normaliser().clone()))
            }
            Guidance::ClassifierFree { scale } => {
                if !(scale.is_finite() && *scale >= 0.0) {
                    return Err(invalid_config(
                        "diffusion_policy.guidance.scale",
                        format!("must be finite ≥ 0, got {scale}"),
                    ));
                }
                if !(p_uncond > 0.0 && p_uncond < 1.0) {
                    return Err(invalid_config(
                        "denoiser.p_uncond",
                        format!(
                            "{p_uncond}: classifier-free guidance needs both the conditional and \
                             the unconditional model trained (0 < p_uncond < 1)"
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
                "legibility classifier action_dim",
                dc.action_dim,
                sc.action_dim,
            )?;
            // It scores the classifier's T_p actions from the first executed one (the whole
            // window when T_p is the denoiser's, as for the MLP denoiser).
            let fits = sc.horizon.min(room);
            dims(
                "legibility classifier window",
                fits * dc.action_dim,
                sc.horizon * sc.action_dim,
            )?;
            dims("legibility classifier n_goals", dc.n_goals, sc.n_goals)?;
            Some((s.model.host()?, s.normaliser.clone()))
        } else {
            None
        };
        Ok(Self {
            denoiser: host,
            shape: dc,
            norm: denoiser.normaliser().clone(),
            sampler,
            guide,
            selector,
            cfg,
            queue: ActionQueue::new("diffusion_policy"),
            history: Vec::new(),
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
        self.shape.n_goals
    }

    /// The observation horizon To the denoiser conditions on.
    pub fn obs_horizon(&self) -> usize {
        self.shape.obs_horizon
    }

    /// `n` guided samples (n × window, f32, in the demos' units: unscaled when the denoiser has
    /// an [`super::ActionScaling`]) for raw observation `obs` (as the whole history) and goal
    /// `goal`, without selection.
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        obs: &[f64],
        goal: usize,
        n: usize,
        rng: &mut R,
    ) -> Result<Vec<f32>> {
        let history = vec![obs; self.shape.obs_horizon];
        self.sample_history(&history, goal, n, rng)
    }

    /// As [`DiffusionPolicy::sample`] from an observation history (To raw observations,
    /// oldest first).
    pub fn sample_history<R: Rng + ?Sized>(
        &mut self,
        history: &[&[f64]],
        goal: usize,
        n: usize,
        rng: &mut R,
    ) -> Result<Vec<f32>> {
        let n_goals = self.n_goals();
        goal_check(goal, n_goals)?;
        if n == 0 {
            return Err(invalid_input("diffusion samples", "n must be ≥ 1"));
        }
        dims(
            "diffusion observation history",
            self.shape.obs_horizon,
            history.len(),
        )?;
        let Self {
            denoiser,
            norm,
            sampler,
            guide,
            cfg,
            obs_d,
            obs_g,
            eps_c,
            eps_u,
            ..
        } = self;
        normalise_history(norm, history, obs_d)?;
        if let Some((_, gn)) = guide {
            normalise_history(gn, history, obs_g)?;
        }
        let w = self.shape.window_dim();
        let sampler: &DdimSampler = sampler;
        let mut samples = sampler.sample(n, w, rng, |k, x, out| {
            match &cfg.guidance {
                Guidance::None => denoiser.eps_into(x, n, k, obs_d, n_goals, out)?,
                Guidance::ClassifierFree { scale } => {
                    // both predictions into the policy's own buffers (no allocation per step
                    // once they have grown), combined into `out`
                    denoiser.eps_into(x, n, k, obs_d, goal, eps_c)?;
                    denoiser.eps_into(x, n, k, obs_d, n_goals, eps_u)?;
                    out.clear();
                    out.resize(eps_u.len(), 0.0);
                    cfg_combine(eps_u, eps_c, *scale, out);
                }
                Guidance::Classifier { .. } => {
                    denoiser.eps_into(x, n, k, obs_d, n_goals, out)?;
                    let (g, _) = guide.as_mut().expect("checked in new");
                    g.apply(sampler.schedule(), obs_g, x, n, k, goal, out)?;
                }
            }
            Ok(())
        })?;
        if let Some(a) = &self.shape.action_scaling {
            a.unscale(&mut samples)?;
        }
        Ok(samples)
    }

    /// One planning step from observation `obs` (as the whole history): N samples, the best by
    /// the legibility classifier when N > 1.
    pub fn plan<R: Rng + ?Sized>(
        &mut self,
        obs: &[f64],
        goal: usize,
        rng: &mut R,
    ) -> Result<DiffusionPlan> {
        let history = vec![obs; self.shape.obs_horizon];
        self.plan_history(&history, goal, rng)
    }

    /// One planning step from an observation history (To raw observations, oldest first).
    pub fn plan_history<R: Rng + ?Sized>(
        &mut self,
        history: &[&[f64]],
        goal: usize,
        rng: &mut R,
    ) -> Result<DiffusionPlan> {
        let n = self.cfg.n_samples;
        let samples = self.sample_history(history, goal, n, rng)?;
        let w = self.shape.window_dim();
        let a = self.shape.action_dim;
        // The executed part of a window starts at entry To − 1.
        let start = (self.shape.obs_horizon - 1) * a;
        let (chosen, scores) = match &self.selector {
            Some((clf, cn)) => {
                let obs = history.last().expect("checked: To ≥ 1 observations");
                let mut o = Vec::new();
                cn.normalise_into(obs, &mut o)?;
                let cw = clf.config().horizon * a;
                let mut rows = Vec::with_capacity(n * (o.len() + cw));
                for i in 0..n {
                    rows.extend_from_slice(&o);
                    rows.extend_from_slice(&samples[i * w + start..i * w + start + cw]);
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
            &samples[chosen * w + start..(chosen + 1) * w],
            a,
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

/// The To observations normalised and concatenated, oldest first, into `out`.
fn normalise_history(norm: &ObsNormaliser, history: &[&[f64]], out: &mut Vec<f32>) -> Result<()> {
    out.clear();
    let mut row = Vec::new();
    for obs in history {
        norm.normalise_into(obs, &mut row)?;
        out.extend_from_slice(&row);
    }
    Ok(())
}

impl Policy for DiffusionPolicy {
    fn reset(&mut self) {
        self.queue.clear();
        self.history.clear();
    }

    /// Pushes `obs` into the history (To copies of it after a reset), then plans when the
    /// open-loop queue of T_a actions is empty.
    fn act(&mut self, obs: &[f64], goal: usize, rng: &mut dyn RngCore) -> Result<Vec<f64>> {
        let to = self.shape.obs_horizon;
        if self.history.is_empty() {
            self.history = vec![obs.to_vec(); to];
        } else {
            self.history.rotate_left(1);
            let last = self.history.last_mut().expect("To ≥ 1");
            last.clear();
            last.extend_from_slice(obs);
        }
        if self.queue.is_empty() {
            let history = std::mem::take(&mut self.history);
            let refs: Vec<&[f64]> = history.iter().map(Vec::as_slice).collect();
            let plan = self.plan_history(&refs, goal, rng);
            self.history = history;
            self.queue.refill(plan?.actions);
        }
        self.queue.pop()
    }
}
