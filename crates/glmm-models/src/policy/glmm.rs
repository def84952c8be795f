//! The GLMM policy (§4.1): N VAE proposals per planning step, ranked by the legibility
//! classifier.

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::action_queue::{ActionQueue, first_actions};
use super::ood_filter::{OodFilter, filter};
use super::{Policy, Scratch, goal_check};
use crate::bf16::{Bf16Backend, Bf16Mlp};
use crate::error::{Result, invalid_config, invalid_input};
use crate::host::{decode_batch, reencoded_density, shared_first_row, split_first_layer};
use crate::legibility_classifier::{HostClassifier, LegibilityClassifier, log_softmax_rows};
use crate::training::Trained;
use crate::vae::{HostVae, Vae};
use crate::windows::ObsNormaliser;

/// Arithmetic of the GLMM policy's decoder and classifier evaluations.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum InferencePrecision {
    /// f32 weights and activations, single-threaded f32 gemm (the default; the trained model as is).
    #[default]
    F32,
    /// bf16 weights (rounded and packed once when the policy is built) and bf16-rounded layer
    /// inputs, f32 accumulation, f32 bias / ReLU / log-softmax, the decoder's tanh via
    /// a libm-free `fast_tanh` (within 2e-7 of tanh; the crate docs' "Precision"): Intel
    /// AMX where usable, otherwise f32 gemm on the bf16-rounded operands (same math, f32 speed;
    /// [`GlmmPolicy::bf16_backend`] says which). Applies to every layer of the decoder and the
    /// classifier except the shared (observation / condition) part of their first layers, which is
    /// computed once per plan in f32. The prior, the sampling and the re-encoding OOD filter stay
    /// f32. Scores move by up to ~1e-2 nats (8.2e-3 measured, see the crate README).
    Bf16,
}

/// GLMM policy configuration (defaults: the paper, N = 64, T_a = 1, best proposal, no filter).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct GlmmConfig {
    /// Proposals per planning step N.
    pub n_proposals: usize,
    /// Actions executed per plan T_a (≤ T_p).
    pub action_horizon: usize,
    /// 0 = the best proposal, 1 = the second best, … (the paper's §7 "n-th highest"). If fewer
    /// proposals survive the filter, the worst surviving one is used.
    pub pick_rank: usize,
    /// OOD filter.
    pub ood_filter: OodFilter,
    /// Arithmetic of the decoder and classifier (F32 default; Bf16 opt-in, faster on AMX CPUs).
    #[serde(default)]
    pub precision: InferencePrecision,
}

impl Default for GlmmConfig {
    fn default() -> Self {
        Self {
            n_proposals: 64,
            action_horizon: 1,
            pick_rank: 0,
            ood_filter: OodFilter::None,
            precision: InferencePrecision::F32,
        }
    }
}

impl GlmmConfig {
    /// Checks every field (`horizon` = the VAE's T_p).
    pub fn validate(&self, horizon: usize) -> Result<()> {
        if self.n_proposals == 0 {
            return Err(invalid_config("glmm.n_proposals", "must be ≥ 1"));
        }
        if self.action_horizon == 0 || self.action_horizon > horizon {
            return Err(invalid_config(
                "glmm.action_horizon",
                format!("must be in 1..={horizon}, got {}", self.action_horizon),
            ));
        }
        if self.pick_rank >= self.n_proposals {
            return Err(invalid_config(
                "glmm.pick_rank",
                format!(
                    "{} must be < n_proposals {}",
                    self.pick_rank, self.n_proposals
                ),
            ));
        }
        self.ood_filter.validate()
    }
}

/// One GLMM planning step.
#[derive(Clone, Debug, PartialEq)]
pub struct GlmmPlan {
    /// The first T_a actions of the chosen proposal (each action_dim long).
    pub actions: Vec<Vec<f64>>,
    /// Index of the chosen proposal.
    pub chosen: usize,
    /// Rank actually used (may be below `pick_rank` if the filter left fewer proposals).
    pub rank_used: usize,
    /// log P(g* | s, τ_i) of every proposal.
    pub scores: Vec<f32>,
    /// Whether each proposal survived the OOD filter.
    pub kept: Vec<bool>,
    /// The OOD score of each proposal (log-density used by the filter; empty without filter).
    pub ood_scores: Vec<f64>,
    /// All proposals, N × (T_p · action_dim) row-major, in [−1, 1].
    pub proposals: Vec<f32>,
}

/// The bf16 copies of the GLMM decoder (first layer: the latent columns) and classifier (first
/// layer: the window columns).
#[derive(Clone, Debug)]
struct Bf16Nets {
    decoder: Bf16Mlp,
    classifier: Bf16Mlp,
}

/// The GLMM policy (VAE proposals ranked by the legibility classifier).
#[derive(Clone, Debug)]
pub struct GlmmPolicy {
    vae: HostVae,
    vae_norm: ObsNormaliser,
    clf: HostClassifier,
    clf_norm: ObsNormaliser,
    cfg: GlmmConfig,
    bf16: Option<Bf16Nets>,
    queue: ActionQueue,
    s: Scratch,
}

impl GlmmPolicy {
    /// Builds the policy from a trained VAE (plain or G-VAE; a G-VAE also receives the commanded
    /// goal) and a trained classifier. Their observation layouts, windows and action widths must
    /// agree.
    pub fn new(
        vae: &Trained<Vae>,
        classifier: &Trained<LegibilityClassifier>,
        cfg: GlmmConfig,
    ) -> Result<Self> {
        let vc = vae.model.config();
        let cc = classifier.model.config();
        cfg.validate(vc.horizon)?;
        vae.normaliser
            .layout
            .ensure_same(&classifier.normaliser.layout)?;
        if vc.horizon != cc.horizon || vc.action_dim != cc.action_dim || vc.obs_dim != cc.obs_dim {
            return Err(invalid_input(
                "glmm models",
                format!(
                    "VAE (obs {}, T_p {}, action {}) and classifier (obs {}, T_p {}, action {}) disagree",
                    vc.obs_dim, vc.horizon, vc.action_dim, cc.obs_dim, cc.horizon, cc.action_dim
                ),
            ));
        }
        if vc.goal_dim != 0 && vc.goal_dim != cc.n_goals {
            return Err(invalid_input(
                "glmm models",
                format!(
                    "G-VAE goal_dim {} ≠ classifier n_goals {}",
                    vc.goal_dim, cc.n_goals
                ),
            ));
        }
        let host_vae = vae.model.host()?;
        let host_clf = classifier.model.host()?;
        let bf16 = match cfg.precision {
            InferencePrecision::F32 => None,
            InferencePrecision::Bf16 => {
                let od = classifier.normaliser.dim();
                Some(Bf16Nets {
                    decoder: Bf16Mlp::with_first_cols(&host_vae.decoder, 0..vc.latent_dim),
                    classifier: Bf16Mlp::with_first_cols(
                        &host_clf.mlp,
                        od..od + cc.horizon * cc.action_dim,
                    ),
                })
            }
        };
        Ok(Self {
            vae: host_vae,
            vae_norm: vae.normaliser.clone(),
            clf: host_clf,
            clf_norm: classifier.normaliser.clone(),
            cfg,
            bf16,
            queue: ActionQueue::new("glmm"),
            s: Scratch::default(),
        })
    }

    /// The bf16 backend the decoder and classifier run on (`None` with
    /// [`InferencePrecision::F32`]).
    pub fn bf16_backend(&self) -> Option<Bf16Backend> {
        self.bf16.as_ref().map(|b| b.decoder.backend())
    }

    /// The configuration.
    pub fn config(&self) -> &GlmmConfig {
        &self.cfg
    }

    /// Number of goals the classifier distinguishes.
    pub fn n_goals(&self) -> usize {
        self.clf.cfg.n_goals
    }

    /// One planning step for raw observation `obs` and commanded goal `goal`.
    pub fn plan<R: Rng + ?Sized>(
        &mut self,
        obs: &[f64],
        goal: usize,
        rng: &mut R,
    ) -> Result<GlmmPlan> {
        let n_goals = self.clf.cfg.n_goals;
        goal_check(goal, n_goals)?;
        let vc = self.vae.cfg.clone();
        let n = self.cfg.n_proposals;
        let (l, w) = (vc.latent_dim, vc.window_dim());
        let s = &mut self.s;
        self.vae_norm.normalise_into(obs, &mut s.obs_v)?;
        self.clf_norm.normalise_into(obs, &mut s.obs_c)?;
        s.cond.clear();
        s.cond.extend_from_slice(&s.obs_v);
        if vc.goal_dim > 0 {
            s.cond
                .extend((0..vc.goal_dim).map(|g| if g == goal { 1.0 } else { 0.0 }));
        }
        let mix = self.vae.prior_mixture(&s.cond)?;
        s.z.clear();
        let mut ood_scores = Vec::new();
        let latent_ood = matches!(
            self.cfg.ood_filter,
            OodFilter::LatentDensityQuantile { .. } | OodFilter::LatentDensityMin { .. }
        );
        for _ in 0..n {
            let (_, z) = mix.sample(rng);
            if latent_ood {
                ood_scores.push(mix.log_density(&z));
            }
            s.z.extend(z.iter().map(|&v| v as f32));
        }
        let mut windows = std::mem::take(&mut s.windows);
        // Classifier: shared observation part once, window part per proposal.
        let od = s.obs_c.len();
        if let Some(nets) = &self.bf16 {
            let wk = &mut s.work;
            let c = s.cond.len();
            shared_first_row(&self.vae.decoder, &mut wk.pre_row, &s.cond, l..l + c);
            nets.decoder
                .forward_into(&s.z, n, Some(&wk.pre_row), &mut wk.bf16, &mut windows);
            crate::bf16::tanh_in_place(&mut windows);
            shared_first_row(&self.clf.mlp, &mut wk.pre_row, &s.obs_c, 0..od);
            nets.classifier.forward_into(
                &windows,
                n,
                Some(&wk.pre_row),
                &mut wk.bf16,
                &mut s.logits,
            );
        } else {
            decode_batch(&self.vae, &s.cond, &s.z, n, &mut s.work, &mut windows);
            let wk = &mut s.work;
            split_first_layer(
                &self.clf.mlp,
                &mut wk.pre,
                &mut wk.pre_row,
                n,
                &windows,
                od..od + w,
                &s.obs_c,
                0..od,
            );
            self.clf
                .mlp
                .forward_into(&[], n, Some(&wk.pre), &mut wk.mlp, &mut s.logits);
        }
        log_softmax_rows(&mut s.logits, n_goals);
        let scores: Vec<f32> = (0..n).map(|i| s.logits[i * n_goals + goal]).collect();
        if let OodFilter::ReencodedDensityQuantile { .. } = self.cfg.ood_filter {
            ood_scores = reencoded_density(&self.vae, &mix, &s.cond, &windows, n, &mut s.work);
        }
        let kept = filter(&self.cfg.ood_filter, &ood_scores, n);
        let mut order: Vec<usize> = (0..n).filter(|&i| kept[i]).collect();
        order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
        let rank_used = self.cfg.pick_rank.min(order.len() - 1);
        let chosen = order[rank_used];
        let actions = first_actions(
            &windows[chosen * w..(chosen + 1) * w],
            vc.action_dim,
            self.cfg.action_horizon,
        );
        let proposals = windows.clone();
        self.s.windows = windows;
        debug_assert_eq!(self.s.z.len(), n * l);
        Ok(GlmmPlan {
            actions,
            chosen,
            rank_used,
            scores,
            kept,
            ood_scores,
            proposals,
        })
    }
}

impl Policy for GlmmPolicy {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::training::{TrainConfig, Trainer};
    use crate::windows::{Demo, ObsLayout, TrainingSet, WindowConfig};
    use crate::{ClassifierConfig, VaeConfig};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Max |bf16 − f32| score deviation (nats) allowed; the observed maximum is printed.
    const SCORE_TOL: f32 = 0.02;

    /// The paper-sized networks (hidden 300, 400; latent 14; 29-d observation, 10 × 4 windows),
    /// briefly trained on seeded demos whose actions reveal the target, so the classifier's
    /// scores spread over the proposals.
    fn models() -> (Trained<Vae>, Trained<LegibilityClassifier>) {
        let obs_dim = 29;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let demos: Vec<Demo> = (0..8)
            .map(|i| {
                let sign = if i % 2 == 0 { -1.0 } else { 1.0 };
                Demo {
                    obs: (0..30 * obs_dim)
                        .map(|_| rng.random_range(-1.0..1.0))
                        .collect(),
                    actions: (0..30 * 4)
                        .map(|j| sign * 0.2 * (j % 4) as f64 + rng.random_range(-0.5..0.5))
                        .collect(),
                    target: i % 2,
                }
            })
            .collect();
        let layout = ObsLayout::new((0..obs_dim).map(|i| (format!("o{i}"), 1))).unwrap();
        let set = TrainingSet::from_demos(&demos, &layout, &WindowConfig::default()).unwrap();
        let train = TrainConfig {
            batch_size: 32,
            adam: crate::AdamConfig {
                lr: 1e-3,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut v = Trainer::<Vae>::new(VaeConfig::default(), train.clone(), &set).unwrap();
        let mut c =
            Trainer::<LegibilityClassifier>::new(ClassifierConfig::default(), train, &set).unwrap();
        for _ in 0..20 {
            v.train_step(&set).unwrap();
        }
        for _ in 0..60 {
            c.train_step(&set).unwrap();
        }
        (v.trained().unwrap(), c.trained().unwrap())
    }

    fn policy(
        m: &(Trained<Vae>, Trained<LegibilityClassifier>),
        precision: InferencePrecision,
    ) -> GlmmPolicy {
        GlmmPolicy::new(
            &m.0,
            &m.1,
            GlmmConfig {
                precision,
                ..Default::default()
            },
        )
        .unwrap()
    }

    #[test]
    fn bf16_policy_scores_match_f32_and_pick_a_near_best_proposal() {
        let m = models();
        let mut f32p = policy(&m, InferencePrecision::F32);
        let mut bf = policy(&m, InferencePrecision::Bf16);
        assert_eq!(f32p.bf16_backend(), None);
        let backend = bf.bf16_backend().unwrap();
        println!("bf16 backend: {backend}");
        let (mut worst, mut worst_pick, mut min_spread) = (0f32, 0f32, f32::INFINITY);
        for seed in 0..6u64 {
            let obs: Vec<f64> = (0..29)
                .map(|i| ((i as f64 + seed as f64 * 7.0) * 0.3).sin() * 0.8)
                .collect();
            let goal = (seed % 2) as usize;
            let a = f32p
                .plan(&obs, goal, &mut ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            let b = bf
                .plan(&obs, goal, &mut ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            for (x, y) in a.scores.iter().zip(&b.scores) {
                worst = worst.max((x - y).abs());
            }
            for (x, y) in a.proposals.iter().zip(&b.proposals) {
                assert!((x - y).abs() <= 0.05, "proposal moved by {}", (x - y).abs());
            }
            let best = a.scores[a.chosen];
            worst_pick = worst_pick.max(best - a.scores[b.chosen]);
            let lo = a.scores.iter().copied().fold(f32::INFINITY, f32::min);
            min_spread = min_spread.min(best - lo);
        }
        println!(
            "bf16 vs f32: max |Δscore| = {worst:e} nats, max f32-score loss of the bf16 pick = \
             {worst_pick:e}, min score spread = {min_spread:e}"
        );
        // Guard against a degenerate test: the scores must spread well beyond the tolerance.
        assert!(
            min_spread > 10.0 * SCORE_TOL,
            "scores spread only {min_spread}"
        );
        assert!(
            worst > 0.0,
            "bf16 gave f32-identical scores: bf16 path not taken?"
        );
        assert!(worst <= SCORE_TOL, "max score deviation {worst}");
        assert!(
            worst_pick <= 2.0 * SCORE_TOL,
            "bf16 pick loses {worst_pick}"
        );
    }

    #[test]
    fn bf16_policy_is_deterministic() {
        let m = models();
        let mut p = policy(&m, InferencePrecision::Bf16);
        let mut q = p.clone();
        let obs: Vec<f64> = (0..29).map(|i| (i as f64 * 0.2).cos() * 0.5).collect();
        for _ in 0..2 {
            let a = p.plan(&obs, 1, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
            let b = q.plan(&obs, 1, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.scores), bits(&b.scores));
            assert_eq!(bits(&a.proposals), bits(&b.proposals));
            assert_eq!(a.chosen, b.chosen);
        }
    }

    #[test]
    fn precision_defaults_to_f32_and_parses_snake_case() {
        assert_eq!(GlmmConfig::default().precision, InferencePrecision::F32);
        let old: GlmmConfig = serde_json::from_str(r#"{"n_proposals": 8}"#).unwrap();
        assert_eq!(old.precision, InferencePrecision::F32);
        let bf: GlmmConfig = serde_json::from_str(r#"{"precision": "bf16"}"#).unwrap();
        assert_eq!(bf.precision, InferencePrecision::Bf16);
        assert_eq!(
            serde_json::to_value(InferencePrecision::F32).unwrap(),
            serde_json::json!("f32")
        );
        assert!(serde_json::from_str::<GlmmConfig>(r#"{"precision": "fp8"}"#).is_err());
    }
}
