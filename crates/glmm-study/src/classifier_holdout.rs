//! The legibility classifier on data it has not seen (issue 14, item 5). With
//! [`StudyConfig::classifier_holdout`](crate::StudyConfig::classifier_holdout) the classifier
//! trains on the demos of the dataset's `mask/train` only (robomimic's split; the demonstrator
//! writes 10 % of its demos to `mask/valid`) and is measured on `mask/valid`: accuracy per third
//! of the demo and per demonstrator mode, the mean log-loss, and calibration as a reliability
//! diagram (10 bins of the predicted class's probability; expected calibration error). The VAEs
//! train on every demo either way. Training-window accuracy ([`ClassifierAccuracy`]) is the same
//! computation on the classifier's own training windows.

use std::collections::BTreeMap;

use glmm_models::{LegibilityClassifier, TrainableModel, Trained, TrainingSet};
use robomimic::Dataset;
use serde::{Deserialize, Serialize};

use crate::demos::StudyDemos;
use crate::error::{Error, Result};

/// Training-window accuracy of the legibility classifier.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ClassifierAccuracy {
    /// Over all windows.
    pub overall: f64,
    /// Windows starting in the first third of their demo.
    pub early: f64,
    /// Middle third.
    pub middle: f64,
    /// Last third.
    pub late: f64,
    /// Mean P(target | window) over the first third (how confident it is early on).
    pub early_mean_p_target: f64,
}

/// Bins of the reliability diagram.
pub const RELIABILITY_BINS: usize = 10;

/// Which demos (indices into the dataset) the classifier trains on and which it is measured on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HoldoutSplit {
    /// `mask/train`, in dataset order.
    pub train: Vec<usize>,
    /// `mask/valid`, in dataset order.
    pub valid: Vec<usize>,
}

/// The dataset's `mask/train` and `mask/valid` as demo indices; `None` when `mask/valid` is empty
/// (fewer than 10 demos from the demonstrator: nothing to hold out, the classifier trains on all).
///
/// # Errors
/// A dataset without both masks, an empty `mask/train`, a mask naming an unknown demo, or a demo
/// in both.
pub fn split(ds: &Dataset) -> Result<Option<HoldoutSplit>> {
    let bad = |reason: String| Error::InvalidConfig {
        field: "classifier_holdout".into(),
        reason,
    };
    let index = |mask: &str, may_be_empty: bool| -> Result<Vec<usize>> {
        let names = ds.masks.get(mask).ok_or_else(|| {
            bad(format!(
                "the demonstrations have no mask/{mask} (set classifier_holdout = false to train on all)"
            ))
        })?;
        let mut idx = names
            .iter()
            .map(|n| {
                ds.demos
                    .iter()
                    .position(|d| &d.name == n)
                    .ok_or_else(|| bad(format!("mask/{mask} names {n}, which is not a demo")))
            })
            .collect::<Result<Vec<_>>>()?;
        if idx.is_empty() && !may_be_empty {
            return Err(bad(format!("mask/{mask} is empty")));
        }
        idx.sort_unstable();
        idx.dedup();
        Ok(idx)
    };
    let (train, valid) = (index("train", false)?, index("valid", true)?);
    if let Some(k) = valid.iter().find(|k| train.binary_search(k).is_ok()) {
        return Err(bad(format!(
            "demo {} is in both mask/train and mask/valid",
            ds.demos[*k].name
        )));
    }
    Ok((!valid.is_empty()).then_some(HoldoutSplit { train, valid }))
}

/// Held-out demos with what [`measure`] needs besides the classifier.
#[derive(Debug)]
pub struct HeldOut {
    /// The demos, as the models see them.
    pub demos: Vec<glmm_models::Demo>,
    /// Their step counts.
    pub lengths: Vec<usize>,
    /// Their demonstrator modes.
    pub modes: Vec<Option<String>>,
}

/// What the classifier trains on and is measured on.
#[derive(Debug)]
pub struct ClassifierData {
    /// Its training windows (normalised with statistics of its own training demos).
    pub train: TrainingSet,
    /// Step counts of its training demos.
    pub train_lengths: Vec<usize>,
    /// Their modes.
    pub train_modes: Vec<Option<String>>,
    /// The held-out demos (None without hold-out or with an empty `mask/valid`).
    pub held_out: Option<HeldOut>,
    /// Its training demos, in dataset order (the windows of `train` are cut from them; a model
    /// with other windows, the U-Net diffusion actor's noise-aware classifier, cuts its own).
    pub train_demos: Vec<glmm_models::Demo>,
    /// Every demo, in dataset order (the VAEs' and the denoisers' demos), for the U-Net
    /// diffusion actor's denoiser, which cuts its own windows.
    pub every_demo: Vec<glmm_models::Demo>,
}

/// The classifier's data under `holdout` (module docs).
///
/// # Errors
/// As [`split`]; window building errors.
pub fn classifier_data(
    holdout: bool,
    demos: &StudyDemos,
    windows: &glmm_models::WindowConfig,
) -> Result<ClassifierData> {
    let ds = &demos.dataset;
    let all: Vec<usize> = (0..ds.demos.len()).collect();
    let sp = if holdout { split(ds)? } else { None };
    let (train_idx, valid_idx) = match &sp {
        Some(s) => (s.train.clone(), Some(s.valid.clone())),
        None => (all, None),
    };
    let pick = |idx: &[usize]| -> (Vec<glmm_models::Demo>, Vec<usize>, Vec<Option<String>>) {
        (
            idx.iter().map(|&k| demos.model_demos[k].clone()).collect(),
            idx.iter().map(|&k| ds.demos[k].num_samples()).collect(),
            idx.iter().map(|&k| ds.demos[k].mode.clone()).collect(),
        )
    };
    let (train_demos, train_lengths, train_modes) = pick(&train_idx);
    let train = TrainingSet::from_demos(&train_demos, &demos.layout, windows)?;
    Ok(ClassifierData {
        train,
        train_lengths,
        train_modes,
        train_demos,
        every_demo: demos.model_demos.clone(),
        held_out: valid_idx.map(|v| {
            let (demos, lengths, modes) = pick(&v);
            HeldOut {
                demos,
                lengths,
                modes,
            }
        }),
    })
}

impl HeldOut {
    /// [`measure`] `clf` on these demos, normalised with the classifier's own statistics.
    ///
    /// # Errors
    /// As [`measure`]; window building errors.
    pub fn measure(&self, clf: &Trained<LegibilityClassifier>) -> Result<WindowAccuracy> {
        let set = TrainingSet::with_normaliser(&self.demos, clf.normaliser.clone(), &clf.windows)?;
        measure(clf, &set, &self.lengths, &self.modes)
    }
}

/// One bin of the reliability diagram.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ReliabilityBin {
    /// Lower edge of the predicted class's probability.
    pub lo: f64,
    /// Upper edge (the last bin includes it).
    pub hi: f64,
    /// Windows in the bin.
    pub n: usize,
    /// Their mean predicted probability (None for an empty bin).
    pub mean_confidence: Option<f64>,
    /// The fraction of them predicted correctly (None for an empty bin).
    pub accuracy: Option<f64>,
}

/// Accuracy of one group of windows.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct GroupAccuracy {
    /// Windows.
    pub n_windows: usize,
    /// Fraction predicted correctly.
    pub accuracy: f64,
}

/// The classifier measured on a set of windows.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct WindowAccuracy {
    /// Demos the windows come from.
    pub n_demos: usize,
    /// Windows.
    pub n_windows: usize,
    /// Over all windows.
    pub overall: f64,
    /// Windows starting in the first third of their demo (None when there are none).
    pub early: Option<f64>,
    /// Middle third.
    pub middle: Option<f64>,
    /// Last third.
    pub late: Option<f64>,
    /// Mean P(target | window) over the first third.
    pub early_mean_p_target: Option<f64>,
    /// Mean −ln P(target | window), nats.
    pub mean_log_loss: f64,
    /// Per demonstrator mode (demos without a mode are left out).
    pub by_mode: BTreeMap<String, GroupAccuracy>,
    /// The reliability diagram over [`RELIABILITY_BINS`] bins of the predicted class's
    /// probability on [0, 1].
    pub reliability: Vec<ReliabilityBin>,
    /// Expected calibration error: Σ_bins (n_b / n) |accuracy_b − confidence_b|.
    pub ece: f64,
}

impl WindowAccuracy {
    /// The older training-window summary.
    pub fn as_classifier_accuracy(&self) -> ClassifierAccuracy {
        let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
        ClassifierAccuracy {
            overall: self.overall,
            early: nan(self.early),
            middle: nan(self.middle),
            late: nan(self.late),
            early_mean_p_target: nan(self.early_mean_p_target),
        }
    }
}

/// Third (0, 1, 2) of its demo in which each window starts.
fn demo_thirds(demo_lengths: &[usize]) -> Vec<usize> {
    demo_lengths
        .iter()
        .flat_map(|&len| (0..len).map(move |t| (3 * t / len.max(1)).min(2)))
        .collect()
}

/// Measure `clf` on the windows of `set` (one window per time step, demo after demo;
/// `demo_lengths` are the demos' step counts and `modes` their demonstrator modes, in that order).
///
/// # Errors
/// An empty set, demo lengths or modes that do not match the set, or a set the classifier does
/// not fit (widths, horizon, one observation per window).
pub fn measure(
    clf: &Trained<LegibilityClassifier>,
    set: &TrainingSet,
    demo_lengths: &[usize],
    modes: &[Option<String>],
) -> Result<WindowAccuracy> {
    let thirds = demo_thirds(demo_lengths);
    if thirds.len() != set.len() || modes.len() != demo_lengths.len() || set.is_empty() {
        return Err(robomimic::Error::LengthMismatch {
            file: Default::default(),
            demo: None,
            key: "demo_lengths".into(),
            what: "classifier windows (sum of demo lengths, one mode per demo)",
            expected: set.len(),
            found: thirds.len(),
        }
        .into());
    }
    <LegibilityClassifier as TrainableModel>::check_set(clf.model.config(), set)?;
    let window_mode: Vec<Option<&str>> = demo_lengths
        .iter()
        .zip(modes)
        .flat_map(|(&len, m)| std::iter::repeat_n(m.as_deref(), len))
        .collect();
    let host = clf.model.host()?;
    let n_goals = set.windows().n_goals;
    let (mut hit, mut cnt) = ([0usize; 3], [0usize; 3]);
    let (mut early_p, mut log_loss) = (0.0, 0.0);
    let mut modes_acc: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    let mut bins = vec![(0usize, 0.0f64, 0usize); RELIABILITY_BINS];
    let mut row = Vec::new();
    for (i, &third) in thirds.iter().enumerate() {
        let (obs, win, target) = set.window(i);
        row.clear();
        row.extend_from_slice(obs);
        row.extend_from_slice(win);
        let lp = host.log_probs(&row, 1);
        let pred = (0..n_goals)
            .max_by(|&a, &b| lp[a].total_cmp(&lp[b]))
            .unwrap_or(0);
        let correct = pred == target;
        cnt[third] += 1;
        hit[third] += usize::from(correct);
        let p_target = (lp[target] as f64).exp();
        if third == 0 {
            early_p += p_target;
        }
        log_loss -= lp[target] as f64;
        if let Some(m) = window_mode[i] {
            let e = modes_acc.entry(m.to_string()).or_default();
            e.0 += 1;
            e.1 += usize::from(correct);
        }
        let conf = (lp[pred] as f64).exp().clamp(0.0, 1.0);
        let b = ((conf * RELIABILITY_BINS as f64) as usize).min(RELIABILITY_BINS - 1);
        bins[b].0 += 1;
        bins[b].1 += conf;
        bins[b].2 += usize::from(correct);
    }
    let n = set.len();
    let frac = |h: usize, c: usize| (c > 0).then(|| h as f64 / c as f64);
    let reliability: Vec<ReliabilityBin> = bins
        .iter()
        .enumerate()
        .map(|(b, &(k, conf, ok))| ReliabilityBin {
            lo: b as f64 / RELIABILITY_BINS as f64,
            hi: (b + 1) as f64 / RELIABILITY_BINS as f64,
            n: k,
            mean_confidence: (k > 0).then(|| conf / k as f64),
            accuracy: frac(ok, k),
        })
        .collect();
    let ece = reliability
        .iter()
        .filter_map(|b| Some(b.n as f64 / n as f64 * (b.accuracy? - b.mean_confidence?).abs()))
        .sum();
    Ok(WindowAccuracy {
        n_demos: demo_lengths.len(),
        n_windows: n,
        overall: hit.iter().sum::<usize>() as f64 / n as f64,
        early: frac(hit[0], cnt[0]),
        middle: frac(hit[1], cnt[1]),
        late: frac(hit[2], cnt[2]),
        early_mean_p_target: (cnt[0] > 0).then(|| early_p / cnt[0] as f64),
        mean_log_loss: log_loss / n as f64,
        by_mode: modes_acc
            .into_iter()
            .map(|(m, (c, h))| {
                (
                    m,
                    GroupAccuracy {
                        n_windows: c,
                        accuracy: h as f64 / c as f64,
                    },
                )
            })
            .collect(),
        reliability,
        ece,
    })
}

impl WindowAccuracy {
    /// A few printable lines.
    pub fn text(&self, what: &str) -> String {
        let f = |x: Option<f64>| {
            x.map(|v| format!("{v:.3}"))
                .unwrap_or_else(|| "—".to_string())
        };
        let mut s = format!(
            "Classifier on {what} ({} demos, {} windows): accuracy {:.3} (early / middle / late {} / {} / {}), \
             early mean P(target) {}, log-loss {:.3} nats, ECE {:.3}\n",
            self.n_demos,
            self.n_windows,
            self.overall,
            f(self.early),
            f(self.middle),
            f(self.late),
            f(self.early_mean_p_target),
            self.mean_log_loss,
            self.ece
        );
        for (m, g) in &self.by_mode {
            s.push_str(&format!(
                "  mode {m:<12} {:>5} windows  accuracy {:.3}\n",
                g.n_windows, g.accuracy
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirds_split_each_demo() {
        assert_eq!(demo_thirds(&[3, 6]), vec![0, 1, 2, 0, 0, 1, 1, 2, 2]);
        assert_eq!(demo_thirds(&[1]), vec![0]);
    }
}
