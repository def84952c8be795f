//! `summary.json`: everything the study measured, deterministic for a seed (wall times go to
//! `timings.json` instead), written atomically (temporary file in the same folder, then rename).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::config::StudyConfig;
use super::demos::DemoSummary;
use super::diagnostics::Diagnostics;
use super::policies::Algorithm;
use super::tables::{AlgorithmResult, Comparison, Tables};
use super::training::TrainingSummary;
use crate::error::Result;

/// The paper's reported numbers (Tables 1–2), kept beside ours for comparison.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PaperNumbers {
    /// Success rates, VAE / G-VAE / GLMM.
    pub success_rate: BTreeMap<String, f64>,
    /// Legibility mean, VAE / G-VAE / GLMM.
    pub legibility_mean: BTreeMap<String, f64>,
    /// Legibility std, VAE / G-VAE / GLMM.
    pub legibility_std: BTreeMap<String, f64>,
}

impl Default for PaperNumbers {
    fn default() -> Self {
        let m = |v: [f64; 3]| {
            [Algorithm::Vae, Algorithm::GVae, Algorithm::GLMM]
                .iter()
                .zip(v)
                .map(|(k, x)| (k.name(), x))
                .collect()
        };
        Self {
            success_rate: m([0.97, 0.93, 0.86]),
            legibility_mean: m([0.24, 0.25, 0.44]),
            legibility_std: m([0.06, 0.11, 0.10]),
        }
    }
}

/// Whether the paper's orderings hold in this run.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Orderings {
    /// GLMM's mean legibility exceeds both baselines' with Welch p < 0.01 against each.
    pub glmm_most_legible_p01: bool,
    /// GLMM's mean legibility exceeds both baselines' (any p).
    pub glmm_most_legible: bool,
    /// VAE's success rate ≥ GLMM's.
    pub vae_success_ge_glmm: bool,
}

/// The study's result.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Summary {
    /// Per algorithm, keyed by its display name ([`Algorithm::name`]; [`Summary::get`] looks an
    /// [`Algorithm`] up): success_rate, legibility_mean, legibility_std, n_rollouts, goal
    /// accuracy, …
    pub algorithms: BTreeMap<String, AlgorithmResult>,
    /// Display order of `algorithms`.
    pub order: Vec<Algorithm>,
    /// Welch's t-tests on legibility, GLMM and variants vs the baselines.
    pub comparisons: Vec<Comparison>,
    /// Whether the paper's orderings hold.
    pub orderings: Orderings,
    /// The demonstrations and the fitted Eq. 8 normaliser.
    pub demos: DemoSummary,
    /// Per model: budget, losses, checkpoint-selection history, the chosen checkpoint.
    pub training: Vec<TrainingSummary>,
    /// Per model ("VAE", "G-VAE", "classifier"): the mean losses of its last epoch by name
    /// (the VAEs: `loss`, `recon`, `kl`, the KL term in nats per window), the scalars of
    /// `training` that a sweep aggregates over seeds.
    #[serde(default)]
    pub final_losses: BTreeMap<String, BTreeMap<String, f64>>,
    /// Proposal diversity and distance to the demos.
    pub diagnostics: Diagnostics,
    /// The configuration that produced this.
    pub config: StudyConfig,
    /// The master seed.
    pub seed: u64,
    /// The paper's numbers, for comparison.
    pub paper: PaperNumbers,
}

impl Summary {
    /// Assemble from the parts.
    pub fn new(
        tables: &Tables,
        demos: DemoSummary,
        training: Vec<TrainingSummary>,
        diagnostics: Diagnostics,
        config: &StudyConfig,
    ) -> Self {
        let order = tables.algorithms.iter().map(|a| a.name).collect();
        let algorithms = tables
            .algorithms
            .iter()
            .map(|a| (a.name.name(), a.clone()))
            .collect();
        Self {
            algorithms,
            order,
            comparisons: tables.comparisons.clone(),
            orderings: orderings(tables),
            demos,
            final_losses: training
                .iter()
                .map(|t| (t.model.clone(), t.final_losses.iter().cloned().collect()))
                .collect(),
            training,
            diagnostics,
            config: config.clone(),
            seed: config.seed,
            paper: PaperNumbers::default(),
        }
    }

    /// The result of `algorithm`.
    pub fn get(&self, algorithm: &Algorithm) -> Option<&AlgorithmResult> {
        self.algorithms.get(&algorithm.name())
    }

    /// Write as pretty JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        Ok(study_kit::fs::write_json_atomic(path, self)?)
    }
}

/// The paper's orderings, evaluated on `tables`.
pub(crate) fn orderings(tables: &Tables) -> Orderings {
    let (vae, gvae, glmm) = (Algorithm::Vae, Algorithm::GVae, Algorithm::GLMM);
    let leg = |a: Algorithm| tables.get(&a).and_then(|r| r.legibility_mean);
    let p = |b: Algorithm| tables.comparison(&glmm, &b).map(|c| c.p_value);
    let glmm_most_legible = match (leg(glmm), leg(vae), leg(gvae)) {
        (Some(g), Some(v), Some(gv)) => g > v && g > gv,
        _ => false,
    };
    let p01 = matches!((p(vae), p(gvae)), (Some(a), Some(b)) if a < 0.01 && b < 0.01);
    let sr = |a: Algorithm| tables.get(&a).map(|r| r.success_rate);
    Orderings {
        glmm_most_legible_p01: glmm_most_legible && p01,
        glmm_most_legible,
        vae_success_ge_glmm: matches!((sr(vae), sr(glmm)), (Some(v), Some(g)) if v >= g),
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b.json");
        study_kit::fs::write_json_atomic(&p, &vec![1, 2]).unwrap();
        study_kit::fs::write_json_atomic(&p, &vec![3]).unwrap();
        let back: Vec<i32> = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        assert_eq!(back, vec![3]);
        let names: Vec<_> = std::fs::read_dir(p.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1);
    }
}
