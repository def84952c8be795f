//! The Busch study's random streams: every seed is `study_kit::seeds::derive(master, stream, group,
//! index)`, with the streams named by [`BuschStream`] and the observer groups by [`Group`].
//!
//! * the observers of a group: `derive(seed, Observers, group, 0)` seeds its population sample;
//! * observer `i`'s session (button order or presentation order, and the PI^BB seeds):
//!   `derive(seed, Session, group, i)`;
//! * within a session, the PI^BB optimiser of button `b`: `derive(session, Optimiser, b, 0)`.

use study_kit::seeds::{Stream, derive};

/// A named stream of the study's master seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BuschStream {
    /// The parameters of a group's observers (`PopulationConfig::sample`).
    Observers = 1,
    /// One observer's session.
    Session = 2,
    /// One button's PI^BB optimiser within a session (master = the session's seed).
    Optimiser = 3,
}

impl Stream for BuschStream {
    fn id(self) -> u64 {
        self as u64
    }
}

/// The observer groups of the study (the `sub` of the derivation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Group {
    /// Experiment A (DMP).
    A = 0,
    /// Experiment B (viapoint).
    B = 1,
    /// Experiment C with the DMP policies of A.
    CDmp = 2,
    /// Experiment C with the viapoint policies of B.
    CViapoint = 3,
    /// Experiment D.
    D = 4,
}

/// The seed for `index` in `group` of `stream` of `master`.
pub fn seed(master: u64, stream: BuschStream, group: Group, index: u64) -> u64 {
    derive(master, stream, group as u64, index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_and_groups_differ() {
        let all = [
            seed(2016, BuschStream::Observers, Group::A, 0),
            seed(2016, BuschStream::Session, Group::A, 0),
            seed(2016, BuschStream::Session, Group::B, 0),
            seed(2016, BuschStream::Session, Group::A, 1),
            seed(2016, BuschStream::Optimiser, Group::A, 0),
        ];
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert_ne!(a, b);
            }
        }
        assert_eq!(
            seed(2016, BuschStream::Session, Group::D, 3),
            derive(2016, BuschStream::Session, 4, 3)
        );
    }
}
