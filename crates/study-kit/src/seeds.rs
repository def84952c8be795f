//! Seed derivation: every stochastic stage of a study draws from its own stream of the master
//! seed, so changing one stage's budget (e.g. the number of rollouts) leaves the others untouched.
//!
//! Each study names its streams with an enum implementing [`Stream`]; [`derive()`] is the one
//! derivation of the workspace.

/// A named stream of a study's master seed. `id` must be distinct per stream and below 2^8
/// (it is placed in the top byte of the master seed before mixing).
pub trait Stream: Copy {
    /// The stream's number.
    fn id(self) -> u64;
}

/// splitmix64 finaliser.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A seed for `index` within `stream` (and `sub`, e.g. a model, algorithm or experiment index) of
/// `master`.
pub fn derive(master: u64, stream: impl Stream, sub: u64, index: u64) -> u64 {
    mix(mix(mix(master ^ (stream.id() << 56)) ^ sub) ^ index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy)]
    enum S {
        A = 3,
        B = 4,
    }
    impl Stream for S {
        fn id(self) -> u64 {
            self as u64
        }
    }

    #[test]
    fn streams_differ_and_are_stable() {
        let a = derive(0, S::B, 0, 0);
        assert_eq!(a, derive(0, S::B, 0, 0));
        assert_ne!(a, derive(0, S::A, 0, 0));
        assert_ne!(a, derive(1, S::B, 0, 0));
        assert_ne!(a, derive(0, S::B, 1, 0));
        assert_ne!(a, derive(0, S::B, 0, 1));
    }

    #[test]
    fn values_are_pinned() {
        // Computed independently in Python (splitmix64 finaliser, 64-bit wrapping):
        //   derive(m, s, sub, i) = mix(mix(mix(m ^ (s << 56)) ^ sub) ^ i)
        // The GLMM study's seeds since its first results follow this formula.
        assert_eq!(derive(0, S::B, 0, 0), 6055275355786726736);
        assert_eq!(derive(7, S::A, 2, 3), 12978720722681478750);
    }
}
