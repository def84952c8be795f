//! [`Matrix`]: the row-major `T × dim` arrays every per-step dataset of a demo is stored as.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, bad_value};

/// A row-major `n_rows × dim` matrix of f64: one row per time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Matrix {
    pub(crate) dim: usize,
    pub(crate) values: Vec<f64>,
}

impl Matrix {
    /// A matrix of rows of width `dim` from row-major `values`.
    ///
    /// Errors if `dim` is 0 or `values.len()` is not a multiple of `dim`.
    pub fn new(dim: usize, values: Vec<f64>) -> Result<Self> {
        if dim == 0 {
            return Err(bad_value(
                Path::new(""),
                None,
                "matrix",
                "row width (dim) is 0".into(),
            ));
        }
        if !values.len().is_multiple_of(dim) {
            return Err(Error::LengthMismatch {
                file: PathBuf::new(),
                demo: None,
                key: "matrix".into(),
                what: "a multiple of dim values; values",
                expected: values.len().div_ceil(dim) * dim,
                found: values.len(),
            });
        }
        Ok(Self { dim, values })
    }

    /// An empty matrix with rows of width `dim` (0 is allowed here; [`crate::Demo::validate`]
    /// refuses it).
    pub fn with_dim(dim: usize) -> Self {
        Self {
            dim,
            values: Vec::new(),
        }
    }

    /// A matrix from rows, all of width `dim`.
    ///
    /// Errors naming the first row of a different width.
    pub fn from_rows<R: AsRef<[f64]>>(dim: usize, rows: &[R]) -> Result<Self> {
        let mut m = Self::with_dim(dim);
        for (i, r) in rows.iter().enumerate() {
            let r = r.as_ref();
            if r.len() != dim {
                return Err(Error::LengthMismatch {
                    file: PathBuf::new(),
                    demo: None,
                    key: format!("matrix row {i}"),
                    what: "columns",
                    expected: dim,
                    found: r.len(),
                });
            }
            m.values.extend_from_slice(r);
        }
        Ok(m)
    }

    /// Appends one row. Errors if its width is not [`Self::dim`].
    pub fn push_row(&mut self, row: &[f64]) -> Result<()> {
        if row.len() != self.dim {
            return Err(Error::LengthMismatch {
                file: PathBuf::new(),
                demo: None,
                key: format!("matrix row {}", self.n_rows()),
                what: "columns",
                expected: self.dim,
                found: row.len(),
            });
        }
        self.values.extend_from_slice(row);
        Ok(())
    }

    /// Row width.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of rows (time steps).
    pub fn n_rows(&self) -> usize {
        self.values.len().checked_div(self.dim).unwrap_or(0)
    }

    /// Row `i`, or `None` past the end.
    pub fn row(&self, i: usize) -> Option<&[f64]> {
        let start = i.checked_mul(self.dim)?;
        self.values.get(start..start + self.dim)
    }

    /// The rows, in order.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        self.values.chunks_exact(self.dim.max(1))
    }

    /// All values, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.values
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_rows_and_errors() {
        let m = Matrix::from_rows(2, &[[1.0, 2.0], [3.0, 4.0]]).unwrap();
        assert_eq!(m.n_rows(), 2);
        assert_eq!(m.row(1), Some(&[3.0, 4.0][..]));
        assert_eq!(m.row(2), None);
        assert!(Matrix::new(0, vec![]).is_err());
        assert!(matches!(
            Matrix::new(3, vec![1.0; 4]),
            Err(Error::LengthMismatch { found: 4, .. })
        ));
        assert!(Matrix::from_rows(2, &[vec![1.0], vec![2.0, 3.0]]).is_err());
    }
}
