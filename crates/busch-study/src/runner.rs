//! The thread pool that runs sessions: one [`Job`] per observer, taken by `threads` workers,
//! each with its own world and robot; results in job order, so the output does not depend on the
//! number of threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::ProgressBar;

use crate::config::StudyConfig;
use crate::error::Result;
use crate::observer::{ObserverParams, SimulatedObserver};
use crate::policies::{PolicyKind, Robot};
use crate::protocol::{self, Presented, Session};
use crate::scene::ButtonWorld;

/// Creates the robot world for one worker.
pub type WorldFactory<'a> = dyn Fn() -> Result<Box<dyn ButtonWorld>> + Sync + 'a;

/// One session to run.
pub(crate) enum Job {
    /// A learning session (A, B, C) of policy `kind` from `theta0`.
    Learn {
        kind: PolicyKind,
        theta0: [Vec<f64>; 2],
        observer: ObserverParams,
        seed: u64,
    },
    /// A presentation session (D) of the runner's presented trajectories.
    Present { observer: ObserverParams, seed: u64 },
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
    /// Runs every job; the sessions come back in job order.
    pub(crate) fn run(&self, jobs: &[Job], presented: &[Presented]) -> Result<Vec<Session>> {
        let results: Mutex<Vec<Option<Result<Session>>>> =
            Mutex::new((0..jobs.len()).map(|_| None).collect());
        let next = AtomicUsize::new(0);
        let worker = || -> Result<()> {
            let mut robot: Option<Robot> = None;
            loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= jobs.len() {
                    return Ok(());
                }
                let r = (|| -> Result<Session> {
                    match &jobs[i] {
                        Job::Learn {
                            kind,
                            theta0,
                            observer,
                            seed,
                        } => {
                            if robot.is_none() {
                                robot =
                                    Some(Robot::new(self.cfg.policy.clone(), (self.factory)()?)?);
                            }
                            let robot = robot.as_mut().expect("just built");
                            let mut obs =
                                SimulatedObserver::new(observer.clone(), &robot.buttons())?;
                            protocol::learning_session(
                                robot,
                                *kind,
                                theta0,
                                &mut obs,
                                observer.clone(),
                                &self.cfg.protocol,
                                *seed,
                            )
                        }
                        Job::Present { observer, seed } => {
                            let mut obs = SimulatedObserver::new(observer.clone(), &self.buttons)?;
                            protocol::presentation_session(
                                presented,
                                self.cfg.d_sequences,
                                &mut obs,
                                observer.clone(),
                                *seed,
                            )
                        }
                    }
                })();
                self.bar.inc(1);
                results.lock().expect("poisoned")[i] = Some(r);
            }
        };
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..self.threads.min(jobs.len()).max(1))
                .map(|_| s.spawn(worker))
                .collect();
            for h in handles {
                h.join().expect("worker panicked")?;
            }
            Ok::<(), crate::Error>(())
        })?;
        results
            .into_inner()
            .expect("poisoned")
            .into_iter()
            .map(|r| r.expect("every job ran"))
            .collect()
    }
}
