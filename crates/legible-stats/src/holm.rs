//! Holm–Bonferroni adjustment of a family of p-values (Holm 1979), as statsmodels'
//! `multipletests(p, method='holm')[1]`.
//!
//! With the m p-values sorted ascending, p₍₁₎ ≤ … ≤ p₍ₘ₎, the adjusted value of the k-th is
//! min(1, max_{j ≤ k} (m − j + 1) · p₍ⱼ₎): each is multiplied by the number of hypotheses not yet
//! rejected at its step, and the running maximum keeps the adjusted values in the order of the raw
//! ones. Rejecting where the adjusted p is below α controls the family-wise error rate at α under
//! any dependence between the tests.

use crate::error::{Error, Result, check_finite};

/// Holm-adjusted p-values of the family `p`, in the order given.
///
/// # Errors
/// Empty input (`Empty`), a non-finite value (`NonFinite`), a value outside [0, 1]
/// (`InvalidValue { field: "p" }`).
pub fn holm_adjust(p: &[f64]) -> Result<Vec<f64>> {
    if p.is_empty() {
        return Err(Error::Empty { what: "p" });
    }
    check_finite("p", p)?;
    if let Some(bad) = p.iter().find(|x| !(0.0..=1.0).contains(*x)) {
        return Err(Error::InvalidValue {
            field: "p",
            value: bad.to_string(),
            reason: "a p-value must lie in [0, 1]",
        });
    }
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]).then(a.cmp(&b)));
    let mut adjusted = vec![0.0; m];
    let mut running = 0.0f64;
    for (k, &i) in order.iter().enumerate() {
        running = running.max((m - k) as f64 * p[i]);
        adjusted[i] = running.min(1.0);
    }
    Ok(adjusted)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn matches_statsmodels_multipletests_holm() {
        // python3 -c "from statsmodels.stats.multitest import multipletests
        // for p in [[0.01, 0.04, 0.03, 0.005, 0.2, 0.04], [0.0625, 0.125, 0.0625, 0.0625],
        //           [0.5, 0.9, 0.7], [0.0078125, 0.0078125, 1.8e-36, 5.0e-69], [0.3]]:
        //     print([float(x) for x in multipletests(p, method='holm')[1]])"
        // (statsmodels 0.15.0) ->
        // [0.05, 0.12, 0.12, 0.03, 0.2, 0.12]
        // [0.25, 0.25, 0.25, 0.25]
        // [1.0, 1.0, 1.0]
        // [0.015625, 0.015625, 5.400000000000001e-36, 2e-68]
        // [0.3]
        // By hand, the first: sorted .005 .01 .03 .04 .04 .2 times 6 5 4 3 2 1 = .03 .05 .12 .12
        // .08 .2, running maximum .03 .05 .12 .12 .12 .2, back in the input order.
        let cases: [(&[f64], &[f64]); 5] = [
            (
                &[0.01, 0.04, 0.03, 0.005, 0.2, 0.04],
                &[0.05, 0.12, 0.12, 0.03, 0.2, 0.12],
            ),
            (&[0.0625, 0.125, 0.0625, 0.0625], &[0.25, 0.25, 0.25, 0.25]),
            (&[0.5, 0.9, 0.7], &[1.0, 1.0, 1.0]),
            (
                &[0.0078125, 0.0078125, 1.8e-36, 5.0e-69],
                &[0.015625, 0.015625, 5.400000000000001e-36, 2e-68],
            ),
            (&[0.3], &[0.3]),
        ];
        for (p, want) in cases {
            let got = holm_adjust(p).unwrap();
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(want) {
                assert_relative_eq!(*g, *w, max_relative = 1e-15);
            }
        }
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert_eq!(holm_adjust(&[]), Err(Error::Empty { what: "p" }));
        assert!(matches!(
            holm_adjust(&[0.1, f64::NAN]),
            Err(Error::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            holm_adjust(&[0.1, 1.5]),
            Err(Error::InvalidValue { field: "p", .. })
        ));
        assert!(matches!(
            holm_adjust(&[-0.1]),
            Err(Error::InvalidValue { field: "p", .. })
        ));
    }
}
