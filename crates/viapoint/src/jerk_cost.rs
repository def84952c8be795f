//! The energy term of Busch Eq. 1: the sum of the jerk (third derivative of the positions) over the
//! time steps of a trajectory, with derivatives taken at Δt = 0.2 s ("arbitrarily set to 0.2").
//!
//! The trajectory (any dimension D: 7 joints for the DMP policy, 3 task coordinates for the viapoint
//! policy) is read at every k-th sample, k = Δt / sample_dt (must be an integer), and the jerk is the
//! third forward difference j_m = (q_{m+3} − 3q_{m+2} + 3q_{m+1} − q_m) / Δt³ at each of the M − 3
//! resampled steps. The cost is
//!
//! - [`JerkNorm::Abs`] (default, the paper's |q⃛_{1…N,1…T}|): Σ_m Σ_d |j_{m,d}|;
//! - [`JerkNorm::Squared`]: Σ_m Σ_d j_{m,d}²;
//! - [`JerkNorm::Euclidean`]: Σ_m ‖j_m‖₂.
//!
//! It does not multiply by Δt (a sum, as in the paper, not an integral); Eq. 1's scaling factor α is
//! the caller's.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_positive};

/// How the jerk vectors are summed.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum JerkNorm {
    /// Σ over steps and dimensions of |jerk| (the paper's).
    #[default]
    Abs,
    /// Σ over steps and dimensions of jerk².
    Squared,
    /// Σ over steps of the Euclidean norm of the jerk vector.
    Euclidean,
}

/// Configuration of the jerk cost. `Default`: Δt = 0.2 s, [`JerkNorm::Abs`] (Busch §3.1.2).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct JerkCostConfig {
    /// Step Δt of the finite differences, in seconds (> 0, an integer multiple of the sample dt).
    pub delta_t: f64,
    /// How jerk vectors are summed.
    pub norm: JerkNorm,
}

impl Default for JerkCostConfig {
    fn default() -> Self {
        Self {
            delta_t: 0.2,
            norm: JerkNorm::Abs,
        }
    }
}

impl JerkCostConfig {
    /// Checks the fields; the error names the bad one.
    pub fn validate(&self) -> Result<()> {
        check_positive("delta_t", self.delta_t)
    }

    /// The stride k = Δt / sample_dt, checked to be an integer ≥ 1 (relative tolerance 1e-6).
    pub fn stride(&self, sample_dt: f64) -> Result<usize> {
        self.validate()?;
        check_positive("sample_dt", sample_dt)?;
        let ratio = self.delta_t / sample_dt;
        let k = ratio.round();
        if k < 1.0 || (ratio - k).abs() > 1e-6 * ratio || k > usize::MAX as f64 {
            return Err(Error::DeltaTNotMultiple {
                delta_t: self.delta_t,
                sample_dt,
            });
        }
        Ok(k as usize)
    }
}

/// The jerk cost of a trajectory stored flat, row-major (`positions.len() = n_samples × n_dims`),
/// sampled uniformly at `sample_dt`. No allocation.
pub fn jerk_cost(
    positions: &[f64],
    n_dims: usize,
    sample_dt: f64,
    cfg: &JerkCostConfig,
) -> Result<f64> {
    if n_dims == 0 || !positions.len().is_multiple_of(n_dims) {
        return Err(Error::WrongLength {
            field: "positions (flat, n_samples × n_dims)".into(),
            expected: n_dims.max(1) * (positions.len() / n_dims.max(1)),
            got: positions.len(),
        });
    }
    crate::error::check_finite("positions", positions)?;
    let n = positions.len() / n_dims;
    let k = cfg.stride(sample_dt)?;
    let needed = 3 * k + 1;
    if n < needed {
        return Err(Error::TooShort {
            n_samples: n,
            stride: k,
            needed,
        });
    }
    let inv = 1.0 / cfg.delta_t.powi(3);
    let row = |i: usize| &positions[i * n_dims..(i + 1) * n_dims];
    let mut total = 0.0;
    let mut m = 0;
    while m + 3 * k < n {
        let (q0, q1, q2, q3) = (row(m), row(m + k), row(m + 2 * k), row(m + 3 * k));
        let mut sq = 0.0;
        for d in 0..n_dims {
            let j = (q3[d] - 3.0 * q2[d] + 3.0 * q1[d] - q0[d]) * inv;
            match cfg.norm {
                JerkNorm::Abs => total += j.abs(),
                JerkNorm::Squared => total += j * j,
                JerkNorm::Euclidean => sq += j * j,
            }
        }
        if cfg.norm == JerkNorm::Euclidean {
            total += sq.sqrt();
        }
        m += k;
    }
    Ok(total)
}

/// The jerk cost of a trajectory given as one row per sample (`Vec<f64>`, `[f64; 3]`, `[f64; 7]`, …).
pub fn jerk_cost_rows<P: AsRef<[f64]>>(
    rows: &[P],
    sample_dt: f64,
    cfg: &JerkCostConfig,
) -> Result<f64> {
    let d = rows.first().map_or(0, |r| r.as_ref().len());
    if d == 0 {
        return Err(Error::WrongLength {
            field: "rows[0]".into(),
            expected: 1,
            got: 0,
        });
    }
    let mut flat = Vec::with_capacity(rows.len() * d);
    for (i, r) in rows.iter().enumerate() {
        let r = r.as_ref();
        if r.len() != d {
            return Err(Error::WrongLength {
                field: format!("rows[{i}]"),
                expected: d,
                got: r.len(),
            });
        }
        flat.extend_from_slice(r);
    }
    jerk_cost(&flat, d, sample_dt, cfg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// q(t) = (t³, −2t³) sampled at dt = 0.1 over [0, 1.2]: at Δt = 0.2 there are 7 resampled points,
    /// 4 third differences, each exactly (6, −12). Abs: 4·18 = 72; Squared: 4·180 = 720;
    /// Euclidean: 4·√180.
    #[test]
    fn cubic_has_the_hand_computed_cost() {
        let rows: Vec<[f64; 2]> = (0..=12)
            .map(|i| {
                let t = i as f64 * 0.1;
                [t.powi(3), -2.0 * t.powi(3)]
            })
            .collect();
        let abs = jerk_cost_rows(&rows, 0.1, &JerkCostConfig::default()).unwrap();
        assert_relative_eq!(abs, 72.0, max_relative = 1e-9);
        let sq = JerkCostConfig {
            norm: JerkNorm::Squared,
            ..Default::default()
        };
        assert_relative_eq!(
            jerk_cost_rows(&rows, 0.1, &sq).unwrap(),
            720.0,
            max_relative = 1e-9
        );
        let eu = JerkCostConfig {
            norm: JerkNorm::Euclidean,
            ..Default::default()
        };
        assert_relative_eq!(
            jerk_cost_rows(&rows, 0.1, &eu).unwrap(),
            4.0 * 180f64.sqrt(),
            max_relative = 1e-9
        );
        // A quadratic has no jerk.
        let quad: Vec<[f64; 1]> = (0..=12).map(|i| [(i as f64 * 0.1).powi(2)]).collect();
        assert!(
            jerk_cost_rows(&quad, 0.1, &JerkCostConfig::default())
                .unwrap()
                .abs()
                < 1e-9
        );
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let cfg = JerkCostConfig::default();
        let rows = vec![[0.0; 3]; 20];
        assert!(matches!(
            jerk_cost_rows(&rows, 0.03, &cfg),
            Err(Error::DeltaTNotMultiple { .. })
        ));
        assert!(matches!(
            jerk_cost_rows(&rows, 0.1, &cfg),
            Ok(c) if c == 0.0
        ));
        assert!(matches!(
            jerk_cost_rows(&rows[..6], 0.1, &cfg),
            Err(Error::TooShort { needed: 7, .. })
        ));
        assert!(matches!(
            jerk_cost(&[0.0; 10], 3, 0.1, &cfg),
            Err(Error::WrongLength { .. })
        ));
        let mut flat = vec![0.0; 60];
        flat[7] = f64::NAN;
        assert!(matches!(
            jerk_cost(&flat, 3, 0.1, &cfg),
            Err(Error::NonFinite { index: 7, .. })
        ));
        let bad = JerkCostConfig {
            delta_t: -0.2,
            ..Default::default()
        };
        assert!(matches!(
            jerk_cost(&[0.0; 60], 3, 0.1, &bad),
            Err(Error::InvalidParameter {
                field: "delta_t",
                ..
            })
        ));
        assert!(matches!(
            jerk_cost(&[0.0; 60], 3, f64::NAN, &cfg),
            Err(Error::InvalidParameter {
                field: "sample_dt",
                ..
            })
        ));
        let ragged = vec![vec![0.0; 3], vec![0.0; 2]];
        assert!(matches!(
            jerk_cost_rows(&ragged, 0.1, &cfg),
            Err(Error::WrongLength { .. })
        ));
    }
}
