//! [`Trajectory`]: a DMP rollout sampled on a uniform time grid.

use serde::Serialize;

/// Times, positions, velocities and accelerations of a D-dimensional rollout.
///
/// Positions, velocities and accelerations are stored flat, row-major: sample `i`, dimension `d`
/// is at index `i * n_dims + d`. Use [`Trajectory::position`] etc. for one sample's row.
/// A `Trajectory` is reusable: [`crate::Dmp::integrate_into`] overwrites it without reallocating
/// once its buffers are large enough.
#[derive(Serialize, Clone, Debug, PartialEq, Default)]
pub struct Trajectory {
    pub(crate) n_dims: usize,
    pub(crate) times: Vec<f64>,
    pub(crate) positions: Vec<f64>,
    pub(crate) velocities: Vec<f64>,
    pub(crate) accelerations: Vec<f64>,
    /// Work space of [`crate::Dmp::integrate_into`] (forcing terms on the grid); not part of the
    /// trajectory's value.
    #[serde(skip)]
    pub(crate) scratch: Scratch,
}

/// Reusable work buffer; compares equal to any other and prints as `..`.
#[derive(Clone, Default)]
pub(crate) struct Scratch(pub(crate) Vec<f64>);

impl PartialEq for Scratch {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("..")
    }
}

impl Trajectory {
    /// An empty trajectory (to be filled by [`crate::Dmp::integrate_into`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Resizes all buffers for `n_samples` × `n_dims` (allocates only when growing past capacity).
    pub(crate) fn resize(&mut self, n_samples: usize, n_dims: usize) {
        self.n_dims = n_dims;
        self.times.resize(n_samples, 0.0);
        self.positions.resize(n_samples * n_dims, 0.0);
        self.velocities.resize(n_samples * n_dims, 0.0);
        self.accelerations.resize(n_samples * n_dims, 0.0);
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True if there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Number of dimensions D.
    pub fn n_dims(&self) -> usize {
        self.n_dims
    }

    /// Sample times (t = 0 at the start of the movement).
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// All positions, flat row-major (n_samples × D).
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// All velocities, flat row-major (n_samples × D).
    pub fn velocities(&self) -> &[f64] {
        &self.velocities
    }

    /// All accelerations, flat row-major (n_samples × D).
    pub fn accelerations(&self) -> &[f64] {
        &self.accelerations
    }

    /// Position of sample `i` (length D). Panics if `i >= len()`.
    pub fn position(&self, i: usize) -> &[f64] {
        &self.positions[i * self.n_dims..(i + 1) * self.n_dims]
    }

    /// Velocity of sample `i` (length D). Panics if `i >= len()`.
    pub fn velocity(&self, i: usize) -> &[f64] {
        &self.velocities[i * self.n_dims..(i + 1) * self.n_dims]
    }

    /// Acceleration of sample `i` (length D). Panics if `i >= len()`.
    pub fn acceleration(&self, i: usize) -> &[f64] {
        &self.accelerations[i * self.n_dims..(i + 1) * self.n_dims]
    }

    /// Positions as one `Vec` per sample.
    pub fn position_rows(&self) -> Vec<Vec<f64>> {
        self.positions
            .chunks_exact(self.n_dims.max(1))
            .map(<[f64]>::to_vec)
            .collect()
    }
}
