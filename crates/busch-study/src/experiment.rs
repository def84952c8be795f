//! The paper's experiments A–D and how one observer's session of each is set up: which policy
//! representation, from which parameters, with which seed (and so which PI^BB optimisers and
//! button order), or which trajectory types a presentation shows.
//!
//! [`ExperimentSession::new`] is the one place this is decided: [`run_study`](crate::run_study)
//! builds every simulated observer's session with it, and the browser experiment (`busch-web`)
//! every participant's.
//!
//! | experiment | policies | sources | seed group |
//! | --- | --- | --- | --- |
//! | A | the robot's initial DMP policies | — | [`Group::A`] |
//! | B | the robot's initial viapoint policies | — | [`Group::B`] |
//! | C | the optimised policies of one A (DMP) or B (viapoint) session | one | [`Group::CDmp`] / [`Group::CViapoint`] |
//! | D | the optimised policies of A sessions (`DMP_1`, `DMP_2`, …) and B sessions (`VP_1`, …), in the order given, then the straight line `S` | any | [`Group::D`] |
//!
//! The session of observer `index` of a group has the seed
//! `seeds::seed(cfg.seed, BuschStream::Session, group, index)`.

use serde::{Deserialize, Serialize};

use crate::config::StudyConfig;
use crate::error::{Error, Result};
use crate::observer::{Evaluator, ObserverParams};
use crate::policies::{Execution, PolicyKind, Robot};
use crate::protocol::{
    LearningSession, PlannedMotion, PresentationSession, Presented, Session, TrialPlan, TrialRecord,
};
use crate::seeds::{BuschStream, Group, seed};

/// One of the paper's experiments. Its name ("A" … "D") is the same in config files, the
/// browser experiment's API and its database (serde's, [`Experiment::name`]).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Experiment {
    /// DMP policy learning (§3).
    A,
    /// Viapoint policy learning (§4).
    B,
    /// Learning from previously optimised policies (§5, Fig. 10).
    C,
    /// Presentation of optimised and straight trajectories to new observers (§5, Fig. 11).
    D,
}

impl Experiment {
    /// A, B, C, D.
    pub const ALL: [Experiment; 4] = [Self::A, Self::B, Self::C, Self::D];

    /// "A", "B", "C" or "D".
    pub fn name(self) -> &'static str {
        match self {
            Self::A => "A",
            Self::B => "B",
            Self::C => "C",
            Self::D => "D",
        }
    }

    /// The experiment named exactly `name` ("A" … "D", as [`name`](Self::name) writes it;
    /// [`FromStr`](std::str::FromStr) also takes lower case and surrounding blanks).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }

    /// The seed group of a session of this experiment started from `sources` (C: the group of
    /// its source's policy representation). Refuses sources that do not fit the experiment
    /// (A and B take none, C exactly one, C and D only A or B sessions).
    pub fn group(self, sources: &[SourceSession<'_>]) -> Result<Group> {
        let bad = |reason: String| Error::BadSource {
            experiment: self,
            reason,
        };
        if let Some(s) = sources
            .iter()
            .find(|s| !matches!(s.experiment, Self::A | Self::B))
        {
            return Err(bad(format!(
                "a source of Experiment {} (sources are A or B sessions)",
                s.experiment
            )));
        }
        match self {
            Self::A | Self::B if !sources.is_empty() => Err(bad(format!(
                "{} sources (A and B start from the robot's initial policies)",
                sources.len()
            ))),
            Self::A => Ok(Group::A),
            Self::B => Ok(Group::B),
            Self::C => match sources {
                [s] if s.experiment == Self::A => Ok(Group::CDmp),
                [_] => Ok(Group::CViapoint),
                _ => Err(bad(format!(
                    "{} sources (C starts from one A or B session)",
                    sources.len()
                ))),
            },
            Self::D => Ok(Group::D),
        }
    }
}

impl std::fmt::Display for Experiment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Experiment {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "A" | "a" => Ok(Self::A),
            "B" | "b" => Ok(Self::B),
            "C" | "c" => Ok(Self::C),
            "D" | "d" => Ok(Self::D),
            other => Err(Error::config("experiments", other, "expected A, B, C or D")),
        }
    }
}

/// A finished session of Experiment A or B whose optimised policies (its PI^BB means,
/// [`Session::final_theta`]) a session of C or D starts from.
#[derive(Clone, Copy, Debug)]
pub struct SourceSession<'a> {
    /// A (DMP policies) or B (viapoint policies).
    pub experiment: Experiment,
    /// The session.
    pub session: &'a Session,
}

impl SourceSession<'_> {
    /// The optimised θ per button.
    fn final_pair(&self, of: Experiment) -> Result<[Vec<f64>; 2]> {
        match self.session.final_theta.as_slice() {
            [a, b] => Ok([a.clone(), b.clone()]),
            other => Err(Error::BadSource {
                experiment: of,
                reason: format!(
                    "a source session of {} with {} optimised policies (expected 2, one per button)",
                    self.experiment,
                    other.len()
                ),
            }),
        }
    }

    /// The policy representation and the label stem of a D trajectory type.
    fn kind(&self) -> (PolicyKind, &'static str) {
        if self.experiment == Experiment::A {
            (PolicyKind::Dmp, "DMP")
        } else {
            (PolicyKind::Viapoint, "VP")
        }
    }
}

/// A trajectory type of Experiment D: an A or B session's optimised policy, or the straight
/// line S.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PresentedPolicy {
    /// "DMP_1", "VP_1", ..., "S".
    pub label: String,
    /// Policy representation.
    pub kind: PolicyKind,
    /// θ per button (empty for S).
    pub theta: [Vec<f64>; 2],
}

impl PresentedPolicy {
    /// The trajectory types shown from `sources`: per source its optimised policies, labelled
    /// `DMP_k` (A) or `VP_k` (B) with k counting per representation in the order given, then S.
    pub fn from_sources(sources: &[SourceSession<'_>]) -> Result<Vec<Self>> {
        Experiment::D.group(sources)?;
        let mut counts = [0usize; 2];
        let mut presented = Vec::with_capacity(sources.len() + 1);
        for s in sources {
            let (kind, stem) = s.kind();
            let c = usize::from(kind == PolicyKind::Viapoint);
            counts[c] += 1;
            presented.push(Self {
                label: format!("{stem}_{}", counts[c]),
                kind,
                theta: s.final_pair(Experiment::D)?,
            });
        }
        presented.push(Self {
            label: "S".into(),
            kind: PolicyKind::Straight,
            theta: [Vec::new(), Vec::new()],
        });
        Ok(presented)
    }

    /// Its motion to `button`.
    pub fn execute(&self, robot: &mut Robot, button: usize) -> Result<Execution> {
        robot.execute(self.kind, button, &self.theta[button])
    }

    /// Its motions to both buttons.
    pub fn execute_both(&self, robot: &mut Robot) -> Result<Presented> {
        Ok(Presented {
            label: self.label.clone(),
            executions: [self.execute(robot, 0)?, self.execute(robot, 1)?],
        })
    }
}

/// One observer's step-able session of any experiment: the study's own
/// [`LearningSession`] (A, B, C) or [`PresentationSession`] (D, with the trajectory types it
/// presents). A plain serde value, so a browser participant's survives a server restart.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub enum ExperimentSession {
    /// Experiments A, B, C.
    Learning(Box<LearningSession>),
    /// Experiment D, with the trajectory types it presents.
    Presentation {
        /// The session.
        session: Box<PresentationSession>,
        /// Its trajectory types, by index.
        presented: Vec<PresentedPolicy>,
    },
}

impl ExperimentSession {
    /// The session of observer `index` of `experiment` (the index within its seed group),
    /// started from `sources` (see [`Experiment::group`]), for the observer `observer`
    /// (recorded in the [`Session`]; a person's may be the default). A and B start from
    /// `robot`'s initial policies.
    pub fn new(
        cfg: &StudyConfig,
        experiment: Experiment,
        index: u64,
        sources: &[SourceSession<'_>],
        robot: &Robot,
        observer: ObserverParams,
    ) -> Result<Self> {
        let group = experiment.group(sources)?;
        let session_seed = seed(cfg.seed, BuschStream::Session, group, index);
        let learning = |kind: PolicyKind, theta0: [Vec<f64>; 2]| -> Result<Self> {
            let s =
                LearningSession::new(kind, &theta0, observer.clone(), &cfg.protocol, session_seed)?;
            Ok(Self::Learning(Box::new(s)))
        };
        match experiment {
            Experiment::A => learning(PolicyKind::Dmp, robot.theta0_pair(PolicyKind::Dmp)),
            Experiment::B => learning(
                PolicyKind::Viapoint,
                robot.theta0_pair(PolicyKind::Viapoint),
            ),
            Experiment::C => {
                let source = &sources[0];
                learning(source.kind().0, source.final_pair(experiment)?)
            }
            Experiment::D => {
                let presented = PresentedPolicy::from_sources(sources)?;
                let session = PresentationSession::new(
                    presented.iter().map(|p| p.label.clone()).collect(),
                    cfg.d_sequences,
                    observer.clone(),
                    session_seed,
                )?;
                Ok(Self::Presentation {
                    session: Box::new(session),
                    presented,
                })
            }
        }
    }

    /// The next trial.
    pub fn next_trial(&mut self) -> Option<TrialPlan> {
        match self {
            Self::Learning(s) => s.next_trial(),
            Self::Presentation { session, .. } => session.next_trial(),
        }
    }

    /// Records `observer`'s response to the current trial's motion `exec`; on error the
    /// session is unchanged.
    pub fn tell(&mut self, exec: &Execution, observer: &mut dyn Evaluator) -> Result<TrialRecord> {
        match self {
            Self::Learning(s) => s.tell(exec, observer).cloned(),
            Self::Presentation { session, .. } => session.tell(exec, observer).cloned(),
        }
    }

    /// Executes `plan` with `robot`.
    pub fn execute(&self, plan: &TrialPlan, robot: &mut Robot) -> Result<Execution> {
        match (&plan.motion, self) {
            (PlannedMotion::Presented { index }, Self::Presentation { presented, .. }) => {
                let p = presented.get(*index).ok_or(Error::BadTrial {
                    index: plan.trial,
                    field: "motion",
                    reason: format!("trajectory type {index} of {}", presented.len()),
                })?;
                p.execute(robot, plan.button)
            }
            _ => robot.execute_plan(plan),
        }
    }

    /// Trials recorded.
    pub fn trials(&self) -> &[TrialRecord] {
        match self {
            Self::Learning(s) => s.trials(),
            Self::Presentation { session, .. } => session.trials(),
        }
    }

    /// Trials of the whole session.
    pub fn n_trials(&self) -> usize {
        match self {
            Self::Learning(s) => s.n_trials(),
            Self::Presentation { session, .. } => session.n_trials(),
        }
    }

    /// PI^BB updates per button (zeros for D).
    pub fn n_updates(&self) -> [usize; 2] {
        match self {
            Self::Learning(s) => s.n_updates(),
            Self::Presentation { .. } => [0, 0],
        }
    }

    /// The (partial) session in the study's format.
    pub fn to_session(&self) -> Session {
        match self {
            Self::Learning(s) => s.as_ref().clone().into_session(),
            Self::Presentation { session, .. } => session.as_ref().clone().into_session(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_serde_and_from_name() {
        for e in Experiment::ALL {
            assert_eq!(serde_json::to_string(&e).unwrap(), format!("\"{e}\""));
            assert_eq!(Experiment::from_name(e.name()), Some(e));
            assert_eq!(e.name().to_lowercase().parse::<Experiment>().unwrap(), e);
        }
        assert_eq!(Experiment::from_name("a"), None);
        assert_eq!(Experiment::from_name("E"), None);
    }

    #[test]
    fn sources_that_do_not_fit_are_refused() {
        let s = Session {
            observer: ObserverParams::default(),
            kind: Some(PolicyKind::Dmp),
            trials: Vec::new(),
            initial_theta: vec![vec![0.0], vec![0.0]],
            final_theta: vec![vec![1.0], vec![2.0]],
            alpha: Vec::new(),
        };
        let src = |experiment| SourceSession {
            experiment,
            session: &s,
        };
        assert_eq!(
            Experiment::C.group(&[src(Experiment::A)]).unwrap(),
            Group::CDmp
        );
        assert_eq!(
            Experiment::C.group(&[src(Experiment::B)]).unwrap(),
            Group::CViapoint
        );
        for (e, sources) in [
            (Experiment::A, vec![src(Experiment::A)]),
            (Experiment::C, vec![]),
            (Experiment::C, vec![src(Experiment::A), src(Experiment::B)]),
            (Experiment::C, vec![src(Experiment::D)]),
            (Experiment::D, vec![src(Experiment::C)]),
        ] {
            assert!(
                matches!(e.group(&sources), Err(Error::BadSource { experiment, .. }) if experiment == e),
                "{e} from {} sources",
                sources.len()
            );
        }
        let labels: Vec<String> = PresentedPolicy::from_sources(&[
            src(Experiment::B),
            src(Experiment::A),
            src(Experiment::A),
        ])
        .unwrap()
        .into_iter()
        .map(|p| p.label)
        .collect();
        assert_eq!(labels, ["VP_1", "DMP_1", "DMP_2", "S"]);
        let half = Session {
            final_theta: Vec::new(),
            ..s.clone()
        };
        let bad = SourceSession {
            experiment: Experiment::A,
            session: &half,
        };
        assert!(matches!(
            PresentedPolicy::from_sources(&[bad]),
            Err(Error::BadSource { .. })
        ));
    }
}
