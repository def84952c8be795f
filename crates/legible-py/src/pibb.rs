//! `legible.pibb`' native part: the PI^BB optimiser (crate `pibb`) with ask/tell on numpy
//! arrays, its exact JSON state (`to_json`/`from_json`, `save_json`/`load_json`) and
//! `minimize` with a Python cost function (called with the GIL held; its exceptions
//! propagate).

use nalgebra::DMatrix;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::envs::{ArrayIn, count, merged, vector};
use crate::error::{Error, Result};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PiBB>()?;
    Ok(())
}

/// A `(rows, cols)` float64 array of a list of rows.
fn rows_array<'py>(py: Python<'py>, rows: &[Vec<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cols = rows.first().map_or(0, Vec::len);
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), cols])
}

/// A (square) nalgebra matrix as a row-major `(n, m)` array.
fn matrix_array<'py>(py: Python<'py>, m: &DMatrix<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (r, c) = m.shape();
    let flat: Vec<f64> = (0..r)
        .flat_map(|i| (0..c).map(move |j| m[(i, j)]))
        .collect();
    PyArray1::from_vec(py, flat).reshape([r, c])
}

/// An update record as a dict of float64 arrays.
fn record_dict<'py>(py: Python<'py>, r: &::pibb::UpdateRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("update", r.update)?;
    d.set_item("mean", PyArray1::from_vec(py, r.mean.clone()))?;
    d.set_item("covariance", matrix_array(py, &r.covariance)?)?;
    d.set_item("samples", rows_array(py, &r.samples)?)?;
    d.set_item("costs", PyArray1::from_vec(py, r.costs.clone()))?;
    d.set_item("weights", PyArray1::from_vec(py, r.weights.clone()))?;
    d.set_item("new_mean", PyArray1::from_vec(py, r.new_mean.clone()))?;
    d.set_item("new_covariance", matrix_array(py, &r.new_covariance)?)?;
    Ok(d)
}

/// PI^BB (Busch et al. Appendix 1; Stulp and Sigaud's black-box PI²) as ask/tell: ``ask()``
/// gives K samples θ_k ~ N(θ, Σ), ``tell(costs)`` updates θ (Eq. 6-7) and Σ. The state is a
/// plain value: ``to_json()`` / ``from_json()`` restore it bit for bit, so a run can stop
/// between ``ask`` and ``tell`` (a person evaluating the samples for hours) and resume.
///
/// Args:
///     theta0: the initial mean ``(D,)``.
///     covariance: an initial covariance ``(D, D)`` (symmetric positive definite); default
///         ``sigma0 * I``.
///     config_json: a JSON object deep-merged into ``PiBBConfig``'s defaults (``n_samples``
///         8, ``sigma0`` 5.0, ``lambda`` 0.9, ``eliteness`` 10.0, ``decay`` ``"Lambda"``,
///         ``seed`` 0).
///
/// Raises:
///     ValueError: a bad config, a non-finite or wrong-sized theta0 or covariance.
#[pyclass(module = "legible._native", name = "PiBB")]
#[derive(Debug)]
pub(crate) struct PiBB(::pibb::PiBB);

#[pymethods]
impl PiBB {
    #[new]
    #[pyo3(signature = (theta0, covariance = None, config_json = None))]
    fn new(
        theta0: ArrayIn<'_>,
        covariance: Option<ArrayIn<'_>>,
        config_json: Option<&str>,
    ) -> Result<Self> {
        let cfg = merged(::pibb::PiBBConfig::default(), config_json, "PiBBConfig")?;
        let theta0 = vector("theta0", &theta0)?;
        let opt = match covariance {
            None => ::pibb::PiBB::new(cfg, theta0)?,
            Some(c) => {
                let v = c.as_array();
                let n = theta0.len();
                if v.shape() != [n, n] {
                    return Err(Error::Shape {
                        what: "covariance",
                        expected: "(D, D)",
                        found: v.shape().to_vec(),
                    });
                }
                let flat: Vec<f64> = v.iter().copied().collect();
                ::pibb::PiBB::with_covariance(cfg, theta0, DMatrix::from_row_slice(n, n, &flat))?
            }
        };
        Ok(Self(opt))
    }

    /// The K samples to evaluate next, ``(K, D)``. Asking again before ``tell`` returns the
    /// same pending samples (no new draws).
    fn ask<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = self.0.ask();
        rows_array(py, &s)
    }

    /// The samples awaiting their costs ``(K, D)``, or None.
    #[getter]
    fn pending_samples<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.0
            .pending_samples()
            .map(|s| rows_array(py, s))
            .transpose()
    }

    /// Updates θ and Σ from the costs ``(K,)`` of the pending samples, in ``ask`` order;
    /// returns the update record (``update``, ``mean``, ``covariance``, ``samples``,
    /// ``costs``, ``weights``, ``new_mean``, ``new_covariance``).
    ///
    /// Raises:
    ///     ValueError: no pending samples, not K costs, a NaN/inf cost (the optimiser is then
    ///         unchanged and the samples stay pending).
    fn tell<'py>(&mut self, py: Python<'py>, costs: ArrayIn<'py>) -> PyResult<Bound<'py, PyDict>> {
        let costs = vector("costs", &costs)?;
        let r = self.0.tell(&costs).map_err(Error::from)?;
        record_dict(py, &r)
    }

    /// Runs ``n_updates`` updates with ``cost(theta: ndarray (D,)) -> float``: each update
    /// evaluates the mean once, then the K samples, then tells (``n_updates * (K + 1)`` calls).
    /// An exception in ``cost`` stops the run and propagates (the optimiser keeps the last
    /// completed update; that update's samples stay pending).
    ///
    /// Returns:
    ///     ``{"mean_costs", "final_mean", "best_theta", "best_cost", "n_evaluations",
    ///     "updates": (first, end)}``.
    ///
    /// Raises:
    ///     ValueError: a cost that is NaN or infinite (the Rust message).
    fn minimize<'py>(
        &mut self,
        py: Python<'py>,
        cost: Bound<'py, PyAny>,
        n_updates: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n_updates = count("n_updates", n_updates)?;
        let mut failure: Option<PyErr> = None;
        let result = self.0.minimize(
            |theta| {
                if failure.is_some() {
                    return f64::NAN;
                }
                let arg = PyArray1::from_vec(py, theta.to_vec());
                match cost.call1((arg,)).and_then(|v| v.extract::<f64>()) {
                    Ok(c) => c,
                    Err(e) => {
                        failure = Some(e);
                        f64::NAN
                    }
                }
            },
            n_updates,
        );
        if let Some(e) = failure {
            return Err(e);
        }
        let r = result.map_err(Error::from)?;
        let d = PyDict::new(py);
        d.set_item("mean_costs", PyArray1::from_vec(py, r.mean_costs))?;
        d.set_item("final_mean", PyArray1::from_vec(py, r.final_mean))?;
        d.set_item("best_theta", PyArray1::from_vec(py, r.best_theta))?;
        d.set_item("best_cost", r.best_cost)?;
        d.set_item("n_evaluations", r.n_evaluations)?;
        d.set_item("updates", (r.updates.start, r.updates.end))?;
        Ok(d)
    }

    /// The current mean θ, ``(D,)``.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.0.mean().to_vec())
    }

    /// The current covariance Σ, ``(D, D)``.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_array(py, self.0.covariance())
    }

    /// Completed updates.
    #[getter]
    fn n_updates(&self) -> usize {
        self.0.n_updates()
    }

    /// The dimension D of θ.
    #[getter]
    fn dim(&self) -> usize {
        self.0.dim()
    }

    /// The configuration, as JSON.
    #[getter]
    fn config_json(&self) -> Result<String> {
        serde_json::to_string(self.0.config()).map_err(|e| Error::Config {
            what: "PiBBConfig",
            message: e.to_string(),
        })
    }

    /// One record per completed update, oldest first (as ``tell`` returns them).
    fn history<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.0
            .history()
            .iter()
            .map(|r| record_dict(py, r))
            .collect()
    }

    /// The whole state as JSON (every f64 round-trips exactly).
    fn to_json(&self) -> String {
        self.0.to_json()
    }

    /// An optimiser from ``to_json`` output, validated.
    ///
    /// Raises:
    ///     ValueError: not a valid PI^BB state (serde's or the validation's message).
    #[staticmethod]
    fn from_json(json: &str) -> Result<Self> {
        ::pibb::PiBB::from_json(json).map(Self).map_err(|e| {
            // A state that parses but does not validate already carries pibb's
            // "invalid PI^BB state: …"; a JSON error does not.
            let message = e.to_string();
            let prefix = "invalid PI^BB state: ";
            Error::Config {
                what: "PI^BB state",
                message: message.strip_prefix(prefix).unwrap_or(&message).to_string(),
            }
        })
    }

    /// Writes the state as JSON to ``path`` atomically (a temporary file, synced, renamed).
    ///
    /// Raises:
    ///     OSError: the file cannot be written.
    fn save_json(&self, path: std::path::PathBuf) -> Result<()> {
        Ok(self.0.save_json(path)?)
    }

    /// Reads a state written by ``save_json``.
    ///
    /// Raises:
    ///     FileNotFoundError: no such file. ValueError: not a valid state.
    #[staticmethod]
    fn load_json(path: std::path::PathBuf) -> Result<Self> {
        Ok(Self(::pibb::PiBB::load_json(path)?))
    }

    fn __repr__(&self) -> String {
        format!(
            "PiBB(dim={}, n_samples={}, n_updates={})",
            self.0.dim(),
            self.0.config().n_samples,
            self.0.n_updates()
        )
    }
}
