//! The viapoint policy of Experiment B: θ = (h, α) in task space (viapoint crate; h in units of
//! `viapoint_h_unit`), mapped to joints with the world's IK.

use nalgebra::Vector3;

use super::{ButtonPolicy, JointPlan, PolicyConfig, check_request};
use crate::error::{Error, Result};
use crate::scene::ButtonWorld;

/// The task-space viapoint policy, per button.
#[derive(Clone, Debug)]
pub struct ViapointPolicy {
    cfg: PolicyConfig,
    policies: [viapoint::ViapointPolicy; 2],
}

impl ViapointPolicy {
    /// Policies from the home TCP to each button's press point of `world` over `cfg.duration`.
    pub fn new(cfg: &PolicyConfig, world: &dyn ButtonWorld) -> Result<Self> {
        let home = Vector3::from(world.home_tcp());
        let policy = |b: usize| {
            viapoint::ViapointPolicy::new(home, Vector3::from(world.press_point(b)), cfg.duration)
        };
        Ok(Self {
            cfg: cfg.clone(),
            policies: [policy(0)?, policy(1)?],
        })
    }

    /// θ of the policy (h in units of `viapoint_h_unit`) → viapoint crate's (h in m, α in rad).
    fn viapoint_theta(&self, theta: &[f64]) -> Result<[f64; 2]> {
        if theta.len() != 2 {
            return Err(Error::config(
                "theta",
                theta.len(),
                "the viapoint policy has 2 parameters (h, alpha)",
            ));
        }
        Ok([theta[0] * self.cfg.viapoint_h_unit, theta[1]])
    }
}

impl ButtonPolicy for ViapointPolicy {
    fn theta0(&self, _button: usize) -> Vec<f64> {
        vec![0.0, 0.0]
    }

    fn plan(
        &mut self,
        world: &mut dyn ButtonWorld,
        button: usize,
        theta: &[f64],
    ) -> Result<JointPlan> {
        check_request(button, theta)?;
        let th = self.viapoint_theta(theta)?;
        let tt = self.policies[button].sample(&th, self.cfg.dt)?;
        let path = tt.position_arrays();
        let mut times = tt.times;
        let jerk = self.cfg.jerk(&path)?;
        let (mut q, ik_converged) = world.task_to_joints(&times, &path)?;
        self.cfg.append_hold(&mut times, &mut q);
        Ok(JointPlan {
            times,
            q,
            jerk,
            ik_converged,
            planned_tcp: path,
        })
    }
}
