//! Training windows: (s_{t−T_o+1} … s_t, a_{t−T_o+1} … a_{t−T_o+T_p}, target) triples cut from
//! demonstrations, with the observation normalisation statistics of the training set.
//!
//! T_o is the observation horizon ([`WindowConfig::obs_horizon`], diffusion_policy's
//! `n_obs_steps`, Chi et al. 2023) and T_p the prediction horizon ([`WindowConfig::horizon`],
//! their H); the action window starts with the oldest observed step, as theirs does. With the
//! default T_o = 1 a window is (s_t, a_t … a_{t+T_p−1}, target). One window is cut per time step
//! t of every demo.
//!
//! Demos arrive as in-memory arrays (the robomimic HDF5 file format is handled by the root
//! package). A window that runs past a demo's end repeats the demo's last action (robomimic's
//! sequence padding); with T_o > 1 one that starts before the demo repeats its first observation
//! and its first action (diffusion_policy's edge padding): every index is clamped to [0, T−1].
//! Observations are normalised with the training set's per-dimension mean and standard deviation
//! (std floored at [`ObsNormaliser::STD_FLOOR`]) and the T_o rows of a window concatenated, oldest
//! first, into one row T_o · obs_dim wide ([`TrainingSet::obs_row_dim`]); actions are not
//! normalised (they already live in [−1, 1], matching the decoder's tanh).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_finite, invalid_config, invalid_input};

/// Named observation fields in order, e.g. `[("robot0_eef_pos", 3), ("robot0_eef_quat", 4), …]`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
#[serde(deny_unknown_fields)]
pub struct ObsLayout {
    /// (key, width) pairs, in the order the flat observation stores them.
    pub fields: Vec<(String, usize)>,
}

impl ObsLayout {
    /// Builds a layout; keys must be unique and non-empty, widths positive.
    pub fn new<S: Into<String>>(fields: impl IntoIterator<Item = (S, usize)>) -> Result<Self> {
        let fields: Vec<(String, usize)> = fields.into_iter().map(|(k, d)| (k.into(), d)).collect();
        if fields.is_empty() {
            return Err(invalid_input("obs_layout", "no fields"));
        }
        for (i, (k, d)) in fields.iter().enumerate() {
            if k.is_empty() {
                return Err(invalid_input(format!("obs_layout[{i}]"), "empty key"));
            }
            if *d == 0 {
                return Err(invalid_input(format!("obs_layout[{i}] ({k})"), "width 0"));
            }
            if fields[..i].iter().any(|(k2, _)| k2 == k) {
                return Err(invalid_input(
                    format!("obs_layout[{i}]"),
                    format!("duplicate key `{k}`"),
                ));
            }
        }
        Ok(Self { fields })
    }

    /// Total width of a flat observation.
    pub fn dim(&self) -> usize {
        self.fields.iter().map(|(_, d)| d).sum()
    }

    /// `Err(LayoutMismatch)` unless `other` equals `self`.
    pub fn ensure_same(&self, other: &ObsLayout) -> Result<()> {
        if self == other {
            Ok(())
        } else {
            Err(Error::LayoutMismatch {
                expected: self.to_string(),
                found: other.to_string(),
            })
        }
    }
}

impl std::fmt::Display for ObsLayout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self
            .fields
            .iter()
            .map(|(k, d)| format!("{k}:{d}"))
            .collect();
        write!(f, "[{}]", parts.join(", "))
    }
}

/// One demonstration as flat row-major arrays.
#[derive(Clone, Debug, PartialEq)]
pub struct Demo {
    /// T × obs_dim observations (row t = s_t, fields in [`ObsLayout`] order).
    pub obs: Vec<f64>,
    /// T × action_dim actions (row t = a_t).
    pub actions: Vec<f64>,
    /// Index of the demo's target goal (0-based, < `n_goals`).
    pub target: usize,
}

/// The longest observation history a window may hold (diffusion_policy uses 2).
pub(crate) const MAX_OBS_HORIZON: usize = 64;

/// How windows are cut.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct WindowConfig {
    /// Prediction horizon T_p (actions per window). Paper: 10.
    pub horizon: usize,
    /// Action width (robosuite OSC_POSITION: 3 deltas + gripper = 4).
    pub action_dim: usize,
    /// Number of goals (one-hot width for G-VAE and classifier output width). Paper: 2.
    pub n_goals: usize,
    /// Observation horizon T_o (observations per window, s_{t−T_o+1} … s_t; module docs).
    /// diffusion_policy: 2. Default 1, and then left out of the JSON, so configs, fingerprints
    /// and checkpoints from before it existed are unchanged.
    #[serde(
        default = "WindowConfig::default_obs_horizon",
        skip_serializing_if = "WindowConfig::is_default_obs_horizon"
    )]
    pub obs_horizon: usize,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            horizon: 10,
            action_dim: 4,
            n_goals: 2,
            obs_horizon: Self::default_obs_horizon(),
        }
    }
}

impl WindowConfig {
    fn default_obs_horizon() -> usize {
        1
    }

    fn is_default_obs_horizon(v: &usize) -> bool {
        *v == Self::default_obs_horizon()
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if self.horizon == 0 {
            return Err(invalid_config("windows.horizon", "must be ≥ 1"));
        }
        if self.action_dim == 0 {
            return Err(invalid_config("windows.action_dim", "must be ≥ 1"));
        }
        if self.n_goals < 2 {
            return Err(invalid_config("windows.n_goals", "must be ≥ 2"));
        }
        if self.obs_horizon == 0 || self.obs_horizon > MAX_OBS_HORIZON {
            return Err(invalid_config(
                "windows.obs_horizon",
                format!("must be in 1..={MAX_OBS_HORIZON}, got {}", self.obs_horizon),
            ));
        }
        Ok(())
    }

    /// Width of a flattened action window (horizon × action_dim).
    pub fn window_dim(&self) -> usize {
        self.horizon * self.action_dim
    }
}

/// Per-dimension observation mean and standard deviation of a training set, tied to its layout.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObsNormaliser {
    /// The observation layout the statistics belong to.
    pub layout: ObsLayout,
    /// Per-dimension mean.
    pub mean: Vec<f64>,
    /// Per-dimension standard deviation (already floored).
    pub std: Vec<f64>,
}

impl ObsNormaliser {
    /// Standard deviations below this are replaced by it (constant fields, e.g. a held
    /// orientation, would otherwise blow up test-time noise).
    pub const STD_FLOOR: f64 = 1e-3;

    /// Mean/std over all rows of `rows` (row-major, `layout.dim()` wide).
    pub fn fit(layout: &ObsLayout, rows: &[f64]) -> Result<Self> {
        let d = layout.dim();
        if rows.is_empty() || !rows.len().is_multiple_of(d) {
            return Err(invalid_input(
                "observations",
                format!(
                    "{} values is not a positive multiple of obs_dim {d}",
                    rows.len()
                ),
            ));
        }
        let n = rows.len() / d;
        let mut mean = vec![0.0; d];
        for r in rows.chunks_exact(d) {
            for (m, x) in mean.iter_mut().zip(r) {
                *m += x;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0; d];
        for r in rows.chunks_exact(d) {
            for ((v, x), m) in var.iter_mut().zip(r).zip(&mean) {
                *v += (x - m) * (x - m);
            }
        }
        let std = var
            .iter()
            .map(|v| (v / n as f64).sqrt().max(Self::STD_FLOOR))
            .collect();
        Ok(Self {
            layout: layout.clone(),
            mean,
            std,
        })
    }

    /// Observation width.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Normalises one raw observation into `out` (f32, the model's input). Errors on a wrong
    /// width or a non-finite value.
    pub fn normalise_into(&self, obs: &[f64], out: &mut Vec<f32>) -> Result<()> {
        if obs.len() != self.dim() {
            return Err(Error::DimensionMismatch {
                what: "observation".into(),
                expected: self.dim(),
                found: obs.len(),
            });
        }
        check_finite("observation", obs)?;
        out.clear();
        out.extend(
            obs.iter()
                .zip(&self.mean)
                .zip(&self.std)
                .map(|((x, m), s)| ((x - m) / s) as f32),
        );
        Ok(())
    }

    /// Checks internal consistency (after deserialisation).
    pub fn validate(&self) -> Result<()> {
        let d = self.layout.dim();
        if self.mean.len() != d || self.std.len() != d {
            return Err(invalid_input(
                "normaliser",
                format!(
                    "mean/std lengths {}/{} differ from layout dim {d}",
                    self.mean.len(),
                    self.std.len()
                ),
            ));
        }
        check_finite("normaliser.mean", &self.mean)?;
        check_finite("normaliser.std", &self.std)?;
        if let Some(i) = self.std.iter().position(|s| *s <= 0.0) {
            return Err(invalid_input(format!("normaliser.std[{i}]"), "must be > 0"));
        }
        Ok(())
    }
}

/// All windows of a demo set, normalised and stored as f32 rows ready for batching.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingSet {
    windows: WindowConfig,
    normaliser: ObsNormaliser,
    obs: Vec<f32>,
    actions: Vec<f32>,
    targets: Vec<u32>,
}

impl TrainingSet {
    /// Cuts one window per time step of every demo and fits the normaliser on all demo
    /// observations. Errors name the demo and field at fault.
    pub fn from_demos(demos: &[Demo], layout: &ObsLayout, windows: &WindowConfig) -> Result<Self> {
        windows.validate()?;
        let d = layout.dim();
        if d == 0 {
            return Err(invalid_input("obs_layout", "dimension 0"));
        }
        if demos.is_empty() {
            return Err(invalid_input("demos", "no demonstrations"));
        }
        let mut all_obs = Vec::new();
        for (i, demo) in demos.iter().enumerate() {
            Self::check_demo(i, demo, d, windows)?;
            all_obs.extend_from_slice(&demo.obs);
        }
        let normaliser = ObsNormaliser::fit(layout, &all_obs)?;
        Self::with_normaliser(demos, normaliser, windows)
    }

    /// Like [`TrainingSet::from_demos`] but reuses given statistics (e.g. a held-out set
    /// normalised like the training set, or resuming with a checkpoint's statistics).
    pub fn with_normaliser(
        demos: &[Demo],
        normaliser: ObsNormaliser,
        windows: &WindowConfig,
    ) -> Result<Self> {
        windows.validate()?;
        normaliser.validate()?;
        let d = normaliser.dim();
        let a = windows.action_dim;
        let hp = windows.horizon;
        // the window at t starts at step t − (T_o − 1) (clamped at 0 by saturating_sub)
        let back = windows.obs_horizon - 1;
        let mut obs = Vec::new();
        let mut actions = Vec::new();
        let mut targets = Vec::new();
        let mut row = Vec::with_capacity(d);
        let mut demo_rows = Vec::new();
        for (i, demo) in demos.iter().enumerate() {
            Self::check_demo(i, demo, d, windows)?;
            let t_len = demo.obs.len() / d;
            demo_rows.clear();
            for t in 0..t_len {
                normaliser.normalise_into(&demo.obs[t * d..(t + 1) * d], &mut row)?;
                demo_rows.extend_from_slice(&row);
            }
            for t in 0..t_len {
                for j in t..=t + back {
                    let tj = j.saturating_sub(back);
                    obs.extend_from_slice(&demo_rows[tj * d..(tj + 1) * d]);
                }
                for k in t..t + hp {
                    let tk = k.saturating_sub(back).min(t_len - 1);
                    actions.extend(demo.actions[tk * a..(tk + 1) * a].iter().map(|&v| v as f32));
                }
                targets.push(demo.target as u32);
            }
        }
        if targets.is_empty() {
            return Err(invalid_input("demos", "no time steps"));
        }
        Ok(Self {
            windows: windows.clone(),
            normaliser,
            obs,
            actions,
            targets,
        })
    }

    fn check_demo(i: usize, demo: &Demo, d: usize, w: &WindowConfig) -> Result<()> {
        if demo.obs.is_empty() || !demo.obs.len().is_multiple_of(d) {
            return Err(invalid_input(
                format!("demos[{i}].obs"),
                format!(
                    "{} values is not a positive multiple of obs_dim {d}",
                    demo.obs.len()
                ),
            ));
        }
        let t_len = demo.obs.len() / d;
        if demo.actions.len() != t_len * w.action_dim {
            return Err(invalid_input(
                format!("demos[{i}].actions"),
                format!(
                    "{} values, expected {t_len} steps × {} = {}",
                    demo.actions.len(),
                    w.action_dim,
                    t_len * w.action_dim
                ),
            ));
        }
        if demo.target >= w.n_goals {
            return Err(invalid_input(
                format!("demos[{i}].target"),
                format!("{} is not < n_goals {}", demo.target, w.n_goals),
            ));
        }
        check_finite(&format!("demos[{i}].obs"), &demo.obs)?;
        check_finite(&format!("demos[{i}].actions"), &demo.actions)?;
        Ok(())
    }

    /// Number of windows.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// Always false (construction rejects empty sets).
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// Width of one observation (the normaliser's; a window holds
    /// [`WindowConfig::obs_horizon`] of them).
    pub fn obs_dim(&self) -> usize {
        self.normaliser.dim()
    }

    /// Width of a window's observation row: obs_horizon × obs_dim (= obs_dim with T_o = 1).
    pub fn obs_row_dim(&self) -> usize {
        self.windows.obs_horizon * self.obs_dim()
    }

    /// The window configuration.
    pub fn windows(&self) -> &WindowConfig {
        &self.windows
    }

    /// The observation layout.
    pub fn layout(&self) -> &ObsLayout {
        &self.normaliser.layout
    }

    /// The normalisation statistics (stored with every checkpoint trained on this set).
    pub fn normaliser(&self) -> &ObsNormaliser {
        &self.normaliser
    }

    /// Window `i`: (normalised s_{t−T_o+1}…s_t concatenated, [`TrainingSet::obs_row_dim`]
    /// wide; flattened a_{t−T_o+1}…a_{t−T_o+T_p}; target). With T_o = 1: (s_t, a_t…a_{t+T_p−1},
    /// target).
    pub fn window(&self, i: usize) -> (&[f32], &[f32], usize) {
        let d = self.obs_row_dim();
        let w = self.windows.window_dim();
        (
            &self.obs[i * d..(i + 1) * d],
            &self.actions[i * w..(i + 1) * w],
            self.targets[i] as usize,
        )
    }

    /// Gathers the rows `idx` into flat (obs, actions, targets) buffers (obs rows
    /// [`TrainingSet::obs_row_dim`] wide).
    pub(crate) fn gather(&self, idx: &[usize]) -> (Vec<f32>, Vec<f32>, Vec<u32>) {
        let d = self.obs_row_dim();
        let w = self.windows.window_dim();
        let mut o = Vec::with_capacity(idx.len() * d);
        let mut a = Vec::with_capacity(idx.len() * w);
        let mut t = Vec::with_capacity(idx.len());
        for &i in idx {
            o.extend_from_slice(&self.obs[i * d..(i + 1) * d]);
            a.extend_from_slice(&self.actions[i * w..(i + 1) * w]);
            t.push(self.targets[i]);
        }
        (o, a, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> ObsLayout {
        ObsLayout::new([("p", 2), ("q", 1)]).unwrap()
    }

    #[test]
    fn windows_repeat_last_action_and_normalise() {
        let demo = Demo {
            obs: vec![0.0, 0.0, 5.0, 2.0, 4.0, 5.0, 4.0, 8.0, 5.0],
            actions: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            target: 1,
        };
        let w = WindowConfig {
            horizon: 3,
            action_dim: 2,
            n_goals: 2,
            ..Default::default()
        };
        let set = TrainingSet::from_demos(&[demo], &layout(), &w).unwrap();
        assert_eq!(set.len(), 3);
        let (_, a2, t) = set.window(2);
        assert_eq!(a2, &[0.5f32, 0.6, 0.5, 0.6, 0.5, 0.6]);
        assert_eq!(t, 1);
        let (_, a1, _) = set.window(1);
        assert_eq!(a1, &[0.3f32, 0.4, 0.5, 0.6, 0.5, 0.6]);
        let n = set.normaliser();
        approx::assert_relative_eq!(n.mean[0], 2.0, epsilon = 1e-12);
        approx::assert_relative_eq!(n.std[0], (8.0f64 / 3.0).sqrt(), epsilon = 1e-12);
        assert_eq!(n.std[2], ObsNormaliser::STD_FLOOR);
        let (o0, _, _) = set.window(0);
        approx::assert_relative_eq!(o0[0], (-2.0 / (8.0f64 / 3.0).sqrt()) as f32, epsilon = 1e-6);
    }

    #[test]
    fn bad_demos_are_typed_errors() {
        let w = WindowConfig::default();
        let bad_actions = Demo {
            obs: vec![0.0; 6],
            actions: vec![0.0; 7],
            target: 0,
        };
        let e = TrainingSet::from_demos(&[bad_actions], &layout(), &w).unwrap_err();
        assert!(e.to_string().contains("demos[0].actions"), "{e}");
        let nan = Demo {
            obs: vec![0.0, f64::NAN, 0.0],
            actions: vec![0.0; 4],
            target: 0,
        };
        let e = TrainingSet::from_demos(&[nan], &layout(), &w).unwrap_err();
        assert!(matches!(e, Error::NonFinite { index: 1, .. }), "{e}");
        let bad_target = Demo {
            obs: vec![0.0; 3],
            actions: vec![0.0; 4],
            target: 2,
        };
        let e = TrainingSet::from_demos(&[bad_target], &layout(), &w).unwrap_err();
        assert!(e.to_string().contains("target"), "{e}");
        let other = ObsLayout::new([("p", 2), ("r", 1)]).unwrap();
        assert!(matches!(
            layout().ensure_same(&other),
            Err(Error::LayoutMismatch { .. })
        ));
    }

    /// The demo of `windows_repeat_last_action_and_normalise`: s_0, s_1, s_2 normalise to
    /// (−z, −z, 0), (0, 0, 0), (z, z, 0) with z = √1.5.
    fn three_step_demo() -> Demo {
        Demo {
            obs: vec![0.0, 0.0, 5.0, 2.0, 4.0, 5.0, 4.0, 8.0, 5.0],
            actions: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            target: 1,
        }
    }

    fn config(horizon: usize, obs_horizon: usize) -> WindowConfig {
        WindowConfig {
            horizon,
            action_dim: 2,
            n_goals: 2,
            obs_horizon,
        }
    }

    /// The normalised rows of `three_step_demo`, computed as the normaliser does.
    fn three_step_rows() -> [[f32; 3]; 3] {
        let z0 = (2.0 / (8.0f64 / 3.0).sqrt()) as f32;
        let z1 = (4.0 / (32.0f64 / 3.0).sqrt()) as f32;
        [[-z0, -z1, 0.0], [0.0, 0.0, 0.0], [z0, z1, 0.0]]
    }

    #[test]
    fn obs_horizon_one_is_the_old_window() {
        let set = TrainingSet::from_demos(&[three_step_demo()], &layout(), &config(3, 1)).unwrap();
        assert_eq!(
            config(3, 1),
            WindowConfig {
                horizon: 3,
                action_dim: 2,
                n_goals: 2,
                ..Default::default()
            }
        );
        assert_eq!((set.obs_dim(), set.obs_row_dim()), (3, 3));
        let [s0, s1, s2] = three_step_rows();
        let (o, a, t) = set.gather(&[0, 1, 2]);
        assert_eq!(o, [s0, s1, s2].concat());
        // a_t, a_{t+1}, a_{t+2}, clamped at a_2
        assert_eq!(
            a,
            [
                [0.1f32, 0.2, 0.3, 0.4, 0.5, 0.6],
                [0.3, 0.4, 0.5, 0.6, 0.5, 0.6],
                [0.5, 0.6, 0.5, 0.6, 0.5, 0.6]
            ]
            .concat()
        );
        assert_eq!(t, [1, 1, 1]);
    }

    #[test]
    fn obs_horizon_two_repeats_the_first_observation_and_starts_one_step_back() {
        let set = TrainingSet::from_demos(&[three_step_demo()], &layout(), &config(3, 2)).unwrap();
        assert_eq!(set.len(), 3);
        assert_eq!((set.obs_dim(), set.obs_row_dim()), (3, 6));
        let [s0, s1, s2] = three_step_rows();
        // s_{t−1} (s_0 repeated at t = 0), s_t
        let obs = [[s0, s0].concat(), [s0, s1].concat(), [s1, s2].concat()];
        // a_{t−1} (a_0 at t = 0), a_t, a_{t+1} (a_2 at t = 2)
        let actions = [
            [0.1f32, 0.2, 0.1, 0.2, 0.3, 0.4],
            [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            [0.3, 0.4, 0.5, 0.6, 0.5, 0.6],
        ];
        for t in 0..3 {
            let (o, a, target) = set.window(t);
            assert_eq!(o, obs[t].as_slice(), "obs of window {t}");
            assert_eq!(a, actions[t].as_slice(), "actions of window {t}");
            assert_eq!(target, 1);
        }
        let (o, a, _) = set.gather(&[2, 0]);
        assert_eq!(o, [obs[2].clone(), obs[0].clone()].concat());
        assert_eq!(a, [actions[2], actions[0]].concat());
        let batch = crate::Batch::gather(&set, &[2, 0]).unwrap();
        assert_eq!(batch.obs.dims(), &[2, 6]);
        assert_eq!(batch.actions.dims(), &[2, 6]);
        // the statistics do not depend on T_o
        let one = TrainingSet::from_demos(&[three_step_demo()], &layout(), &config(3, 1)).unwrap();
        assert_eq!(set.normaliser(), one.normaliser());
    }

    #[test]
    fn default_json_is_unchanged_and_old_json_parses() {
        let json = serde_json::to_string(&WindowConfig::default()).unwrap();
        assert_eq!(json, r#"{"horizon":10,"action_dim":4,"n_goals":2}"#);
        let old: WindowConfig =
            serde_json::from_str(r#"{"horizon":3,"action_dim":2,"n_goals":2}"#).unwrap();
        assert_eq!(old, config(3, 1));
        let two = serde_json::to_string(&config(3, 2)).unwrap();
        assert_eq!(
            two,
            r#"{"horizon":3,"action_dim":2,"n_goals":2,"obs_horizon":2}"#
        );
        assert_eq!(
            serde_json::from_str::<WindowConfig>(&two).unwrap(),
            config(3, 2)
        );
        assert!(serde_json::from_str::<WindowConfig>(r#"{"obs_horizn":2}"#).is_err());
    }

    #[test]
    fn zero_obs_horizon_is_a_named_error() {
        let e = config(3, 0).validate().unwrap_err();
        assert!(
            matches!(&e, Error::InvalidConfig { field, .. } if field == "windows.obs_horizon"),
            "{e}"
        );
        let e =
            TrainingSet::from_demos(&[three_step_demo()], &layout(), &config(3, 0)).unwrap_err();
        assert!(e.to_string().contains("windows.obs_horizon"), "{e}");
    }

    #[test]
    fn the_four_models_refuse_an_obs_horizon_above_one() {
        use crate::TrainableModel;
        let set = TrainingSet::from_demos(&[three_step_demo()], &layout(), &config(3, 2)).unwrap();
        let one = TrainingSet::from_demos(&[three_step_demo()], &layout(), &config(3, 1)).unwrap();
        fn refuses<M: TrainableModel>(
            cfg: M::Config,
            one: &TrainingSet,
            set: &TrainingSet,
            name: &str,
        ) {
            M::check_set(&cfg, one).unwrap();
            let e = M::check_set(&cfg, set).unwrap_err();
            assert!(
                matches!(&e, Error::DimensionMismatch { what, expected: 1, found: 2 }
                    if what == &format!("{name}.obs_horizon vs training set")),
                "{e}"
            );
        }
        refuses::<crate::Vae>(
            crate::VaeConfig {
                obs_dim: 3,
                action_dim: 2,
                horizon: 3,
                goal_dim: 2,
                ..Default::default()
            },
            &one,
            &set,
            "vae",
        );
        refuses::<crate::LegibilityClassifier>(
            crate::ClassifierConfig {
                obs_dim: 3,
                action_dim: 2,
                horizon: 3,
                n_goals: 2,
                ..Default::default()
            },
            &one,
            &set,
            "classifier",
        );
        refuses::<crate::Denoiser>(
            crate::DenoiserConfig {
                obs_dim: 3,
                action_dim: 2,
                horizon: 3,
                n_goals: 2,
                ..Default::default()
            },
            &one,
            &set,
            "denoiser",
        );
        refuses::<crate::NoiseAwareClassifier>(
            crate::NoiseAwareClassifierConfig {
                obs_dim: 3,
                action_dim: 2,
                horizon: 3,
                n_goals: 2,
                ..Default::default()
            },
            &one,
            &set,
            "noise_aware_classifier",
        );
    }

    mod proptests {
        use super::*;
        use proptest::prelude::*;

        /// Demos of lengths `lens` over `layout()` with distinct values, two actions wide.
        fn demos(lens: &[usize]) -> Vec<Demo> {
            lens.iter()
                .enumerate()
                .map(|(i, &len)| Demo {
                    obs: (0..len * 3).map(|k| (i * 100 + k) as f64 * 0.37).collect(),
                    actions: (0..len * 2).map(|k| (i * 100 + k) as f64 * 0.01).collect(),
                    target: i % 2,
                })
                .collect()
        }

        proptest! {
            #[test]
            fn windows_hold_the_clamped_steps(
                lens in prop::collection::vec(1usize..7, 1..4),
                horizon in 1usize..5,
                obs_horizon in 1usize..4,
            ) {
                let demos = demos(&lens);
                let set = TrainingSet::from_demos(&demos, &layout(), &config(horizon, obs_horizon))
                    .unwrap();
                let one = TrainingSet::from_demos(&demos, &layout(), &config(horizon, 1)).unwrap();
                prop_assert_eq!(set.len(), lens.iter().sum::<usize>());
                prop_assert_eq!(set.normaliser(), one.normaliser());
                let (d, back) = (3, obs_horizon - 1);
                let mut i = 0;
                for (demo, &len) in demos.iter().zip(&lens) {
                    for t in 0..len {
                        let (o, a, target) = set.window(i);
                        prop_assert_eq!(o.len(), obs_horizon * d);
                        prop_assert_eq!(a.len(), horizon * 2);
                        prop_assert_eq!(target, demo.target);
                        // observation block j is the To = 1 row of step max(t − back + j, 0)
                        for j in 0..obs_horizon {
                            let s = (t + j).saturating_sub(back);
                            prop_assert_eq!(&o[j * d..(j + 1) * d], one.window(i - t + s).0);
                        }
                        // the last block is s_t
                        prop_assert_eq!(&o[back * d..], one.window(i).0);
                        for k in 0..horizon {
                            let s = (t + k).saturating_sub(back).min(len - 1);
                            let want: Vec<f32> =
                                demo.actions[s * 2..s * 2 + 2].iter().map(|&v| v as f32).collect();
                            prop_assert_eq!(&a[k * 2..k * 2 + 2], want.as_slice());
                        }
                        i += 1;
                    }
                }
            }
        }
    }
}
