//! The shuffled-epoch minibatch sampler.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::FieldError;

/// Shuffled-epoch minibatch sampler (its state is checkpointed).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct BatchSampler {
    perm: Vec<u32>,
    cursor: usize,
}

impl BatchSampler {
    /// Errors unless this is a state [`BatchSampler::next_batch`] can continue from (a
    /// restored checkpoint's): `perm` a permutation of `0..perm.len()` and `cursor` within it.
    pub(crate) fn check(&self) -> Result<(), FieldError> {
        let n = self.perm.len();
        let mut seen = vec![false; n];
        for (i, &w) in self.perm.iter().enumerate() {
            let w = w as usize;
            let field = || format!("state.sampler.perm[{i}]");
            if w >= n {
                return Err(FieldError::new(
                    field(),
                    format!("window index {w} is out of range for a permutation of {n} windows"),
                ));
            }
            if std::mem::replace(&mut seen[w], true) {
                return Err(FieldError::new(
                    field(),
                    format!("window index {w} appears twice (not a permutation)"),
                ));
            }
        }
        if self.cursor > n {
            return Err(FieldError::new(
                "state.sampler.cursor",
                format!(
                    "{} is past the end of the {n}-window permutation",
                    self.cursor
                ),
            ));
        }
        Ok(())
    }

    /// Windows the current permutation covers (0 before the first batch).
    pub(crate) fn len(&self) -> usize {
        self.perm.len()
    }

    pub(crate) fn next_batch(&mut self, n: usize, b: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
        if self.perm.len() != n || self.cursor + b > n {
            self.perm = (0..n as u32).collect();
            for i in (1..n).rev() {
                let j = rng.random_range(0..=i);
                self.perm.swap(i, j);
            }
            self.cursor = 0;
        }
        let out = self.perm[self.cursor..self.cursor + b]
            .iter()
            .map(|&i| i as usize)
            .collect();
        self.cursor += b;
        out
    }
}
