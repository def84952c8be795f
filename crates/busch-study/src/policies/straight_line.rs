//! S: the straight minimum-jerk line from the home TCP to each button's press point
//! (`viapoint::min_jerk_line`), mapped to joints once with the world's IK. No parameters. It is
//! also the DMP's demonstration.

use super::{ButtonPolicy, JointPlan, PolicyConfig, check_request};
use crate::error::Result;
use crate::scene::ButtonWorld;

/// The straight line to one button: times, TCP path and its IK joint angles (no hold).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Line {
    pub(super) times: Vec<f64>,
    pub(super) tcp: Vec<[f64; 3]>,
    pub(super) q: Vec<[f64; 7]>,
}

/// The straight minimum-jerk baseline S of Experiment D, per button.
#[derive(Clone, Debug)]
pub struct StraightLine {
    cfg: PolicyConfig,
    lines: [Line; 2],
}

impl StraightLine {
    /// The lines to both buttons of `world`, sampled every `cfg.dt` over `cfg.duration`.
    pub fn new(cfg: &PolicyConfig, world: &mut dyn ButtonWorld) -> Result<Self> {
        let home = world.home_tcp();
        let mut line = |b: usize| -> Result<Line> {
            let (times, tcp) =
                viapoint::min_jerk_line(home, world.press_point(b), cfg.n_motion(), cfg.dt);
            let (q, _converged) = world.task_to_joints(&times, &tcp)?;
            Ok(Line { times, tcp, q })
        };
        let lines = [line(0)?, line(1)?];
        Ok(Self {
            cfg: cfg.clone(),
            lines,
        })
    }

    /// The line to `button` (0 or 1).
    pub(super) fn line(&self, button: usize) -> &Line {
        &self.lines[button]
    }
}

impl ButtonPolicy for StraightLine {
    fn theta0(&self, _button: usize) -> Vec<f64> {
        Vec::new()
    }

    fn plan(
        &mut self,
        _world: &mut dyn ButtonWorld,
        button: usize,
        theta: &[f64],
    ) -> Result<JointPlan> {
        check_request(button, theta)?;
        let Line { times, tcp, q } = self.lines[button].clone();
        let (mut times, mut q) = (times, q);
        let jerk = self.cfg.jerk(&tcp)?;
        self.cfg.append_hold(&mut times, &mut q);
        Ok(JointPlan {
            times,
            q,
            jerk,
            ik_converged: true,
            planned_tcp: tcp,
        })
    }
}
