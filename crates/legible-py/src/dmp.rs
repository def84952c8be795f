//! `legible.dmp`' native part: the dynamic movement primitive of crate `dmp` (Ijspeert-style,
//! dmpbbo's formulation) with numpy in and out: build, train on a demonstration, set the
//! weights θ, integrate (RK4 or Euler), and its exact JSON form.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::envs::{ArrayIn, count, merged, vector};
use crate::error::{Error, Result};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Dmp>()?;
    Ok(())
}

/// The rows of a 2-D array (copied).
fn rows(what: &'static str, a: &ArrayIn<'_>) -> Result<Vec<Vec<f64>>> {
    let v = a.as_array();
    if v.ndim() != 2 {
        return Err(Error::Shape {
            what,
            expected: "(n, D)",
            found: v.shape().to_vec(),
        });
    }
    Ok(v.rows().into_iter().map(|r| r.to_vec()).collect())
}

fn integrator(name: &str) -> Result<::dmp::Integrator> {
    match name {
        "rk4" => Ok(::dmp::Integrator::Rk4),
        "euler" => Ok(::dmp::Integrator::Euler),
        other => Err(Error::InvalidOption {
            what: "integrator",
            value: format!("{other:?}"),
            reason: "\"rk4\" or \"euler\"",
        }),
    }
}

fn config(config_json: Option<&str>) -> Result<::dmp::DmpConfig> {
    merged(::dmp::DmpConfig::default(), config_json, "DmpConfig")
}

/// A trajectory as a dict of arrays.
fn trajectory<'py>(py: Python<'py>, t: &::dmp::Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let (n, d) = (t.len(), t.n_dims());
    let m = |v: &[f64]| PyArray1::from_vec(py, v.to_vec()).reshape([n, d]);
    let out = PyDict::new(py);
    out.set_item("times", PyArray1::from_vec(py, t.times().to_vec()))?;
    out.set_item("positions", m(t.positions())?)?;
    out.set_item("velocities", m(t.velocities())?)?;
    out.set_item("accelerations", m(t.accelerations())?)?;
    Ok(out)
}

/// A dynamic movement primitive (dmpbbo's formulation; Busch et al.'s joint-space policy):
/// a critically damped spring from ``start`` to ``goal`` over ``tau`` s, shaped by a forcing
/// term of ``n_basis`` radial basis functions per dimension with weights θ (D × B,
/// dimension-major, zero at first).
///
/// Args:
///     start, goal: ``(D,)``.
///     tau: the duration (s, > 0).
///     config_json: a JSON object deep-merged into ``DmpConfig``'s defaults (``alpha`` 20,
///         ``beta`` 5, ``alpha_s`` 4, ``n_basis`` 3, ``intersection_height`` 0.7).
///
/// Raises:
///     ValueError: a bad config, lengths that differ, a non-finite value, tau <= 0.
#[pyclass(module = "legible._native", name = "Dmp")]
#[derive(Debug)]
pub(crate) struct Dmp(::dmp::Dmp);

#[pymethods]
impl Dmp {
    #[new]
    #[pyo3(signature = (start, goal, tau, config_json = None))]
    fn new(
        start: ArrayIn<'_>,
        goal: ArrayIn<'_>,
        tau: f64,
        config_json: Option<&str>,
    ) -> Result<Self> {
        let (s, g) = (vector("start", &start)?, vector("goal", &goal)?);
        Ok(Self(::dmp::Dmp::new(config(config_json)?, &s, &g, tau)?))
    }

    /// A DMP trained on a demonstration: ``times`` ``(n,)`` (strictly increasing), ``positions``
    /// ``(n, D)``; velocities and accelerations by finite differences; ridge ``regularisation``
    /// >= 0. Start, goal and tau come from the demonstration.
    ///
    /// Raises:
    ///     ValueError: wrong shapes, unsorted times, NaN, a bad config.
    #[staticmethod]
    #[pyo3(signature = (times, positions, regularisation = 0.0, config_json = None))]
    fn train(
        times: ArrayIn<'_>,
        positions: ArrayIn<'_>,
        regularisation: f64,
        config_json: Option<&str>,
    ) -> Result<Self> {
        let t = vector("times", &times)?;
        let p = rows("positions", &positions)?;
        Ok(Self(::dmp::Dmp::train(
            &config(config_json)?,
            &t,
            &p,
            regularisation,
        )?))
    }

    /// Integrates ``n_samples`` samples ``dt`` apart from t = 0 with ``integrator`` ``"rk4"``
    /// (default) or ``"euler"`` (dmpbbo's). Returns ``{"times" (n,), "positions",
    /// "velocities", "accelerations"}`` (each ``(n, D)``).
    ///
    /// Raises:
    ///     ValueError: ``dt`` <= 0, too many samples, an unknown integrator.
    #[pyo3(signature = (dt, n_samples, integrator = "rk4"))]
    fn integrate<'py>(
        &self,
        py: Python<'py>,
        dt: f64,
        n_samples: &Bound<'py, PyAny>,
        integrator: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = count("n_samples", n_samples)?;
        let integ = self::integrator(integrator)?;
        let dmp = &self.0;
        let t = py
            .detach(|| dmp.integrate(dt, n, integ))
            .map_err(Error::from)?;
        trajectory(py, &t)
    }

    /// Integrates from 0 to ``duration`` s at spacing ``dt`` (``round(duration / dt) + 1``
    /// samples); as :meth:`integrate`.
    #[pyo3(signature = (duration, dt, integrator = "rk4"))]
    fn integrate_duration<'py>(
        &self,
        py: Python<'py>,
        duration: f64,
        dt: f64,
        integrator: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let integ = self::integrator(integrator)?;
        let dmp = &self.0;
        let t = py
            .detach(|| dmp.integrate_duration(duration, dt, integ))
            .map_err(Error::from)?;
        trajectory(py, &t)
    }

    /// The weights θ, flat ``(D * B,)``, dimension-major.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.0.weights().to_vec())
    }

    /// Sets θ (``D * B`` finite values; on an error the DMP is unchanged).
    #[setter]
    fn set_weights(&mut self, w: ArrayIn<'_>) -> Result<()> {
        Ok(self.0.set_weights(&vector("weights", &w)?)?)
    }

    /// The start y0, ``(D,)``.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.0.start().to_vec())
    }

    /// Sets the start (``D`` finite values).
    #[setter]
    fn set_start(&mut self, v: ArrayIn<'_>) -> Result<()> {
        Ok(self.0.set_start(&vector("start", &v)?)?)
    }

    /// The goal g, ``(D,)``.
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.0.goal().to_vec())
    }

    /// Sets the goal (``D`` finite values).
    #[setter]
    fn set_goal(&mut self, v: ArrayIn<'_>) -> Result<()> {
        Ok(self.0.set_goal(&vector("goal", &v)?)?)
    }

    /// The duration tau (s).
    #[getter]
    fn tau(&self) -> f64 {
        self.0.tau()
    }

    /// Sets tau (finite, > 0).
    #[setter]
    fn set_tau(&mut self, tau: f64) -> Result<()> {
        Ok(self.0.set_tau(tau)?)
    }

    /// D, the number of dimensions.
    #[getter]
    fn n_dims(&self) -> usize {
        self.0.n_dims()
    }

    /// B, basis functions per dimension.
    #[getter]
    fn n_basis(&self) -> usize {
        self.0.n_basis()
    }

    /// D * B.
    #[getter]
    fn n_weights(&self) -> usize {
        self.0.n_weights()
    }

    /// The phase s(t) = exp(-alpha_s t / tau).
    fn phase(&self, t: f64) -> f64 {
        self.0.phase(t)
    }

    /// The forcing term at phase ``s``, ``(D,)``.
    fn forcing<'py>(&self, py: Python<'py>, s: f64) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.0.forcing(s))
    }

    /// The DMP as JSON (config, tau, start, goal, weights; every float round-trips exactly).
    fn to_json(&self) -> Result<String> {
        serde_json::to_string(&self.0).map_err(|e| Error::Config {
            what: "Dmp",
            message: e.to_string(),
        })
    }

    /// A DMP from :meth:`to_json` output, validated.
    ///
    /// Raises:
    ///     ValueError: not a valid DMP (serde's or the validation's message).
    #[staticmethod]
    fn from_json(json: &str) -> Result<Self> {
        serde_json::from_str(json)
            .map(Self)
            .map_err(|e| Error::Config {
                what: "Dmp",
                message: e.to_string(),
            })
    }

    fn __repr__(&self) -> String {
        format!(
            "Dmp(n_dims={}, n_basis={}, tau={})",
            self.0.n_dims(),
            self.0.n_basis(),
            self.0.tau()
        )
    }
}
