//! `legible.robomimic`' native part: read and write the robomimic dataset layout (crate
//! `robomimic`, pure-Rust HDF5) with numpy in and out. A demo is a dict (`name`, `obs`,
//! `next_obs`, `actions`, `rewards`, `dones`, `target`, `reset_seed`, `mode`); the file's
//! `env_args` travels as JSON text.

use std::collections::BTreeMap;
use std::path::PathBuf;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::envs::{ArrayIn, build_config, count, merged};
use crate::error::{Error, Result};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(write_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(make_demos, m)?)?;
    Ok(())
}

fn matrix_array<'py>(
    py: Python<'py>,
    m: &::robomimic::Matrix,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_vec(py, m.as_slice().to_vec()).reshape([m.n_rows(), m.dim()])
}

fn obs_dict<'py>(
    py: Python<'py>,
    obs: &BTreeMap<String, ::robomimic::Matrix>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, m) in obs {
        d.set_item(k, matrix_array(py, m)?)?;
    }
    Ok(d)
}

fn demo_dict<'py>(py: Python<'py>, demo: &::robomimic::Demo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &demo.name)?;
    d.set_item("obs", obs_dict(py, &demo.obs)?)?;
    match &demo.next_obs {
        Some(n) => d.set_item("next_obs", obs_dict(py, n)?)?,
        None => d.set_item("next_obs", py.None())?,
    }
    d.set_item("actions", matrix_array(py, &demo.actions)?)?;
    d.set_item("rewards", PyArray1::from_vec(py, demo.rewards.clone()))?;
    d.set_item("dones", PyArray1::from_vec(py, demo.dones.clone()))?;
    d.set_item("target", demo.target)?;
    d.set_item("reset_seed", demo.reset_seed)?;
    d.set_item("mode", demo.mode.as_deref())?;
    Ok(d)
}

/// Reads a robomimic-layout file (ours, or one h5py/robomimic wrote): ``(demos, env_args_json,
/// masks)``, the demos as dicts in robomimic's order, ``masks`` ``{split: [demo names]}``.
/// With ``n_cubes``, every demo must have that many cubes.
///
/// Raises:
///     FileNotFoundError / OSError: the file cannot be opened.
///     ValueError: not valid HDF5, a missing key, lengths that disagree, a bad value (the
///         message names the file, demo and key).
#[pyfunction]
#[pyo3(signature = (path, n_cubes = None))]
fn read_dataset<'py>(
    py: Python<'py>,
    path: PathBuf,
    n_cubes: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyList>, String, Bound<'py, PyDict>)> {
    let n = n_cubes.map(|v| count("n_cubes", v)).transpose()?;
    let ds = py
        .detach(|| match n {
            Some(n) => ::robomimic::Dataset::read_n_cubes(&path, n),
            None => ::robomimic::Dataset::read(&path),
        })
        .map_err(Error::from)?;
    let demos = PyList::empty(py);
    for d in &ds.demos {
        demos.append(demo_dict(py, d)?)?;
    }
    let masks = PyDict::new(py);
    for (k, v) in &ds.masks {
        masks.set_item(k, v)?;
    }
    Ok((demos, ds.env_args.to_string(), masks))
}

/// A `(T, d)` float64 matrix from a Python array-like.
fn matrix(what: String, v: &Bound<'_, PyAny>) -> Result<::robomimic::Matrix> {
    let a: ArrayIn<'_> = v.extract().map_err(|_| Error::DemoField {
        field: what.clone(),
        reason: "must be an array of numbers".into(),
    })?;
    let view = a.as_array();
    if view.ndim() != 2 {
        return Err(Error::DemoField {
            field: what,
            reason: format!("must have shape (T, d), got {:?}", view.shape()),
        });
    }
    let dim = view.shape()[1];
    Ok(::robomimic::Matrix::new(
        dim,
        view.iter().copied().collect(),
    )?)
}

/// An item of a demo dict (`None` when absent or None).
fn item<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    Ok(d.get_item(key)?.filter(|v| !v.is_none()))
}

fn obs_map(
    demo: &str,
    key: &str,
    v: &Bound<'_, PyAny>,
) -> Result<BTreeMap<String, ::robomimic::Matrix>> {
    let d = v.cast::<PyDict>().map_err(|_| Error::DemoField {
        field: format!("{demo}.{key}"),
        reason: "must be a dict of arrays".into(),
    })?;
    let mut out = BTreeMap::new();
    for (k, m) in d.iter() {
        let k: String = k.extract().map_err(|_| Error::DemoField {
            field: format!("{demo}.{key}"),
            reason: "keys must be strings".into(),
        })?;
        let m = matrix(format!("{demo}.{key}.{k}"), &m)?;
        out.insert(k, m);
    }
    Ok(out)
}

fn demo_from_dict(i: usize, v: &Bound<'_, PyAny>) -> PyResult<::robomimic::Demo> {
    let d = v.cast::<PyDict>().map_err(|_| Error::DemoField {
        field: format!("demos[{i}]"),
        reason: "must be a dict".into(),
    })?;
    let field = |k: &str| format!("demos[{i}].{k}");
    let need = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        item(d, k)?.ok_or_else(|| {
            Error::DemoField {
                field: field(k),
                reason: "missing".into(),
            }
            .into()
        })
    };
    let name: String = need("name")?.extract().map_err(|_| Error::DemoField {
        field: field("name"),
        reason: "must be a string".into(),
    })?;
    let obs = obs_map(&field(""), "obs", &need("obs")?)?;
    let next_obs = item(d, "next_obs")?
        .map(|v| obs_map(&field(""), "next_obs", &v))
        .transpose()?;
    let actions = matrix(field("actions"), &need("actions")?)?;
    let rewards: Vec<f64> = need("rewards")?.extract().map_err(|_| Error::DemoField {
        field: field("rewards"),
        reason: "must be a sequence of floats".into(),
    })?;
    let dones: Vec<bool> = need("dones")?.extract().map_err(|_| Error::DemoField {
        field: field("dones"),
        reason: "must be a sequence of bools".into(),
    })?;
    let target = item(d, "target")?
        .map(|v| count("target", &v))
        .transpose()?;
    let reset_seed = item(d, "reset_seed")?
        .map(|v| crate::envs::parse_seed(|| field("reset_seed"), &v))
        .transpose()?;
    let mode: Option<String> = item(d, "mode")?
        .map(|v| v.extract())
        .transpose()
        .map_err(|_| Error::DemoField {
            field: field("mode"),
            reason: "must be a string".into(),
        })?;
    Ok(::robomimic::Demo {
        name,
        obs,
        next_obs,
        actions,
        rewards,
        dones,
        target,
        reset_seed,
        mode,
    })
}

/// Writes demos (dicts as ``read_dataset`` returns them) with ``env_args_json`` (a JSON object)
/// and ``masks`` ``{split: [demo names]}`` to ``path`` atomically in robomimic's layout; the
/// dataset is validated first and the bytes depend only on it.
///
/// Raises:
///     ValueError: a bad demo (missing key, wrong shape, lengths that disagree, NaN), bad JSON.
///     OSError: the file cannot be written.
#[pyfunction]
#[pyo3(signature = (path, demos, env_args_json, masks = None))]
fn write_dataset(
    py: Python<'_>,
    path: PathBuf,
    demos: &Bound<'_, PyAny>,
    env_args_json: &str,
    masks: Option<BTreeMap<String, Vec<String>>>,
) -> PyResult<()> {
    let env_args: serde_json::Value =
        serde_json::from_str(env_args_json).map_err(|e| Error::Config {
            what: "env_args JSON",
            message: e.to_string(),
        })?;
    let mut out = Vec::new();
    for (i, d) in demos.try_iter()?.enumerate() {
        out.push(demo_from_dict(i, &d?)?);
    }
    let mut ds = ::robomimic::Dataset::new(out, env_args);
    if let Some(m) = masks {
        ds.masks = m;
    }
    py.detach(|| ds.write_atomic(&path)).map_err(Error::from)?;
    Ok(())
}

/// The most demos one ``make_demos`` call makes (the study uses 280).
const MAX_DEMOS: usize = 100_000;

/// Generates ``n`` successful scripted demonstrations of the two-block pick (the GLMM study's
/// stand-in for the paper's human demos: a mixture of legible, straight, deceptive and arc
/// approaches, balanced over the cubes; crate demonstrator's ``make_demos_report``) and writes
/// them with a seeded 90/10 ``train``/``valid`` split to ``path`` atomically in robomimic's
/// layout. ``env_args`` holds the scene (``env_kwargs``) and the demonstrator config, so the
/// file says what made it. The same arguments give the same bytes.
///
/// Args:
///     path: the HDF5 file to write.
///     n: the number of successful demos (1..=100000).
///     seed: the demo set's seed (0..2**64).
///     n_cubes, overlay_json: the scene, as for ``TwoBlockEnv``.
///     demonstrator_json: a JSON overlay of ``DemonstratorConfig`` (or ``None``).
///     progress: called as ``progress(done, n)`` after each demo (or ``None``).
///
/// Returns:
///     ``{"demos", "samples", "attempts", "failures": [{"demo_index", "mode", "reason"}]}``.
///
/// Raises:
///     ValueError: a bad scene or demonstrator config, ``n`` out of range, a demo that still
///         fails after ``max_attempts``.
///     OSError: the file cannot be written.
#[pyfunction]
#[pyo3(signature = (path, n, seed, n_cubes, overlay_json = None, demonstrator_json = None, progress = None))]
#[allow(clippy::too_many_arguments)]
fn make_demos<'py>(
    py: Python<'py>,
    path: PathBuf,
    n: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    n_cubes: &Bound<'py, PyAny>,
    overlay_json: Option<&str>,
    demonstrator_json: Option<&str>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let n_demos = count("n", n)?;
    if !(1..=MAX_DEMOS).contains(&n_demos) {
        return Err(Error::InvalidOption {
            what: "n",
            value: n_demos.to_string(),
            reason: "between 1 and 100000 demos",
        }
        .into());
    }
    let seed = crate::envs::parse_seed(|| "seed".into(), seed)?;
    let sim = build_config(n_cubes, overlay_json)?;
    let cfg = merged(
        ::demonstrator::DemonstratorConfig::default(),
        demonstrator_json,
        "DemonstratorConfig",
    )?;
    // The first error the progress callback raised: reported after the run.
    let mut callback_error: Option<PyErr> = None;
    let report = py
        .detach(|| {
            ::demonstrator::make_demos_report(&sim, &cfg, n_demos, seed, |k| {
                if let (Some(cb), None) = (&progress, &callback_error) {
                    Python::attach(|py| {
                        if let Err(e) = cb.call1(py, (k, n_demos)) {
                            callback_error = Some(e);
                        }
                    });
                }
            })
        })
        .map_err(Error::from)?;
    if let Some(e) = callback_error {
        return Err(e);
    }
    let failures = PyList::empty(py);
    for f in &report.failures {
        let d = PyDict::new(py);
        d.set_item("demo_index", f.demo_index)?;
        d.set_item("mode", f.plan.mode.as_str())?;
        d.set_item("reason", &f.reason)?;
        failures.append(d)?;
    }
    let attempts = report.attempts;
    let dataset =
        ::demonstrator::to_dataset(report.demos, &sim, &cfg, seed).map_err(Error::from)?;
    py.detach(|| dataset.write_atomic(&path))
        .map_err(Error::from)?;
    let out = PyDict::new(py);
    out.set_item("demos", dataset.demos.len())?;
    out.set_item("samples", dataset.total())?;
    out.set_item("attempts", attempts)?;
    out.set_item("failures", failures)?;
    Ok(out)
}
