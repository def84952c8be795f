//! `TwoBlockVecEnv`: `glmm_sim::TwoBlockBatch` (N two-block environments, Gymnasium's
//! autoreset modes) stepped on a rayon pool the vector env owns, inside `Python::detach`, so other
//! Python threads run meanwhile. The environments are split into disjoint chunks; each
//! environment's bits do not depend on the chunking or the thread count.

use glmm_sim::{Autoreset, BatchChunk, BatchOut, TwoBlockBatch};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::envs::{ArrayIn, build_config, count, seeds};
use crate::error::{Error, Result};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<TwoBlockVecEnv>()?;
    Ok(())
}

/// `(obs (n, d), reward (n,), terminated (n,), truncated (n,), success (n,), final_obs (n, d)
/// with SAME_STEP, else None)`.
type VecStep<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Option<Bound<'py, PyArray2<f64>>>,
);

/// ``num_envs`` two-block environments of one config stepped together in Rust, on
/// ``num_threads`` worker threads, with the GIL released, and one of Gymnasium's autoreset
/// modes: ``"next_step"`` (the step after a sub-environment's episode ended resets it, its
/// action ignored, reward 0, both flags false), ``"same_step"`` (the ending step resets it and
/// ``step`` also returns the episode's last observations) or ``"disabled"`` (the caller resets
/// with a mask; stepping an ended one is a ``ValueError``). Autoresets take the next seed of
/// ``autoreset_seeds(s)``, ``s`` the sub-environment's last explicit seed. Use
/// ``legible.envs.TwoBlockVectorEnv`` (the Gymnasium vector env) unless you want the raw arrays.
///
/// Args:
///     n_cubes, overlay_json: the scene, as for ``TwoBlockEnv``.
///     num_envs: at least 1.
///     num_threads: worker threads (default: the machine's available parallelism); 1 steps
///         on the calling thread.
///     autoreset: ``"next_step"`` (default), ``"same_step"`` or ``"disabled"``.
///
/// Raises:
///     ValueError: a bad config, ``num_envs`` < 1, ``num_threads`` < 1, an unknown mode.
///     FileNotFoundError: a URDF file that does not exist.
#[pyclass(module = "legible._native", name = "TwoBlockVecEnv")]
#[derive(Debug)]
pub(crate) struct TwoBlockVecEnv {
    batch: TwoBlockBatch,
    /// `None` with one thread: the batch steps on the caller's thread.
    pool: Option<rayon::ThreadPool>,
    num_threads: usize,
    /// The observations the last `reset` or `step` returned (`n × d`): a masked reset keeps
    /// the unmasked rows.
    last_obs: Vec<f64>,
    /// When the last step's Rust part (without the GIL) began and ended, in seconds since the
    /// Unix epoch.
    last_window: (f64, f64),
}

/// Now, in seconds since the Unix epoch (Python's `time.time()` clock).
fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

impl TwoBlockVecEnv {
    /// Sub-environment 0 (a batch has at least one).
    fn first(&self) -> &glmm_sim::TwoBlockEnv {
        self.batch
            .env(0)
            .unwrap_or_else(|| unreachable!("TwoBlockBatch::new refuses 0 environments"))
    }
}

#[pymethods]
impl TwoBlockVecEnv {
    #[new]
    #[pyo3(signature = (n_cubes, overlay_json, num_envs, num_threads = None, autoreset = "next_step"))]
    fn new(
        py: Python<'_>,
        n_cubes: &Bound<'_, PyAny>,
        overlay_json: Option<&str>,
        num_envs: &Bound<'_, PyAny>,
        num_threads: Option<&Bound<'_, PyAny>>,
        autoreset: &str,
    ) -> Result<Self> {
        let mode = Autoreset::from_name(autoreset).ok_or_else(|| Error::InvalidOption {
            what: "autoreset",
            value: format!("{autoreset:?}"),
            reason: "one of \"next_step\", \"same_step\", \"disabled\"",
        })?;
        let cfg = build_config(n_cubes, overlay_json)?;
        let n = count("num_envs", num_envs)?;
        let threads = match num_threads {
            Some(t) => count("num_threads", t)?,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        if threads == 0 {
            return Err(Error::InvalidOption {
                what: "num_threads",
                value: "0".into(),
                reason: "at least one thread",
            });
        }
        let batch = py
            .detach(|| TwoBlockBatch::new(cfg, n))?
            .with_autoreset(mode);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("legible-vec-{i}"))
                    .build()
                    .map_err(|e| Error::ThreadPool {
                        threads,
                        message: e.to_string(),
                    })?,
            )
        } else {
            None
        };
        let last_obs = vec![0.0; n * batch.obs_dim()];
        Ok(Self {
            batch,
            pool,
            num_threads: threads,
            last_obs,
            last_window: (0.0, 0.0),
        })
    }

    /// The number of sub-environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    /// The worker threads a step runs on.
    #[getter]
    fn num_threads(&self) -> usize {
        self.num_threads
    }

    /// The autoreset mode: ``"next_step"``, ``"same_step"`` or ``"disabled"``.
    #[getter]
    fn autoreset(&self) -> &'static str {
        self.batch.autoreset().as_str()
    }

    /// The length of one observation row.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.batch.obs_dim()
    }

    /// Resets sub-environment ``i`` with ``seeds[i]`` (``num_envs`` integers in 0..2**64),
    /// restarting its autoreset seed stream; with ``mask`` (``num_envs`` bools) only those where
    /// it is true, the other rows repeating the observations last returned. Returns the
    /// observations ``(num_envs, obs_dim)``.
    ///
    /// Raises:
    ///     ValueError: a seed out of range, not ``num_envs`` seeds or mask entries.
    #[pyo3(signature = (seeds, mask = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: &Bound<'py, PyAny>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let seeds = self::seeds(seeds)?;
        let (n, d) = (self.batch.len(), self.batch.obs_dim());
        let mut obs = self.last_obs.clone();
        let batch = &mut self.batch;
        py.detach(|| batch.reset_masked(&seeds, mask.as_deref(), &mut obs))
            .map_err(Error::from)?;
        self.last_obs.copy_from_slice(&obs);
        PyArray1::from_vec(py, obs).reshape([n, d])
    }

    /// Steps every sub-environment (or autoresets it) with its row of ``actions``
    /// ``(num_envs, 4)``, on the pool, with the GIL released. Returns ``(obs, reward,
    /// terminated, truncated, success, final_obs)``: ``final_obs`` ``(num_envs, obs_dim)`` with
    /// ``"same_step"`` (a row is the episode's last observation where the step ended it, else
    /// NaN), ``None`` otherwise.
    ///
    /// Raises:
    ///     ValueError: a wrong shape or a NaN/inf action, or (``"disabled"``) a sub-environment
    ///         whose episode ended and was not reset (nothing is stepped then).
    fn step<'py>(&mut self, py: Python<'py>, actions: ArrayIn<'py>) -> PyResult<VecStep<'py>> {
        let (n, d) = (self.batch.len(), self.batch.obs_dim());
        let v = actions.as_array();
        if v.shape() != [n, 4] {
            return Err(Error::Shape {
                what: "actions",
                expected: "(num_envs, 4)",
                found: v.shape().to_vec(),
            }
            .into());
        }
        let a: Vec<f64> = v.iter().copied().collect();
        let mut obs = vec![0.0; n * d];
        let mut reward = vec![0.0; n];
        let mut terminated = vec![false; n];
        let mut truncated = vec![false; n];
        let mut success = vec![false; n];
        let same_step = self.batch.autoreset() == Autoreset::SameStep;
        let mut final_obs = if same_step {
            vec![f64::NAN; n * d]
        } else {
            Vec::new()
        };
        let (batch, pool, threads) = (&mut self.batch, &self.pool, self.num_threads);
        let window = &mut self.last_window;
        py.detach(|| -> Result<()> {
            let start = unix_now();
            let out = BatchOut {
                obs: &mut obs,
                reward: &mut reward,
                terminated: &mut terminated,
                truncated: &mut truncated,
                success: &mut success,
                final_obs: same_step.then_some(&mut final_obs[..]),
            };
            match pool {
                None => batch.step(&a, out)?,
                Some(pool) => {
                    // A few chunks per thread, so a chunk whose steps run physics does not hold
                    // the others up.
                    let chunk = n.div_ceil(2 * threads);
                    let chunks: Vec<BatchChunk<'_>> = batch.step_chunks(&a, out, chunk)?.collect();
                    pool.install(|| chunks.into_par_iter().for_each(BatchChunk::run));
                }
            }
            *window = (start, unix_now());
            Ok(())
        })?;
        self.last_obs.copy_from_slice(&obs);
        let final_obs = if same_step {
            Some(PyArray1::from_vec(py, final_obs).reshape([n, d])?)
        } else {
            None
        };
        Ok((
            PyArray1::from_vec(py, obs).reshape([n, d])?,
            PyArray1::from_vec(py, reward),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
            PyArray1::from_vec(py, success),
            final_obs,
        ))
    }

    /// The number of cubes of every sub-environment.
    #[getter]
    fn n_cubes(&self) -> usize {
        self.first().n_cubes()
    }

    /// The episode length in control steps.
    #[getter]
    fn horizon(&self) -> usize {
        self.first().config().horizon
    }

    /// The finger opening range ``(lo, hi)`` (m per finger), as ``TwoBlockEnv.gripper_range``.
    #[getter]
    fn gripper_range(&self) -> (f64, f64) {
        let r = self
            .first()
            .robot()
            .gripper()
            .map_or([0.0, glmm_sim::FINGER_MAX], |g| g.range);
        (r[0], r[1])
    }

    /// The observation layout of a row (see ``obs_layout``).
    fn layout(&self) -> Vec<(&'static str, usize, usize)> {
        glmm_sim::obs_layout(self.first().n_cubes())
            .iter()
            .map(|(k, r)| (*k, r.start, r.end))
            .collect()
    }

    /// ``(start, end)`` of the last ``step``'s Rust part, which runs without the GIL, in
    /// seconds since the Unix epoch (``time.time()``'s clock): any Python that ran in another
    /// thread between the two ran while this step held no GIL (the tests check it).
    #[getter]
    fn last_step_window(&self) -> (f64, f64) {
        self.last_window
    }

    /// The cube centres of every sub-environment at its last reset, ``(num_envs, n_cubes, 3)``.
    #[getter]
    fn cube_start_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n_cubes = self.first().n_cubes();
        let v: Vec<f64> = self
            .batch
            .envs()
            .flat_map(|e| e.cube_start_positions().as_flattened().iter().copied())
            .collect();
        Ok(PyArray1::from_vec(py, v)
            .reshape([self.batch.len(), n_cubes, 3])?
            .into_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "TwoBlockVecEnv(num_envs={}, num_threads={}, autoreset={:?})",
            self.batch.len(),
            self.num_threads,
            self.batch.autoreset().as_str()
        )
    }
}
