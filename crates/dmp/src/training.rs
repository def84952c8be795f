//! Training a DMP from a demonstration by regularised least squares.
//!
//! With y0 = first sample, g = last sample and τ = duration (times are shifted so the demo starts at
//! t = 0), the target of the forcing function at every sample is
//!
//! ```text
//! f_target(s_i) = (τ²ÿ_i − α(β(g − y_i) − τẏ_i)) / s_i,       s_i = exp(−α_s t_i/τ),
//! ```
//!
//! and the weights of dimension d minimise Σ_i (f_target,d(s_i) − Σ_b g_b(s_i) θ_{d,b})² + λ‖θ_d‖²
//! (λ = `regularisation`), solved through the B×B normal equations by Cholesky. [`Dmp::train`]
//! estimates ẏ and ÿ by finite differences (second order, the same stencil as
//! `numpy.gradient(y, t, edge_order=2)`, applied twice); [`Dmp::train_with_derivatives`] takes them
//! from the caller. The DMP always starts at rest, so a demo with non-zero initial velocity is not
//! reproduced at its very start.

use nalgebra::{DMatrix, DVector};

use crate::config::DmpConfig;
use crate::dmp::Dmp;
use crate::error::{Error, Result, check_finite};

/// Second-order finite-difference derivative of `f` sampled at strictly increasing `t`
/// (interior: non-uniform central differences; ends: second-order one-sided), as
/// `numpy.gradient(f, t, edge_order=2)`. Needs at least 3 samples.
pub fn gradient(t: &[f64], f: &[f64]) -> Vec<f64> {
    let n = t.len();
    assert!(
        n >= 3 && f.len() == n,
        "gradient needs >= 3 matching samples"
    );
    let mut out = vec![0.0; n];
    for i in 1..n - 1 {
        let h1 = t[i] - t[i - 1];
        let h2 = t[i + 1] - t[i];
        out[i] = (h1 * h1 * f[i + 1] - h2 * h2 * f[i - 1] + (h2 * h2 - h1 * h1) * f[i])
            / (h1 * h2 * (h1 + h2));
    }
    let (h1, h2) = (t[1] - t[0], t[2] - t[1]);
    out[0] = -(2.0 * h1 + h2) / (h1 * (h1 + h2)) * f[0] + (h1 + h2) / (h1 * h2) * f[1]
        - h1 / (h2 * (h1 + h2)) * f[2];
    let (h1, h2) = (t[n - 2] - t[n - 3], t[n - 1] - t[n - 2]);
    out[n - 1] = h2 / (h1 * (h1 + h2)) * f[n - 3] - (h1 + h2) / (h1 * h2) * f[n - 2]
        + (2.0 * h2 + h1) / (h2 * (h1 + h2)) * f[n - 1];
    out
}

/// Validates a demo: `times` strictly increasing, ≥ 3 samples, rows of equal length D ≥ 1, all finite.
/// Returns D.
fn check_rows<P: AsRef<[f64]>>(
    field: &str,
    rows: &[P],
    n: usize,
    dims: Option<usize>,
) -> Result<usize> {
    if rows.len() != n {
        return Err(Error::WrongLength {
            field: field.to_string(),
            expected: n,
            got: rows.len(),
        });
    }
    let d = dims.unwrap_or_else(|| rows[0].as_ref().len());
    if d == 0 {
        return Err(Error::InvalidDemonstration {
            reason: format!("`{field}[0]` is empty (need >= 1 dimension)"),
        });
    }
    for (i, r) in rows.iter().enumerate() {
        let r = r.as_ref();
        if r.len() != d {
            return Err(Error::WrongLength {
                field: format!("{field}[{i}]"),
                expected: d,
                got: r.len(),
            });
        }
        check_finite(&format!("{field}[{i}]"), r)?;
    }
    Ok(d)
}

fn check_times(times: &[f64]) -> Result<()> {
    if times.len() < 3 {
        return Err(Error::InvalidDemonstration {
            reason: format!("need at least 3 samples, got {}", times.len()),
        });
    }
    check_finite("times", times)?;
    if let Some(i) = times.windows(2).position(|w| w[1] <= w[0]) {
        return Err(Error::InvalidDemonstration {
            reason: format!(
                "times must be strictly increasing: times[{}] = {} >= times[{}] = {}",
                i,
                times[i],
                i + 1,
                times[i + 1]
            ),
        });
    }
    Ok(())
}

impl Dmp {
    /// Trains a DMP on a demonstration (`times`, `positions`: one row of D values per sample),
    /// estimating velocities and accelerations by finite differences. `regularisation` λ ≥ 0.
    pub fn train<P: AsRef<[f64]>>(
        config: &DmpConfig,
        times: &[f64],
        positions: &[P],
        regularisation: f64,
    ) -> Result<Dmp> {
        check_times(times)?;
        let d = check_rows("positions", positions, times.len(), None)?;
        let n = times.len();
        let mut vel = vec![vec![0.0; d]; n];
        let mut acc = vec![vec![0.0; d]; n];
        for k in 0..d {
            let y: Vec<f64> = positions.iter().map(|r| r.as_ref()[k]).collect();
            let v = gradient(times, &y);
            let a = gradient(times, &v);
            for i in 0..n {
                vel[i][k] = v[i];
                acc[i][k] = a[i];
            }
        }
        Self::train_with_derivatives(config, times, positions, &vel, &acc, regularisation)
    }

    /// Trains a DMP from a demonstration with known velocities and accelerations (rows as
    /// `positions`). `regularisation` λ ≥ 0.
    pub fn train_with_derivatives<P: AsRef<[f64]>, V: AsRef<[f64]>, A: AsRef<[f64]>>(
        config: &DmpConfig,
        times: &[f64],
        positions: &[P],
        velocities: &[V],
        accelerations: &[A],
        regularisation: f64,
    ) -> Result<Dmp> {
        config.validate()?;
        check_times(times)?;
        let n = times.len();
        let d = check_rows("positions", positions, n, None)?;
        check_rows("velocities", velocities, n, Some(d))?;
        check_rows("accelerations", accelerations, n, Some(d))?;
        if !(regularisation.is_finite() && regularisation >= 0.0) {
            return Err(Error::InvalidParameter {
                field: "regularisation",
                value: regularisation,
                reason: "must be finite and >= 0",
            });
        }
        let t0 = times[0];
        let tau = times[n - 1] - t0;
        let start = positions[0].as_ref();
        let goal = positions[n - 1].as_ref();
        let mut dmp = Dmp::new(config.clone(), start, goal, tau)?;
        let nb = config.n_basis;
        let (alpha, beta) = (config.alpha, config.beta);

        // Design matrix Φ (n × B) and the normal matrix ΦᵀΦ + λI (shared by all dimensions).
        let mut phi = DMatrix::<f64>::zeros(n, nb);
        let mut s_all = vec![0.0; n];
        let mut row = vec![0.0; nb];
        for i in 0..n {
            let s = dmp.phase(times[i] - t0);
            s_all[i] = s;
            dmp.rbfn().activations_into(s, &mut row);
            for b in 0..nb {
                phi[(i, b)] = row[b];
            }
        }
        let mut normal = phi.transpose() * &phi;
        for b in 0..nb {
            normal[(b, b)] += regularisation;
        }
        let mut weights = vec![0.0; d * nb];
        let chol = normal.cholesky();
        for k in 0..d {
            let g = goal[k];
            let target = DVector::from_iterator(
                n,
                (0..n).map(|i| {
                    let y = positions[i].as_ref()[k];
                    let v = velocities[i].as_ref()[k];
                    let a = accelerations[i].as_ref()[k];
                    (tau * tau * a - alpha * (beta * (g - y) - tau * v)) / s_all[i]
                }),
            );
            let rhs = phi.transpose() * target;
            let w = match &chol {
                Some(c) => c.solve(&rhs),
                None => return Err(Error::SingularLeastSquares { dim: k }),
            };
            if w.iter().any(|x| !x.is_finite()) {
                return Err(Error::SingularLeastSquares { dim: k });
            }
            weights[k * nb..(k + 1) * nb].copy_from_slice(w.as_slice());
        }
        dmp.set_weights(&weights)?;
        Ok(dmp)
    }
}
