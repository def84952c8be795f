//! The legibility classifier separates a separable toy.

mod common;
use candle_core::{Device, Tensor};
use common::*;
use glmm_models::*;

#[test]
fn classifier_separates_a_separable_toy() {
    let set =
        TrainingSet::from_demos(&bimodal_demos(20, 10, 0.5, 5), &layout(), &windows()).unwrap();
    let mut t =
        Trainer::<LegibilityClassifier>::new(small_classifier(), quick_train(1, 20), &set).unwrap();
    let report = t
        .fit(&set, &FitOptions::default(), &mut (), no_eval)
        .unwrap();
    let first = report.history.first().unwrap().losses[0].1;
    let last = report.history.last().unwrap().losses[0].1;
    assert!(
        last < 0.05 && last < first,
        "cross-entropy {first} → {last}"
    );
    let n = set.len();
    let (mut o, mut a, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let (oi, ai, ti) = set.window(i);
        o.extend_from_slice(oi);
        a.extend_from_slice(ai);
        y.push(ti);
    }
    let o = Tensor::from_vec(o, (n, 3), &Device::Cpu).unwrap();
    let a = Tensor::from_vec(a, (n, 6), &Device::Cpu).unwrap();
    let lp = t
        .model()
        .log_probs(&o, &a)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    let correct = lp
        .iter()
        .zip(&y)
        .filter(|(r, t)| (r[1] > r[0]) == (**t == 1))
        .count();
    assert_eq!(correct, n, "training accuracy {correct}/{n}");
}
