//! The drift-diffusion observer: a two-choice evidence accumulator reading the direction of the
//! robot's motion (its heading towards each button). It has no memory and does not learn.
//!
//! # Model and sources
//!
//! The diffusion decision model of Ratcliff & McKoon (2008, *Neural Computation* 20(4), 873–922,
//! "The diffusion decision model: theory and data for two-choice decision tasks"): evidence `X`
//! starts at `z = a/2` (no bias) between an absorbing lower bound `0` (button 1) and upper bound
//! `a` (button 0) and moves with drift `v(t)` plus within-trial Gaussian noise of standard
//! deviation `s` per √s; the response time is the first passage time plus the non-decision time
//! `Ter` (encoding and motor time). We use their scaling convention `s = 0.1` and, per observer,
//! `a` and `Ter` drawn from the ranges that review reports as typical of two-choice fits,
//! boundary separation a ≈ 0.08–0.16 and Ter ≈ 0.3–0.45 s
//! ([`PopulationConfig::drift_diffusion`](crate::PopulationConfig)). Bound, noise and Ter are
//! these published values and are not tuned to Busch's numbers.
//!
//! *Verification status:* the ranges are the conventional ones for the `s = 0.1` scaling (the
//! two boundary separations 0.08 and 0.16 and Ter ≈ 0.3 s are also the values Ratcliff &
//! Tuerlinckx (2002, *Psychonomic Bulletin & Review* 9(3), 438–481) simulate as representative
//! of fits to data). They were written from those papers' text as recalled; on 2026-12-19 the
//! papers' parameter tables could not be retrieved here to re-check the numbers line by line.
//!
//! The drift is proportional to the stimulus strength, as in the proportional-rate diffusion
//! model that Palmer, Huk & Shadlen (2005, *Journal of Vision* 5(5), 376–404) fitted to
//! motion-direction discrimination (mean drift = k · motion coherence). Here the stimulus is the
//! heading of the TCP, and its strength is the difference of the cosines between the velocity
//! `ẋ` and the directions to the two buttons:
//!
//! ```text
//! c(t) = cos∠(ẋ, g₀ − x) − cos∠(ẋ, g₁ − x)  ∈ [−2, 2],      v(t) = k · c(t)
//! ```
//!
//! (`c = 0` while the TCP does not move: no heading). The gain `k` is the model's one free
//! parameter; it is set by the calibration rule of [`calibration`](crate::calibration) from the
//! straight-line baseline only.
//!
//! The observer integrates on its perception frames (every `frame_dt`, Euler–Maruyama). If `X`
//! reaches a bound before the robot presses, it presses that bound's button `Ter` later (it can
//! be wrong); otherwise it presses the robot's button `Ter` after the robot. On a straight line
//! the heading points almost as much at the other button (`c` small), so the straight line is
//! read late or guessed; a lateral exaggeration turns the heading away from the other button and
//! is read early; a swing orthogonal to both (e.g. upwards) lowers both cosines alike and carries
//! almost no evidence, however often it is seen.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::observer::{
    Evaluator, ObserverParams, Response, Trial, check_goals, check_trial, resample_frames, respond,
};

/// Parameters of one drift-diffusion observer (Ratcliff's notation, `s = 0.1` units).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DriftDiffusionParams {
    /// k: drift per unit of heading strength c (1/s in s = 0.1 units). The model's one free
    /// parameter; [`Default`] is the frozen output of the calibration rule
    /// ([`calibrate_drift_gain`](crate::calibration::calibrate_drift_gain)).
    pub drift_gain: f64,
    /// a: boundary separation (> 0); the start is a/2. Ratcliff & McKoon (2008): ≈ 0.08–0.16.
    pub bound: f64,
    /// s: within-trial noise per √s (≥ 0); Ratcliff's scaling convention 0.1.
    pub noise: f64,
    /// Ter: non-decision time added to the first passage (s, ≥ 0). Ratcliff & McKoon (2008):
    /// ≈ 0.3–0.45 s.
    pub non_decision_time: f64,
}

/// The frozen output of the calibration rule for the drift gain k.
pub const DRIFT_GAIN: f64 = 10.00000000000001;

impl Default for DriftDiffusionParams {
    fn default() -> Self {
        Self {
            drift_gain: DRIFT_GAIN,
            bound: 0.12,
            noise: 0.1,
            non_decision_time: 0.375,
        }
    }
}

impl DriftDiffusionParams {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        for (f, v, ok) in [
            (
                "drift_diffusion.drift_gain",
                self.drift_gain,
                self.drift_gain >= 0.0,
            ),
            ("drift_diffusion.bound", self.bound, self.bound > 0.0),
            ("drift_diffusion.noise", self.noise, self.noise >= 0.0),
            (
                "drift_diffusion.non_decision_time",
                self.non_decision_time,
                self.non_decision_time >= 0.0,
            ),
        ] {
            if !(v.is_finite() && ok) {
                return Err(Error::config(f, v, "must be finite and in range"));
            }
        }
        Ok(())
    }
}

/// The heading strength c = cos∠(v, g₀ − x) − cos∠(v, g₁ − x) (0 when `v` or a direction is zero).
pub fn heading_strength(x: [f64; 3], v: [f64; 3], goals: &[[f64; 3]; 2]) -> f64 {
    let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let speed = norm(v);
    if speed < 1e-9 {
        return 0.0;
    }
    let cos = |g: [f64; 3]| {
        let d = [g[0] - x[0], g[1] - x[1], g[2] - x[2]];
        let n = norm(d);
        if n < 1e-9 {
            1.0
        } else {
            (v[0] * d[0] + v[1] * d[1] + v[2] * d[2]) / (speed * n)
        }
    };
    cos(goals[0]) - cos(goals[1])
}

/// The drift-diffusion observer.
#[derive(Clone, Debug)]
pub struct DriftDiffusionObserver {
    params: ObserverParams,
    goals: [[f64; 3]; 2],
    rng: ChaCha8Rng,
    frames: Vec<[f64; 3]>,
}

impl DriftDiffusionObserver {
    /// An observer of a scene with exactly two goal (button) positions.
    pub fn new(params: ObserverParams, goals: &[[f64; 3]]) -> Result<Self> {
        params.validate()?;
        check_goals(goals)?;
        if goals.len() != 2 {
            return Err(Error::config(
                "goals",
                goals.len(),
                "the drift-diffusion observer is a two-choice model",
            ));
        }
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(params.seed),
            goals: [goals[0], goals[1]],
            params,
            frames: Vec::new(),
        })
    }

    /// The observer's parameters.
    pub fn params(&self) -> &ObserverParams {
        &self.params
    }
}

impl Evaluator for DriftDiffusionObserver {
    fn evaluate(&mut self, trial: &Trial<'_>) -> Result<Response> {
        check_trial(trial, 2)?;
        let p = &self.params;
        let d = &p.drift_diffusion;
        let dt = p.frame_dt;
        let t_end = trial.t_robot.max(*trial.times.last().expect("checked"));
        resample_frames(&mut self.frames, dt, trial.times, trial.tcp, t_end);
        let step_sd = d.noise * dt.sqrt();
        let mut x_ev = 0.5 * d.bound;
        let mut decision = None;
        for k in 1..self.frames.len() {
            let t = k as f64 * dt;
            if t > trial.t_robot {
                break;
            }
            let (a, b) = (self.frames[k - 1], self.frames[k]);
            let v = [(b[0] - a[0]) / dt, (b[1] - a[1]) / dt, (b[2] - a[2]) / dt];
            let c = heading_strength(b, v, &self.goals);
            let z: f64 = StandardNormal.sample(&mut self.rng);
            x_ev += d.drift_gain * c * dt + step_sd * z;
            if x_ev >= d.bound {
                decision = Some((0, t));
                break;
            }
            if x_ev <= 0.0 {
                decision = Some((1, t));
                break;
            }
        }
        Ok(respond(decision, d.non_decision_time, trial))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_straight_at_a_goal_favours_it() {
        let goals = [[0.5, 0.05, 0.0], [0.5, -0.05, 0.0]];
        let x = [0.0, 0.0, 0.0];
        let towards0 = [0.5, 0.05, 0.0];
        let c = heading_strength(x, towards0, &goals);
        assert!(c > 0.0 && c < 0.1, "{c}");
        let lateral = [0.5, 0.3, 0.0];
        assert!(heading_strength(x, lateral, &goals) > 5.0 * c);
        assert_eq!(heading_strength(x, [0.0; 3], &goals), 0.0);
        // Straight up: both cosines are equal.
        assert!(heading_strength(x, [0.0, 0.0, 1.0], &goals).abs() < 1e-12);
    }
}
