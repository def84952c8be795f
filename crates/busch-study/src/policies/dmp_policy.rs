//! The DMP policy of Experiment A: per button a 7-D joint-space DMP (3 basis functions per joint,
//! 21 parameters θ = forcing-term weights / `dmp_weight_unit`), trained on the straight line's
//! joint angles. It keeps integrating, converging on its goal, through the hold.

use dmp::{Dmp, Integrator, RolloutPlan, Trajectory};

use super::{ButtonPolicy, JointPlan, PolicyConfig, StraightLine, check_request};
use crate::error::Result;
use crate::scene::ButtonWorld;

/// The joint-space DMP policy, per button.
#[derive(Clone, Debug)]
pub struct DmpPolicy {
    cfg: PolicyConfig,
    /// The DMP per button; its weights are those of the last plan.
    dmps: [Dmp; 2],
    /// θ of the trained DMPs.
    theta0: [Vec<f64>; 2],
    rollout: RolloutPlan,
    traj: Trajectory,
}

impl DmpPolicy {
    /// DMPs trained on `straight`'s joint trajectories (start = home pose, goal = the line's last
    /// configuration, τ = the motion duration).
    pub fn new(cfg: &PolicyConfig, straight: &StraightLine) -> Result<Self> {
        let train = |b: usize| -> Result<Dmp> {
            let line = straight.line(b);
            let rows: Vec<Vec<f64>> = line.q.iter().map(|r| r.to_vec()).collect();
            Ok(Dmp::train(
                &cfg.dmp,
                &line.times,
                &rows,
                cfg.dmp_regularisation,
            )?)
        };
        let dmps = [train(0)?, train(1)?];
        let theta0 = [0, 1].map(|b| {
            dmps[b]
                .weights()
                .iter()
                .map(|w| w / cfg.dmp_weight_unit)
                .collect()
        });
        let rollout = dmps[0].plan(cfg.dt, cfg.n_motion() + cfg.n_hold(), Integrator::Rk4)?;
        Ok(Self {
            cfg: cfg.clone(),
            dmps,
            theta0,
            rollout,
            traj: Trajectory::new(),
        })
    }
}

impl DmpPolicy {
    /// How far one standard-normal sample of raw forcing-term weights moves the TCP (m): the
    /// root of the sum over one DMP's weights of the squared largest TCP displacement over the
    /// motion per unit change of that weight (finite difference of one weight unit through the
    /// forward kinematics), the sum averaged over both buttons' DMPs. For a linear map from the
    /// weights to the path this is the root-mean-square displacement that a sample with unit
    /// variance in every weight causes. The geometry the θ units rule needs
    /// ([`PolicyConfig::theta_unit_fraction`]).
    pub fn tcp_per_weight_sample(&mut self, world: &mut dyn ButtonWorld) -> Result<f64> {
        let delta = 1.0;
        let mut sum = 0.0;
        for b in 0..2 {
            let theta0 = self.theta0[b].clone();
            let base = self.plan(world, b, &theta0)?.planned_tcp;
            for i in 0..theta0.len() {
                let mut th = theta0.clone();
                th[i] += delta / self.cfg.dmp_weight_unit;
                let tcp = self.plan(world, b, &th)?.planned_tcp;
                let largest = tcp
                    .iter()
                    .zip(&base)
                    .map(|(p, q)| {
                        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
                            .sqrt()
                    })
                    .fold(0.0, f64::max);
                sum += (largest / delta).powi(2);
            }
            // Leave the DMP with its initial weights.
            self.plan(world, b, &theta0)?;
        }
        Ok((sum / 2.0).sqrt())
    }
}

impl ButtonPolicy for DmpPolicy {
    fn theta0(&self, button: usize) -> Vec<f64> {
        self.theta0[button].clone()
    }

    fn plan(
        &mut self,
        _world: &mut dyn ButtonWorld,
        button: usize,
        theta: &[f64],
    ) -> Result<JointPlan> {
        check_request(button, theta)?;
        let w: Vec<f64> = theta.iter().map(|t| t * self.cfg.dmp_weight_unit).collect();
        let dmp = &mut self.dmps[button];
        dmp.set_weights(&w)?;
        dmp.integrate_into(&self.rollout, &mut self.traj)?;
        let q: Vec<[f64; 7]> = (0..self.traj.len())
            .map(|i| {
                let p = self.traj.position(i);
                std::array::from_fn(|j| p[j].clamp(glmm_sim::Q_MIN[j], glmm_sim::Q_MAX[j]))
            })
            .collect();
        let jerk = self.cfg.jerk(&q)?;
        let planned_tcp = q
            .iter()
            .map(|r| {
                let p = glmm_sim::tcp_position(r);
                [p.x, p.y, p.z]
            })
            .collect();
        Ok(JointPlan {
            times: self.traj.times().to_vec(),
            q,
            jerk,
            ik_converged: true,
            planned_tcp,
        })
    }
}
