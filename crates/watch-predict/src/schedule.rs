//! A participant's trials: every algorithm of the design equally often, both cubes equally often
//! within each algorithm, the rollouts rotated over participants so that each is seen about equally
//! often, in an order drawn from the participant's seed; catch trials at drawn positions (never
//! the first two).
//!
//! Seeds (all from `study_kit::seeds::derive` of the design's seed): the rotation of cell `c`
//! (algorithm × cube) from stream `Rotation`, sub `c`; participant `p`'s order and catch trials
//! from stream `Order`, index `p`. Participant `p` (the `p`-th created) takes, in cell `c` with `m`
//! eligible rollouts, rotated positions `p·k … p·k + k − 1` (mod `m`), `k = trials_per_cell`.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::design::Design;
use crate::error::{Error, Result};
use crate::stimuli::{StimulusId, StimulusSet};

#[derive(Clone, Copy)]
enum Stream {
    Rotation = 1,
    Order = 2,
}

impl study_kit::seeds::Stream for Stream {
    fn id(self) -> u64 {
        self as u64
    }
}

/// Frames a catch trial shows at least (so it is a motion, not a still).
const MIN_CATCH_FRAMES: usize = 4;

/// One trial of a participant's session, as planned.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PlannedTrial {
    /// The rollout shown.
    pub stimulus: StimulusId,
    /// A catch trial (an unambiguous motion that measures attention).
    pub catch: bool,
    /// The first frame shown (0 for a test trial; a catch trial starts near the cube).
    pub start_frame: usize,
    /// The correct answer: the cube the robot lifted.
    pub answer: usize,
}

/// The trials of participant `participant` (its index among the experiment's participants).
///
/// # Errors
/// [`Error::Design`]: an invalid design, an algorithm the stimuli do not have, a cell with fewer
/// eligible rollouts than `trials_per_cell`, no rollout that can be a catch trial for a cube.
pub fn schedule(design: &Design, set: &StimulusSet, participant: u64) -> Result<Vec<PlannedTrial>> {
    design.validate()?;
    let k = design.trials_per_cell;
    let mut tests = Vec::new();
    for (a, alg) in design.algorithms.iter().enumerate() {
        if !set.algorithms.contains(alg) {
            return Err(Error::design(
                "algorithms",
                alg,
                &format!("not among the stimuli's algorithms {:?}", set.algorithms),
            ));
        }
        for goal in 0..2 {
            let mut cell: Vec<&StimulusId> = set
                .stimuli
                .iter()
                .filter(|s| &s.id.algorithm == alg && s.lifted == goal)
                .map(|s| &s.id)
                .collect();
            let m = cell.len();
            if m < k {
                return Err(Error::design(
                    "trials_per_cell",
                    k,
                    &format!("{alg} lifted cube {goal} in only {m} successful rollouts"),
                ));
            }
            let c = (2 * a + goal) as u64;
            let mut rot = ChaCha8Rng::seed_from_u64(study_kit::seeds::derive(
                design.seed,
                Stream::Rotation,
                c,
                0,
            ));
            cell.shuffle(&mut rot);
            let m64 = m as u64;
            for j in 0..k as u64 {
                let pos = ((participant % m64) * (k as u64 % m64) + j) % m64;
                tests.push(PlannedTrial {
                    stimulus: cell[pos as usize].clone(),
                    catch: false,
                    start_frame: 0,
                    answer: goal,
                });
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(study_kit::seeds::derive(
        design.seed,
        Stream::Order,
        0,
        participant,
    ));
    tests.shuffle(&mut rng);
    if design.catch_trials == 0 {
        return Ok(tests);
    }
    let mut catches = Vec::new();
    let first_goal = rng.random_range(0..2usize);
    for c in 0..design.catch_trials {
        let goal = (first_goal + c) % 2;
        let candidates: Vec<(&StimulusId, usize)> = set
            .stimuli
            .iter()
            .filter(|s| s.lifted == goal && design.algorithms.contains(&s.id.algorithm))
            .filter_map(|s| {
                s.first_frame_near_goal(design.catch_distance)
                    .filter(|&f| f + MIN_CATCH_FRAMES <= s.steps)
                    .map(|f| (&s.id, f))
            })
            .collect();
        if candidates.is_empty() {
            return Err(Error::design(
                "catch_distance",
                design.catch_distance,
                &format!(
                    "no rollout of the design's algorithms comes this close to cube {goal} with {MIN_CATCH_FRAMES} frames left for a catch trial"
                ),
            ));
        }
        let (id, f) = candidates[rng.random_range(0..candidates.len())];
        catches.push(PlannedTrial {
            stimulus: id.clone(),
            catch: true,
            start_frame: f,
            answer: goal,
        });
    }
    // Insert each catch trial at a drawn position after the first two trials.
    let mut plan = tests;
    for c in catches {
        let lo = 2.min(plan.len());
        let at = rng.random_range(lo..=plan.len());
        plan.insert(at, c);
    }
    Ok(plan)
}
