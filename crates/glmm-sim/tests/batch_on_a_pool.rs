//! A `TwoBlockBatch` stepped on a `lockstep::Pool` (one environment per item, as the Python
//! vector env steps it) gives the sequential batch's bits, with autoresets, for 2 and 3 threads
//! and a worker that spins or sleeps between steps.

use std::time::Duration;

use glmm_sim::{BatchChunk, TwoBlockBatch, TwoBlockConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `steps` steps of `n` environments (horizon 6, so episodes end and autoreset) on random
/// actions; every output of every step, as bits. `pool = None` steps sequentially.
fn run(pool: Option<&lockstep::Pool>, n: usize, steps: usize) -> Vec<u64> {
    let cfg = TwoBlockConfig {
        horizon: 6,
        ..TwoBlockConfig::default()
    };
    let mut batch = TwoBlockBatch::new(cfg, n).unwrap();
    let mut b = batch.buffers();
    let seeds: Vec<u64> = (0..n as u64).map(|i| 100 + i).collect();
    batch.reset(&seeds, &mut b.obs).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut bits: Vec<u64> = b.obs.iter().map(|x| x.to_bits()).collect();
    for _ in 0..steps {
        let actions: Vec<f64> = (0..n * 4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let out = b.out();
        match pool {
            None => batch.step(&actions, out).unwrap(),
            Some(pool) => {
                let mut chunks: Vec<_> = batch.step_chunks(&actions, out, 1).unwrap().collect();
                pool.for_each(&mut chunks, BatchChunk::run);
            }
        }
        bits.extend(b.obs.iter().chain(&b.reward).map(|x| x.to_bits()));
        bits.extend(
            b.terminated
                .iter()
                .chain(&b.truncated)
                .chain(&b.success)
                .map(|&f| f as u64),
        );
    }
    bits
}

#[test]
fn a_batch_on_a_pool_is_the_sequential_batch_bit_for_bit() {
    let (n, steps) = (9, 20);
    let sequential = run(None, n, steps);
    for (threads, spin) in [(2, lockstep::DEFAULT_SPIN), (3, Duration::ZERO)] {
        let pool = lockstep::Pool::with_spin(threads, spin).unwrap();
        assert_eq!(
            run(Some(&pool), n, steps),
            sequential,
            "{threads} threads, spin {spin:?}"
        );
    }
}
