//! How the exploration covariance Σ changes after an update.
//!
//! * [`CovarianceDecay::Lambda`]: Σ ← λ Σ, as the paper's text says (Busch Appendix 1).
//! * [`CovarianceDecay::LambdaSquared`]: Σ ← λ² Σ, dmpbbo's `UpdaterCovarDecay`
//!   (the standard deviation shrinks by λ).
//! * [`CovarianceDecay::RewardWeighted`]: reward-weighted covariance adaptation in the spirit of
//!   dmpbbo's `UpdaterCovarAdaptation`: Σ ← Σ_k P_k (θ_k − θ)(θ_k − θ)ᵀ with θ the mean the
//!   samples were drawn around, then its eigenvalues clamped to `[floor, ceiling]` (the floor
//!   keeps Σ positive definite even when K < dim θ and prevents premature convergence).

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Covariance update rule applied after each PI^BB update.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum CovarianceDecay {
    /// Σ ← λ Σ (the paper).
    Lambda,
    /// Σ ← λ² Σ (dmpbbo's `UpdaterCovarDecay`).
    LambdaSquared,
    /// Σ ← Σ_k P_k (θ_k − θ)(θ_k − θ)ᵀ, eigenvalues clamped to `[floor, ceiling]`; λ is unused.
    RewardWeighted {
        /// Smallest allowed eigenvalue (variance) of Σ, > 0.
        floor: f64,
        /// Largest allowed eigenvalue (variance) of Σ, ≥ `floor`.
        ceiling: f64,
    },
}

impl CovarianceDecay {
    /// Checks the variant's parameters (the field is named `decay.floor` / `decay.ceiling`).
    pub fn validate(&self) -> Result<()> {
        if let CovarianceDecay::RewardWeighted { floor, ceiling } = *self {
            if !(floor.is_finite() && floor > 0.0) {
                return Err(Error::InvalidConfig {
                    field: "decay.floor",
                    value: floor.to_string(),
                    reason: "must be finite and > 0",
                });
            }
            if !(ceiling.is_finite() && ceiling >= floor) {
                return Err(Error::InvalidConfig {
                    field: "decay.ceiling",
                    value: ceiling.to_string(),
                    reason: "must be finite and >= decay.floor",
                });
            }
        }
        Ok(())
    }

    /// The covariance for the next update.
    ///
    /// `covariance` and `mean` are those the `samples` were drawn from; `weights` are the
    /// normalised Eq. 6 weights of the samples; `lambda` is the decay factor.
    pub fn next_covariance(
        &self,
        covariance: &DMatrix<f64>,
        mean: &[f64],
        samples: &[Vec<f64>],
        weights: &[f64],
        lambda: f64,
    ) -> DMatrix<f64> {
        match *self {
            CovarianceDecay::Lambda => covariance * lambda,
            CovarianceDecay::LambdaSquared => covariance * (lambda * lambda),
            CovarianceDecay::RewardWeighted { floor, ceiling } => {
                let n = mean.len();
                let mut c = DMatrix::<f64>::zeros(n, n);
                let mut eps = DVector::<f64>::zeros(n);
                for (sample, &w) in samples.iter().zip(weights) {
                    for i in 0..n {
                        eps[i] = sample[i] - mean[i];
                    }
                    // c += w * eps * eps^T
                    c.ger(w, &eps, &eps, 1.0);
                }
                clamp_eigenvalues(c, floor, ceiling)
            }
        }
    }
}

/// Symmetric matrix with its eigenvalues clamped to `[floor, ceiling]`, exactly symmetric.
fn clamp_eigenvalues(c: DMatrix<f64>, floor: f64, ceiling: f64) -> DMatrix<f64> {
    let eig = SymmetricEigen::new(c);
    let clamped = eig.eigenvalues.map(|v| v.clamp(floor, ceiling));
    let v = &eig.eigenvectors;
    let m = v * DMatrix::from_diagonal(&clamped) * v.transpose();
    (&m + m.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn lambda_and_lambda_squared() {
        let c = DMatrix::<f64>::identity(2, 2) * 5.0;
        let s = vec![vec![0.0, 0.0]; 2];
        let w = [0.5, 0.5];
        let m = [0.0, 0.0];
        let a = CovarianceDecay::Lambda.next_covariance(&c, &m, &s, &w, 0.9);
        let b = CovarianceDecay::LambdaSquared.next_covariance(&c, &m, &s, &w, 0.9);
        assert_relative_eq!(a[(0, 0)], 4.5, epsilon = 1e-15);
        assert_relative_eq!(b[(1, 1)], 5.0 * 0.81, epsilon = 1e-15);
        assert_eq!(a[(0, 1)], 0.0);
    }

    #[test]
    fn reward_weighted_matches_hand_computation() {
        // Samples ±(1, 1) around the mean 0 with weights 0.75 / 0.25: Σ = [[1, 1], [1, 1]],
        // eigenvalues 2 (along (1,1)/√2) and 0 (along (1,−1)/√2). Clamped to [0.1, 1.5]:
        // Σ = 1.5·uuᵀ + 0.1·vvᵀ = [[0.8, 0.7], [0.7, 0.8]].
        let c = DMatrix::<f64>::identity(2, 2);
        let s = vec![vec![1.0, 1.0], vec![-1.0, -1.0]];
        let w = [0.75, 0.25];
        let d = CovarianceDecay::RewardWeighted {
            floor: 0.1,
            ceiling: 1.5,
        };
        let n = d.next_covariance(&c, &[0.0, 0.0], &s, &w, 0.9);
        assert_relative_eq!(n[(0, 0)], 0.8, epsilon = 1e-12);
        assert_relative_eq!(n[(1, 1)], 0.8, epsilon = 1e-12);
        assert_relative_eq!(n[(0, 1)], 0.7, epsilon = 1e-12);
        assert_eq!(n[(0, 1)], n[(1, 0)]);
    }

    #[test]
    fn reward_weighted_without_clamping_is_weighted_outer_product() {
        // eps = (1, 2) and (3, -1) with weights 0.5 each:
        // Σ = 0.5 [[1, 2], [2, 4]] + 0.5 [[9, -3], [-3, 1]] = [[5, -0.5], [-0.5, 2.5]].
        let d = CovarianceDecay::RewardWeighted {
            floor: 1e-6,
            ceiling: 1e6,
        };
        let mean = [1.0, 1.0];
        let s = vec![vec![2.0, 3.0], vec![4.0, 0.0]];
        let n = d.next_covariance(&DMatrix::identity(2, 2), &mean, &s, &[0.5, 0.5], 0.9);
        assert_relative_eq!(n[(0, 0)], 5.0, epsilon = 1e-12);
        assert_relative_eq!(n[(0, 1)], -0.5, epsilon = 1e-12);
        assert_relative_eq!(n[(1, 1)], 2.5, epsilon = 1e-12);
    }
}
