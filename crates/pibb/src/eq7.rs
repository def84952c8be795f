//! Eq. 7 of Busch et al.: reward-weighted averaging, θ ← Σ_k P_k θ_k.

/// Σ_k `weights[k]` · `samples[k]` (the weights are the normalised output of
/// [`cost_weights`](crate::cost_weights)). `samples` must be non-empty and all of one length.
pub fn reward_weighted_mean(samples: &[Vec<f64>], weights: &[f64]) -> Vec<f64> {
    let n = samples.first().map_or(0, Vec::len);
    let mut mean = vec![0.0; n];
    for (s, &w) in samples.iter().zip(weights) {
        for (m, &x) in mean.iter_mut().zip(s) {
            *m += w * x;
        }
    }
    mean
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn weighted_average_by_hand() {
        let s = vec![vec![1.0, 0.0], vec![3.0, 4.0]];
        let m = reward_weighted_mean(&s, &[0.25, 0.75]);
        assert_relative_eq!(m[0], 2.5, epsilon = 1e-15);
        assert_relative_eq!(m[1], 3.0, epsilon = 1e-15);
    }
}
