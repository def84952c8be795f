//! Ordinary least squares of y on one covariate x (scipy `stats.linregress`), with the two-sided
//! t-test of the intercept: used to compare paired legibility differences at equal episode length
//! (the intercept of the difference regressed on the length difference).

use serde::{Deserialize, Serialize};

use super::special::student_t_sf;
use crate::error::{Error, Result, check_finite};

/// The fit y ≈ intercept + slope · x.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct LinearFit {
    /// Points used.
    pub n: usize,
    /// Slope.
    pub slope: f64,
    /// Intercept: y at x = 0.
    pub intercept: f64,
    /// Standard error of the slope (scipy's `stderr`).
    pub slope_stderr: f64,
    /// Standard error of the intercept (scipy's `intercept_stderr`).
    pub intercept_stderr: f64,
    /// Two-sided p-value of intercept = 0 (Student t, n − 2 degrees of freedom).
    pub intercept_p: f64,
    /// Two-sided p-value of slope = 0 (scipy's `pvalue`).
    pub slope_p: f64,
}

/// Least-squares line through `(x[i], y[i])`.
///
/// # Errors
/// Fewer than 3 points (no residual degree of freedom); length mismatch; non-finite values; all
/// `x` equal (the slope is undefined).
pub fn linear_fit(x: &[f64], y: &[f64]) -> Result<LinearFit> {
    if x.len() != y.len() {
        return Err(Error::LengthMismatch {
            what: "y",
            expected: x.len(),
            found: y.len(),
        });
    }
    if x.len() < 3 {
        return Err(Error::TooFew {
            what: "x",
            needed: 3,
            found: x.len(),
        });
    }
    check_finite("x", x)?;
    check_finite("y", y)?;
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxx += (a - mx) * (a - mx);
        sxy += (a - mx) * (b - my);
        syy += (b - my) * (b - my);
    }
    if sxx <= 0.0 {
        return Err(Error::Degenerate {
            what: "linear fit",
            reason: "every x is the same".into(),
        });
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let df = n - 2.0;
    // Residual variance; clamped at 0 against rounding for an exact fit.
    let s2 = ((syy - slope * sxy) / df).max(0.0);
    let slope_stderr = (s2 / sxx).sqrt();
    let intercept_stderr = (s2 * (1.0 / n + mx * mx / sxx)).sqrt();
    let p = |est: f64, se: f64| {
        if se > 0.0 {
            (2.0 * student_t_sf((est / se).abs(), df)).min(1.0)
        } else if est == 0.0 {
            1.0
        } else {
            0.0
        }
    };
    Ok(LinearFit {
        n: x.len(),
        slope,
        intercept,
        slope_stderr,
        intercept_stderr,
        intercept_p: p(intercept, intercept_stderr),
        slope_p: p(slope, slope_stderr),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// ```python
    /// # scipy 1.17.1
    /// from scipy import stats; import numpy as np
    /// x=np.array([-12.,-3,0,4,7,9,15,-6,2,11]); y=np.array([0.05,0.12,0.08,0.21,0.15,0.3,0.41,-0.02,0.1,0.33])
    /// r=stats.linregress(x,y); p=2*stats.t.sf(abs(r.intercept/r.intercept_stderr),len(x)-2)
    /// # slope 0.014799869302401566, intercept 0.13304035288351576, intercept_stderr 0.021788740308519593,
    /// # stderr 0.002632611881242092, intercept p 0.0002875887318510847, pvalue 0.0004974854252979764
    /// ```
    #[test]
    fn matches_scipy_linregress() {
        let x = [-12.0, -3.0, 0.0, 4.0, 7.0, 9.0, 15.0, -6.0, 2.0, 11.0];
        let y = [0.05, 0.12, 0.08, 0.21, 0.15, 0.3, 0.41, -0.02, 0.1, 0.33];
        let f = linear_fit(&x, &y).unwrap();
        assert_relative_eq!(f.slope, 0.014799869302401566, max_relative = 1e-12);
        assert_relative_eq!(f.intercept, 0.13304035288351576, max_relative = 1e-12);
        assert_relative_eq!(
            f.intercept_stderr,
            0.021788740308519593,
            max_relative = 1e-10
        );
        assert_relative_eq!(f.slope_stderr, 0.002632611881242092, max_relative = 1e-10);
        assert_relative_eq!(f.intercept_p, 0.0002875887318510847, max_relative = 1e-6);
        assert_relative_eq!(f.slope_p, 0.0004974854252979764, max_relative = 1e-6);
    }

    #[test]
    fn an_exact_line_has_zero_errors() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let y: Vec<f64> = x.iter().map(|v| 0.5 - 2.0 * v).collect();
        let f = linear_fit(&x, &y).unwrap();
        assert_relative_eq!(f.slope, -2.0, epsilon = 1e-12);
        assert_relative_eq!(f.intercept, 0.5, epsilon = 1e-12);
        assert!(f.intercept_stderr < 1e-7 && f.intercept_p < 1e-6);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert!(matches!(
            linear_fit(&[1.0, 2.0], &[1.0, 2.0]),
            Err(Error::TooFew { needed: 3, .. })
        ));
        assert!(matches!(
            linear_fit(&[1.0, 2.0, 3.0], &[1.0, 2.0]),
            Err(Error::LengthMismatch { .. })
        ));
        assert!(matches!(
            linear_fit(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]),
            Err(Error::Degenerate { .. })
        ));
        assert!(matches!(
            linear_fit(&[1.0, f64::NAN, 3.0], &[1.0, 2.0, 3.0]),
            Err(Error::NonFinite { what: "x", .. })
        ));
    }
}
