//! Min–max scaling of the action window to [−1, 1], per action dimension: diffusion_policy's
//! `LinearNormalizer` in `mode='limits'` (Chi et al. 2023, `model/common/normalizer.py`,
//! `_fit`: output range [−1, 1], `range_eps` 1e-4), which its policies apply to actions before
//! DDPM training and undo after sampling.
//!
//! Why: the demos' actions have standard deviations of .04–.08 in x, y, z while the gripper is
//! ±1, and the forward process adds unit-variance noise; unscaled, the ε-target of the three
//! motion dimensions is almost all noise and `clip_sample`'s [−1, 1] does not bound them. The
//! diagnosis is in `docs/GLMM_STUDY.md` (the diffusion actor).
//!
//! For dimension j with fitted range `[min_j, max_j]`: `y = 2 (x − min_j) / (max_j − min_j) − 1`.
//! A dimension whose range is below [`ActionScaling::RANGE_EPS`] is only shifted, `y = x − min_j`
//! (diffusion_policy's `ignore_dim` rule). The denoiser and the noise-aware classifier carry the
//! same scaling in their configs ([`super::DenoiserConfig::action_scaling`],
//! [`super::NoiseAwareClassifierConfig::action_scaling`]), so it is saved with every checkpoint;
//! both train on scaled windows, guidance acts in the scaled space, and
//! [`super::DiffusionPolicy::sample`] returns windows unscaled into the demos' units.

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config, invalid_input};
use crate::windows::TrainingSet;

/// The fitted per-dimension range (module docs).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActionScaling {
    /// Smallest demo action per dimension.
    pub min: Vec<f64>,
    /// Largest demo action per dimension.
    pub max: Vec<f64>,
}

impl ActionScaling {
    /// Ranges narrower than this are shifted, not stretched (diffusion_policy's `range_eps`).
    pub const RANGE_EPS: f64 = 1e-4;

    /// The range of every action of `set`'s windows (one row per time step and window offset,
    /// so the padded ends of demos count as the demos' last actions and, with
    /// [`crate::WindowConfig::obs_horizon`] > 1, the padded starts as their first, as in training).
    pub fn fit(set: &TrainingSet) -> Result<Self> {
        let a = set.windows().action_dim;
        let mut min = vec![f64::INFINITY; a];
        let mut max = vec![f64::NEG_INFINITY; a];
        for i in 0..set.len() {
            for (j, &v) in set.window(i).1.iter().enumerate() {
                let (j, v) = (j % a, v as f64);
                min[j] = min[j].min(v);
                max[j] = max[j].max(v);
            }
        }
        let s = Self { min, max };
        s.validate_as("action_scaling", a)?;
        Ok(s)
    }

    /// Checks the widths against `action_dim` and that every bound is finite with min ≤ max;
    /// errors name `field`.
    pub fn validate_as(&self, field: &str, action_dim: usize) -> Result<()> {
        for (name, v) in [("min", &self.min), ("max", &self.max)] {
            if v.len() != action_dim {
                return Err(invalid_config(
                    format!("{field}.{name}"),
                    format!("{} values, but action_dim is {action_dim}", v.len()),
                ));
            }
            if let Some((j, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(invalid_config(
                    format!("{field}.{name}[{j}]"),
                    format!("must be finite, got {x}"),
                ));
            }
        }
        if let Some(j) = (0..action_dim).find(|&j| self.min[j] > self.max[j]) {
            return Err(invalid_config(
                format!("{field}.min[{j}]"),
                format!("{} > max {}", self.min[j], self.max[j]),
            ));
        }
        Ok(())
    }

    /// `(scale, offset)` of dimension j: `y = scale · x + offset`.
    fn affine(&self, j: usize) -> (f64, f64) {
        let range = self.max[j] - self.min[j];
        if range < Self::RANGE_EPS {
            (1.0, -self.min[j])
        } else {
            let s = 2.0 / range;
            (s, -1.0 - self.min[j] * s)
        }
    }

    /// Scales flattened windows (any number of whole time steps) in place, demo units → [−1, 1].
    pub fn scale(&self, x: &mut [f32]) -> Result<()> {
        self.apply(x, |v, (s, o)| s * v + o)
    }

    /// Undoes [`ActionScaling::scale`] in place.
    pub fn unscale(&self, y: &mut [f32]) -> Result<()> {
        self.apply(y, |v, (s, o)| (v - o) / s)
    }

    fn apply(&self, x: &mut [f32], f: impl Fn(f64, (f64, f64)) -> f64) -> Result<()> {
        let a = self.min.len();
        if a == 0 || !x.len().is_multiple_of(a) {
            return Err(invalid_input(
                "action window",
                format!("{} values is not a multiple of action_dim {a}", x.len()),
            ));
        }
        // one time step (a values) at a time: no buffer for the coefficients, which matters on
        // `DiffusionPolicy::sample`'s per-control-step path
        for step in x.chunks_exact_mut(a) {
            for (j, v) in step.iter_mut().enumerate() {
                *v = f(*v as f64, self.affine(j)) as f32;
            }
        }
        Ok(())
    }
}

/// `actions` scaled by `scaling`, or borrowed unchanged without one.
pub(crate) fn scaled<'a>(
    scaling: Option<&ActionScaling>,
    actions: &'a [f32],
) -> Result<std::borrow::Cow<'a, [f32]>> {
    match scaling {
        None => Ok(std::borrow::Cow::Borrowed(actions)),
        Some(s) => {
            let mut v = actions.to_vec();
            s.scale(&mut v)?;
            Ok(std::borrow::Cow::Owned(v))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::windows::{Demo, ObsLayout, WindowConfig};
    use proptest::prelude::*;

    fn set(actions: Vec<f64>) -> TrainingSet {
        let steps = actions.len() / 2;
        let demo = Demo {
            obs: (0..steps).map(|t| t as f64).collect(),
            actions,
            target: 0,
        };
        let layout = ObsLayout::new([("x", 1)]).unwrap();
        let windows = WindowConfig {
            action_dim: 2,
            horizon: 3,
            n_goals: 2,
            ..Default::default()
        };
        TrainingSet::from_demos(&[demo], &layout, &windows).unwrap()
    }

    #[test]
    fn fit_takes_the_range_and_maps_it_onto_minus_one_one() {
        // dimension 0 in [−0.2, 0.6], dimension 1 constant (shift only)
        let s = ActionScaling::fit(&set(vec![-0.2, 0.5, 0.6, 0.5, 0.2, 0.5])).unwrap();
        assert_eq!(s.min, vec![-0.2f32 as f64, 0.5]);
        assert_eq!(s.max, vec![0.6f32 as f64, 0.5]);
        let mut x = vec![-0.2, 0.5, 0.6, 0.5, 0.2, 0.5];
        s.scale(&mut x).unwrap();
        let want = [-1.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        for (g, w) in x.iter().zip(want) {
            approx::assert_abs_diff_eq!(*g, w, epsilon = 1e-6);
        }
    }

    #[test]
    fn bad_bounds_and_widths_are_typed_errors_naming_the_field() {
        let ok = ActionScaling {
            min: vec![0.0, -1.0],
            max: vec![1.0, 1.0],
        };
        let cases = [
            (
                ActionScaling {
                    min: vec![0.0],
                    ..ok.clone()
                },
                "a.min",
            ),
            (
                ActionScaling {
                    max: vec![1.0, f64::NAN],
                    ..ok.clone()
                },
                "a.max[1]",
            ),
            (
                ActionScaling {
                    min: vec![2.0, -1.0],
                    ..ok.clone()
                },
                "a.min[0]",
            ),
        ];
        for (s, field) in cases {
            match s.validate_as("a", 2) {
                Err(crate::Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        assert!(ok.validate_as("a", 2).is_ok());
        assert!(matches!(
            ok.scale(&mut [0.0; 3]),
            Err(crate::Error::InvalidInput { .. })
        ));
    }

    #[test]
    fn json_round_trips() {
        let s = ActionScaling {
            min: vec![-0.25, -1.0],
            max: vec![0.125, 1.0],
        };
        let back: ActionScaling =
            serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }

    proptest! {
        /// unscale ∘ scale is the identity within f32 rounding, and scaled values of in-range
        /// actions lie in [−1, 1].
        #[test]
        fn scale_round_trips_and_bounds_in_range_actions(
            lo in -2.0f64..1.0, width in 0.0f64..3.0, t in prop::collection::vec(0.0f64..=1.0, 1..40)
        ) {
            let s = ActionScaling { min: vec![lo], max: vec![lo + width] };
            let x: Vec<f32> = t.iter().map(|u| (lo + u * width) as f32).collect();
            let mut y = x.clone();
            s.scale(&mut y).unwrap();
            if width >= ActionScaling::RANGE_EPS {
                prop_assert!(y.iter().all(|v| (-1.0 - 1e-5..=1.0 + 1e-5).contains(v)), "{y:?}");
            }
            s.unscale(&mut y).unwrap();
            for (a, b) in x.iter().zip(&y) {
                prop_assert!((a - b).abs() <= 1e-5 * (1.0 + a.abs()), "{a} vs {b}");
            }
        }
    }
}
