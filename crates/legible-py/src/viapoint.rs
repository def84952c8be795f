//! `legible.viapoint`' native part: Busch's viapoint policy (crate `viapoint`: a minimum-jerk
//! path from S to G through a viapoint set by θ = (r, α)), its samples on numpy arrays, the
//! jerk cost of Busch Eq. 1 and the minimum-jerk straight line.

use nalgebra::Vector3;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::envs::{ArrayIn, count, point, vector};

/// The most samples `min_jerk_line` makes (as `ViapointPolicy::n_samples` allows).
const MAX_SAMPLES: usize = 50_000_000;
use crate::error::{Error, Result};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("VIAPOINT_N_PARAMS", ::viapoint::N_PARAMS)?;
    m.add_function(wrap_pyfunction!(jerk_cost, m)?)?;
    m.add_function(wrap_pyfunction!(min_jerk_line, m)?)?;
    m.add_class::<ViapointPolicy>()?;
    Ok(())
}

/// `(n, 3)` float64 array of vectors.
fn points_array<'py>(py: Python<'py>, p: &[Vector3<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = p.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
    PyArray1::from_vec(py, flat).reshape([p.len(), 3])
}

fn vec3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, vec![v.x, v.y, v.z])
}

/// The jerk cost of Busch Eq. 1 (its energy term): the trajectory ``positions`` ``(n, D)``,
/// sampled every ``sample_dt`` s, read every ``delta_t / sample_dt`` samples (an integer), third
/// forward differences at ``delta_t``, summed over steps and dimensions as ``norm``: ``"abs"``
/// (the paper's, default), ``"squared"`` or ``"euclidean"``. Not multiplied by any time step.
///
/// Raises:
///     ValueError: a wrong shape, NaN, a ``delta_t`` that is not a multiple of ``sample_dt``,
///         fewer samples than the differences need, an unknown ``norm``.
#[pyfunction]
#[pyo3(signature = (positions, sample_dt, delta_t = 0.2, norm = "abs"))]
fn jerk_cost(positions: ArrayIn<'_>, sample_dt: f64, delta_t: f64, norm: &str) -> Result<f64> {
    let v = positions.as_array();
    if v.ndim() != 2 || v.shape()[1] == 0 {
        return Err(Error::Shape {
            what: "positions",
            expected: "(n, D)",
            found: v.shape().to_vec(),
        });
    }
    let norm = match norm {
        "abs" => ::viapoint::JerkNorm::Abs,
        "squared" => ::viapoint::JerkNorm::Squared,
        "euclidean" => ::viapoint::JerkNorm::Euclidean,
        other => {
            return Err(Error::InvalidOption {
                what: "norm",
                value: format!("{other:?}"),
                reason: "\"abs\", \"squared\" or \"euclidean\"",
            });
        }
    };
    let flat: Vec<f64> = v.iter().copied().collect();
    let cfg = ::viapoint::JerkCostConfig { delta_t, norm };
    Ok(::viapoint::jerk_cost(&flat, v.shape()[1], sample_dt, &cfg)?)
}

/// `(times (n,), positions (n, 3))`.
type TimesPositions<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// The minimum-jerk straight line from ``a`` to ``b`` ``(3,)``: ``n`` samples ``dt`` apart;
/// returns ``(times (n,), positions (n, 3))``.
///
/// Raises:
///     ValueError: a wrong shape.
#[pyfunction]
fn min_jerk_line<'py>(
    py: Python<'py>,
    a: ArrayIn<'py>,
    b: ArrayIn<'py>,
    n: &Bound<'py, PyAny>,
    dt: f64,
) -> PyResult<TimesPositions<'py>> {
    let (a, b) = (point("a", &a)?, point("b", &b)?);
    let n = count("n", n)?;
    if n > MAX_SAMPLES {
        return Err(Error::InvalidOption {
            what: "n",
            value: n.to_string(),
            reason: "at most 5e7 samples",
        }
        .into());
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::InvalidOption {
            what: "dt",
            value: dt.to_string(),
            reason: "finite and > 0",
        }
        .into());
    }
    if let Some(v) = a.iter().chain(&b).find(|v| !v.is_finite()) {
        return Err(Error::InvalidOption {
            what: "a, b",
            value: v.to_string(),
            reason: "finite coordinates",
        }
        .into());
    }
    let (t, p) = ::viapoint::min_jerk_line(a, b, n, dt);
    Ok((
        PyArray1::from_vec(py, t),
        PyArray1::from_vec(py, p.as_flattened().to_vec()).reshape([p.len(), 3])?,
    ))
}

/// Busch et al.'s viapoint policy: a minimum-jerk path from ``start`` to ``goal`` over
/// ``duration`` s through a viapoint at the middle of S-G, offset by ``r = theta[0]`` (m) in
/// the direction ``alpha = theta[1]`` (rad) around the S-G axis (0 = towards ``up``).
///
/// Args:
///     start, goal: ``(3,)``.
///     duration: T (s, > 0).
///     up: the reference direction of alpha = 0 (default +z); not parallel to S-G.
///
/// Raises:
///     ValueError: non-finite points, S = G, ``up`` parallel to S-G, T <= 0.
#[pyclass(module = "legible._native", name = "ViapointPolicy")]
#[derive(Debug)]
pub(crate) struct ViapointPolicy(::viapoint::ViapointPolicy);

#[pymethods]
impl ViapointPolicy {
    #[new]
    #[pyo3(signature = (start, goal, duration, up = None))]
    fn new(
        start: ArrayIn<'_>,
        goal: ArrayIn<'_>,
        duration: f64,
        up: Option<ArrayIn<'_>>,
    ) -> Result<Self> {
        let s = Vector3::from(point("start", &start)?);
        let g = Vector3::from(point("goal", &goal)?);
        let mut p = ::viapoint::ViapointPolicy::new(s, g, duration)?;
        if let Some(up) = up {
            p.up = Vector3::from(point("up", &up)?);
            p.validate()?;
        }
        Ok(Self(p))
    }

    /// The viapoint of ``theta = (r, alpha)``, ``(3,)``.
    fn viapoint<'py>(
        &self,
        py: Python<'py>,
        theta: ArrayIn<'py>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let th = vector("theta", &theta)?;
        Ok(vec3(py, &self.0.viapoint(&th)?))
    }

    /// The state at time ``t``: ``{"position", "velocity", "acceleration", "jerk"}``, each
    /// ``(3,)``.
    fn state_at<'py>(
        &self,
        py: Python<'py>,
        theta: ArrayIn<'py>,
        t: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let th = vector("theta", &theta)?;
        let s = self.0.state_at(&th, t).map_err(Error::from)?;
        let d = PyDict::new(py);
        d.set_item("position", vec3(py, &s.position))?;
        d.set_item("velocity", vec3(py, &s.velocity))?;
        d.set_item("acceleration", vec3(py, &s.acceleration))?;
        d.set_item("jerk", vec3(py, &s.jerk))?;
        Ok(d)
    }

    /// The path of ``theta`` sampled every ``dt`` s from 0 to T: ``{"times" (n,), "positions",
    /// "velocities", "accelerations", "jerks"}`` (each ``(n, 3)``).
    ///
    /// Raises:
    ///     ValueError: a bad ``theta`` or ``dt``.
    fn sample<'py>(
        &self,
        py: Python<'py>,
        theta: ArrayIn<'py>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let th = vector("theta", &theta)?;
        let tr = self.0.sample(&th, dt).map_err(Error::from)?;
        let d = PyDict::new(py);
        d.set_item("times", PyArray1::from_vec(py, tr.times))?;
        d.set_item("positions", points_array(py, &tr.positions)?)?;
        d.set_item("velocities", points_array(py, &tr.velocities)?)?;
        d.set_item("accelerations", points_array(py, &tr.accelerations)?)?;
        d.set_item("jerks", points_array(py, &tr.jerks)?)?;
        Ok(d)
    }

    /// The number of samples ``sample(theta, dt)`` gives.
    fn n_samples(&self, dt: f64) -> Result<usize> {
        Ok(self.0.n_samples(dt)?)
    }

    /// S, ``(3,)``.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.0.start)
    }

    /// G, ``(3,)``.
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.0.goal)
    }

    /// T (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.0.duration
    }

    fn __repr__(&self) -> String {
        format!(
            "ViapointPolicy(start={:?}, goal={:?}, duration={})",
            self.0.start.as_slice(),
            self.0.goal.as_slice(),
            self.0.duration
        )
    }
}
