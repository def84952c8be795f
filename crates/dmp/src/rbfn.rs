//! The radial basis function network of the forcing term (Busch Eq. 4–5):
//! f(s) = Σ_b g_b(s) θ_b with unnormalised Gaussian kernels g_b(s) = exp(−(s − c_b)² / (2σ_b²)).
//!
//! Centres are evenly spaced over the phase range [s_min, s_max] (ascending in s, as dmpbbo's
//! `linspace(min, max)`: kernel 0 sits at the *end* of the movement, kernel B−1 at its start s = 1).
//! Widths make neighbouring kernels intersect at `intersection_height` h:
//! σ² = Δc² / (−8 ln h). With a single kernel (B = 1) it sits at the middle of the range with a width
//! such that it has height h at both ends, σ² = (range/2)² / (−2 ln h).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Kernel centres and widths of one RBF network (shared by all DMP dimensions).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rbfn {
    centres: Vec<f64>,
    widths: Vec<f64>,
}

impl Rbfn {
    /// B kernels over [s_min, s_max] intersecting at height `intersection_height`.
    pub fn new(n_basis: usize, s_min: f64, s_max: f64, intersection_height: f64) -> Result<Self> {
        if n_basis == 0 {
            return Err(Error::InvalidCount {
                field: "n_basis",
                value: 0,
                reason: "must be >= 1",
            });
        }
        if !(s_min.is_finite() && s_max.is_finite() && s_min < s_max) {
            return Err(Error::InvalidParameter {
                field: "s_min",
                value: s_min,
                reason: "phase range must be finite with s_min < s_max",
            });
        }
        let h = intersection_height;
        if !(h.is_finite() && h > 0.0 && h < 1.0) {
            return Err(Error::InvalidParameter {
                field: "intersection_height",
                value: h,
                reason: "must lie in (0, 1)",
            });
        }
        let range = s_max - s_min;
        let (centres, sigma) = if n_basis == 1 {
            let half = 0.5 * range;
            (vec![s_min + half], (half * half / (-2.0 * h.ln())).sqrt())
        } else {
            let spacing = range / (n_basis - 1) as f64;
            let centres = (0..n_basis)
                .map(|b| {
                    if b == n_basis - 1 {
                        s_max
                    } else {
                        s_min + spacing * b as f64
                    }
                })
                .collect();
            (centres, (spacing * spacing / (-8.0 * h.ln())).sqrt())
        };
        Ok(Self {
            widths: vec![sigma; n_basis],
            centres,
        })
    }

    /// Number of kernels B.
    pub fn n_basis(&self) -> usize {
        self.centres.len()
    }

    /// Kernel centres c_b (ascending in s).
    pub fn centres(&self) -> &[f64] {
        &self.centres
    }

    /// Kernel widths σ_b.
    pub fn widths(&self) -> &[f64] {
        &self.widths
    }

    /// Writes g_b(s) for all b into `out` (length B).
    #[inline]
    pub fn activations_into(&self, s: f64, out: &mut [f64]) {
        for ((o, &c), &w) in out.iter_mut().zip(&self.centres).zip(&self.widths) {
            let d = s - c;
            *o = (-d * d / (2.0 * w * w)).exp();
        }
    }

    /// g_b(s) for all b.
    pub fn activations(&self, s: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.n_basis()];
        self.activations_into(s, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn neighbours_intersect_at_the_requested_height() {
        let r = Rbfn::new(5, 0.1, 1.0, 0.7).unwrap();
        assert_relative_eq!(r.centres()[0], 0.1);
        assert_relative_eq!(r.centres()[4], 1.0);
        for b in 0..4 {
            let mid = 0.5 * (r.centres()[b] + r.centres()[b + 1]);
            let g = r.activations(mid);
            assert_relative_eq!(g[b], 0.7, epsilon = 1e-12);
            assert_relative_eq!(g[b + 1], 0.7, epsilon = 1e-12);
            // Unnormalised: height 1 at the own centre.
            assert_relative_eq!(r.activations(r.centres()[b])[b], 1.0);
        }
    }

    #[test]
    fn single_kernel_has_height_h_at_both_ends() {
        let r = Rbfn::new(1, 0.2, 1.0, 0.7).unwrap();
        assert_relative_eq!(r.centres()[0], 0.6);
        assert_relative_eq!(r.activations(0.2)[0], 0.7, epsilon = 1e-12);
        assert_relative_eq!(r.activations(1.0)[0], 0.7, epsilon = 1e-12);
    }

    #[test]
    fn bad_arguments_are_typed_errors() {
        assert!(matches!(
            Rbfn::new(0, 0.0, 1.0, 0.7),
            Err(Error::InvalidCount {
                field: "n_basis",
                ..
            })
        ));
        assert!(matches!(
            Rbfn::new(3, 0.0, 1.0, 1.0),
            Err(Error::InvalidParameter {
                field: "intersection_height",
                ..
            })
        ));
        assert!(Rbfn::new(3, 1.0, 1.0, 0.5).is_err());
        assert!(Rbfn::new(3, f64::NAN, 1.0, 0.5).is_err());
    }
}
