//! The scripted multimodal demonstrator: a stand-in for the GLMM paper's 280 spacemouse
//! demonstrations of the two-block pick (§5.1, Fig. 2).
//!
//! Per demo: a commanded target cube (balanced over the set), a start state (the simulator's
//! `reset` seed) and an approach mode drawn from a mixture —
//! [`ApproachMode::Legible`] (swerve away from the other cube), [`ApproachMode::Straight`],
//! [`ApproachMode::Deceptive`] (swerve toward it) and [`ApproachMode::Arc`] (a high arc) —
//! with per-demo random amplitude, peak position, duration and speed modulation.
//!
//! # How a demo is driven
//!
//! Like a person with a spacemouse, the demonstrator closes the loop on the observation: at every
//! control step it computes a waypoint on its intended path and emits the same 4-D action the
//! policies emit, `a = clip((waypoint − eef) / 0.05, −1, 1)` for x, y, z (robosuite's
//! OSC_POSITION scale: 1.0 moves the position goal 5 cm) plus the gripper command (−1 open,
//! +1 close). The waypoint follows a minimum-jerk time scaling `10τ³ − 15τ⁴ + 6τ⁵` of a phase
//! that is itself warped by a slow sinusoidal speed modulation (human-like speed variation),
//! plus AR(1)-correlated noise (a hand that drifts rather than jitters). Phases:
//!
//! 1. **approach** from the start to a hover point above the target cube, offset sideways
//!    (legible/deceptive/straight) or upward (arc) by a bump `sin(π s^γ)` that peaks at a
//!    random phase;
//! 2. **descend** to the grasp point (gripper open), waiting until the end effector is there;
//! 3. **grasp**: close the gripper for a few steps, holding position;
//! 4. **lift** until the simulator reports success.
//!
//! Only successful attempts that lifted the commanded cube are kept; a failed attempt is retried
//! with a new start state (same target and mode), and [`MakeDemosReport`] counts the failures.
//!
//! # Determinism
//!
//! Demo `i` of `make_demos(n, seed)` draws everything from its own ChaCha8 stream
//! (`seed`, stream `i + 1`), so a demo depends only on `(seed, i)` and the set is bit-for-bit
//! reproducible.

mod error;
pub use error::{Error, Result};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glmm_sim::{Cube, OBS_LAYOUT, Obs, TwoBlockConfig, TwoBlockEnv};
use legible_figures::pictures::{PathStyle, SceneSketch, SideAxis, StyledPath, draw_scene};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use robomimic::{Dataset, Demo, EEF_POS_KEY, Matrix};

/// An approach mode of the demonstrator's mixture.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum ApproachMode {
    /// Swerve away from the other cube (high Eq. 8 legibility).
    Legible,
    /// Straight at the target (with a little lateral wander).
    Straight,
    /// Swerve toward the other cube first (low Eq. 8 legibility).
    Deceptive,
    /// A high arc over the straight line.
    Arc,
}

impl ApproachMode {
    /// All modes, in mixture-weight order.
    pub const ALL: [ApproachMode; 4] = [Self::Legible, Self::Straight, Self::Deceptive, Self::Arc];

    /// The name stored in the demo's `mode` attribute.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Legible => "legible",
            Self::Straight => "straight",
            Self::Deceptive => "deceptive",
            Self::Arc => "arc",
        }
    }

    /// Parses [`Self::as_str`]'s names.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == name)
    }
}

/// The demonstrator's parameters. Ranges `[lo, hi]` are sampled uniformly per demo.
///
/// These are our choices (the paper describes its human demonstrations only as "a variety of
/// modes and a range of legibility"); see the module docs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DemonstratorConfig {
    /// Mixture weights of [legible, straight, deceptive, arc] (normalised internally).
    pub mode_weights: [f64; 4],
    /// Hover height of the approach's end point above the cube centre (m).
    pub hover_height: f64,
    /// Approach duration range (s).
    pub approach_duration: [f64; 2],
    /// Peak sideways offset of the legible/deceptive swerve (m).
    pub swerve_amplitude: [f64; 2],
    /// Phase (0–1 along the approach) at which the swerve or arc peaks.
    pub bump_peak: [f64; 2],
    /// Std of the sideways offset of a straight approach (m).
    pub straight_wander: f64,
    /// Peak height of the arc above the straight line (m).
    pub arc_height: [f64; 2],
    /// Relative amplitude of the speed modulation (0 = constant-speed phase).
    pub speed_wobble: f64,
    /// Stationary std of the AR(1) waypoint noise per axis (m).
    pub noise_std: f64,
    /// AR(1) coefficient of the waypoint noise per control step.
    pub noise_correlation: f64,
    /// Descent duration range (s).
    pub descend_duration: [f64; 2],
    /// How close (m) the end effector must be to the grasp point before closing.
    pub grasp_tolerance: f64,
    /// Extra steps allowed to reach the grasp point after the descent.
    pub max_settle_steps: usize,
    /// Steps with the gripper closing before lifting.
    pub grasp_steps: usize,
    /// Grasp point depth below the cube centre (m).
    pub grasp_depth: f64,
    /// Lift height above the grasp point (m).
    pub lift_height: f64,
    /// Lift duration range (s).
    pub lift_duration: [f64; 2],
    /// Attempts per demo before giving up (each with a new start state).
    pub max_attempts: usize,
}

impl Default for DemonstratorConfig {
    fn default() -> Self {
        Self {
            mode_weights: [0.3, 0.25, 0.2, 0.25],
            hover_height: 0.07,
            approach_duration: [1.8, 3.2],
            swerve_amplitude: [0.06, 0.16],
            bump_peak: [0.25, 0.5],
            straight_wander: 0.012,
            arc_height: [0.08, 0.18],
            speed_wobble: 0.3,
            noise_std: 0.004,
            noise_correlation: 0.92,
            descend_duration: [0.8, 1.3],
            grasp_tolerance: 0.008,
            max_settle_steps: 20,
            grasp_steps: 10,
            grasp_depth: 0.0,
            lift_height: 0.15,
            lift_duration: [0.8, 1.2],
            max_attempts: 20,
        }
    }
}

impl DemonstratorConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| Err(Error::InvalidConfig { field, reason });
        if self.mode_weights.iter().any(|w| !w.is_finite() || *w < 0.0)
            || self.mode_weights.iter().sum::<f64>() <= 0.0
        {
            return bad(
                "mode_weights",
                format!(
                    "{:?}: need finite, non-negative, positive sum",
                    self.mode_weights
                ),
            );
        }
        let ranges: [(&'static str, [f64; 2], f64, f64); 6] = [
            ("approach_duration", self.approach_duration, 0.2, 15.0),
            ("swerve_amplitude", self.swerve_amplitude, 0.0, 0.4),
            ("bump_peak", self.bump_peak, 0.05, 0.95),
            ("arc_height", self.arc_height, 0.0, 0.4),
            ("descend_duration", self.descend_duration, 0.1, 10.0),
            ("lift_duration", self.lift_duration, 0.1, 10.0),
        ];
        for (field, [lo, hi], min, max) in ranges {
            if !(lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max) {
                return bad(
                    field,
                    format!("[{lo}, {hi}] must satisfy {min} <= lo <= hi <= {max}"),
                );
            }
        }
        let scalars: [(&'static str, f64, f64, f64); 7] = [
            ("hover_height", self.hover_height, 0.02, 0.3),
            ("straight_wander", self.straight_wander, 0.0, 0.1),
            ("speed_wobble", self.speed_wobble, 0.0, 0.9),
            ("noise_std", self.noise_std, 0.0, 0.05),
            ("noise_correlation", self.noise_correlation, 0.0, 0.999),
            ("grasp_tolerance", self.grasp_tolerance, 0.001, 0.05),
            ("lift_height", self.lift_height, 0.05, 0.4),
        ];
        for (field, v, min, max) in scalars {
            if !(v.is_finite() && (min..=max).contains(&v)) {
                return bad(field, format!("{v} is not in [{min}, {max}]"));
            }
        }
        if !(self.grasp_depth.is_finite() && (-0.02..=0.02).contains(&self.grasp_depth)) {
            return bad(
                "grasp_depth",
                format!("{} is not in [-0.02, 0.02]", self.grasp_depth),
            );
        }
        if self.grasp_steps == 0 || self.grasp_steps > 100 {
            return bad(
                "grasp_steps",
                format!("{} is not in 1..=100", self.grasp_steps),
            );
        }
        if self.max_attempts == 0 {
            return bad("max_attempts", "must be at least 1".into());
        }
        Ok(())
    }
}

/// The per-demo random draws (kept for inspection; all derived from the demo's RNG).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DemoPlan {
    /// Commanded target.
    pub target: Cube,
    /// Approach mode.
    pub mode: ApproachMode,
    /// Seed passed to `TwoBlockEnv::reset`.
    pub reset_seed: u64,
    /// Approach duration (s).
    pub approach_duration: f64,
    /// Signed sideways offset amplitude (m; positive = away from the other cube).
    pub lateral_amplitude: f64,
    /// Upward offset amplitude (m).
    pub vertical_amplitude: f64,
    /// Phase of the bump's peak.
    pub bump_peak: f64,
    /// Speed-modulation frequency (cycles per approach) and phase (rad).
    pub wobble: [f64; 2],
    /// Descent and lift durations (s).
    pub descend_duration: f64,
    /// Lift duration (s).
    pub lift_duration: f64,
}

/// The outcome of one attempt.
#[derive(Clone, Debug)]
pub struct Attempt {
    /// The recorded demo (named `demo_0`; [`make_demos_report`] renames it).
    pub demo: Demo,
    /// The plan that produced it.
    pub plan: DemoPlan,
    /// True when the commanded cube was lifted within the horizon.
    pub success: bool,
    /// Why it failed, when it did.
    pub failure: Option<String>,
}

fn uniform(rng: &mut impl Rng, [lo, hi]: [f64; 2]) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}

fn gauss(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Minimum-jerk time scaling on [0, 1].
fn min_jerk(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// A smooth bump on [0, 1]: 0 at both ends, 1 at `peak`.
fn bump(s: f64, peak: f64) -> f64 {
    let gamma = 0.5f64.ln() / peak.ln();
    (std::f64::consts::PI * s.clamp(0.0, 1.0).powf(gamma)).sin()
}

impl DemoPlan {
    /// Draws a plan for `target` and `mode` from `rng`.
    pub fn draw(
        cfg: &DemonstratorConfig,
        target: Cube,
        mode: ApproachMode,
        rng: &mut impl Rng,
    ) -> Self {
        let reset_seed = rng.next_u64();
        let approach_duration = uniform(rng, cfg.approach_duration);
        let bump_peak = uniform(rng, cfg.bump_peak);
        let (lateral_amplitude, vertical_amplitude) = match mode {
            ApproachMode::Legible => (uniform(rng, cfg.swerve_amplitude), 0.01 * gauss(rng)),
            ApproachMode::Deceptive => (-uniform(rng, cfg.swerve_amplitude), 0.01 * gauss(rng)),
            ApproachMode::Straight => (cfg.straight_wander * gauss(rng), 0.01 * gauss(rng)),
            ApproachMode::Arc => (
                cfg.straight_wander * gauss(rng),
                uniform(rng, cfg.arc_height),
            ),
        };
        let wobble = [
            rng.random_range(0.5..1.5),
            rng.random_range(0.0..std::f64::consts::TAU),
        ];
        Self {
            target,
            mode,
            reset_seed,
            approach_duration,
            lateral_amplitude,
            vertical_amplitude,
            bump_peak,
            wobble,
            descend_duration: uniform(rng, cfg.descend_duration),
            lift_duration: uniform(rng, cfg.lift_duration),
        }
    }
}

/// Warped phase: a slow speed modulation `1 + w sin(2π f τ + φ)`, integrated and normalised so
/// the phase still runs 0 → 1.
fn warped_phase(tau: f64, wobble: f64, [f, phi]: [f64; 2]) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    let w = 2.0 * std::f64::consts::PI * f;
    // ∫₀^τ (1 + a sin(w u + φ)) du = τ + a (cos φ − cos(w τ + φ)) / w
    let integral = |t: f64| t + wobble * (phi.cos() - (w * t + phi).cos()) / w;
    (integral(tau) / integral(1.0)).clamp(0.0, 1.0)
}

/// AR(1) noise, stationary std `std`, coefficient `rho`.
struct Ar1 {
    state: [f64; 3],
    std: f64,
    rho: f64,
}

impl Ar1 {
    fn new(std: f64, rho: f64, rng: &mut impl Rng) -> Self {
        Self {
            state: [gauss(rng) * std, gauss(rng) * std, gauss(rng) * std],
            std,
            rho,
        }
    }
    fn step(&mut self, rng: &mut impl Rng) -> [f64; 3] {
        let k = (1.0 - self.rho * self.rho).sqrt() * self.std;
        for s in &mut self.state {
            *s = self.rho * *s + k * gauss(rng);
        }
        self.state
    }
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: [f64; 3], k: f64) -> [f64; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}
fn lerp(a: [f64; 3], b: [f64; 3], s: f64) -> [f64; 3] {
    add(a, scale(sub(b, a), s))
}
fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// The action that moves the position goal to `waypoint` (clipped to [-1, 1]) with gripper `grip`.
fn action_towards(eef: [f64; 3], waypoint: [f64; 3], grip: f64, max_delta: f64) -> [f64; 4] {
    let d = sub(waypoint, eef);
    let c = |v: f64| (v / max_delta).clamp(-1.0, 1.0);
    [c(d[0]), c(d[1]), c(d[2]), grip]
}

/// Records observations/actions/rewards in robomimic's convention: obs[t] is seen before
/// action[t]; reward[t] and done[t] follow it.
struct Recorder {
    obs: Vec<Vec<f64>>,
    /// The observation after the last action (the last row of `next_obs`).
    last_obs: Vec<f64>,
    actions: Vec<[f64; 4]>,
    rewards: Vec<f64>,
}

impl Recorder {
    fn into_demo(self, plan: &DemoPlan) -> Result<Demo> {
        let t = self.actions.len();
        let mut obs = BTreeMap::new();
        let mut next_obs = BTreeMap::new();
        for (key, range) in OBS_LAYOUT.iter() {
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
    let other = 1 - target;
    let start = obs.robot0_eef_pos;
    let mut rec = Recorder {
        obs: Vec::new(),
        last_obs: Vec::new(),
        actions: Vec::new(),
        rewards: Vec::new(),
    };
    let mut noise = Ar1::new(cfg.noise_std, cfg.noise_correlation, rng);
    let mut success = false;
    let mut failure = None;

    // Sideways unit vector: horizontal, from the other cube toward the target (a legible swerve
    // exaggerates the side the target is on; a deceptive one heads for the other cube first).
    let apart = sub(obs.cubes[target].pos, obs.cubes[other].pos);
    let h = (apart[0] * apart[0] + apart[1] * apart[1]).sqrt().max(1e-9);
    let side = [apart[0] / h, apart[1] / h, 0.0];

    let n_approach = ((plan.approach_duration / control_dt).round() as usize).max(2);
    let n_descend = ((plan.descend_duration / control_dt).round() as usize).max(2);
    let n_lift = ((plan.lift_duration / control_dt).round() as usize).max(2);
    let mut phase = 0usize; // 0 approach, 1 descend, 2 settle, 3 grasp, 4 lift
    let mut k = 0usize; // step within the phase
    let mut grasp_point = [0.0; 3];
    let mut lift_from = [0.0; 3];

    for _ in 0..horizon {
        let eef = obs.robot0_eef_pos;
        let cube = obs.cubes[target].pos;
        let hover = add(cube, [0.0, 0.0, cfg.hover_height]);
        let n = noise.step(rng);
        let (waypoint, grip) = match phase {
            0 => {
                let tau = (k + 1) as f64 / n_approach as f64;
                let s = min_jerk(warped_phase(tau, cfg.speed_wobble, plan.wobble));
                let b = bump(s, plan.bump_peak);
                let p = lerp(start, hover, s);
                let p = add(p, scale(side, plan.lateral_amplitude * b));
                let p = add(p, [0.0, 0.0, plan.vertical_amplitude * b]);
                (add(p, n), -1.0)
            }
            1 => {
                let tau = (k + 1) as f64 / n_descend as f64;
                let s = min_jerk(tau);
                grasp_point = add(cube, [0.0, 0.0, -cfg.grasp_depth]);
                (
                    add(lerp(hover, grasp_point, s), scale(n, 0.3 * (1.0 - s))),
                    -1.0,
                )
            }
            2 => (grasp_point, -1.0),
            3 => (grasp_point, 1.0),
            _ => {
                let tau = (k + 1) as f64 / n_lift as f64;
                let top = add(lift_from, [0.0, 0.0, cfg.lift_height]);
                (add(lerp(lift_from, top, min_jerk(tau)), scale(n, 0.3)), 1.0)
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
            failure = Some(format!("lifted the other cube ({lifted:?})"));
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
            2 if norm(sub(obs.robot0_eef_pos, grasp_point)) < cfg.grasp_tolerance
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
        demo: rec.into_demo(plan)?,
        plan: plan.clone(),
        success,
        failure,
    })
}

/// A failed attempt, for the report.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FailedAttempt {
    /// Index of the demo being generated.
    pub demo_index: usize,
    /// The plan that failed.
    pub plan: DemoPlan,
    /// Why.
    pub reason: String,
}

/// Everything [`make_demos_report`] produced.
#[derive(Clone, Debug)]
pub struct MakeDemosReport {
    /// The successful demos, `demo_0 … demo_{n-1}`.
    pub demos: Vec<Demo>,
    /// Their plans.
    pub plans: Vec<DemoPlan>,
    /// Number of attempts made (≥ n).
    pub attempts: usize,
    /// The failed attempts.
    pub failures: Vec<FailedAttempt>,
}

impl MakeDemosReport {
    /// Failed attempts / attempts.
    pub fn failure_rate(&self) -> f64 {
        if self.attempts == 0 {
            0.0
        } else {
            self.failures.len() as f64 / self.attempts as f64
        }
    }
}

/// Balanced targets for `n` demos (⌈n/2⌉ red, ⌊n/2⌋ green), shuffled by `seed`.
pub fn balanced_targets(n: usize, seed: u64) -> Vec<Cube> {
    use rand::seq::SliceRandom;
    let mut t: Vec<Cube> = (0..n)
        .map(|i| if i % 2 == 0 { Cube::Red } else { Cube::Green })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(0);
    t.shuffle(&mut rng);
    t
}

fn draw_mode(weights: &[f64; 4], rng: &mut impl Rng) -> ApproachMode {
    let total: f64 = weights.iter().sum();
    let mut u = rng.random_range(0.0..total);
    for (m, w) in ApproachMode::ALL.into_iter().zip(weights) {
        if u < *w {
            return m;
        }
        u -= w;
    }
    ApproachMode::Arc
}

/// Generates `n` successful demos with seed `seed` and the default configs.
///
/// Errors if the simulator fails, or [`Error::DemonstratorGaveUp`] if a demo still fails after
/// `max_attempts`.
pub fn make_demos(n: usize, seed: u64) -> Result<Vec<Demo>> {
    Ok(make_demos_report(
        &TwoBlockConfig::default(),
        &DemonstratorConfig::default(),
        n,
        seed,
        |_| {},
    )?
    .demos)
}

/// [`make_demos`] with explicit configs and a progress callback (called with the number of
/// finished demos), returning the plans and the failure count too.
pub fn make_demos_report(
    sim: &TwoBlockConfig,
    cfg: &DemonstratorConfig,
    n: usize,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> Result<MakeDemosReport> {
    cfg.validate()?;
    let mut env = TwoBlockEnv::new(sim.clone())?;
    let targets = balanced_targets(n, seed);
    let mut report = MakeDemosReport {
        demos: Vec::with_capacity(n),
        plans: Vec::with_capacity(n),
        attempts: 0,
        failures: Vec::new(),
    };
    for (i, &target) in targets.iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(i as u64 + 1);
        let mode = draw_mode(&cfg.mode_weights, &mut rng);
        let mut done = false;
        for _ in 0..cfg.max_attempts {
            let plan = DemoPlan::draw(cfg, target, mode, &mut rng);
            report.attempts += 1;
            let attempt = demonstrate(&mut env, cfg, &plan, &mut rng)?;
            if attempt.success {
                let mut demo = attempt.demo;
                demo.name = format!("demo_{i}");
                report.demos.push(demo);
                report.plans.push(plan);
                done = true;
                break;
            }
            report.failures.push(FailedAttempt {
                demo_index: i,
                plan,
                reason: attempt.failure.unwrap_or_default(),
            });
        }
        if !done {
            return Err(Error::GaveUp {
                demo_index: i,
                target: format!("{target:?}"),
                mode: mode.as_str().to_string(),
                attempts: cfg.max_attempts,
                last_failure: report
                    .failures
                    .last()
                    .map(|f| f.reason.clone())
                    .unwrap_or_default(),
            });
        }
        progress(i + 1);
    }
    Ok(report)
}

/// robomimic's `env_args` for our demos: `env_name`, `type` and the simulator config as
/// `env_kwargs`.
pub fn env_args(sim: &TwoBlockConfig, cfg: &DemonstratorConfig) -> serde_json::Value {
    serde_json::json!({
        "env_name": "TwoBlockPick",
        // robomimic's EnvType.ROBOSUITE_TYPE: the task follows robosuite's conventions; the
        // simulator is glmm-sim (rapier3d), named below.
        "type": 1,
        "simulator": "glmm-sim",
        "env_kwargs": sim,
        "demonstrator": cfg,
    })
}

/// The demos as a robomimic [`Dataset`] with a seeded 90/10 train/valid split.
pub fn to_dataset(
    demos: Vec<Demo>,
    sim: &TwoBlockConfig,
    cfg: &DemonstratorConfig,
    seed: u64,
) -> Result<Dataset> {
    let mut ds = Dataset::new(demos, env_args(sim, cfg));
    ds.split_train_valid(0.1, seed)?;
    Ok(ds)
}

/// Eq. 8 legibility of each demo: its `robot0_eef_pos` path against the cube positions of its
/// first observation (`cubeA_pos`, `cubeB_pos`), g* = its `target`.
pub fn eq8_scores(demos: &[Demo]) -> Result<Vec<f64>> {
    demos
        .iter()
        .map(|d| {
            let missing = |key: &str| robomimic::Error::MissingKey {
                file: Default::default(),
                demo: Some(d.name.clone()),
                key: key.to_string(),
            };
            let path = d.eef_path().ok_or_else(|| missing(EEF_POS_KEY))?;
            let goal = |key: &str| -> Result<[f64; 3]> {
                let row = d
                    .obs
                    .get(key)
                    .and_then(|m| m.row(0))
                    .filter(|r| r.len() == 3)
                    .ok_or_else(|| missing(key))?;
                Ok([row[0], row[1], row[2]])
            };
            let goals = [goal("cubeA_pos")?, goal("cubeB_pos")?];
            let target = d.target.ok_or_else(|| missing("target"))?;
            Ok(glmm_metrics::distance_legibility(&path, &goals, target)?)
        })
        .collect()
}

/// Eq. 8 statistics of the demos of one approach mode.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ModeEq8 {
    /// Number of demos.
    pub n: usize,
    /// Mean raw Eq. 8 score.
    pub mean: f64,
    /// Smallest score.
    pub min: f64,
    /// Largest score.
    pub max: f64,
}

/// Per approach mode (the demos' `mode` attribute, `"?"` if absent): count, mean, min, max of
/// `scores` (one per demo) over the demos at `indices`.
pub fn eq8_by_mode(demos: &[Demo], scores: &[f64], indices: &[usize]) -> BTreeMap<String, ModeEq8> {
    let mut out: BTreeMap<String, ModeEq8> = BTreeMap::new();
    for &i in indices {
        let (Some(d), Some(&s)) = (demos.get(i), scores.get(i)) else {
            continue;
        };
        let e = out
            .entry(d.mode.clone().unwrap_or_else(|| "?".into()))
            .or_insert(ModeEq8 {
                n: 0,
                mean: 0.0,
                min: f64::INFINITY,
                max: f64::NEG_INFINITY,
            });
        e.n += 1;
        e.mean += s;
        e.min = e.min.min(s);
        e.max = e.max.max(s);
    }
    for e in out.values_mut() {
        e.mean /= e.n as f64;
    }
    out
}

/// Indices of the top `fraction` of `scores` (at least one), most legible first.
pub fn top_fraction(scores: &[f64], fraction: f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    idx.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let k = ((scores.len() as f64 * fraction).round() as usize)
        .clamp(1.min(scores.len()), scores.len());
    idx.truncate(k);
    idx
}

/// A histogram of `values` with `bins` equal-width bins over [min, max]: `(lo, hi, count)`.
pub fn histogram(values: &[f64], bins: usize) -> Vec<(f64, f64, usize)> {
    if values.is_empty() || bins == 0 {
        return Vec::new();
    }
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0
    };
    let mut counts = vec![0usize; bins];
    for &v in values {
        let b = (((v - lo) / width) as usize).min(bins - 1);
        counts[b] += 1;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(b, c)| (lo + b as f64 * width, lo + (b + 1) as f64 * width, c))
        .collect()
}

/// Colour of an approach mode in the figures.
pub fn mode_colour(mode: Option<&str>) -> [u8; 3] {
    match mode.and_then(ApproachMode::from_name) {
        Some(ApproachMode::Legible) => [31, 90, 200],
        Some(ApproachMode::Straight) => [110, 110, 110],
        Some(ApproachMode::Deceptive) => [200, 40, 160],
        Some(ApproachMode::Arc) => [0, 150, 140],
        None => [0, 0, 0],
    }
}

/// GLMM Fig. 2b/2c: the end-effector paths of `demos[i]` for `i` in `indices`, top view (x–y)
/// and side view (y–z), coloured by approach mode (one legend entry per mode, with its count),
/// over the two-block scene of `sim` with the cubes at their mean start position over those
/// demos. Drawn by `glmm_sim::pictures`; writes `<stem>.svg` and `<stem>.png` (atomically) and
/// returns their paths.
pub fn plot_demo_paths(
    sim: &TwoBlockConfig,
    demos: &[Demo],
    indices: &[usize],
    stem: &Path,
    title: &str,
) -> Result<Vec<PathBuf>> {
    let mut paths = Vec::with_capacity(indices.len());
    let mut cube_sum = [[0.0; 3]; 2];
    for &i in indices {
        let d = demos.get(i).ok_or_else(|| legible_figures::Error::Plot {
            file: stem.to_path_buf(),
            reason: format!("demo index {i} out of range ({} demos)", demos.len()),
        })?;
        let missing = |key: &str| robomimic::Error::MissingKey {
            file: PathBuf::new(),
            demo: Some(d.name.clone()),
            key: key.to_string(),
        };
        let path = d.eef_path().ok_or_else(|| missing(EEF_POS_KEY))?;
        for (c, key) in ["cubeA_pos", "cubeB_pos"].iter().enumerate() {
            let row = d
                .obs
                .get(*key)
                .and_then(|m| m.row(0))
                .filter(|r| r.len() == 3);
            let row = row.ok_or_else(|| missing(key))?;
            for k in 0..3 {
                cube_sum[c][k] += row[k] / indices.len() as f64;
            }
        }
        paths.push((d.mode.as_deref(), path));
    }
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for (m, _) in &paths {
        *counts.entry(m.unwrap_or("?")).or_default() += 1;
    }
    let mut labelled = std::collections::BTreeSet::new();
    let styled: Vec<StyledPath> = paths
        .iter()
        .map(|(mode, p)| {
            let name = mode.unwrap_or("?");
            // One legend entry per mode: only its first path carries the label.
            let label = if labelled.insert(name) {
                format!("{name} ({})", counts[name])
            } else {
                String::new()
            };
            StyledPath {
                points: p,
                style: PathStyle {
                    label,
                    color: mode_colour(*mode),
                    dashed: false,
                },
            }
        })
        .collect();
    let mut env = TwoBlockEnv::new(sim.clone())?;
    env.reset(0);
    let mut sketch = SceneSketch::two_block(&env);
    sketch.title = format!("{title} (n = {})", paths.len());
    sketch.side = SideAxis::YZ;
    // Like the paper's Fig. 2b/2c, zoom on the paths: no table outline or robot base marker
    // (they would set the axes' extent).
    sketch.table = None;
    sketch.robot_base = None;
    if !indices.is_empty() {
        for (obj, c) in sketch.objects.iter_mut().zip(cube_sum) {
            obj.center = c;
        }
    }
    let (svg, png) = draw_scene(stem, &sketch, &styled)?;
    Ok(vec![svg, png])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn min_jerk_and_bump_shapes() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_relative_eq!(min_jerk(1.0), 1.0, epsilon = 1e-15);
        assert_relative_eq!(min_jerk(0.5), 0.5, epsilon = 1e-15);
        for peak in [0.3, 0.5, 0.55] {
            assert_relative_eq!(bump(peak, peak), 1.0, epsilon = 1e-12);
            assert!(bump(0.0, peak).abs() < 1e-12 && bump(1.0, peak).abs() < 1e-12);
        }
    }

    #[test]
    fn warped_phase_is_monotone_from_0_to_1() {
        for (w, f, phi) in [
            (0.3, 0.5, 0.0),
            (0.3, 1.5, 2.0),
            (0.9, 1.0, 4.0),
            (0.0, 1.0, 0.0),
        ] {
            assert_relative_eq!(warped_phase(0.0, w, [f, phi]), 0.0, epsilon = 1e-12);
            assert_relative_eq!(warped_phase(1.0, w, [f, phi]), 1.0, epsilon = 1e-12);
            let mut prev = 0.0;
            for i in 1..=100 {
                let p = warped_phase(i as f64 / 100.0, w, [f, phi]);
                assert!(p >= prev, "not monotone at {i}");
                prev = p;
            }
        }
    }

    #[test]
    fn ar1_has_the_requested_stationary_std() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut ar = Ar1::new(0.01, 0.9, &mut rng);
        let n = 200_000;
        let mut s2 = 0.0;
        let mut lag = 0.0;
        let mut prev = ar.state[0];
        for _ in 0..n {
            let x = ar.step(&mut rng)[0];
            s2 += x * x;
            lag += x * prev;
            prev = x;
        }
        assert_relative_eq!((s2 / n as f64).sqrt(), 0.01, max_relative = 0.05);
        assert_relative_eq!(lag / s2, 0.9, epsilon = 0.02);
    }

    #[test]
    fn action_is_clipped_and_scaled() {
        let a = action_towards([0.0; 3], [0.01, -0.2, 0.0], 1.0, 0.05);
        assert_relative_eq!(a[0], 0.2, epsilon = 1e-12);
        assert_eq!(a[1..], [-1.0, 0.0, 1.0]);
    }

    #[test]
    fn balanced_targets_are_balanced_and_seeded() {
        let t = balanced_targets(281, 5);
        assert_eq!(t.iter().filter(|c| **c == Cube::Red).count(), 141);
        assert_eq!(t, balanced_targets(281, 5));
        assert_ne!(t, balanced_targets(281, 6));
    }

    #[test]
    fn config_validation_names_the_field() {
        assert!(DemonstratorConfig::default().validate().is_ok());
        let cfg = DemonstratorConfig {
            noise_correlation: 1.5,
            ..Default::default()
        };
        assert!(matches!(
            cfg.validate(),
            Err(Error::InvalidConfig {
                field: "noise_correlation",
                ..
            })
        ));
        let cfg = DemonstratorConfig {
            bump_peak: [0.6, 0.4],
            ..Default::default()
        };
        assert!(matches!(
            cfg.validate(),
            Err(Error::InvalidConfig {
                field: "bump_peak",
                ..
            })
        ));
        let cfg = DemonstratorConfig {
            mode_weights: [0.0; 4],
            ..Default::default()
        };
        assert!(matches!(
            cfg.validate(),
            Err(Error::InvalidConfig {
                field: "mode_weights",
                ..
            })
        ));
    }

    #[test]
    fn histogram_and_top_fraction() {
        let v = [0.0, 1.0, 2.0, 3.0, 10.0];
        let h = histogram(&v, 5);
        assert_eq!(h.iter().map(|b| b.2).collect::<Vec<_>>(), [2, 2, 0, 0, 1]);
        assert_eq!(top_fraction(&v, 0.4), [4, 3]);
        assert_eq!(top_fraction(&v, 0.01), [4]);
    }
}
