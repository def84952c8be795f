//! GLMM ranks proposals by the classifier: the chosen one is the best (or the n-th best).

mod common;
use candle_core::{Device, Tensor};
use common::*;
use glmm_models::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Models {
    vae: Trained<Vae>,
    clf: Trained<LegibilityClassifier>,
}

fn models() -> Models {
    let set =
        TrainingSet::from_demos(&bimodal_demos(20, 10, 0.8, 7), &layout(), &windows()).unwrap();
    let mut v = Trainer::<Vae>::new(small_vae(0), quick_train(5, 5), &set).unwrap();
    v.fit(&set, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    let mut c =
        Trainer::<LegibilityClassifier>::new(small_classifier(), quick_train(6, 5), &set).unwrap();
    c.fit(&set, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    Models {
        vae: v.trained().unwrap(),
        clf: c.trained().unwrap(),
    }
}

/// log P(goal | s, τ_i) of each proposal, computed independently with the candle classifier.
fn candle_scores(m: &Models, obs: &[f64], proposals: &[f32], goal: usize) -> Vec<f32> {
    let n = proposals.len() / 6;
    let mut o = Vec::new();
    m.clf.normaliser.normalise_into(obs, &mut o).unwrap();
    let o: Vec<f32> = (0..n).flat_map(|_| o.clone()).collect();
    let o = Tensor::from_vec(o, (n, 3), &Device::Cpu).unwrap();
    let a = Tensor::from_vec(proposals.to_vec(), (n, 6), &Device::Cpu).unwrap();
    let lp = m
        .clf
        .model
        .log_probs(&o, &a)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    lp.iter().map(|r| r[goal]).collect()
}

fn ranking(scores: &[f32]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    idx.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    idx
}

#[test]
fn glmm_picks_the_proposal_the_classifier_prefers_and_nth_best_picks_nth() {
    let m = models();
    let obs = [0.3, -0.2, 0.5];
    for goal in 0..2 {
        let mut best = GlmmPolicy::new(
            &m.vae,
            &m.clf,
            GlmmConfig {
                n_proposals: 32,
                ..Default::default()
            },
        )
        .unwrap();
        let plan = best
            .plan(&obs, goal, &mut ChaCha8Rng::seed_from_u64(9))
            .unwrap();
        let reference = candle_scores(&m, &obs, &plan.proposals, goal);
        for (s, r) in plan.scores.iter().zip(&reference) {
            approx::assert_abs_diff_eq!(s, r, epsilon = 1e-4);
        }
        let order = ranking(&reference);
        // Guard against a degenerate test: the proposals must actually differ in score.
        assert!(reference[order[0]] > reference[order[31]] + 1e-3);
        assert_eq!(plan.chosen, order[0]);
        assert_eq!(plan.actions.len(), 1);
        let a0: Vec<f64> = plan.proposals[plan.chosen * 6..plan.chosen * 6 + 2]
            .iter()
            .map(|&v| v as f64)
            .collect();
        assert_eq!(plan.actions[0], a0);
        for rank in [1usize, 3, 10] {
            let cfg = GlmmConfig {
                n_proposals: 32,
                pick_rank: rank,
                action_horizon: 2,
                ..Default::default()
            };
            let mut p = GlmmPolicy::new(&m.vae, &m.clf, cfg).unwrap();
            let plan_n = p
                .plan(&obs, goal, &mut ChaCha8Rng::seed_from_u64(9))
                .unwrap();
            assert_eq!(
                plan_n.proposals, plan.proposals,
                "same seed ⇒ same proposals"
            );
            assert_eq!(plan_n.chosen, order[rank], "rank {rank}");
            assert_eq!(plan_n.rank_used, rank);
            assert_eq!(plan_n.actions.len(), 2);
        }
    }
}

#[test]
fn ood_filter_drops_unlikely_latents_before_ranking() {
    let m = models();
    let obs = [0.1, 0.4, -0.3];
    for filter in [
        OodFilter::LatentDensityQuantile { quantile: 0.5 },
        OodFilter::ReencodedDensityQuantile { quantile: 0.5 },
    ] {
        let cfg = GlmmConfig {
            n_proposals: 40,
            ood_filter: filter,
            ..Default::default()
        };
        let mut p = GlmmPolicy::new(&m.vae, &m.clf, cfg).unwrap();
        let plan = p.plan(&obs, 1, &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        let kept = plan.kept.iter().filter(|&&k| k).count();
        assert_eq!(kept, 20, "{filter:?}");
        let mut sorted = plan.ood_scores.clone();
        sorted.sort_by(f64::total_cmp);
        for (k, d) in plan.kept.iter().zip(&plan.ood_scores) {
            assert_eq!(*k, *d >= sorted[20], "{filter:?}");
        }
        let best_kept = (0..40)
            .filter(|&i| plan.kept[i])
            .max_by(|&a, &b| plan.scores[a].total_cmp(&plan.scores[b]).then(b.cmp(&a)))
            .unwrap();
        assert_eq!(plan.chosen, best_kept, "{filter:?}");
    }
    // A threshold nothing passes keeps the single most likely proposal.
    let cfg = GlmmConfig {
        n_proposals: 16,
        ood_filter: OodFilter::LatentDensityMin {
            min_log_density: 1e9,
        },
        ..Default::default()
    };
    let plan = GlmmPolicy::new(&m.vae, &m.clf, cfg)
        .unwrap()
        .plan(&obs, 0, &mut ChaCha8Rng::seed_from_u64(2))
        .unwrap();
    assert_eq!(plan.kept.iter().filter(|&&k| k).count(), 1);
}

#[test]
fn policies_reject_bad_inputs_with_typed_errors() {
    let m = models();
    let mut p = GlmmPolicy::new(&m.vae, &m.clf, GlmmConfig::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    assert!(matches!(
        p.plan(&[0.0, 0.0], 0, &mut rng),
        Err(Error::DimensionMismatch {
            expected: 3,
            found: 2,
            ..
        })
    ));
    assert!(matches!(
        p.plan(&[0.0, f64::NAN, 0.0], 0, &mut rng),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        p.plan(&[0.0; 3], 2, &mut rng),
        Err(Error::InvalidInput { .. })
    ));
    let bad = GlmmConfig {
        pick_rank: 64,
        ..Default::default()
    };
    assert!(matches!(
        GlmmPolicy::new(&m.vae, &m.clf, bad),
        Err(Error::InvalidConfig { .. })
    ));
    let bad = GlmmConfig {
        action_horizon: 4,
        ..Default::default()
    };
    assert!(matches!(
        GlmmPolicy::new(&m.vae, &m.clf, bad),
        Err(Error::InvalidConfig { .. })
    ));
}
