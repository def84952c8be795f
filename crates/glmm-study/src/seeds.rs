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

impl study_kit::seeds::Stream for Stream {
    fn id(self) -> u64 {
        self as u64
    }
}

/// The workspace's one seed derivation ([`study_kit::seeds::derive`]), with this study's streams.
pub use study_kit::seeds::derive;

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

    #[test]
    fn stream_ids_are_the_studys_since_its_first_results() {
        let ids: Vec<u64> = [
            Stream::Demos,
            Stream::Training,
            Stream::EvalReset,
            Stream::TestReset,
            Stream::TestPolicy,
            Stream::EvalPolicy,
        ]
        .iter()
        .map(|&s| study_kit::seeds::Stream::id(s))
        .collect();
        assert_eq!(ids, vec![1, 2, 3, 4, 5, 6]);
    }
}
