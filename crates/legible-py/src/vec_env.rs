//! `TwoBlockVecEnv`: `glmm_sim::TwoBlockBatch` (N two-block environments, Gymnasium's
//! autoreset modes) stepped on a `lockstep::Pool` the vector env owns (its workers spin between
//! steps rather than sleep: docs/PERFORMANCE.md), inside `Python::detach`, so other Python
//! threads run meanwhile. Each environment is one item of the pool; its bits do not depend on
//! the thread that steps it or the thread count.

use glmm_sim::{Autoreset, BatchBuffers, BatchChunk, TwoBlockBatch};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;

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
/// ``num_threads`` threads (the caller and ``num_threads - 1`` workers), with the GIL released, and one of Gymnasium's autoreset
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
///     num_threads: threads stepping the batch, the calling one included, in 1..=256 (default:
///         the machine's available parallelism, at most ``num_envs``); 1 steps on the calling
///         thread. Between steps
///         the workers spin up to ``spin_us`` µs for the next one, then sleep (threads that
///         sleep between steps lose most of the two-thread gain on the machines measured).
///     autoreset: ``"next_step"`` (default), ``"same_step"`` or ``"disabled"``.
///     spin_us: how long (µs, at most 100 000) a worker spins for the next step before it
///         sleeps (default 200; 0 sleeps at once, for a caller that thinks long between steps
///         and wants the core, e.g. a policy on the CPU).
///
/// Raises:
///     ValueError: a bad config, ``num_envs`` < 1, ``num_threads`` outside 1..=256,
///         ``spin_us`` above 100 000, an unknown mode.
///     FileNotFoundError: a URDF file that does not exist.
///     OSError: the operating system refused a worker thread.
#[pyclass(module = "legible._native", name = "TwoBlockVecEnv")]
#[derive(Debug)]
pub(crate) struct TwoBlockVecEnv {
    batch: TwoBlockBatch,
    /// `None` with one thread: the batch steps on the caller's thread.
    pool: Option<lockstep::Pool>,
    num_threads: usize,
    /// The workers' spin budget, µs.
    spin_us: u64,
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
    #[pyo3(signature = (n_cubes, overlay_json, num_envs, num_threads = None, autoreset = "next_step", spin_us = None))]
    fn new(
        py: Python<'_>,
        n_cubes: &Bound<'_, PyAny>,
        overlay_json: Option<&str>,
        num_envs: &Bound<'_, PyAny>,
        num_threads: Option<&Bound<'_, PyAny>>,
        autoreset: &str,
        spin_us: Option<&Bound<'_, PyAny>>,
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
            // No more threads than environments (an idle worker would only spin) or than the
            // pool takes.
            None => std::thread::available_parallelism()
                .map_or(1, |c| c.get())
                .min(n.max(1))
                .min(lockstep::MAX_THREADS),
        };
        if threads == 0 {
            return Err(Error::InvalidOption {
                what: "num_threads",
                value: "0".into(),
                reason: "at least one thread",
            });
        }
        let default_spin = lockstep::DEFAULT_SPIN.as_micros() as u64;
        let spin_us = match spin_us {
            Some(s) => u64::try_from(count("spin_us", s)?).unwrap_or(u64::MAX),
            None => default_spin,
        };
        // Checked with one thread too, where no worker spins: the same arguments are valid or
        // not whatever the machine's core count.
        let spin = std::time::Duration::from_micros(spin_us);
        if spin > lockstep::MAX_SPIN {
            return Err(lockstep::Error::Spin {
                value: spin,
                max: lockstep::MAX_SPIN,
            }
            .into());
        }
        let batch = py
            .detach(|| TwoBlockBatch::new(cfg, n))?
            .with_autoreset(mode);
        let pool = if threads > 1 {
            Some(lockstep::Pool::with_spin(threads, spin)?)
        } else {
            None
        };
        let last_obs = vec![0.0; n * batch.obs_dim()];
        Ok(Self {
            batch,
            pool,
            num_threads: threads,
            spin_us,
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

    /// How long (µs) a worker spins for the next step before it sleeps.
    #[getter]
    fn spin_us(&self) -> u64 {
        self.spin_us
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
        let mut bufs = self.batch.buffers();
        let (batch, pool) = (&mut self.batch, &self.pool);
        let window = &mut self.last_window;
        py.detach(|| -> Result<()> {
            let start = unix_now();
            let out = bufs.out();
            match pool {
                None => batch.step(&a, out)?,
                Some(pool) => {
                    // One environment per item: the pool hands them out by ticket, so an
                    // environment whose step runs physics (≈ 70 µs against ≈ 9 µs) does not
                    // hold the others up.
                    let mut chunks: Vec<BatchChunk<'_>> = batch.step_chunks(&a, out, 1)?.collect();
                    pool.for_each(&mut chunks, BatchChunk::run);
                }
            }
            *window = (start, unix_now());
            Ok(())
        })?;
        let BatchBuffers {
            obs,
            reward,
            terminated,
            truncated,
            success,
            final_obs,
        } = bufs;
        self.last_obs.copy_from_slice(&obs);
        // Rows only in SAME_STEP (`buffers` sizes them for the batch's mode).
        let final_obs = if final_obs.is_empty() {
            None
        } else {
            Some(PyArray1::from_vec(py, final_obs).reshape([n, d])?)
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
