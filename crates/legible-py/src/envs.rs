//! `legible.envs`' native part: the two-block pick (`glmm_sim::TwoBlockEnv`) as `TwoBlockEnv`,
//! its config built from a JSON overlay ([`two_block_config`]), and the observation layout.
//! Observations are flat float64 arrays in `glmm_sim::obs_layout` order (numpy adopts the Rust
//! allocation); the Python wrapper `legible.envs.TwoBlock` gives them as Gymnasium dicts.
//! A step runs with the GIL released (`Python::detach`).

use glmm_sim::{self as sim, FailureReason, TwoBlockConfig};
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLikeDyn, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

use crate::error::{Error, Result};

/// Any array-like of numbers, converted to float64 by numpy if it is not already.
pub(crate) type ArrayIn<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// A 1-D array (copied).
pub(crate) fn vector(what: &'static str, a: &ArrayIn<'_>) -> Result<Vec<f64>> {
    one_dim(what, "(n,)", a)
}

/// A 1-D array of any length, copied; `expected` is the shape the error names (an env's
/// `step` names its action's, `(4,)`, and leaves the length to the env's own check).
fn one_dim(what: &'static str, expected: &'static str, a: &ArrayIn<'_>) -> Result<Vec<f64>> {
    let v = a.as_array();
    if v.ndim() != 1 {
        return Err(Error::Shape {
            what,
            expected,
            found: v.shape().to_vec(),
        });
    }
    Ok(v.iter().copied().collect())
}

/// A point, shape `(3,)`.
pub(crate) fn point(what: &'static str, a: &ArrayIn<'_>) -> Result<[f64; 3]> {
    let v = a.as_array();
    if v.shape() != [3] {
        return Err(Error::Shape {
            what,
            expected: "(3,)",
            found: v.shape().to_vec(),
        });
    }
    Ok([v[[0]], v[[1]], v[[2]]])
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(two_block_config, m)?)?;
    m.add_function(wrap_pyfunction!(obs_layout, m)?)?;
    m.add_function(wrap_pyfunction!(autoreset_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(button_press_config, m)?)?;
    m.add_class::<TwoBlockEnv>()?;
    m.add_class::<ButtonPressEnv>()?;
    Ok(())
}

/// `repr(v)`, for messages.
fn repr(v: &Bound<'_, PyAny>) -> String {
    v.repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// A non-negative Python integer (anything with `__index__`).
pub(crate) fn count(what: &'static str, v: &Bound<'_, PyAny>) -> Result<usize> {
    v.extract::<usize>().map_err(|_| Error::NotAnIndex {
        what,
        value: repr(v),
    })
}

/// A seed: a Python integer in 0 ..= 2^64 − 1.
pub(crate) fn parse_seed(what: impl FnOnce() -> String, v: &Bound<'_, PyAny>) -> Result<u64> {
    v.extract::<u64>().map_err(|_| Error::Seed {
        what: what(),
        value: repr(v),
    })
}

/// Deep merge: objects key by key (recursively), anything else replaced by the overlay.
fn merge(base: &mut Value, overlay: Value) {
    match (base, overlay) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(bv) => merge(bv, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// `base` with the JSON `overlay` deep-merged into it, deserialised (`what` names the type in
/// the error).
pub(crate) fn merged<T: serde::Serialize + serde::de::DeserializeOwned>(
    base: T,
    overlay: Option<&str>,
    what: &'static str,
) -> Result<T> {
    let Some(overlay) = overlay else {
        return Ok(base);
    };
    let overlay: Value = serde_json::from_str(overlay).map_err(|e| Error::Config {
        what: "config overlay",
        message: e.to_string(),
    })?;
    let config_error = |e: serde_json::Error| Error::Config {
        what,
        message: e.to_string(),
    };
    let mut v = serde_json::to_value(&base).map_err(config_error)?;
    merge(&mut v, overlay);
    serde_json::from_value(v).map_err(config_error)
}

/// `TwoBlockConfig::with_goals(n_cubes)` with the JSON `overlay` deep-merged into it, checked.
pub(crate) fn build_config(
    n_cubes: &Bound<'_, PyAny>,
    overlay: Option<&str>,
) -> Result<TwoBlockConfig> {
    let n = count("n_cubes", n_cubes)?;
    let base = TwoBlockConfig::with_goals(n, "n_cubes")?;
    let cfg = merged(base, overlay, "TwoBlockConfig")?;
    cfg.validate()?;
    Ok(cfg)
}

/// `ButtonPressConfig::default()` with the JSON `overlay` deep-merged into it, checked.
fn build_button_config(overlay: Option<&str>) -> Result<sim::ButtonPressConfig> {
    let cfg = merged(
        sim::ButtonPressConfig::default(),
        overlay,
        "ButtonPressConfig",
    )?;
    cfg.validate()?;
    Ok(cfg)
}

/// The scene config the environment would run with, as JSON: the study's scene of ``n_cubes``
/// cubes (``TwoBlockConfig::with_goals``) with ``overlay_json`` (a JSON object, or ``None``)
/// deep-merged into it (objects key by key, anything else replaced), deserialised and
/// validated by Rust.
///
/// Raises:
///     ValueError: ``n_cubes`` outside 2..=5, an overlay that is not JSON, an unknown key (serde's
///         message names it and the allowed ones), a value out of range.
#[pyfunction]
#[pyo3(signature = (n_cubes, overlay_json = None))]
fn two_block_config(n_cubes: &Bound<'_, PyAny>, overlay_json: Option<&str>) -> Result<String> {
    let cfg = build_config(n_cubes, overlay_json)?;
    serde_json::to_string(&cfg).map_err(|e| Error::Config {
        what: "TwoBlockConfig",
        message: e.to_string(),
    })
}

/// The flat observation's layout with ``n_cubes`` cubes: ``[(key, start, stop), ...]`` in order,
/// with the robosuite key names the HDF5 datasets use (``robot0_eef_pos``, ``robot0_eef_quat``,
/// ``robot0_gripper_qpos``, then per cube letter L = A..E ``cube{L}_pos``, ``cube{L}_quat``,
/// ``gripper_to_cube{L}``).
///
/// Raises:
///     ValueError: ``n_cubes`` outside 2..=5.
#[pyfunction]
fn obs_layout(n_cubes: &Bound<'_, PyAny>) -> Result<Vec<(&'static str, usize, usize)>> {
    let n = count("n_cubes", n_cubes)?;
    TwoBlockConfig::with_goals(n, "n_cubes")?;
    Ok(sim::obs_layout(n)
        .iter()
        .map(|(k, r)| (*k, r.start, r.end))
        .collect())
}

/// The first ``n`` reset seeds a vector environment's sub-environment autoresets with after an
/// explicit ``reset`` with ``seed`` (a ChaCha8 stream of ``seed``).
///
/// Raises:
///     ValueError: ``seed`` not in 0..2**64, ``n`` negative.
#[pyfunction]
fn autoreset_seeds(seed: &Bound<'_, PyAny>, n: &Bound<'_, PyAny>) -> Result<Vec<u64>> {
    let s = parse_seed(|| "seed".into(), seed)?;
    let n = count("n", n)?;
    Ok(sim::autoreset_seeds(s).take(n).collect())
}

/// A flat float64 array of a Rust observation.
fn flat<'py>(py: Python<'py>, obs: &sim::Obs) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, obs.to_flat())
}

/// `(obs (k, d), reward (k,), terminated (k,), truncated (k,), success (k,))` of `run_actions`.
type VecRun<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
);

/// The two-block pick task (GLMM §5.1) in Rust: ``reset(seed)`` and ``step(action)`` on flat
/// float64 observations. Use ``legible.envs.TwoBlock`` (the Gymnasium environment) unless
/// you want the raw arrays.
///
/// Args:
///     n_cubes: 2..=5 (the study's scene: ``TwoBlockConfig::with_goals``).
///     overlay_json: a JSON object deep-merged into that config (see ``two_block_config``).
///
/// Raises:
///     ValueError: a bad config (see ``two_block_config``) or robot description.
///     FileNotFoundError: a URDF file that does not exist.
#[pyclass(module = "legible._native", name = "TwoBlockEnv")]
#[derive(Debug)]
pub(crate) struct TwoBlockEnv {
    env: sim::TwoBlockEnv,
}

// The vector env's closures move the environments to other threads, and a pyclass must be
// Send + Sync.
const _: fn() = || {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<sim::TwoBlockEnv>();
    send_sync::<sim::TwoBlockBatch>();
    send_sync::<sim::ButtonPressEnv>();
};

/// `StepInfo` and the step's flags as a dict with plain Python values (the same types every
/// step, as Gymnasium's determinism check compares them).
fn info_dict<'py>(py: Python<'py>, r: &sim::StepResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", r.success)?;
    d.set_item("lifted", r.lifted.map(|c| c.index()))?;
    d.set_item("held", r.info.held.map(|c| c.index()))?;
    d.set_item("ik_converged", r.info.ik.converged())?;
    d.set_item("velocity_limited", r.info.velocity_limited)?;
    d.set_item("physics_steps", r.info.physics_steps)?;
    d.set_item(
        "table_penetration",
        r.info.table_penetration.as_ref().map(|p| p.depth),
    )?;
    d.set_item(
        "penetrating_link",
        r.info.table_penetration.as_ref().map(|p| p.link.as_str()),
    )?;
    d.set_item(
        "failure",
        r.info.failure.as_ref().map(|f| match f {
            FailureReason::TablePenetration { .. } => "table_penetration",
            _ => "other",
        }),
    )?;
    d.set_item("step", r.info.step)?;
    Ok(d)
}

/// `(obs, reward, terminated, truncated, info)`.
type StepTuple<'py> = (
    Bound<'py, PyArray1<f64>>,
    f64,
    bool,
    bool,
    Bound<'py, PyDict>,
);

#[pymethods]
impl TwoBlockEnv {
    #[new]
    #[pyo3(signature = (n_cubes, overlay_json = None))]
    fn new(py: Python<'_>, n_cubes: &Bound<'_, PyAny>, overlay_json: Option<&str>) -> Result<Self> {
        let cfg = build_config(n_cubes, overlay_json)?;
        let env = py.detach(|| sim::TwoBlockEnv::new(cfg))?;
        Ok(Self { env })
    }

    /// Starts an episode from ``seed`` (an integer in 0..2**64; the same seed gives the same
    /// bits as ``TwoBlockEnv::reset(seed)`` in Rust) and returns the flat observation.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let s = parse_seed(|| "seed".into(), seed)?;
        let env = &mut self.env;
        let obs = py.detach(|| env.reset(s));
        Ok(flat(py, &obs))
    }

    /// One control step with ``action = [dx, dy, dz, grip]`` (clipped to [-1, 1]); returns
    /// ``(obs, reward, terminated, truncated, info)`` with ``terminated = success or failure``,
    /// ``truncated`` = the horizon reached. The GIL is released while Rust steps.
    ///
    /// Raises:
    ///     ValueError: not 4 numbers, or a NaN/inf entry (the environment is left unchanged).
    fn step<'py>(&mut self, py: Python<'py>, action: ArrayIn<'py>) -> PyResult<StepTuple<'py>> {
        let a = one_dim("action", "(4,)", &action)?;
        let env = &mut self.env;
        let r = py.detach(|| env.step(&a)).map_err(Error::from)?;
        let terminated = r.success || r.info.failure.is_some();
        let info = info_dict(py, &r)?;
        Ok((
            flat(py, &r.obs),
            r.reward,
            terminated,
            r.info.truncated,
            info,
        ))
    }

    /// The flat observation now.
    fn observe<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        flat(py, &self.env.observe())
    }

    /// The number of cubes.
    #[getter]
    fn n_cubes(&self) -> usize {
        self.env.n_cubes()
    }

    /// The length of the flat observation, ``9 + 10 * n_cubes``.
    #[getter]
    fn obs_dim(&self) -> usize {
        sim::obs_dim(self.env.n_cubes())
    }

    /// The episode length in control steps (``truncated`` from then on).
    #[getter]
    fn horizon(&self) -> usize {
        self.env.config().horizon
    }

    /// The config the environment runs with, as JSON.
    #[getter]
    fn config_json(&self) -> Result<String> {
        serde_json::to_string(self.env.config()).map_err(|e| Error::Config {
            what: "TwoBlockConfig",
            message: e.to_string(),
        })
    }

    /// The finger opening range ``(lo, hi)`` in m per finger (the observation's
    /// ``robot0_gripper_qpos`` is ``[q, -q]`` with ``q`` in it).
    #[getter]
    fn gripper_range(&self) -> (f64, f64) {
        let r = self
            .env
            .robot()
            .gripper()
            .map_or([0.0, sim::FINGER_MAX], |g| g.range);
        (r[0], r[1])
    }

    /// The cube centres at the last reset, ``(n_cubes, 3)``: the goals of Eq. 8.
    #[getter]
    fn cube_start_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = self.env.cube_start_positions();
        PyArray1::from_vec(py, p.as_flattened().to_vec()).reshape([p.len(), 3])
    }

    /// Steps the actions ``(T, 4)`` in order, without Python in between (GIL released), until
    /// one ends the episode (terminated or truncated) or they run out: an open-loop action
    /// sequence at Rust speed, with the bits of ``step`` called row by row. Returns ``(obs (k,
    /// obs_dim), reward (k,), terminated (k,), truncated (k,), success (k,))`` of the ``k`` steps
    /// taken.
    ///
    /// Raises:
    ///     ValueError: not ``(T, 4)``, or a NaN/inf anywhere (checked first: nothing is stepped).
    fn run_actions<'py>(
        &mut self,
        py: Python<'py>,
        actions: ArrayIn<'py>,
    ) -> PyResult<VecRun<'py>> {
        let v = actions.as_array();
        if v.ndim() != 2 || v.shape()[1] != sim::ACTION_DIM {
            return Err(Error::Shape {
                what: "actions",
                expected: "(T, 4)",
                found: v.shape().to_vec(),
            }
            .into());
        }
        let a: Vec<f64> = v.iter().copied().collect();
        if let Some((index, &value)) = a.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(Error::Sim(sim::Error::NonFinite {
                what: "actions",
                index,
                value,
            })
            .into());
        }
        let d = sim::obs_dim(self.env.n_cubes());
        let env = &mut self.env;
        let (obs, reward, terminated, truncated, success) = py.detach(|| -> Result<_> {
            let t = a.len() / sim::ACTION_DIM;
            let mut obs = Vec::with_capacity(t * d);
            let (mut reward, mut terminated, mut truncated, mut success) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for row in a.chunks_exact(sim::ACTION_DIM) {
                let r = env.step(row)?;
                let term = r.success || r.info.failure.is_some();
                obs.extend_from_slice(&r.obs.to_flat());
                reward.push(r.reward);
                terminated.push(term);
                truncated.push(r.info.truncated);
                success.push(r.success);
                if term || r.info.truncated {
                    break;
                }
            }
            Ok((obs, reward, terminated, truncated, success))
        })?;
        let k = reward.len();
        Ok((
            PyArray1::from_vec(py, obs).reshape([k, d])?,
            PyArray1::from_vec(py, reward),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
            PyArray1::from_vec(py, success),
        ))
    }

    /// Control steps taken in this episode.
    #[getter]
    fn steps_taken(&self) -> usize {
        self.env.steps_taken()
    }

    /// The arm's joints now, ``(7,)``.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.env.q().to_vec())
    }

    /// The held cube's index, or ``None``.
    #[getter]
    fn held(&self) -> Option<usize> {
        self.env.held().map(|c| c.index())
    }

    /// This scene's observation layout (see ``obs_layout``).
    fn layout(&self) -> Vec<(&'static str, usize, usize)> {
        sim::obs_layout(self.env.n_cubes())
            .iter()
            .map(|(k, r)| (*k, r.start, r.end))
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "TwoBlockEnv(n_cubes={}, horizon={}, step={})",
            self.env.n_cubes(),
            self.env.config().horizon,
            self.env.steps_taken()
        )
    }
}

/// A list of seeds from a Python sequence of integers.
pub(crate) fn seeds(v: &Bound<'_, PyAny>) -> Result<Vec<u64>> {
    let not_a_sequence = || Error::Seed {
        what: "seeds".into(),
        value: repr(v),
    };
    if v.is_instance_of::<PyList>() || v.hasattr("__len__").unwrap_or(false) {
        let it = v.try_iter().map_err(|_| not_a_sequence())?;
        it.enumerate()
            .map(|(i, x)| parse_seed(|| format!("seeds[{i}]"), &x.map_err(|_| not_a_sequence())?))
            .collect()
    } else {
        Err(not_a_sequence())
    }
}

/// The button-press config the environment would run with, as JSON: ``ButtonPressConfig``'s
/// defaults with ``overlay_json`` (a JSON object, or ``None``) deep-merged into it.
///
/// Raises:
///     ValueError: an overlay that is not JSON, an unknown key, a value out of range.
#[pyfunction]
#[pyo3(signature = (overlay_json = None))]
fn button_press_config(overlay_json: Option<&str>) -> Result<String> {
    let cfg = build_button_config(overlay_json)?;
    serde_json::to_string(&cfg).map_err(|e| Error::Config {
        what: "ButtonPressConfig",
        message: e.to_string(),
    })
}

/// Busch et al.'s button scene as a step environment in Rust (``glmm_sim::ButtonPressEnv``):
/// ``reset(seed)`` and ``step([dx, dy, dz])`` on flat float64 observations. Use
/// ``legible.envs.ButtonPress`` (the Gymnasium environment) unless you want the raw arrays.
///
/// Args:
///     overlay_json: a JSON object deep-merged into ``ButtonPressConfig``'s defaults.
///
/// Raises:
///     ValueError: a bad config or robot description, unreachable buttons.
///     FileNotFoundError: a URDF file that does not exist.
#[pyclass(module = "legible._native", name = "ButtonPressEnv")]
#[derive(Debug)]
pub(crate) struct ButtonPressEnv {
    env: sim::ButtonPressEnv,
}

/// A path `(n, 3)` and its times `(n,)`.
type PathTimes<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

/// `(obs, reward, terminated, truncated, info)`.
type ButtonStepTuple<'py> = (
    Bound<'py, PyArray1<f64>>,
    f64,
    bool,
    bool,
    Bound<'py, PyDict>,
);

#[pymethods]
impl ButtonPressEnv {
    #[new]
    #[pyo3(signature = (overlay_json = None))]
    fn new(py: Python<'_>, overlay_json: Option<&str>) -> Result<Self> {
        let cfg = build_button_config(overlay_json)?;
        let env = py.detach(|| sim::ButtonPressEnv::new(cfg))?;
        Ok(Self { env })
    }

    /// Starts an episode at the home pose (the target from the config, or drawn from ``seed``,
    /// an integer in 0..2**64) and returns the flat observation.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let s = parse_seed(|| "seed".into(), seed)?;
        let obs = self.env.reset(s);
        Ok(PyArray1::from_vec(py, obs.to_flat().to_vec()))
    }

    /// One control step with ``action = [dx, dy, dz]`` (clipped to [-1, 1]); returns ``(obs,
    /// reward, terminated, truncated, info)``, ``info = {"pressed": 0 red | 1 yellow | None,
    /// "ik_converged": bool, "step": int}``. The GIL is released while Rust steps.
    ///
    /// Raises:
    ///     ValueError: not 3 numbers, or a NaN/inf entry (the environment is left unchanged).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: ArrayIn<'py>,
    ) -> PyResult<ButtonStepTuple<'py>> {
        let a = one_dim("action", "(3,)", &action)?;
        let env = &mut self.env;
        let r = py.detach(|| env.step(&a)).map_err(Error::from)?;
        let info = PyDict::new(py);
        info.set_item("pressed", r.pressed.map(|b| b.index()))?;
        info.set_item("ik_converged", r.ik.converged())?;
        info.set_item("step", r.step)?;
        Ok((
            PyArray1::from_vec(py, r.obs.to_flat().to_vec()),
            r.reward,
            r.terminated,
            r.truncated,
            info,
        ))
    }

    /// The flat observation now.
    fn observe<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.env.observe().to_flat().to_vec())
    }

    /// The observation layout, ``[(key, start, stop), ...]``.
    fn layout(&self) -> Vec<(&'static str, usize, usize)> {
        sim::BUTTON_OBS_LAYOUT
            .iter()
            .map(|(k, r)| (*k, r.start, r.end))
            .collect()
    }

    /// This episode's target: 0 red (``buttonA``), 1 yellow (``buttonB``).
    #[getter]
    fn target(&self) -> usize {
        self.env.target().index()
    }

    /// The episode length in steps.
    #[getter]
    fn horizon(&self) -> usize {
        self.env.config().horizon
    }

    /// Steps taken in this episode.
    #[getter]
    fn steps_taken(&self) -> usize {
        self.env.steps_taken()
    }

    /// The config the environment runs with, as JSON.
    #[getter]
    fn config_json(&self) -> Result<String> {
        serde_json::to_string(self.env.config()).map_err(|e| Error::Config {
            what: "ButtonPressConfig",
            message: e.to_string(),
        })
    }

    /// The arm's joint limits ``(lower (7,), upper (7,))``.
    #[getter]
    fn joint_limits<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let arm = self.env.scene().robot();
        (
            PyArray1::from_vec(py, arm.lower_limits().to_vec()),
            PyArray1::from_vec(py, arm.upper_limits().to_vec()),
        )
    }

    /// The TCP path of this episode ``(n, 3)`` (the reset position first) and its times
    /// ``(n,)``, ``i * dt``: what Dragan's legibility (``legible.metrics.GoalPosterior``) reads.
    fn path<'py>(&self, py: Python<'py>) -> PyResult<PathTimes<'py>> {
        let p = self.env.path();
        Ok((
            PyArray1::from_vec(py, p.as_flattened().to_vec()).reshape([p.len(), 3])?,
            PyArray1::from_vec(py, self.env.path_times()),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "ButtonPressEnv(horizon={}, step={})",
            self.env.config().horizon,
            self.env.steps_taken()
        )
    }
}
