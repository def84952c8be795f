//! What a [`super::DiffusionPolicy`] needs of its networks, whichever they are: the denoiser
//! trait [`DenoiserSource`] (implemented for a trained MLP [`Denoiser`] and a trained
//! [`UnetDenoiser`]) and the guide trait [`GuideSource`] (a trained MLP
//! [`NoiseAwareClassifier`] or a trained [`UnetNoiseAwareClassifier`]).
//!
//! Both traits are sealed: their host snapshots ([`HostEps`], [`HostGuide`]) are the crate's
//! own. A `&Trained<…>` coerces to `&dyn DenoiserSource` at a call, so
//! `DiffusionPolicy::new(&denoiser, Some(&guide), None, cfg)` reads the same for either network;
//! a named `Option<&Trained<…>>` needs `.map(|g| g as _)`.
//!
//! The policy calls the networks through the two enums below, one `match` per call (the only
//! dispatch), so the MLP path runs the same code, and gives the same bits, as before the U-Net.

use super::classifier_guidance::ClassifierGuidance;
use super::denoiser::{Denoiser, DenoiserWork, HostDenoiser};
use super::noise_aware_classifier::{GuidanceWork, HostNoiseAwareClassifier, NoiseAwareClassifier};
use super::noise_schedule::NoiseSchedule;
use super::shape::DiffusionShape;
use super::unet::classifier::{HostUnetClassifier, UnetGuidanceWork, UnetNoiseAwareClassifier};
use super::unet::denoiser::{HostUnet, UnetDenoiser, UnetWork};
use crate::error::Result;
use crate::training::Trained;
use crate::windows::ObsNormaliser;

mod sealed {
    /// Seals [`super::DenoiserSource`] and [`super::GuideSource`]: unnameable outside this
    /// module on purpose, so no other crate can implement them.
    #[allow(unnameable_types)]
    pub trait Sealed {}
}

impl sealed::Sealed for Trained<Denoiser> {}
impl sealed::Sealed for Trained<UnetDenoiser> {}
impl sealed::Sealed for Trained<NoiseAwareClassifier> {}
impl sealed::Sealed for Trained<UnetNoiseAwareClassifier> {}

/// A trained denoiser a [`super::DiffusionPolicy`] can sample with (module docs).
pub trait DenoiserSource: sealed::Sealed {
    /// What a guide must share with it.
    fn shape(&self) -> DiffusionShape;
    /// Its training's goal-drop probability (0: no unconditional model; 1: no conditional).
    fn p_uncond(&self) -> f64;
    /// Its training set's observation statistics.
    fn normaliser(&self) -> &ObsNormaliser;
    /// The f32 host snapshot the policy samples with.
    #[doc(hidden)]
    fn host_eps(&self) -> Result<HostEps>;
}

/// A trained noise-aware classifier that can guide a [`DenoiserSource`] (module docs).
pub trait GuideSource: sealed::Sealed {
    /// What it shares with the denoiser it guides.
    fn shape(&self) -> DiffusionShape;
    /// Its training set's observation statistics.
    fn normaliser(&self) -> &ObsNormaliser;
    /// The f32 host snapshot the guidance evaluates.
    #[doc(hidden)]
    fn host_guide(&self) -> Result<HostGuide>;
}

impl DenoiserSource for Trained<Denoiser> {
    fn shape(&self) -> DiffusionShape {
        self.model.config().shape()
    }
    fn p_uncond(&self) -> f64 {
        self.model.config().p_uncond
    }
    fn normaliser(&self) -> &ObsNormaliser {
        &self.normaliser
    }
    fn host_eps(&self) -> Result<HostEps> {
        Ok(HostEps(Eps::Mlp(
            self.model.host()?,
            DenoiserWork::default(),
        )))
    }
}

impl DenoiserSource for Trained<UnetDenoiser> {
    fn shape(&self) -> DiffusionShape {
        self.model.config().shape()
    }
    fn p_uncond(&self) -> f64 {
        self.model.config().p_uncond
    }
    fn normaliser(&self) -> &ObsNormaliser {
        &self.normaliser
    }
    fn host_eps(&self) -> Result<HostEps> {
        Ok(HostEps(Eps::Unet(Box::new((
            self.model.host()?,
            UnetWork::default(),
        )))))
    }
}

impl GuideSource for Trained<NoiseAwareClassifier> {
    fn shape(&self) -> DiffusionShape {
        self.model.config().shape()
    }
    fn normaliser(&self) -> &ObsNormaliser {
        &self.normaliser
    }
    fn host_guide(&self) -> Result<HostGuide> {
        Ok(HostGuide(Guide::Mlp(
            self.model.host()?,
            GuidanceWork::default(),
        )))
    }
}

impl GuideSource for Trained<UnetNoiseAwareClassifier> {
    fn shape(&self) -> DiffusionShape {
        self.model.config().shape()
    }
    fn normaliser(&self) -> &ObsNormaliser {
        &self.normaliser
    }
    fn host_guide(&self) -> Result<HostGuide> {
        Ok(HostGuide(Guide::Unet(Box::new((
            self.model.host()?,
            UnetGuidanceWork::default(),
        )))))
    }
}

/// The denoiser's host snapshot and its buffers (opaque outside the crate).
#[derive(Clone, Debug)]
pub struct HostEps(Eps);

// One per policy, built once: the size difference does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Eps {
    Mlp(HostDenoiser, DenoiserWork),
    Unet(Box<(HostUnet, UnetWork)>),
}

impl HostEps {
    /// ε̂ for `rows` windows `x` at step `k`, all with the normalised observation history `obs`
    /// (To × obs_dim; To = 1 for the MLP) and goal token `goal`, into `out`.
    pub(crate) fn eps_into(
        &mut self,
        x: &[f32],
        rows: usize,
        k: usize,
        obs: &[f32],
        goal: usize,
        out: &mut Vec<f32>,
    ) -> Result<()> {
        match &mut self.0 {
            Eps::Mlp(d, w) => {
                crate::training::dim_check("denoiser observation", d.cfg.obs_dim, obs.len())?;
                d.eps_into(x, rows, k, obs, goal, w, out);
                Ok(())
            }
            Eps::Unet(b) => {
                let (d, w) = &mut **b;
                d.eps_into(x, rows, k, obs, goal, w, out)
            }
        }
    }

    /// The schedule it was trained for.
    pub(crate) fn schedule(&self) -> &NoiseSchedule {
        match &self.0 {
            Eps::Mlp(d, _) => &d.schedule,
            Eps::Unet(b) => &b.0.schedule,
        }
    }
}

/// The guide's host snapshot and its buffers (opaque outside the crate).
#[derive(Clone, Debug)]
pub struct HostGuide(Guide);

#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Guide {
    Mlp(HostNoiseAwareClassifier, GuidanceWork),
    Unet(Box<(HostUnetClassifier, UnetGuidanceWork)>),
}

impl HostGuide {
    /// `log P(goal | obs, x_r, k)` per row and its gradient with respect to `x` into `grad`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn log_prob_and_grad(
        &mut self,
        obs: &[f32],
        x: &[f32],
        rows: usize,
        k: usize,
        goal: usize,
        grad: &mut Vec<f32>,
    ) -> Result<Vec<f32>> {
        match &mut self.0 {
            Guide::Mlp(c, w) => c.log_prob_and_grad(obs, x, rows, k, goal, w, grad),
            Guide::Unet(b) => {
                let (c, w) = &mut **b;
                c.log_prob_and_grad(obs, x, rows, k, goal, w, grad)
            }
        }
    }

    /// Wrapped with its weight, for the policy.
    pub(crate) fn with_weight(self, weight: f64) -> ClassifierGuidance {
        ClassifierGuidance::new(self, weight)
    }
}
