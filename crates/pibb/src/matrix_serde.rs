//! Serde of the covariance matrices in a saved PI^BB state, in nalgebra's own format
//! (`[data (column-major), nrows, ncols]`), read with the shape checked before a matrix is built.
//!
//! nalgebra 0.35's `Deserialize` for a dynamic matrix compares `nrows · ncols` with the data's
//! length without checking the product: a hostile shape such as 2³² × 2³² overflows it, which
//! panics in a debug build and wraps to 0 in a release build, so an empty list would then be
//! accepted as a 2³² × 2³² matrix. Here the product is checked and a mismatch is a serde error
//! naming the shape and the number of values (serde_json adds the line and column).

use nalgebra::DMatrix;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// nalgebra's format, unchanged.
pub(crate) fn serialize<S: Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
    m.serialize(s)
}

/// `[data, nrows, ncols]` with `nrows · ncols = data.len()`, checked.
pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DMatrix<f64>, D::Error> {
    let (data, nrows, ncols): (Vec<f64>, usize, usize) = Deserialize::deserialize(d)?;
    match nrows.checked_mul(ncols) {
        Some(n) if n == data.len() => Ok(DMatrix::from_vec(nrows, ncols, data)),
        Some(n) => Err(D::Error::custom(format!(
            "a {nrows} × {ncols} matrix needs {n} values, the data has {}",
            data.len()
        ))),
        None => Err(D::Error::custom(format!(
            "a {nrows} × {ncols} matrix has more entries than usize can count (the data has {})",
            data.len()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, Deserialize, Debug, PartialEq)]
    struct M(#[serde(with = "super")] DMatrix<f64>);

    #[test]
    fn round_trips_in_nalgebras_format() {
        let m = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let text = serde_json::to_string(&M(m.clone())).unwrap();
        assert_eq!(text, serde_json::to_string(&m).unwrap());
        assert_eq!(serde_json::from_str::<M>(&text).unwrap().0, m);
    }

    #[test]
    fn shapes_that_do_not_fit_the_data_are_errors_not_panics() {
        let e = serde_json::from_str::<M>("[[], 4294967296, 4294967296]")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a 4294967296 × 4294967296 matrix has more entries than usize can count"),
            "{e}"
        );
        let e = serde_json::from_str::<M>("[[1.0, 2.0], 2, 2]")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a 2 × 2 matrix needs 4 values, the data has 2"),
            "{e}"
        );
    }
}
