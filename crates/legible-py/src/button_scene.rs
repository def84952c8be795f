//! `legible.envs.ButtonScene`: Busch et al.'s episodic button scene (`glmm_sim::ButtonScene`) as
//! it is, with numpy in and out: play a joint trajectory and find the press, or turn a TCP path
//! into joints by IK. With a viapoint policy and PI^BB, this is what Busch's optimiser needs.

use glmm_sim::{self as sim, Button, ButtonSceneConfig, JointTrajectory};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::envs::{ArrayIn, count, merged, vector};
use crate::error::{Error, Result};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ButtonScene>()?;
    Ok(())
}

/// The rows of an `(n, K)` array (copied, row-major).
fn rows<const K: usize>(
    what: &'static str,
    expected: &'static str,
    a: &ArrayIn<'_>,
) -> Result<Vec<[f64; K]>> {
    let v = a.as_array();
    if v.ndim() != 2 || v.shape()[1] != K {
        return Err(Error::Shape {
            what,
            expected,
            found: v.shape().to_vec(),
        });
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| std::array::from_fn(|i| r[i]))
        .collect())
}

/// `(n, K)` float64 array of rows.
fn matrix<'py, const K: usize>(
    py: Python<'py>,
    rows: &[[f64; K]],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_vec(py, rows.as_flattened().to_vec()).reshape([rows.len(), K])
}

/// A button from its index (0 red, 1 yellow).
fn button(v: &Bound<'_, PyAny>) -> Result<Button> {
    let i = count("button", v)?;
    Button::ALL
        .get(i)
        .copied()
        .ok_or_else(|| Error::InvalidOption {
            what: "button",
            value: i.to_string(),
            reason: "0 (red) or 1 (yellow)",
        })
}

/// Busch et al.'s button scene (§3.1.1), episodic: the arm (robot base frame, table top at
/// ``table_height``) in front of a red (index 0, +y) and a yellow (index 1, -y) button.
///
/// Args:
///     overlay_json: a JSON object deep-merged into ``ButtonSceneConfig``'s defaults
///         (``table_height``, ``buttons_center``, ``button_separation``, ``button_radius``,
///         ``button_height``, ``press_tolerance``, ``home_q``, ``ik``, ``robot``).
///
/// Raises:
///     ValueError: an unknown key, a value out of range, a button the arm cannot reach.
///     FileNotFoundError: a URDF file that does not exist.
#[pyclass(module = "legible._native", name = "ButtonScene")]
#[derive(Debug)]
pub(crate) struct ButtonScene {
    scene: sim::ButtonScene,
}

#[pymethods]
impl ButtonScene {
    #[new]
    #[pyo3(signature = (overlay_json = None))]
    fn new(py: Python<'_>, overlay_json: Option<&str>) -> Result<Self> {
        let cfg = merged(
            ButtonSceneConfig::default(),
            overlay_json,
            "ButtonSceneConfig",
        )?;
        let scene = py.detach(|| sim::ButtonScene::new(cfg))?;
        Ok(Self { scene })
    }

    /// The home joints, ``(7,)``.
    #[getter]
    fn home_q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.scene.home_q().to_vec())
    }

    /// The TCP at home, ``(3,)``.
    #[getter]
    fn home_tcp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let p = self.scene.home_tcp();
        PyArray1::from_vec(py, vec![p.x, p.y, p.z])
    }

    /// The config, as JSON.
    #[getter]
    fn config_json(&self) -> Result<String> {
        serde_json::to_string(self.scene.config()).map_err(|e| Error::Config {
            what: "ButtonSceneConfig",
            message: e.to_string(),
        })
    }

    /// The centre of button ``button``'s top surface (0 red, 1 yellow), ``(3,)``.
    ///
    /// Raises:
    ///     ValueError: ``button`` not 0 or 1.
    fn button_position<'py>(
        &self,
        py: Python<'py>,
        button: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let p = self.scene.button_position(self::button(button)?);
        Ok(PyArray1::from_vec(py, vec![p.x, p.y, p.z]))
    }

    /// The button (0 red, 1 yellow) whose top surface the point ``p`` ``(3,)`` reaches, or
    /// ``None``.
    fn button_at(&self, p: ArrayIn<'_>) -> Result<Option<usize>> {
        let v = vector("p", &p)?;
        let [x, y, z]: [f64; 3] = v.as_slice().try_into().map_err(|_| Error::Shape {
            what: "p",
            expected: "(3,)",
            found: vec![v.len()],
        })?;
        Ok(self
            .scene
            .button_at(&nalgebra::Vector3::new(x, y, z))
            .map(|b| b.index()))
    }

    /// Plays the joint trajectory ``q`` ``(T, 7)`` at ``times`` ``(T,)`` (strictly
    /// increasing) kinematically, joints clamped to the limits, and finds the first press.
    ///
    /// Returns:
    ///     A dict: ``t_robot`` (the press time relative to ``times[0]``, interpolated, or
    ///     None), ``pressed`` (0, 1 or None), ``press_index`` (int or None), ``times`` (T,),
    ///     ``tcp`` (T, 3), ``q`` (T, 7) as played, ``limits_clamped`` (bool).
    ///
    /// Raises:
    ///     ValueError: wrong shapes, no samples, unsorted times, NaN.
    fn play<'py>(
        &self,
        py: Python<'py>,
        times: ArrayIn<'py>,
        q: ArrayIn<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let traj = JointTrajectory {
            times: vector("times", &times)?,
            q: rows::<7>("q", "(T, 7)", &q)?,
        };
        let scene = &self.scene;
        let r = py.detach(|| scene.play(&traj)).map_err(Error::from)?;
        let d = PyDict::new(py);
        d.set_item("t_robot", r.t_robot)?;
        d.set_item("pressed", r.pressed.map(|b| b.index()))?;
        d.set_item("press_index", r.press_index)?;
        d.set_item("times", PyArray1::from_vec(py, r.times))?;
        d.set_item("tcp", matrix(py, &r.tcp)?)?;
        d.set_item("q", matrix(py, &r.q)?)?;
        d.set_item("limits_clamped", r.limits_clamped)?;
        Ok(d)
    }

    /// IK of the TCP path ``tcp`` ``(T, 3)`` (gripper down), warm-started from the home pose and
    /// then from each previous solution.
    ///
    /// Returns:
    ///     ``(q (T, 7), ik)`` with ``ik = {"converged": bool, "residual": float}``, the worst
    ///     IK status along the path.
    ///
    /// Raises:
    ///     ValueError: wrong shapes, lengths that differ, NaN, unsorted times.
    fn task_path_to_joints<'py>(
        &self,
        py: Python<'py>,
        times: ArrayIn<'py>,
        tcp: ArrayIn<'py>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
        let times = vector("times", &times)?;
        let path = rows::<3>("tcp", "(T, 3)", &tcp)?;
        let scene = &self.scene;
        let (traj, worst) = py
            .detach(|| scene.task_path_to_joints(&times, &path))
            .map_err(Error::from)?;
        let ik = PyDict::new(py);
        ik.set_item("converged", worst.converged())?;
        ik.set_item("residual", worst.residual())?;
        Ok((matrix(py, &traj.q)?, ik))
    }

    fn __repr__(&self) -> String {
        let c = self.scene.config();
        format!(
            "ButtonScene(buttons_center={:?}, button_separation={})",
            c.buttons_center, c.button_separation
        )
    }
}
