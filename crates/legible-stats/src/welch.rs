//! Welch's unequal-variance t-test (scipy `ttest_ind(x, y, equal_var=False)`, two-sided).

use super::{PMethod, TestResult, special::student_t_sf};
use crate::error::{Error, Result, check_finite};

/// Welch's t-test of equal means. `statistic` = (mean x − mean y) / sqrt(s²ₓ/nₓ + s²ᵧ/nᵧ) (sample variances,
/// ddof 1), `df` = Welch–Satterthwaite, p = 2 P(T_df > |t|).
///
/// # Errors
/// Fewer than 2 values in either sample; non-finite values; both samples constant (t undefined; scipy
/// returns NaN).
pub fn welch_t_test(x: &[f64], y: &[f64]) -> Result<TestResult> {
    for (what, v) in [("x", x), ("y", y)] {
        if v.len() < 2 {
            return Err(Error::TooFew {
                what,
                needed: 2,
                found: v.len(),
            });
        }
        check_finite(what, v)?;
    }
    let mv = |v: &[f64]| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        (
            m,
            v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0),
            n,
        )
    };
    let (mx, vx, nx) = mv(x);
    let (my, vy, ny) = mv(y);
    let (ax, ay) = (vx / nx, vy / ny);
    let se2 = ax + ay;
    if se2.is_nan() || se2 <= 0.0 {
        return Err(Error::Degenerate {
            what: "Welch's t-test",
            reason: "both samples have zero variance".into(),
        });
    }
    let t = (mx - my) / se2.sqrt();
    let df = se2 * se2 / (ax * ax / (nx - 1.0) + ay * ay / (ny - 1.0));
    let p = (2.0 * student_t_sf(t.abs(), df)).min(1.0);
    Ok(TestResult {
        statistic: t,
        p_value: p,
        method: PMethod::StudentT,
        df: Some(df),
        z: None,
    })
}
