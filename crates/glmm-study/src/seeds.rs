//! Seed derivation: every stochastic stage of the study draws from its own stream of the master
//! seed, so changing one stage's budget (e.g. the number of rollouts) leaves the others untouched.

/// The streams of the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Demonstration generation.
    Demos = 1,
    /// Model initialisation and minibatches of one model (combined with the model index).
    Training = 2,
    /// Environment resets of the checkpoint-selection rollouts.
    EvalReset = 3,
    /// Environment resets of the test rollouts (shared by all algorithms: paired start states).
    TestReset = 4,
    /// Policy sampling during the test rollouts (combined with the algorithm index).
    TestPolicy = 5,
    /// Policy sampling during the checkpoint-selection rollouts.
    EvalPolicy = 6,
}

/// splitmix64 finaliser.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A seed for `index` within `stream` (and `sub`, e.g. a model or algorithm index) of `master`.
pub fn derive(master: u64, stream: Stream, sub: u64, index: u64) -> u64 {
    mix(mix(mix(master ^ ((stream as u64) << 56)) ^ sub) ^ index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_are_stable() {
        let a = derive(0, Stream::TestReset, 0, 0);
        assert_eq!(a, derive(0, Stream::TestReset, 0, 0));
        assert_ne!(a, derive(0, Stream::EvalReset, 0, 0));
        assert_ne!(a, derive(1, Stream::TestReset, 0, 0));
        assert_ne!(a, derive(0, Stream::TestReset, 1, 0));
        assert_ne!(a, derive(0, Stream::TestReset, 0, 1));
    }
}
