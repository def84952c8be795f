//! The per-update history of a PI^BB run (for learning curves and audits).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// What happened in one PI^BB update: the distribution the samples were drawn from, the
/// samples, their costs and Eq. 6 weights, and the resulting mean and covariance.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UpdateRecord {
    /// 0-based index of the update.
    pub update: usize,
    /// Mean θ the samples were drawn around.
    pub mean: Vec<f64>,
    /// Covariance Σ the samples were drawn with.
    #[serde(with = "crate::matrix_serde")]
    pub covariance: DMatrix<f64>,
    /// The K samples θ_k, in `ask` order.
    pub samples: Vec<Vec<f64>>,
    /// Their costs J_k, as given to `tell`.
    pub costs: Vec<f64>,
    /// Their normalised weights P_k (Eq. 6).
    pub weights: Vec<f64>,
    /// θ after the update (Eq. 7).
    pub new_mean: Vec<f64>,
    /// Σ after the update.
    #[serde(with = "crate::matrix_serde")]
    pub new_covariance: DMatrix<f64>,
}
