//! The shuffled-epoch minibatch sampler.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Shuffled-epoch minibatch sampler (its state is checkpointed).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct BatchSampler {
    perm: Vec<u32>,
    cursor: usize,
}

impl BatchSampler {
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
