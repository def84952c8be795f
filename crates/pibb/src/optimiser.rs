//! The PI^BB optimiser with an ask/tell interface (Busch et al. Appendix 1).

use std::fs;
use std::ops::Range;
use std::path::Path;

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{MAX_SAMPLE_VALUES, PiBBConfig};
use crate::eq6::cost_weights;
use crate::eq7::reward_weighted_mean;
use crate::error::{Error, Result};
use crate::exploration::{cholesky_or_error, sample_gaussian};
use crate::history::UpdateRecord;

/// A PI^BB optimiser: a plain value holding the whole state (config, mean θ, covariance Σ,
/// update count, the samples handed out by [`ask`](PiBB::ask) and not yet
/// [`tell`](PiBB::tell)-ed, the ChaCha8 generator state and the history).
///
/// It serialises with serde (and [`save_json`](PiBB::save_json) /
/// [`load_json`](PiBB::load_json)); a deserialised optimiser continues bit-identically.
/// Deserialisation validates the state (config, dimensions, finiteness, positive definite Σ),
/// so every `PiBB` value is usable.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(try_from = "PiBBState", into = "PiBBState")]
pub struct PiBB {
    state: PiBBState,
    /// Lower Cholesky factor of `state.covariance` (derived, not serialised).
    chol: DMatrix<f64>,
}

/// The serialised form of [`PiBB`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
struct PiBBState {
    config: PiBBConfig,
    mean: Vec<f64>,
    #[serde(with = "crate::matrix_serde")]
    covariance: DMatrix<f64>,
    n_updates: usize,
    pending: Option<Vec<Vec<f64>>>,
    rng: ChaCha8Rng,
    history: Vec<UpdateRecord>,
}

impl TryFrom<PiBBState> for PiBB {
    type Error = Error;

    fn try_from(state: PiBBState) -> Result<Self> {
        state.config.validate()?;
        check_mean(&state.mean, "mean")?;
        check_sample_budget(&state.config, state.mean.len())?;
        let covariance = check_covariance(&state.covariance, state.mean.len())?;
        if covariance != state.covariance {
            return Err(Error::InvalidState(
                "covariance is not exactly symmetric".into(),
            ));
        }
        let chol = cholesky_or_error(&state.covariance, || {
            format!("saved state after {} updates", state.n_updates)
        })?;
        if let Some(p) = &state.pending {
            if p.len() != state.config.n_samples {
                return Err(Error::InvalidState(format!(
                    "{} pending samples but n_samples = {}",
                    p.len(),
                    state.config.n_samples
                )));
            }
            for s in p {
                check_len(s.len(), state.mean.len(), "pending sample")?;
                check_mean(s, "pending sample")?;
            }
        }
        if state.history.len() != state.n_updates {
            return Err(Error::InvalidState(format!(
                "history has {} records but n_updates = {}",
                state.history.len(),
                state.n_updates
            )));
        }
        for (i, r) in state.history.iter().enumerate() {
            check_record(i, r, state.mean.len())?;
        }
        Ok(PiBB { state, chol })
    }
}

impl From<PiBB> for PiBBState {
    fn from(p: PiBB) -> Self {
        p.state
    }
}

/// K · dim θ ≤ [`MAX_SAMPLE_VALUES`]: what one `ask` allocates.
fn check_sample_budget(cfg: &PiBBConfig, dim: usize) -> Result<()> {
    if cfg.n_samples.saturating_mul(dim) > MAX_SAMPLE_VALUES {
        return Err(Error::InvalidConfig {
            field: "n_samples",
            value: format!("{} (with dim θ = {dim})", cfg.n_samples),
            reason: "n_samples × dim θ must be ≤ 2^24 (pibb::config::MAX_SAMPLE_VALUES)",
        });
    }
    Ok(())
}

/// A history record has this optimiser's shapes: dim-θ means and samples, dim × dim covariances,
/// one cost and weight per sample, and its own index.
fn check_record(i: usize, r: &UpdateRecord, dim: usize) -> Result<()> {
    let bad = |what: String| Err(Error::InvalidState(format!("history[{i}]: {what}")));
    if r.update != i {
        return bad(format!("update {} (expected {i})", r.update));
    }
    for (what, len) in [("mean", r.mean.len()), ("new_mean", r.new_mean.len())] {
        if len != dim {
            return bad(format!("{what} has {len} entries, expected {dim}"));
        }
    }
    for (what, c) in [
        ("covariance", &r.covariance),
        ("new_covariance", &r.new_covariance),
    ] {
        if (c.nrows(), c.ncols()) != (dim, dim) {
            return bad(format!(
                "{what} is {} × {}, expected {dim} × {dim}",
                c.nrows(),
                c.ncols()
            ));
        }
    }
    let k = r.samples.len();
    if r.costs.len() != k || r.weights.len() != k {
        return bad(format!(
            "{k} samples, {} costs, {} weights",
            r.costs.len(),
            r.weights.len()
        ));
    }
    if let Some(s) = r.samples.iter().find(|s| s.len() != dim) {
        return bad(format!("a sample has {} entries, expected {dim}", s.len()));
    }
    Ok(())
}

fn check_len(found: usize, expected: usize, what: &'static str) -> Result<()> {
    if found != expected {
        return Err(Error::DimensionMismatch {
            what,
            expected,
            found,
        });
    }
    Ok(())
}

fn check_mean(theta: &[f64], what: &'static str) -> Result<()> {
    if theta.is_empty() {
        return Err(Error::DimensionMismatch {
            what,
            expected: 1,
            found: 0,
        });
    }
    if let Some((index, &value)) = theta.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(Error::NonFiniteParameter { what, index, value });
    }
    Ok(())
}

/// Checks size, finiteness and symmetry (relative tolerance 1e-12); returns the exactly
/// symmetrised matrix.
fn check_covariance(c: &DMatrix<f64>, n: usize) -> Result<DMatrix<f64>> {
    check_len(c.nrows(), n, "covariance rows")?;
    check_len(c.ncols(), n, "covariance columns")?;
    if let Some((index, &value)) = c.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(Error::NonFiniteParameter {
            what: "covariance",
            index,
            value,
        });
    }
    let scale = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..n {
        for j in (i + 1)..n {
            let (a, b) = (c[(i, j)], c[(j, i)]);
            if (a - b).abs() > 1e-12 * scale {
                return Err(Error::NotSymmetric {
                    row: i,
                    col: j,
                    a,
                    b,
                });
            }
        }
    }
    Ok((c + c.transpose()) * 0.5)
}

/// The result of [`PiBB::minimize`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MinimizeReport {
    /// Cost of the mean θ evaluated at the start of each update (the learning curve).
    pub mean_costs: Vec<f64>,
    /// θ after the last update (not evaluated).
    pub final_mean: Vec<f64>,
    /// Lowest-cost point among all evaluated means and samples.
    pub best_theta: Vec<f64>,
    /// Its cost.
    pub best_cost: f64,
    /// Number of cost evaluations, n_updates · (K + 1).
    pub n_evaluations: usize,
    /// Indices of this run's updates in [`PiBB::history`].
    pub updates: Range<usize>,
}

impl PiBB {
    /// An optimiser starting at `theta0` with Σ₀ = `cfg.sigma0` · I.
    pub fn new(cfg: PiBBConfig, theta0: Vec<f64>) -> Result<Self> {
        cfg.validate()?;
        check_mean(&theta0, "theta0")?;
        check_sample_budget(&cfg, theta0.len())?;
        let n = theta0.len();
        let cov = DMatrix::<f64>::identity(n, n) * cfg.sigma0;
        Self::build(cfg, theta0, cov)
    }

    /// An optimiser starting at `theta0` with the given initial covariance (e.g. a diagonal with
    /// per-parameter scales); `cfg.sigma0` is ignored. Σ must be symmetric (relative tolerance
    /// 1e-12; it is then symmetrised exactly) and positive definite.
    pub fn with_covariance(
        cfg: PiBBConfig,
        theta0: Vec<f64>,
        covariance: DMatrix<f64>,
    ) -> Result<Self> {
        cfg.validate()?;
        check_mean(&theta0, "theta0")?;
        check_sample_budget(&cfg, theta0.len())?;
        let cov = check_covariance(&covariance, theta0.len())?;
        Self::build(cfg, theta0, cov)
    }

    fn build(cfg: PiBBConfig, theta0: Vec<f64>, covariance: DMatrix<f64>) -> Result<Self> {
        let chol = cholesky_or_error(&covariance, || "initial".into())?;
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        Ok(PiBB {
            state: PiBBState {
                config: cfg,
                mean: theta0,
                covariance,
                n_updates: 0,
                pending: None,
                rng,
                history: Vec::new(),
            },
            chol,
        })
    }

    /// The K samples θ_k ~ N(θ, Σ) to evaluate next.
    ///
    /// Calling `ask` again before [`tell`](PiBB::tell) returns the *same* pending samples (no
    /// new random draws), so a crashed or restarted evaluation session is offered them again.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        if let Some(p) = &self.state.pending {
            return p.clone();
        }
        let s = sample_gaussian(
            &self.state.mean,
            &self.chol,
            self.state.config.n_samples,
            &mut self.state.rng,
        );
        self.state.pending = Some(s.clone());
        s
    }

    /// Samples handed out by [`ask`](PiBB::ask) that still await their costs.
    pub fn pending_samples(&self) -> Option<&[Vec<f64>]> {
        self.state.pending.as_deref()
    }

    /// Updates θ (Eq. 6–7) and Σ (the configured [`CovarianceDecay`](crate::CovarianceDecay))
    /// from the costs of the pending samples, in `ask` order.
    ///
    /// On error the optimiser is unchanged (the samples stay pending), so the caller may retry
    /// with corrected costs. Errors: [`Error::TellWithoutAsk`],
    /// [`Error::WrongCostCount`], [`Error::NonFiniteCost`],
    /// [`Error::NotPositiveDefinite`] (the new Σ).
    pub fn tell(&mut self, costs: &[f64]) -> Result<UpdateRecord> {
        let samples = self.state.pending.as_ref().ok_or(Error::TellWithoutAsk)?;
        check_len_costs(costs.len(), samples.len())?;
        let cfg = &self.state.config;
        let weights = cost_weights(costs, cfg.eliteness)?;
        let new_mean = reward_weighted_mean(samples, &weights);
        let new_cov = cfg.decay.next_covariance(
            &self.state.covariance,
            &self.state.mean,
            samples,
            &weights,
            cfg.lambda,
        );
        let n_updates = self.state.n_updates;
        let context = || format!("after update {n_updates}");
        if let Some((index, &value)) = new_mean.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(Error::NonFiniteParameter {
                what: "mean",
                index,
                value,
            });
        }
        if new_cov.iter().any(|x| !x.is_finite()) {
            return Err(Error::NotPositiveDefinite { context: context() });
        }
        let chol = cholesky_or_error(&new_cov, context)?;
        let samples = self.state.pending.take().expect("checked above");
        let record = UpdateRecord {
            update: self.state.n_updates,
            mean: std::mem::replace(&mut self.state.mean, new_mean.clone()),
            covariance: std::mem::replace(&mut self.state.covariance, new_cov.clone()),
            samples,
            costs: costs.to_vec(),
            weights,
            new_mean,
            new_covariance: new_cov,
        };
        self.chol = chol;
        self.state.n_updates += 1;
        self.state.history.push(record.clone());
        Ok(record)
    }

    /// Runs `n_updates` updates with the cost function: each update evaluates the current mean
    /// once (recorded in [`MinimizeReport::mean_costs`]), then the K samples, then tells.
    /// That is n_updates · (K + 1) evaluations, as dmpbbo's `run_optimization`.
    ///
    /// A NaN/∞ cost aborts with an error (the optimiser keeps the state of the last completed
    /// update; samples already asked stay pending).
    pub fn minimize(
        &mut self,
        mut cost: impl FnMut(&[f64]) -> f64,
        n_updates: usize,
    ) -> Result<MinimizeReport> {
        let first = self.state.n_updates;
        let mut mean_costs = Vec::with_capacity(n_updates);
        let mut best_theta = self.state.mean.clone();
        let mut best_cost = f64::INFINITY;
        let mut n_evaluations = 0;
        let mut costs = Vec::with_capacity(self.state.config.n_samples);
        for _ in 0..n_updates {
            let mc = cost(&self.state.mean);
            n_evaluations += 1;
            if !mc.is_finite() {
                return Err(Error::NonFiniteMeanCost {
                    update: self.state.n_updates,
                    value: mc,
                });
            }
            mean_costs.push(mc);
            if mc < best_cost {
                best_cost = mc;
                best_theta.clone_from(&self.state.mean);
            }
            let samples = self.ask();
            costs.clear();
            for s in &samples {
                let c = cost(s);
                n_evaluations += 1;
                costs.push(c);
                if c < best_cost {
                    best_cost = c;
                    best_theta.clone_from(s);
                }
            }
            self.tell(&costs)?;
        }
        Ok(MinimizeReport {
            mean_costs,
            final_mean: self.state.mean.clone(),
            best_theta,
            best_cost,
            n_evaluations,
            updates: first..self.state.n_updates,
        })
    }

    /// Current mean θ.
    pub fn mean(&self) -> &[f64] {
        &self.state.mean
    }

    /// Current covariance Σ.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.state.covariance
    }

    /// Number of completed updates.
    pub fn n_updates(&self) -> usize {
        self.state.n_updates
    }

    /// Dimension of θ.
    pub fn dim(&self) -> usize {
        self.state.mean.len()
    }

    /// The configuration.
    pub fn config(&self) -> &PiBBConfig {
        &self.state.config
    }

    /// One record per completed update, oldest first.
    pub fn history(&self) -> &[UpdateRecord] {
        &self.state.history
    }

    /// The whole state as JSON (f64 values round-trip exactly).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("PiBB state is always serialisable")
    }

    /// An optimiser from [`to_json`](PiBB::to_json) output, validated.
    pub fn from_json(json: &str) -> std::result::Result<Self, serde_json::Error> {
        serde_json::from_str(json)
    }

    /// Writes the state as JSON to `path` atomically (`study_kit::fs::write_atomic`: a temporary
    /// file in the same directory, synced, then renamed), so a crash never leaves a half-written
    /// state.
    pub fn save_json(&self, path: impl AsRef<Path>) -> Result<()> {
        Ok(study_kit::fs::write_atomic(
            path.as_ref(),
            self.to_json().as_bytes(),
        )?)
    }

    /// Reads a state written by [`save_json`](PiBB::save_json); errors name the file.
    pub fn load_json(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })
    }
}

fn check_len_costs(found: usize, expected: usize) -> Result<()> {
    if found != expected {
        return Err(Error::WrongCostCount { expected, found });
    }
    Ok(())
}
