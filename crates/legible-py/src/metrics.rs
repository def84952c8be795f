//! `legible.metrics`: GLMM Eq. 8 and its normaliser, Dragan's goal posterior and legibility
//! (Eq. 1–3), Busch's trajectory completion, on numpy arrays. Every number is glmm-metrics' own:
//! the arrays are read in place (a copy only for a non-contiguous array) and passed to the Rust
//! functions unchanged, so the results are the Rust results bit for bit.

use std::borrow::Cow;

use glmm_metrics as gm;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::envs::{ArrayIn, point};
use crate::error::{Error, Result};

/// `GoalPosterior.curves`' result: the `(T, G)` probabilities and the `(T,)` prefix costs.
type Curves<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(distance_legibility, m)?)?;
    m.add_function(wrap_pyfunction!(start_term, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory_completion, m)?)?;
    m.add_function(wrap_pyfunction!(summarise_rollouts, m)?)?;
    m.add_class::<Eq8Normaliser>()?;
    m.add_class::<GoalPosterior>()?;
    Ok(())
}

/// The rows of an `(n, 3)` array as 3-D points (borrowed when the array is C-contiguous).
fn points<'a>(what: &'static str, a: &'a ArrayIn<'_>) -> Result<Cow<'a, [[f64; 3]]>> {
    let v = a.as_array();
    if v.ndim() != 2 || v.shape()[1] != 3 {
        return Err(Error::Shape {
            what,
            expected: "(n, 3)",
            found: v.shape().to_vec(),
        });
    }
    Ok(match v.to_slice() {
        Some(s) => Cow::Borrowed(s.as_chunks::<3>().0),
        None => Cow::Owned(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect()),
    })
}

/// A 1-D array (borrowed when contiguous).
fn vector<'a>(what: &'static str, a: &'a ArrayIn<'_>) -> Result<Cow<'a, [f64]>> {
    let v = a.as_array();
    if v.ndim() != 1 {
        return Err(Error::Shape {
            what,
            expected: "(n,)",
            found: v.shape().to_vec(),
        });
    }
    Ok(match v.to_slice() {
        Some(s) => Cow::Borrowed(s),
        None => Cow::Owned(v.iter().copied().collect()),
    })
}

/// A non-negative Python integer (anything with `__index__`: int, numpy integers).
fn index(what: &'static str, v: &Bound<'_, PyAny>) -> Result<usize> {
    v.extract::<usize>().map_err(|_| Error::NotAnIndex {
        what,
        value: v
            .repr()
            .map(|r| r.to_string())
            .unwrap_or_else(|_| "?".into()),
    })
}

/// A sequence of non-negative integers.
fn indices(what: &'static str, v: &Bound<'_, PyAny>) -> Result<Vec<usize>> {
    let not_a_sequence = || Error::NotAnIndex {
        what,
        value: v
            .repr()
            .map(|r| r.to_string())
            .unwrap_or_else(|_| "?".into()),
    };
    let it = v.try_iter().map_err(|_| not_a_sequence())?;
    it.map(|x| index(what, &x.map_err(|_| not_a_sequence())?))
        .collect()
}

/// A 2-D float64 array from a row-major Vec (numpy adopts the allocation).
fn matrix<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_vec(py, data).reshape([rows, cols])
}

/// GLMM Eq. 8, the distance legibility of a complete end-effector path:
/// ``sum_i sum_{g != target} ||goals[g] - path[i]|| / i`` (i counts from 1).
///
/// Args:
///     path: the end-effector positions, shape ``(n, 3)``.
///     goals: the goal positions, shape ``(G, 3)``.
///     target: the index of the target goal g* in ``goals``.
///
/// Returns:
///     The raw score (a float; higher is more legible). With one goal it is 0.
///
/// Raises:
///     ValueError: a wrong shape, an empty path or goal set, ``target`` out of range, a NaN or
///         infinite coordinate.
#[pyfunction]
fn distance_legibility(
    path: ArrayIn<'_>,
    goals: ArrayIn<'_>,
    target: &Bound<'_, PyAny>,
) -> Result<f64> {
    let path = points("path", &path)?;
    let goals = points("goals", &goals)?;
    let target = index("target", target)?;
    Ok(gm::distance_legibility(&path, &goals, target)?)
}

/// The start term of Eq. 8: the distances from ``path[0]`` to the non-target goals, summed, times
/// ``H_n = sum_{i<=n} 1/i`` (n = ``len(path)``): the Eq. 8 score of a path of the same length that
/// never left its start. ``distance_legibility - start_term`` is what the path's shape adds.
///
/// An empty path gives 0. Unlike the Rust function, which sums over every goal for a ``target``
/// out of range and lets NaN through, this one refuses both.
///
/// Raises:
///     ValueError: a wrong shape, ``target`` out of range, a NaN or infinite coordinate.
#[pyfunction]
fn start_term(path: ArrayIn<'_>, goals: ArrayIn<'_>, target: &Bound<'_, PyAny>) -> Result<f64> {
    let path = points("path", &path)?;
    let goals = points("goals", &goals)?;
    let target = index("target", target)?;
    if target >= goals.len() {
        return Err(gm::Error::TargetOutOfRange {
            what: "target",
            index: target,
            n_goals: goals.len(),
        }
        .into());
    }
    check_finite_points("path", &path)?;
    check_finite_points("goals", &goals)?;
    Ok(gm::start_term(&path, &goals, target))
}

/// glmm-metrics' NonFinite error (flat index 3*row + component) for the first non-finite coordinate.
fn check_finite_points(what: &'static str, pts: &[[f64; 3]]) -> Result<()> {
    match pts.as_flattened().iter().position(|v| !v.is_finite()) {
        Some(index) => Err(gm::Error::NonFinite {
            what,
            index,
            value: pts.as_flattened()[index],
        }
        .into()),
        None => Ok(()),
    }
}

/// Busch et al.'s trajectory completion at prediction time, in percent:
/// ``100 * (1 - (t_robot - t_subject) / t_robot)``. Above 100 when the subject answered after the
/// robot had finished (not clipped).
///
/// Raises:
///     ValueError: ``t_robot`` not finite and > 0, ``t_subject`` not finite and >= 0.
#[pyfunction]
fn trajectory_completion(t_robot: f64, t_subject: f64) -> Result<f64> {
    Ok(gm::trajectory_completion(t_robot, t_subject)?)
}

/// One rollout read from a Python mapping (owned: the arrays are copied).
#[derive(Debug)]
struct OwnedRollout {
    path: Vec<[f64; 3]>,
    goals: Vec<[f64; 3]>,
    lifted: Option<usize>,
    commanded: Option<usize>,
}

impl OwnedRollout {
    fn view(&self) -> gm::Rollout<'_> {
        gm::Rollout {
            path: &self.path,
            goals: &self.goals,
            lifted: self.lifted,
            commanded: self.commanded,
        }
    }
}

/// A sequence of mappings with keys `path` `(n, 3)`, `goals` `(G, 3)`, `lifted` (an index or
/// None) and optionally `commanded` (an index or None).
fn rollouts(seq: &Bound<'_, PyAny>) -> PyResult<Vec<OwnedRollout>> {
    let py = seq.py();
    let bad = |index, reason: String| PyErr::from(Error::Rollout { index, reason });
    let mut out = vec![];
    for (k, item) in seq.try_iter()?.enumerate() {
        let item = item?;
        // a missing key is None here; `need` makes it an error
        let get = |key: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
            match item.get_item(key) {
                Ok(v) => Ok(Some(v)),
                Err(e) if e.is_instance_of::<PyKeyError>(py) => Ok(None),
                Err(e) => Err(e),
            }
        };
        let need = |key: &str| -> PyResult<Bound<'_, PyAny>> {
            get(key)?
                .ok_or_else(|| bad(k, format!("has no key {key:?} (needs path, goals, lifted)")))
        };
        let opt_index = |what, v: Option<Bound<'_, PyAny>>| -> PyResult<Option<usize>> {
            match v {
                Some(v) if !v.is_none() => {
                    Ok(Some(index(what, &v).map_err(|e| bad(k, e.to_string()))?))
                }
                _ => Ok(None),
            }
        };
        let arr = |what, v: Bound<'_, PyAny>| -> PyResult<Vec<[f64; 3]>> {
            let a: ArrayIn<'_> = v.extract()?;
            Ok(points(what, &a)
                .map_err(|e| bad(k, e.to_string()))?
                .into_owned())
        };
        out.push(OwnedRollout {
            path: arr("path", need("path")?)?,
            goals: arr("goals", need("goals")?)?,
            lifted: opt_index("lifted", Some(need("lifted")?))?,
            commanded: opt_index("commanded", get("commanded")?)?,
        });
    }
    Ok(out)
}

/// Scores and summarises rollouts under Eq. 8 with the paper's rules: failed rollouts
/// (``lifted`` None) are not scored; a successful one is scored with g* = the goal lifted.
///
/// Args:
///     rollouts: a sequence of dicts with ``path`` ``(n, 3)``, ``goals`` ``(G, 3)``, ``lifted``
///         (the goal reached, or None) and optionally ``commanded`` (the goal asked for, or None).
///     normaliser: the :class:`Eq8Normaliser` for the normalised scores.
///
/// Returns:
///     A dict: ``n_rollouts``, ``n_successful``, ``success_rate``, ``scored`` (the indices of the
///     scored rollouts), ``raw`` and ``legibility`` (float64 arrays, one per scored rollout),
///     ``n_commanded``, ``n_commanded_successful``, ``n_goal_correct``, ``goal_accuracy`` and
///     ``commanded_success_rate`` (None without goal-conditioned rollouts).
///
/// Raises:
///     ValueError: no rollouts, a missing key, a bad path or goal set, an index out of range.
#[pyfunction]
fn summarise_rollouts<'py>(
    py: Python<'py>,
    rollouts: &Bound<'py, PyAny>,
    normaliser: &Eq8Normaliser,
) -> PyResult<Bound<'py, PyDict>> {
    let owned = self::rollouts(rollouts)?;
    let views: Vec<_> = owned.iter().map(OwnedRollout::view).collect();
    let s = gm::summarise_rollouts(&views, &normaliser.0).map_err(Error::from)?;
    let d = PyDict::new(py);
    d.set_item("n_rollouts", s.n_rollouts)?;
    d.set_item("n_successful", s.n_successful)?;
    d.set_item("success_rate", s.success_rate)?;
    d.set_item("scored", s.scored)?;
    d.set_item("raw", PyArray1::from_vec(py, s.raw))?;
    d.set_item("legibility", PyArray1::from_vec(py, s.legibility))?;
    d.set_item("n_commanded", s.n_commanded)?;
    d.set_item("n_commanded_successful", s.n_commanded_successful)?;
    d.set_item("n_goal_correct", s.n_goal_correct)?;
    d.set_item("goal_accuracy", s.goal_accuracy)?;
    d.set_item("commanded_success_rate", s.commanded_success_rate)?;
    Ok(d)
}

/// Maps Eq. 8 scores linearly so that the fitting set's least legible path scores 0 and its most
/// legible scores 1: ``(score - min) / (max - min)``, not clipped.
///
/// Build one with ``Eq8Normaliser.fit_global(scores)`` (the paper's normalisation) or
/// ``Eq8Normaliser.fit_per_target(scores, targets, n_targets)`` (one range per target goal).
#[pyclass(module = "legible.metrics", frozen)]
#[derive(Debug)]
struct Eq8Normaliser(gm::Eq8Normaliser);

#[pymethods]
impl Eq8Normaliser {
    /// One min/max over all ``scores`` (1-D), the paper's normalisation.
    ///
    /// Raises:
    ///     ValueError: empty or non-finite scores, all scores equal.
    #[staticmethod]
    fn fit_global(scores: ArrayIn<'_>) -> Result<Self> {
        let scores = vector("scores", &scores)?;
        Ok(Self(gm::Eq8Normaliser::fit_global(&scores)?))
    }

    /// One min/max per target: ``scores[k]`` belongs to target ``targets[k]`` in
    /// ``0..n_targets``.
    ///
    /// Raises:
    ///     ValueError: lengths differ, a target out of range, a target with fewer than two
    ///         distinct scores, non-finite scores.
    #[staticmethod]
    fn fit_per_target(
        scores: ArrayIn<'_>,
        targets: &Bound<'_, PyAny>,
        n_targets: &Bound<'_, PyAny>,
    ) -> Result<Self> {
        let scores = vector("scores", &scores)?;
        let targets = indices("targets", targets)?;
        let n_targets = index("n_targets", n_targets)?;
        Ok(Self(gm::Eq8Normaliser::fit_per_target(
            &scores, &targets, n_targets,
        )?))
    }

    /// Fits on rollouts (dicts as :func:`summarise_rollouts` takes): each successful one is scored
    /// with g* = the goal lifted, failures are skipped. ``mode`` is ``"global"`` or
    /// ``"per_target"`` (then every rollout must have the same number of goals).
    ///
    /// Raises:
    ///     ValueError: no successful rollout, a bad rollout, an unknown mode, as ``fit_global`` /
    ///         ``fit_per_target``.
    #[staticmethod]
    #[pyo3(signature = (rollouts, mode="global"))]
    fn fit_rollouts(rollouts: &Bound<'_, PyAny>, mode: &str) -> PyResult<Self> {
        let mode = match mode {
            "global" => gm::NormaliserMode::Global,
            "per_target" => gm::NormaliserMode::PerTarget,
            m => {
                return Err(Error::InvalidOption {
                    what: "mode",
                    value: format!("{m:?}"),
                    reason: "must be \"global\" or \"per_target\"",
                }
                .into());
            }
        };
        let owned = self::rollouts(rollouts)?;
        let views: Vec<_> = owned.iter().map(OwnedRollout::view).collect();
        Ok(Self(
            gm::Eq8Normaliser::fit_rollouts(&views, mode).map_err(Error::from)?,
        ))
    }

    /// ``"global"`` or ``"per_target"``.
    #[getter]
    fn mode(&self) -> &'static str {
        match self.0.mode() {
            gm::NormaliserMode::PerTarget => "per_target",
            _ => "global",
        }
    }

    /// ``(min, max)`` used for ``target`` (the global range in global mode, whatever ``target``).
    ///
    /// Raises:
    ///     ValueError: ``target`` out of range in per-target mode.
    fn range(&self, target: &Bound<'_, PyAny>) -> Result<(f64, f64)> {
        Ok(self.0.range(index("target", target)?)?)
    }

    /// ``(score - min) / (max - min)`` for ``target``, not clipped.
    ///
    /// Raises:
    ///     ValueError: a non-finite score, ``target`` out of range in per-target mode.
    fn normalise(&self, score: f64, target: &Bound<'_, PyAny>) -> Result<f64> {
        Ok(self.0.normalise(score, index("target", target)?)?)
    }

    fn __repr__(&self) -> String {
        format!("Eq8Normaliser(mode={:?})", self.mode())
    }
}

/// An observer that infers the goal of an ongoing path (Dragan's Eq. 2) and scores its legibility
/// (Eq. 1).
///
/// Args:
///     goals: the goal positions, shape ``(G, 3)``.
///     prior: non-negative weights, one per goal (normalised here); ``None`` is uniform.
///     beta: the rationality beta >= 0 (0: the posterior stays at the prior). Default 1.
///     duration: V_g assumes an optimal path of ``duration`` seconds (the default, 1 s):
///         ``V_g(x) = 0.5 ||g - x||^2 / duration``.
///     speed: instead, V_g assumes an optimal path at ``speed`` m/s:
///         ``V_g(x) = 0.5 * speed * ||g - x||``. Give at most one of ``duration`` and ``speed``.
///     weighting: f(t) of Eq. 1: ``"t_minus_t"`` (T - t, Dragan's, the default), ``"uniform"``
///         or ``"exponential"`` (``exp(-rate (t - t0))``, needs ``rate`` >= 0).
///     rate: the decay rate of the exponential weighting, 1/s.
///
/// Raises:
///     ValueError: no goals, non-finite goals, a bad prior, beta/duration/speed/rate out of range,
///         an unknown weighting, both duration and speed.
#[pyclass(module = "legible.metrics", frozen)]
#[derive(Debug)]
struct GoalPosterior(gm::GoalPosterior);

#[pymethods]
impl GoalPosterior {
    #[new]
    #[pyo3(signature = (goals, prior=None, *, beta=1.0, duration=None, speed=None, weighting="t_minus_t", rate=None))]
    fn new(
        goals: ArrayIn<'_>,
        prior: Option<ArrayIn<'_>>,
        beta: f64,
        duration: Option<f64>,
        speed: Option<f64>,
        weighting: &str,
        rate: Option<f64>,
    ) -> Result<Self> {
        let goals = points("goals", &goals)?.into_owned();
        let optimal_path = match (duration, speed) {
            (Some(_), Some(_)) => {
                return Err(Error::InvalidOption {
                    what: "speed",
                    value: format!("{speed:?} with duration = {duration:?}"),
                    reason: "give at most one of `duration` and `speed`",
                });
            }
            (_, Some(speed)) => gm::OptimalPathModel::ConstantSpeed { speed },
            (duration, None) => gm::OptimalPathModel::FixedDuration {
                duration: duration.unwrap_or(1.0),
            },
        };
        let weighting = match (weighting, rate) {
            ("t_minus_t", None) => gm::Weighting::TMinusT,
            ("uniform", None) => gm::Weighting::Uniform,
            ("exponential", Some(rate)) => gm::Weighting::Exponential { rate },
            ("exponential", None) => {
                return Err(Error::InvalidOption {
                    what: "rate",
                    value: "None".into(),
                    reason: "the exponential weighting needs a `rate`",
                });
            }
            ("t_minus_t" | "uniform", Some(r)) => {
                return Err(Error::InvalidOption {
                    what: "rate",
                    value: r.to_string(),
                    reason: "only the exponential weighting takes a `rate`",
                });
            }
            (w, _) => {
                return Err(Error::InvalidOption {
                    what: "weighting",
                    value: format!("{w:?}"),
                    reason: "must be \"t_minus_t\", \"uniform\" or \"exponential\"",
                });
            }
        };
        let cfg = gm::GoalPosteriorConfig {
            beta,
            optimal_path,
            weighting,
        };
        Ok(Self(match prior {
            None => gm::GoalPosterior::uniform(goals, cfg)?,
            Some(p) => gm::GoalPosterior::new(goals, vector("prior", &p)?.into_owned(), cfg)?,
        }))
    }

    /// The goal positions, shape ``(G, 3)`` (a copy).
    #[getter]
    fn goals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let g = self.0.goals();
        matrix(py, g.as_flattened().to_vec(), g.len(), 3)
    }

    /// The normalised prior, shape ``(G,)`` (a copy).
    #[getter]
    fn prior<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.0.prior())
    }

    /// The rationality beta.
    #[getter]
    fn beta(&self) -> f64 {
        self.0.config().beta
    }

    /// V_goal(x): the cost of the optimal path from ``x`` (shape ``(3,)``) to goal ``goal``.
    ///
    /// Raises:
    ///     ValueError: a wrong shape, ``goal`` out of range.
    fn optimal_cost(&self, x: ArrayIn<'_>, goal: &Bound<'_, PyAny>) -> Result<f64> {
        let x = point("x", &x)?;
        Ok(self.0.optimal_cost(x, index("goal", goal)?)?)
    }

    /// P(g | path from ``start`` to ``q``) for every goal g, shape ``(G,)`` (Eq. 2; the path cost
    /// cancels, so only the two points matter).
    ///
    /// Raises:
    ///     ValueError: a wrong shape, a non-finite coordinate.
    fn posterior<'py>(
        &self,
        py: Python<'py>,
        start: ArrayIn<'_>,
        q: ArrayIn<'_>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let p = self.0.posterior(point("start", &start)?, point("q", &q)?)?;
        Ok(PyArray1::from_vec(py, p))
    }

    /// The posterior at every sample of a timed path: ``(probabilities, path_cost)`` where
    /// ``probabilities[k, g]`` = P(g | the path up to sample k), shape ``(T, G)`` (row 0 is the
    /// prior), and ``path_cost[k]`` is C of that prefix (Eq. 3), shape ``(T,)``.
    ///
    /// Args:
    ///     times: strictly increasing sample times, shape ``(T,)``, T >= 2.
    ///     positions: the path, shape ``(T, 3)``; the start is ``positions[0]``.
    ///
    /// Raises:
    ///     ValueError: wrong shapes or lengths, fewer than 2 samples, times not increasing,
    ///         non-finite values.
    fn curves<'py>(
        &self,
        py: Python<'py>,
        times: ArrayIn<'_>,
        positions: ArrayIn<'_>,
    ) -> PyResult<Curves<'py>> {
        let times = vector("times", &times)?;
        let positions = points("positions", &positions)?;
        let c = self.0.curves(&times, &positions).map_err(Error::from)?;
        let (t, g) = (c.probabilities.len(), self.0.goals().len());
        let p = matrix(py, c.probabilities.concat(), t, g)?;
        Ok((p, PyArray1::from_vec(py, c.path_cost)))
    }

    /// Eq. 1, the legibility of the timed path for ``target`` with the configured weighting: the
    /// f(t)-weighted time average of P(target | path so far) (trapezoidal rule).
    ///
    /// Raises:
    ///     ValueError: as ``curves``; ``target`` out of range.
    fn legibility(
        &self,
        times: ArrayIn<'_>,
        positions: ArrayIn<'_>,
        target: &Bound<'_, PyAny>,
    ) -> Result<f64> {
        let times = vector("times", &times)?;
        let positions = points("positions", &positions)?;
        Ok(self
            .0
            .legibility(&times, &positions, index("target", target)?)?)
    }

    fn __repr__(&self) -> String {
        format!(
            "GoalPosterior(n_goals={}, beta={})",
            self.0.goals().len(),
            self.0.config().beta
        )
    }
}
