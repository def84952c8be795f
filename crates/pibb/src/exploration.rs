//! Exploration: sampling θ_k ~ N(θ, Σ) as θ + L z with Σ = L Lᵀ (Cholesky) and
//! z ~ N(0, I) drawn from `rand_distr::StandardNormal` on the seeded ChaCha8 generator.

use nalgebra::{Cholesky, DMatrix};
use rand::Rng;
use rand_distr::StandardNormal;

use crate::error::{Error, Result};

/// Lower Cholesky factor L of `covariance` (Σ = L Lᵀ), or `None` if Σ is not positive
/// definite (callers turn that into [`Error::NotPositiveDefinite`]).
pub(crate) fn cholesky_factor(covariance: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let l = Cholesky::new(covariance.clone())?.unpack();
    if l.iter().any(|x| !x.is_finite()) || l.diagonal().iter().any(|&d| d <= 0.0) {
        return None;
    }
    Some(l)
}

/// [`cholesky_factor`] with the error naming where Σ came from.
pub(crate) fn cholesky_or_error(
    covariance: &DMatrix<f64>,
    context: impl FnOnce() -> String,
) -> Result<DMatrix<f64>> {
    cholesky_factor(covariance).ok_or_else(|| Error::NotPositiveDefinite { context: context() })
}

/// `k` samples of N(`mean`, L Lᵀ), each `mean + L z`; z's entries are drawn sample by sample,
/// dimension by dimension, so the same generator state gives the same samples.
pub(crate) fn sample_gaussian(
    mean: &[f64],
    l: &DMatrix<f64>,
    k: usize,
    rng: &mut impl Rng,
) -> Vec<Vec<f64>> {
    let n = mean.len();
    debug_assert_eq!(l.shape(), (n, n));
    // nalgebra stores L column-major: accumulate column by column (x_i = θ_i + Σ_{j≤i} L_ij z_j,
    // summed in order j = 0, 1, …).
    let l = l.as_slice();
    let mut z = vec![0.0; n];
    (0..k)
        .map(|_| {
            for zi in z.iter_mut() {
                *zi = rng.sample(StandardNormal);
            }
            let mut x = mean.to_vec();
            for (j, &zj) in z.iter().enumerate() {
                let col = &l[j * n + j..(j + 1) * n];
                for (xi, &lij) in x[j..].iter_mut().zip(col) {
                    *xi += lij * zj;
                }
            }
            x
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sample_moments_match() {
        let cov = DMatrix::from_row_slice(2, 2, &[4.0, 1.2, 1.2, 1.0]);
        let l = cholesky_factor(&cov).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200_000;
        let s = sample_gaussian(&[1.0, -2.0], &l, n, &mut rng);
        let mx = s.iter().map(|v| v[0]).sum::<f64>() / n as f64;
        let my = s.iter().map(|v| v[1]).sum::<f64>() / n as f64;
        let cxx = s.iter().map(|v| (v[0] - mx).powi(2)).sum::<f64>() / n as f64;
        let cxy = s.iter().map(|v| (v[0] - mx) * (v[1] - my)).sum::<f64>() / n as f64;
        let cyy = s.iter().map(|v| (v[1] - my).powi(2)).sum::<f64>() / n as f64;
        // Standard errors at n = 2e5 are ~0.005–0.015; tolerances are ~4 standard errors.
        assert_relative_eq!(mx, 1.0, epsilon = 0.02);
        assert_relative_eq!(my, -2.0, epsilon = 0.01);
        assert_relative_eq!(cxx, 4.0, epsilon = 0.06);
        assert_relative_eq!(cxy, 1.2, epsilon = 0.03);
        assert_relative_eq!(cyy, 1.0, epsilon = 0.015);
    }

    #[test]
    fn not_positive_definite_is_an_error() {
        let cov = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(matches!(
            cholesky_or_error(&cov, || "initial".into()),
            Err(Error::NotPositiveDefinite { context }) if context == "initial"
        ));
        let zero = DMatrix::<f64>::zeros(2, 2);
        assert!(cholesky_factor(&zero).is_none());
    }
}
