//! Eq. 6 of Busch et al.: costs → weights,
//! P_k = exp(−h (J_k − min J)/(max J − min J)), normalised to sum to 1.

use crate::error::{Error, Result};

/// Normalised PI^BB weights of `costs` with eliteness `h` (Eq. 6).
///
/// The lowest cost gets the highest weight. If all costs are equal the weights are uniform
/// (1/K). The mapping only depends on (J_k − min J)/(max J − min J), so it is invariant to
/// adding a constant to all costs and to scaling them by a positive factor (up to rounding).
///
/// Errors: an empty slice ([`Error::WrongCostCount`]) or a NaN/∞ cost
/// ([`Error::NonFiniteCost`]).
pub fn cost_weights(costs: &[f64], h: f64) -> Result<Vec<f64>> {
    if costs.is_empty() {
        return Err(Error::WrongCostCount {
            expected: 1,
            found: 0,
        });
    }
    if let Some((index, &value)) = costs.iter().enumerate().find(|(_, c)| !c.is_finite()) {
        return Err(Error::NonFiniteCost { index, value });
    }
    let min = costs.iter().copied().fold(f64::INFINITY, f64::min);
    let max = costs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let k = costs.len();
    if max == min {
        return Ok(vec![1.0 / k as f64; k]);
    }
    // max − min can overflow for costs near ±f64::MAX; halving keeps the ratio exact enough.
    let (scale, range) = if (max - min).is_finite() {
        (1.0, max - min)
    } else {
        (0.5, 0.5 * max - 0.5 * min)
    };
    let mut p: Vec<f64> = costs
        .iter()
        .map(|&j| (-h * ((scale * j - scale * min) / range)).exp())
        .collect();
    // The minimum has exp(0) = 1, so the sum is ≥ 1: no division by zero.
    let sum: f64 = p.iter().sum();
    for w in &mut p {
        *w /= sum;
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    #[test]
    fn equal_costs_give_uniform_weights() {
        let w = cost_weights(&[3.0; 8], 10.0).unwrap();
        for x in w {
            assert_eq!(x, 0.125);
        }
    }

    #[test]
    fn matches_closed_form() {
        // costs 0, 0.5, 1 with h = 10: unnormalised 1, e^-5, e^-10.
        let w = cost_weights(&[0.0, 0.5, 1.0], 10.0).unwrap();
        let z = 1.0 + (-5.0f64).exp() + (-10.0f64).exp();
        assert_relative_eq!(w[0], 1.0 / z, epsilon = 1e-15);
        assert_relative_eq!(w[1], (-5.0f64).exp() / z, epsilon = 1e-15);
        assert_relative_eq!(w[2], (-10.0f64).exp() / z, epsilon = 1e-15);
    }

    #[test]
    fn rejects_non_finite_and_empty() {
        assert!(matches!(
            cost_weights(&[1.0, f64::NAN], 10.0),
            Err(Error::NonFiniteCost { index: 1, .. })
        ));
        assert!(matches!(
            cost_weights(&[f64::NEG_INFINITY, 1.0], 10.0),
            Err(Error::NonFiniteCost { index: 0, .. })
        ));
        assert!(cost_weights(&[], 10.0).is_err());
    }

    #[test]
    fn huge_range_does_not_overflow() {
        let w = cost_weights(&[-f64::MAX, f64::MAX], 10.0).unwrap();
        assert_relative_eq!(w[0], 1.0 / (1.0 + (-10.0f64).exp()), epsilon = 1e-15);
        assert!(w.iter().all(|x| x.is_finite()));
    }

    proptest! {
        #[test]
        fn weights_sum_to_one_and_follow_cost_order(
            costs in prop::collection::vec(-1e6f64..1e6, 2..20),
            h in 0.1f64..50.0,
        ) {
            let w = cost_weights(&costs, h).unwrap();
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            for i in 0..costs.len() {
                for j in 0..costs.len() {
                    if costs[i] < costs[j] {
                        prop_assert!(w[i] >= w[j]);
                    }
                }
            }
        }

        #[test]
        fn invariant_to_shift_and_positive_scale(
            costs in prop::collection::vec(-100.0f64..100.0, 2..20),
            shift in -1e3f64..1e3,
            scale in 1e-3f64..1e3,
        ) {
            let w = cost_weights(&costs, 10.0).unwrap();
            let shifted: Vec<f64> = costs.iter().map(|c| c + shift).collect();
            let scaled: Vec<f64> = costs.iter().map(|c| c * scale).collect();
            let ws = cost_weights(&shifted, 10.0).unwrap();
            let wc = cost_weights(&scaled, 10.0).unwrap();
            for i in 0..costs.len() {
                // Rounding of c + shift is ≤ ulp(1e3) ≈ 1e-13 relative to a range ≥ ~1e-10.
                prop_assert!((w[i] - ws[i]).abs() < 1e-9, "shift: {} vs {}", w[i], ws[i]);
                prop_assert!((w[i] - wc[i]).abs() < 1e-12, "scale: {} vs {}", w[i], wc[i]);
            }
        }
    }
}
