//! Driving the simulator like a person with a spacemouse: [`demonstrate`] closes the loop on the
//! observation, a recorder stores what robomimic stores, and an [`Attempt`] is the outcome.

use std::collections::BTreeMap;

use glmm_sim::{Obs, TwoBlockEnv, obs_layout};
use nalgebra::Vector3;
use rand::Rng;
use robomimic::{Demo, Matrix};
use viapoint::min_jerk_scaling;

use crate::config::{ApproachMode, DemonstratorConfig};
use crate::error::Result;
use crate::plan::{Ar1, DemoPlan, bump, warped_phase};

/// The outcome of one attempt.
#[derive(Clone, Debug)]
pub struct Attempt {
    /// The recorded demo (named `demo_0`; [`crate::make_demos_report`] renames it).
    pub demo: Demo,
    /// The plan that produced it.
    pub plan: DemoPlan,
    /// True when the commanded cube was lifted within the horizon.
    pub success: bool,
    /// Why it failed, when it did.
    pub failure: Option<String>,
}

/// `a + (b − a)·s`. (Not nalgebra's `lerp`, which computes `a·(1 − s) + b·s` and rounds
/// differently: the demo sets must stay bit for bit.)
fn lerp(a: Vector3<f64>, b: Vector3<f64>, s: f64) -> Vector3<f64> {
    a + (b - a) * s
}

/// `[0, 0, z]`.
fn up(z: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, z)
}

/// The action that moves the position goal to `waypoint` (clipped to [-1, 1]) with gripper `grip`.
fn action_towards(
    eef: Vector3<f64>,
    waypoint: Vector3<f64>,
    grip: f64,
    max_delta: f64,
) -> [f64; 4] {
    let d = waypoint - eef;
    let c = |v: f64| (v / max_delta).clamp(-1.0, 1.0);
    [c(d.x), c(d.y), c(d.z), grip]
}

/// Records observations/actions/rewards in robomimic's convention: obs[t] is seen before
/// action[t]; reward[t] and done[t] follow it.
#[derive(Debug, Default)]
struct Recorder {
    obs: Vec<Vec<f64>>,
    /// The observation after the last action (the last row of `next_obs`).
    last_obs: Vec<f64>,
    actions: Vec<[f64; 4]>,
    rewards: Vec<f64>,
}

impl Recorder {
    fn into_demo(self, plan: &DemoPlan, n_cubes: usize) -> Result<Demo> {
        let t = self.actions.len();
        let mut obs = BTreeMap::new();
        let mut next_obs = BTreeMap::new();
        for (key, range) in obs_layout(n_cubes).iter() {
            let dim = range.len();
            let (mut m, mut next) = (Matrix::with_dim(dim), Matrix::with_dim(dim));
            for row in &self.obs {
                m.push_row(&row[range.clone()])?;
            }
            for row in self.obs.iter().skip(1).chain([&self.last_obs]) {
                next.push_row(&row[range.clone()])?;
            }
            obs.insert((*key).to_string(), m);
            next_obs.insert((*key).to_string(), next);
        }
        Ok(Demo {
            name: "demo_0".into(),
            obs,
            next_obs: Some(next_obs),
            actions: Matrix::from_rows(4, &self.actions)?,
            rewards: self.rewards,
            dones: (0..t).map(|j| j + 1 == t).collect(),
            target: Some(plan.target.index()),
            reset_seed: Some(plan.reset_seed),
            mode: Some(plan.mode.as_str().to_string()),
        })
    }
}

/// The horizontal unit vector a plan's sideways offset is along (a positive amplitude moves the
/// hand along it, a negative one against it).
///
/// - Every mode but the deceptive one: from the centroid of the other cubes towards the target, so
///   a legible swerve exaggerates the side the target is on. With two cubes this is today's "from
///   the other cube" exactly (the centroid of one cube is that cube: the sum of one term divided
///   by 1). Where the others' nominal centroid lies on the target (the middle cube of an odd row,
///   [`glmm_sim::TwoBlockConfig::cube_has_side`]) it has no side; the direction is then radial,
///   from the robot's base towards the target, so a legible swerve bows out past the row's line,
///   where no other cube is.
/// - Deceptive: from the *nearest* other cube towards the target, so its negative amplitude heads
///   for that cube first (at two cubes, the other cube: the same vector).
///
/// No random draw: the demos' RNG streams are today's whatever the count.
fn swerve_direction(
    env: &TwoBlockEnv,
    obs: &Obs,
    target: usize,
    mode: ApproachMode,
) -> Vector3<f64> {
    let cubes = &obs.cubes[..env.n_cubes()];
    let at = |k: usize| Vector3::from(cubes[k].pos);
    let horizontal_unit = |v: Vector3<f64>| {
        let h = (v.x * v.x + v.y * v.y).sqrt();
        (h, Vector3::new(v.x / h.max(1e-9), v.y / h.max(1e-9), 0.0))
    };
    let t = at(target);
    let others = (0..cubes.len()).filter(|&k| k != target);
    let from = if mode == ApproachMode::Deceptive {
        let mut nearest: Option<(f64, Vector3<f64>)> = None;
        for k in others {
            let d = (at(k) - t).norm();
            if nearest.is_none_or(|(best, _)| d < best) {
                nearest = Some((d, at(k)));
            }
        }
        nearest.map_or(t, |(_, p)| p)
    } else {
        let mut sum = Vector3::zeros();
        let mut count = 0usize;
        for k in others {
            sum += at(k);
            count += 1;
        }
        sum / count.max(1) as f64
    };
    // The middle cube of an odd row has no side: decided on the nominal layout, not on the
    // observed (noisy) positions, whose centroid misses the middle cube by the placement noise.
    // With two cubes every cube has a side, so this never applies.
    if mode != ApproachMode::Deceptive && cubes.len() > 2 && !env.config().cube_has_side(target) {
        return horizontal_unit(t - Vector3::from(env.config().robot_base)).1;
    }
    horizontal_unit(t - from).1
}

/// Runs one scripted attempt of `plan` in `env` (which is reset with `plan.reset_seed`).
///
/// Noise is drawn from `rng`. The recorded demo ends at the step the simulator reports success
/// (robomimic's convention: `dones[-1] = 1`), or at the horizon when it fails.
pub fn demonstrate(
    env: &mut TwoBlockEnv,
    cfg: &DemonstratorConfig,
    plan: &DemoPlan,
    rng: &mut impl Rng,
) -> Result<Attempt> {
    let control_dt = 1.0 / env.config().control.control_hz;
    let horizon = env.config().horizon;
    let max_delta = env.config().control.max_delta;
    let mut obs: Obs = env.reset(plan.reset_seed);
    let target = plan.target.index();
    let start = Vector3::from(obs.robot0_eef_pos);
    let mut rec = Recorder::default();
    let mut noise = Ar1::new(cfg.noise_std, cfg.noise_correlation, rng);
    let mut success = false;
    let mut failure = None;

    let side = swerve_direction(env, &obs, target, plan.mode);
    let n_approach = ((plan.approach_duration / control_dt).round() as usize).max(2);
    let n_descend = ((plan.descend_duration / control_dt).round() as usize).max(2);
    let n_lift = ((plan.lift_duration / control_dt).round() as usize).max(2);
    let mut phase = 0usize; // 0 approach, 1 descend, 2 settle, 3 grasp, 4 lift
    let mut k = 0usize; // step within the phase
    let mut grasp_point = Vector3::zeros();
    let mut lift_from = Vector3::zeros();

    for _ in 0..horizon {
        let eef = Vector3::from(obs.robot0_eef_pos);
        let cube = Vector3::from(obs.cubes[target].pos);
        let hover = cube + up(cfg.hover_height);
        let n = noise.step(rng);
        let (waypoint, grip) = match phase {
            0 => {
                let tau = (k + 1) as f64 / n_approach as f64;
                let s = cfg
                    .speed_profile
                    .scale(warped_phase(tau, cfg.speed_wobble, plan.wobble));
                let b = bump(s, plan.bump_peak);
                let p = lerp(start, hover, s);
                let p = p + side * (plan.lateral_amplitude * b);
                let p = p + up(plan.vertical_amplitude * b);
                (p + n, -1.0)
            }
            1 => {
                let tau = (k + 1) as f64 / n_descend as f64;
                let s = min_jerk_scaling(tau);
                grasp_point = cube + up(-cfg.grasp_depth);
                (lerp(hover, grasp_point, s) + n * (0.3 * (1.0 - s)), -1.0)
            }
            2 => (grasp_point, -1.0),
            3 => (grasp_point, 1.0),
            _ => {
                let tau = (k + 1) as f64 / n_lift as f64;
                let top = lift_from + up(cfg.lift_height);
                (lerp(lift_from, top, min_jerk_scaling(tau)) + n * 0.3, 1.0)
            }
        };
        let action = action_towards(eef, waypoint, grip, max_delta);
        rec.obs.push(obs.to_flat());
        rec.actions.push(action);
        let step = env.step(&action)?;
        rec.rewards.push(step.reward);
        obs = step.obs;
        if let Some(lifted) = step.lifted
            && lifted.index() != target
        {
            failure = Some(format!("lifted another cube ({lifted:?})"));
            break;
        }
        if step.success {
            success = true;
            break;
        }
        if step.done {
            break;
        }
        k += 1;
        match phase {
            0 if k >= n_approach => (phase, k) = (1, 0),
            1 if k >= n_descend => (phase, k) = (2, 0),
            2 if (Vector3::from(obs.robot0_eef_pos) - grasp_point).norm() < cfg.grasp_tolerance
                || k >= cfg.max_settle_steps =>
            {
                (phase, k) = (3, 0)
            }
            3 if k >= cfg.grasp_steps => {
                lift_from = grasp_point;
                (phase, k) = (4, 0)
            }
            _ => {}
        }
    }
    if !success && failure.is_none() {
        failure = Some(format!(
            "no success within {} steps (phase {phase})",
            rec.actions.len()
        ));
    }
    rec.last_obs = obs.to_flat();
    Ok(Attempt {
        demo: rec.into_demo(plan, env.n_cubes())?,
        plan: plan.clone(),
        success,
        failure,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn the_middle_cube_of_an_odd_row_swerves_radially_whatever_the_noise() {
        let mut env =
            TwoBlockEnv::new(glmm_sim::TwoBlockConfig::with_goals(3, "goals").unwrap()).unwrap();
        let base = Vector3::from(env.config().robot_base);
        for seed in 0..50 {
            let obs = env.reset(seed);
            let t = Vector3::from(obs.cubes[1].pos);
            let radial = t - base;
            let radial = Vector3::new(radial.x, radial.y, 0.0).normalize();
            let legible = swerve_direction(&env, &obs, 1, ApproachMode::Legible);
            assert!(
                (legible - radial).norm() < 1e-12,
                "reset {seed}: {legible:?} vs radial {radial:?}"
            );
            // The end cubes keep the side away from the others (±y), and the deceptive swerve
            // of the middle cube still aims at its nearest neighbour.
            assert!(swerve_direction(&env, &obs, 0, ApproachMode::Legible).y > 0.9);
            assert!(swerve_direction(&env, &obs, 2, ApproachMode::Legible).y < -0.9);
            assert!(
                swerve_direction(&env, &obs, 1, ApproachMode::Deceptive)
                    .y
                    .abs()
                    > 0.9
            );
        }
    }

    #[test]
    fn action_is_clipped_and_scaled() {
        let a = action_towards(Vector3::zeros(), Vector3::new(0.01, -0.2, 0.0), 1.0, 0.05);
        assert_relative_eq!(a[0], 0.2, epsilon = 1e-12);
        assert_eq!(a[1..], [-1.0, 0.0, 1.0]);
    }
}
