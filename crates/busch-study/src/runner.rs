//! The sessions of a study: one [`Job`] per observer, taken by `threads` workers of
//! `study_kit::pool`, each with its own world and robot; results in job order, so the output does
//! not depend on the number of threads.

use indicatif::ProgressBar;

use crate::config::StudyConfig;
use crate::error::Result;
use crate::experiment::ExperimentSession;
use crate::observer::ObserverParams;
use crate::observer_model::new_observer;
use crate::policies::Robot;
use crate::protocol::{Presented, Session};
use crate::scene::ButtonWorld;

/// Creates the robot world for one worker.
pub type WorldFactory<'a> = dyn Fn() -> Result<Box<dyn ButtonWorld>> + Sync + 'a;

/// One session to run: an observer and its session ([`ExperimentSession::new`]).
pub(crate) struct Job {
    pub(crate) session: ExperimentSession,
    pub(crate) observer: ObserverParams,
}

/// Runs jobs on `threads` workers, each building its world with `factory`.
pub(crate) struct Runner<'a> {
    pub(crate) cfg: &'a StudyConfig,
    pub(crate) factory: &'a WorldFactory<'a>,
    pub(crate) threads: usize,
    pub(crate) bar: ProgressBar,
    pub(crate) buttons: [[f64; 3]; 2],
}

impl Runner<'_> {
    /// Runs every job on the workspace's one bounded pool ([`study_kit::pool::run_ordered`]);
    /// the sessions come back in job order. Each worker builds its robot once, for its first
    /// learning job.
    pub(crate) fn run(&self, jobs: &[Job], presented: &[Presented]) -> Result<Vec<Session>> {
        study_kit::pool::run_ordered(
            self.threads,
            jobs.len(),
            || Ok(None::<Robot>),
            |i, robot| {
                let r = self.run_job(&jobs[i], robot, presented);
                self.bar.inc(1);
                r
            },
        )
    }

    fn run_job(
        &self,
        job: &Job,
        robot: &mut Option<Robot>,
        presented: &[Presented],
    ) -> Result<Session> {
        match job.session.clone() {
            ExperimentSession::Learning(session) => {
                let robot = match robot {
                    Some(r) => r,
                    None => robot.insert(Robot::new(self.cfg.policy.clone(), (self.factory)()?)?),
                };
                let mut obs = new_observer(&job.observer, &robot.buttons())?;
                session.run(robot, obs.as_mut())
            }
            ExperimentSession::Presentation { session, .. } => {
                let mut obs = new_observer(&job.observer, &self.buttons)?;
                session.run(presented, obs.as_mut())
            }
        }
    }
}
