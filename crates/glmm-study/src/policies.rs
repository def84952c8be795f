//! The algorithms compared (§5.2) as rollout policies: VAE and G-VAE sample one proposal from the
//! prior and execute its first T_a actions; GLMM ranks N proposals of the (unconditioned) VAE with
//! the legibility classifier; the variants pick the n-th best or filter out proposals the VAE finds
//! unlikely first (§7). Each episode reseeds the policy's own ChaCha8 stream.

use glmm_models::{
    GlmmConfig, GlmmPolicy, LegibilityClassifier, OodFilter, Policy, Trained, Vae, VaePolicy,
    VaePolicyConfig,
};
use std::cmp::Ordering;
use std::fmt;
use std::str::FromStr;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::MAX_WEIGHT;
use crate::error::{Error, Result};
use crate::training::TrainedModels;

/// A policy that can run an episode of the two-block task.
pub trait RolloutPolicy {
    /// Start an episode commanding goal `commanded`, reseeding the policy's sampling.
    fn begin(&mut self, commanded: usize, seed: u64) -> Result<()>;
    /// The next action (4-D) for the flat observation.
    fn act(&mut self, obs: &[f64]) -> Result<Vec<f64>>;
}

/// Any [`Policy`] with its commanded goal and its own ChaCha8 stream, reseeded per episode: the
/// one rollout wrapper of the study (VAE, G-VAE, GLMM and its variants).
#[derive(Debug)]
pub struct Seeded<P> {
    policy: P,
    goal: usize,
    rng: ChaCha8Rng,
}

impl<P: Policy> Seeded<P> {
    /// Wraps `policy` (goal 0 and seed 0 until [`RolloutPolicy::begin`]).
    pub fn new(policy: P) -> Self {
        Self {
            policy,
            goal: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

/// The VAE / G-VAE policy of a trained (G-)VAE.
pub fn vae_rollout(vae: &Trained<Vae>, action_horizon: usize) -> Result<Seeded<VaePolicy>> {
    Ok(Seeded::new(VaePolicy::new(
        vae,
        VaePolicyConfig { action_horizon },
    )?))
}

/// The GLMM policy (or a variant) of the trained VAE and classifier.
pub fn glmm_rollout(
    vae: &Trained<Vae>,
    classifier: &Trained<LegibilityClassifier>,
    cfg: GlmmConfig,
) -> Result<Seeded<GlmmPolicy>> {
    Ok(Seeded::new(GlmmPolicy::new(vae, classifier, cfg)?))
}

impl<P: Policy> RolloutPolicy for Seeded<P> {
    fn begin(&mut self, commanded: usize, seed: u64) -> Result<()> {
        self.policy.reset();
        self.goal = commanded;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        Ok(())
    }

    fn act(&mut self, obs: &[f64]) -> Result<Vec<f64>> {
        Ok(self.policy.act(obs, self.goal, &mut self.rng)?)
    }
}

/// A quantile in [0, 1): the fraction of proposals an OOD filter drops. Totally ordered (so an
/// [`Algorithm`] can key a map); displayed as the `f64` it holds.
#[derive(Clone, Copy, Debug)]
pub struct Quantile(f64);

impl Quantile {
    /// `q` in [0, 1) (−0 becomes 0).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming `ood_drop_fraction` for a non-finite `q` or one outside
    /// [0, 1).
    pub fn new(q: f64) -> Result<Self> {
        if !(q.is_finite() && (0.0..1.0).contains(&q)) {
            return Err(Error::InvalidConfig {
                field: "ood_drop_fraction".into(),
                reason: format!("{q} not in [0, 1)"),
            });
        }
        Ok(Self(if q == 0.0 { 0.0 } else { q }))
    }

    /// The fraction.
    pub fn value(self) -> f64 {
        self.0
    }
}

/// The total order, equality, hash and display of a newtype over an `f64` that is never NaN and
/// never −0 (its constructor's job): one implementation for [`Quantile`] and [`GuidanceWeight`].
macro_rules! totally_ordered_f64 {
    ($t:ident) => {
        impl PartialEq for $t {
            fn eq(&self, other: &Self) -> bool {
                self.cmp(other) == Ordering::Equal
            }
        }

        impl Eq for $t {}

        impl PartialOrd for $t {
            fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
                Some(self.cmp(other))
            }
        }

        impl Ord for $t {
            fn cmp(&self, other: &Self) -> Ordering {
                self.0.total_cmp(&other.0)
            }
        }

        impl std::hash::Hash for $t {
            fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
                // Equal under `total_cmp` means equal bits.
                self.0.to_bits().hash(state);
            }
        }

        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                fmt::Display::fmt(&self.0, f)
            }
        }
    };
}

totally_ordered_f64!(Quantile);
totally_ordered_f64!(GuidanceWeight);

/// A guidance weight w or scale γ in [0, [`MAX_WEIGHT`]] (−0 becomes 0). Totally ordered, like
/// [`Quantile`].
#[derive(Clone, Copy, Debug)]
pub struct GuidanceWeight(f64);

impl GuidanceWeight {
    /// `w` in [0, [`MAX_WEIGHT`]].
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming `field` for a non-finite `w` or one out of range.
    pub fn new(w: f64, field: &str) -> Result<Self> {
        if !(w.is_finite() && (0.0..=MAX_WEIGHT).contains(&w)) {
            return Err(Error::InvalidConfig {
                field: field.into(),
                reason: format!("{w} not in [0, {MAX_WEIGHT}]"),
            });
        }
        Ok(Self(if w == 0.0 { 0.0 } else { w }))
    }

    /// The weight.
    pub fn value(self) -> f64 {
        self.0
    }
}

/// The diffusion actor's algorithms ([`crate::diffusion_actor`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DiffusionVariant {
    /// Unconditional samples ("no goal" token), one per step: the VAE's counterpart.
    Unguided,
    /// Classifier guidance with weight w on the unconditional model.
    Classifier(GuidanceWeight),
    /// Classifier-free guidance with scale γ (0 = unconditional, 1 = goal-conditioned).
    ClassifierFree(GuidanceWeight),
    /// The best of N unconditional samples by the legibility classifier: GLMM's selection.
    BestOfN(usize),
}

/// GLMM and its §7 variants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum GlmmVariant {
    /// The paper's GLMM: the best proposal, no filter.
    Paper,
    /// The n-th best proposal (1-based: 2 = the second best), against outliers.
    NthBest(usize),
    /// The paper's GLMM with this many proposals per step instead of the study's `n_proposals`
    /// (issue 14, question 4: the models are trained once, and only the test rollouts differ).
    Proposals(usize),
    /// The best proposal after dropping this fraction of the proposals whose latent the prior
    /// finds least likely.
    OodLatent(Quantile),
    /// The best proposal after dropping this fraction of the proposals whose re-encoding the
    /// prior finds least likely.
    OodReencoded(Quantile),
}

/// An algorithm of the study. The derived order is the display order of the tables (VAE, G-VAE,
/// GLMM, n-th best, GLMM at other proposal counts by N, OOD latent, OOD re-encoded, then the
/// diffusion actor: unguided, CG by w, CFG by γ, best-of-N), so a [`crate::Runs`] map iterates in it. It
/// serialises as its [`Algorithm::name`] (and parses back from it), so the JSON outputs are keyed
/// by the display names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Algorithm {
    /// The unconditioned VAE.
    Vae,
    /// The goal-conditioned VAE.
    GVae,
    /// GLMM (the unconditioned VAE's proposals ranked by the legibility classifier) or a variant.
    Glmm(GlmmVariant),
    /// The diffusion actor (beyond the paper; [`crate::diffusion_actor`]).
    Diffusion(DiffusionVariant),
}

impl Algorithm {
    /// The paper's GLMM.
    pub const GLMM: Algorithm = Algorithm::Glmm(GlmmVariant::Paper);

    /// Rank of the cost of its test rollouts (0 = costliest: the re-encoding OOD filter, which
    /// decodes and re-encodes every proposal; 1 = the latent OOD filter; 2 = GLMM and its n-th
    /// best (and GLMM with more than 64 proposals: 1; the diffusion actor: 2, best-of-N: 0);
    /// 4 = the VAEs, one sample a step; measured in `timings.json`), for scheduling the
    /// costliest jobs first. Never changes a result.
    pub fn cost_rank(&self) -> usize {
        match self {
            Algorithm::Glmm(GlmmVariant::OodReencoded(_)) => 0,
            Algorithm::Glmm(GlmmVariant::OodLatent(_)) => 1,
            Algorithm::Glmm(GlmmVariant::Proposals(n)) if *n > 64 => 1,
            Algorithm::Glmm(_) => 2,
            Algorithm::Diffusion(DiffusionVariant::BestOfN(_)) => 0,
            Algorithm::Diffusion(_) => 2,
            Algorithm::Vae | Algorithm::GVae => 4,
        }
    }

    /// Display name: "VAE", "G-VAE", "GLMM", "GLMM n-th best (n=2)", "GLMM (N=8)",
    /// "GLMM OOD latent (q=0.5)", "GLMM OOD re-encoded (q=0.5)".
    pub fn name(&self) -> String {
        match self {
            Algorithm::Vae => "VAE".into(),
            Algorithm::GVae => "G-VAE".into(),
            Algorithm::Glmm(GlmmVariant::Paper) => "GLMM".into(),
            Algorithm::Glmm(GlmmVariant::NthBest(n)) => format!("GLMM n-th best (n={n})"),
            Algorithm::Glmm(GlmmVariant::Proposals(n)) => format!("GLMM (N={n})"),
            Algorithm::Glmm(GlmmVariant::OodLatent(q)) => format!("GLMM OOD latent (q={q})"),
            Algorithm::Glmm(GlmmVariant::OodReencoded(q)) => {
                format!("GLMM OOD re-encoded (q={q})")
            }
            Algorithm::Diffusion(DiffusionVariant::Unguided) => "Diffusion".into(),
            Algorithm::Diffusion(DiffusionVariant::Classifier(w)) => {
                format!("Diffusion CG (w={w})")
            }
            Algorithm::Diffusion(DiffusionVariant::ClassifierFree(g)) => {
                format!("Diffusion CFG (scale={g})")
            }
            Algorithm::Diffusion(DiffusionVariant::BestOfN(n)) => {
                format!("Diffusion best-of-N (N={n})")
            }
        }
    }

    /// GLMM or one of its variants.
    pub fn is_glmm(&self) -> bool {
        matches!(self, Algorithm::Glmm(_))
    }

    /// One of the diffusion actor's algorithms.
    pub fn is_diffusion(&self) -> bool {
        matches!(self, Algorithm::Diffusion(_))
    }

    /// The study's algorithm list: the paper's three, then the n-th-best variant (`nth_best` ≥
    /// 2), the two OOD-filter variants (`ood_drop_fraction` > 0), and GLMM at each of
    /// `other_proposal_counts`, in that order. The order fixes each algorithm's policy stream
    /// (its index), so adding proposal counts leaves the other algorithms' rollouts unchanged;
    /// the tables show them in the display order ([`Algorithm`]).
    ///
    /// # Errors
    /// `ood_drop_fraction` outside [0, 1) ([`Quantile::new`]).
    pub fn study_list(
        nth_best: usize,
        ood_drop_fraction: f64,
        other_proposal_counts: &[usize],
    ) -> Result<Vec<Algorithm>> {
        let q = Quantile::new(ood_drop_fraction)?;
        let mut v = vec![Algorithm::Vae, Algorithm::GVae, Algorithm::GLMM];
        if nth_best >= 2 {
            v.push(Algorithm::Glmm(GlmmVariant::NthBest(nth_best)));
        }
        if q.value() > 0.0 {
            v.push(Algorithm::Glmm(GlmmVariant::OodLatent(q)));
            v.push(Algorithm::Glmm(GlmmVariant::OodReencoded(q)));
        }
        v.extend(
            other_proposal_counts
                .iter()
                .map(|&n| Algorithm::Glmm(GlmmVariant::Proposals(n))),
        );
        Ok(v)
    }

    /// The GLMM options of a GLMM algorithm: `base` (its proposal count, action horizon and
    /// precision) with this variant's pick rank and filter; `None` for the VAEs.
    pub fn glmm_config(&self, base: &GlmmConfig) -> Option<GlmmConfig> {
        let Algorithm::Glmm(variant) = self else {
            return None;
        };
        let mut n_proposals = base.n_proposals;
        let (pick_rank, ood_filter) = match *variant {
            GlmmVariant::Paper => (0, OodFilter::None),
            GlmmVariant::Proposals(n) => {
                n_proposals = n;
                (0, OodFilter::None)
            }
            GlmmVariant::NthBest(n) => (n.saturating_sub(1), OodFilter::None),
            GlmmVariant::OodLatent(q) => (
                0,
                OodFilter::LatentDensityQuantile {
                    quantile: q.value(),
                },
            ),
            GlmmVariant::OodReencoded(q) => (
                0,
                OodFilter::ReencodedDensityQuantile {
                    quantile: q.value(),
                },
            ),
        };
        Some(GlmmConfig {
            n_proposals,
            pick_rank,
            ood_filter,
            ..base.clone()
        })
    }
}

impl fmt::Display for Algorithm {
    /// The [`Algorithm::name`], padded as the format asks (`{:<30}`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(&self.name())
    }
}

impl From<Algorithm> for String {
    fn from(a: Algorithm) -> String {
        a.name()
    }
}

impl FromStr for Algorithm {
    type Err = Error;

    /// The algorithm of a display name ([`Algorithm::name`] inverted).
    fn from_str(s: &str) -> Result<Self> {
        let unknown = || Error::UnknownAlgorithm {
            found: s.to_string(),
        };
        let arg = |prefix: &str, key: &str| -> Option<String> {
            s.strip_prefix(prefix)?
                .strip_prefix(key)?
                .strip_suffix(')')
                .map(str::to_string)
        };
        let quantile = |q: String| -> Result<Quantile> {
            Quantile::new(q.parse::<f64>().map_err(|_| unknown())?).map_err(|_| unknown())
        };
        let weight = |w: String| -> Result<GuidanceWeight> {
            GuidanceWeight::new(w.parse::<f64>().map_err(|_| unknown())?, "").map_err(|_| unknown())
        };
        Ok(match s {
            "VAE" => Algorithm::Vae,
            "G-VAE" => Algorithm::GVae,
            "GLMM" => Algorithm::GLMM,
            "Diffusion" => Algorithm::Diffusion(DiffusionVariant::Unguided),
            _ => {
                if let Some(n) = arg("GLMM n-th best (", "n=") {
                    Algorithm::Glmm(GlmmVariant::NthBest(n.parse().map_err(|_| unknown())?))
                } else if let Some(n) = arg("GLMM (", "N=") {
                    Algorithm::Glmm(GlmmVariant::Proposals(n.parse().map_err(|_| unknown())?))
                } else if let Some(q) = arg("GLMM OOD latent (", "q=") {
                    Algorithm::Glmm(GlmmVariant::OodLatent(quantile(q)?))
                } else if let Some(q) = arg("GLMM OOD re-encoded (", "q=") {
                    Algorithm::Glmm(GlmmVariant::OodReencoded(quantile(q)?))
                } else if let Some(w) = arg("Diffusion CG (", "w=") {
                    Algorithm::Diffusion(DiffusionVariant::Classifier(weight(w)?))
                } else if let Some(g) = arg("Diffusion CFG (", "scale=") {
                    Algorithm::Diffusion(DiffusionVariant::ClassifierFree(weight(g)?))
                } else if let Some(n) = arg("Diffusion best-of-N (", "N=") {
                    Algorithm::Diffusion(DiffusionVariant::BestOfN(
                        n.parse().map_err(|_| unknown())?,
                    ))
                } else {
                    return Err(unknown());
                }
            }
        })
    }
}

impl TryFrom<String> for Algorithm {
    type Error = Error;

    fn try_from(s: String) -> Result<Self> {
        s.parse()
    }
}

/// A family of the study's algorithms, trained together: the paper's ([`PaperAlgorithms`]: VAE,
/// G-VAE, GLMM and its variants) and the diffusion actor's
/// ([`DiffusionAlgorithms`](crate::diffusion_actor::DiffusionAlgorithms)). Each family's module
/// trains its networks (the paper's in [`crate::training`], the diffusion actor's in
/// [`crate::diffusion_actor`]) and wraps them in its `AlgorithmFamily`; the rollout phase only
/// asks the families, in the study's order, for their algorithms and their policies.
pub trait AlgorithmFamily: Sync {
    /// Its algorithms, in the study list's order (an algorithm's index in the whole list is its
    /// policy stream, so a family added after the others changes none of their rollouts).
    fn algorithms(&self) -> &[Algorithm];

    /// The rollout policy of `alg`, one of [`AlgorithmFamily::algorithms`].
    ///
    /// # Errors
    /// [`Error::UnknownAlgorithm`] for an algorithm of another family; the policy's own errors.
    fn policy(&self, alg: Algorithm) -> Result<Box<dyn RolloutPolicy>>;
}

/// The paper's algorithms on the trained VAE, G-VAE and legibility classifier: VAE, G-VAE, GLMM
/// and its variants ([`Algorithm::study_list`]).
#[derive(Debug)]
pub struct PaperAlgorithms<'a> {
    models: &'a TrainedModels,
    glmm: GlmmConfig,
    list: Vec<Algorithm>,
}

impl<'a> PaperAlgorithms<'a> {
    /// The family of `list` ([`Algorithm::study_list`]) on `models`; `glmm` gives GLMM's proposal
    /// count and the action horizon (also the VAEs').
    pub fn new(models: &'a TrainedModels, glmm: GlmmConfig, list: Vec<Algorithm>) -> Self {
        Self { models, glmm, list }
    }
}

impl AlgorithmFamily for PaperAlgorithms<'_> {
    fn algorithms(&self) -> &[Algorithm] {
        &self.list
    }

    fn policy(&self, alg: Algorithm) -> Result<Box<dyn RolloutPolicy>> {
        let m = self.models;
        Ok(match (alg, alg.glmm_config(&self.glmm)) {
            (Algorithm::Glmm(_), Some(cfg)) => Box::new(glmm_rollout(&m.vae, &m.classifier, cfg)?),
            (Algorithm::Vae, _) => Box::new(vae_rollout(&m.vae, self.glmm.action_horizon)?),
            (Algorithm::GVae, _) => Box::new(vae_rollout(&m.gvae, self.glmm.action_horizon)?),
            _ => {
                return Err(Error::UnknownAlgorithm { found: alg.name() });
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_display_strings_and_parse_back() {
        let list = Algorithm::study_list(2, 0.5, &[]).unwrap();
        let names: Vec<String> = list.iter().map(Algorithm::name).collect();
        assert_eq!(
            names,
            [
                "VAE",
                "G-VAE",
                "GLMM",
                "GLMM n-th best (n=2)",
                "GLMM OOD latent (q=0.5)",
                "GLMM OOD re-encoded (q=0.5)"
            ]
        );
        // Without other proposal counts, the derived order is the list's order.
        let mut sorted = list.clone();
        sorted.sort();
        assert_eq!(sorted, list);
        // Other proposal counts come last in the list (the earlier ones keep their index and so
        // their policy stream) and sort by N between the n-th best and the OOD filters.
        let with_n = Algorithm::study_list(2, 0.5, &[256, 8]).unwrap();
        assert_eq!(with_n[..6], list[..]);
        assert_eq!(with_n[6].name(), "GLMM (N=256)");
        assert_eq!(with_n[7].name(), "GLMM (N=8)");
        let mut by_order = with_n.clone();
        by_order.sort();
        let sorted: Vec<String> = by_order.iter().map(Algorithm::name).collect();
        assert_eq!(
            sorted[3..6],
            ["GLMM n-th best (n=2)", "GLMM (N=8)", "GLMM (N=256)"]
        );
        let list = with_n;
        for a in &list {
            assert_eq!(a.name().parse::<Algorithm>().unwrap(), *a);
            let json = serde_json::to_string(a).unwrap();
            assert_eq!(json, format!("\"{}\"", a.name()));
            assert_eq!(serde_json::from_str::<Algorithm>(&json).unwrap(), *a);
        }
        assert_eq!(format!("{:<6}|", Algorithm::Vae), "VAE   |");
        let q = Algorithm::study_list(0, 0.25, &[]).unwrap();
        assert_eq!(q.len(), 5);
        assert_eq!(q[3].name(), "GLMM OOD latent (q=0.25)");
        assert_eq!(Algorithm::study_list(1, 0.0, &[]).unwrap().len(), 3);
        assert!(Algorithm::study_list(2, 1.0, &[]).is_err());
        for bad in [
            "vae",
            "GLMM n-th best (n=x)",
            "GLMM OOD latent (q=2)",
            "GLMM (N=)",
            "GLMM (n=8)",
            "GLMM ",
        ] {
            assert!(bad.parse::<Algorithm>().is_err(), "{bad}");
        }
    }

    #[test]
    fn glmm_configs_of_the_variants() {
        let base = GlmmConfig {
            n_proposals: 8,
            action_horizon: 2,
            ..GlmmConfig::default()
        };
        assert_eq!(Algorithm::Vae.glmm_config(&base), None);
        assert_eq!(Algorithm::GLMM.glmm_config(&base), Some(base.clone()));
        let nth = Algorithm::Glmm(GlmmVariant::NthBest(3))
            .glmm_config(&base)
            .unwrap();
        assert_eq!(
            (nth.pick_rank, nth.n_proposals, nth.action_horizon),
            (2, 8, 2)
        );
        let q = Quantile::new(0.25).unwrap();
        assert_eq!(
            Algorithm::Glmm(GlmmVariant::OodReencoded(q))
                .glmm_config(&base)
                .unwrap()
                .ood_filter,
            OodFilter::ReencodedDensityQuantile { quantile: 0.25 }
        );
        let more = Algorithm::Glmm(GlmmVariant::Proposals(256))
            .glmm_config(&base)
            .unwrap();
        assert_eq!(
            (more.pick_rank, more.n_proposals, more.action_horizon),
            (0, 256, 2)
        );
        assert_eq!(more.ood_filter, OodFilter::None);
    }
}
