//! An exponential moving average (EMA) of the weights, as diffusion_policy's `EMAModel`
//! (Chi et al. 2023, `diffusion_policy/model/diffusion/ema_model.py`), which evaluates and
//! deploys the averaged weights of its diffusion policies.
//!
//! * After every optimiser step `n = 0, 1, 2, …` (the count of steps completed before it), every
//!   averaged weight becomes `e ← d(n) · e + (1 − d(n)) · p`, computed in f64 per element and
//!   rounded to f32 once.
//! * The decay warms up (diffusers' / diffusion_policy's `get_decay`): with
//!   `m = max(0, n − update_after_step − 1)`, `d(n) = 0` for `m = 0`, otherwise
//!   `clamp(1 − (1 + m / inv_gamma)^(−power), min_decay, max_decay)`. The first updates therefore
//!   copy the weights; with diffusion_policy's defaults (power 0.75, max 0.9999) the decay is
//!   ≈ 0.999 after 10 k steps.
//! * With [`crate::TrainConfig::ema`] set, the [`crate::Trainer`] keeps the average beside the
//!   weights, saves it in its checkpoints (tensors `ema/<name>`) so that a resumed run continues
//!   it bit-identically, and hands the *averaged* model to the evaluation hook, to
//!   [`crate::Trainer::trained`] and to [`crate::load_trained`]. Without it nothing changes (the
//!   field is omitted from the config's JSON, so fingerprints of earlier runs stay the same).

use candle_core::{CpuStorage, Layout};
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid_config};
use crate::mlp::ParamSet;
use crate::mlp_backprop::f32_slice;

/// EMA settings; `Default` is diffusion_policy's (`power` 0.75, `inv_gamma` 1, decay in
/// [0, 0.9999], from the first step).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct EmaConfig {
    /// Exponent of the warm-up (0.75; diffusers recommends 2/3–3/4 for long runs).
    pub power: f64,
    /// Step scale of the warm-up (1).
    pub inv_gamma: f64,
    /// Lower clip of the decay (0).
    pub min_decay: f64,
    /// Upper clip of the decay (0.9999).
    pub max_decay: f64,
    /// Steps before the average starts moving away from a copy of the weights (0).
    pub update_after_step: u64,
}

impl Default for EmaConfig {
    fn default() -> Self {
        Self {
            power: 0.75,
            inv_gamma: 1.0,
            min_decay: 0.0,
            max_decay: 0.9999,
            update_after_step: 0,
        }
    }
}

impl EmaConfig {
    /// Checks every field (named `train.ema.…`).
    pub fn validate(&self) -> Result<()> {
        if !(self.power.is_finite() && self.power > 0.0) {
            return Err(invalid_config(
                "train.ema.power",
                format!("must be finite > 0, got {}", self.power),
            ));
        }
        if !(self.inv_gamma.is_finite() && self.inv_gamma > 0.0) {
            return Err(invalid_config(
                "train.ema.inv_gamma",
                format!("must be finite > 0, got {}", self.inv_gamma),
            ));
        }
        if !(0.0..1.0).contains(&self.max_decay) {
            return Err(invalid_config(
                "train.ema.max_decay",
                format!("must be in [0, 1), got {}", self.max_decay),
            ));
        }
        if !(0.0..=self.max_decay).contains(&self.min_decay) {
            return Err(invalid_config(
                "train.ema.min_decay",
                format!(
                    "must be in [0, max_decay = {}], got {}",
                    self.max_decay, self.min_decay
                ),
            ));
        }
        Ok(())
    }

    /// The decay d(n) of the update after optimiser step `n` (module docs).
    pub fn decay(&self, n: u64) -> f64 {
        let m = n.saturating_sub(self.update_after_step.saturating_add(1));
        if m == 0 {
            return 0.0;
        }
        let v = 1.0 - (1.0 + m as f64 / self.inv_gamma).powf(-self.power);
        v.clamp(self.min_decay, self.max_decay)
    }
}

/// `e ← d e + (1 − d) p` on one f32 tensor, in place.
struct EmaKernel<'a> {
    p: &'a [f32],
    decay: f64,
}

impl candle_core::InplaceOp1 for EmaKernel<'_> {
    fn name(&self) -> &'static str {
        "ema-update"
    }

    fn cpu_fwd(&self, dst: &mut CpuStorage, dst_l: &Layout) -> candle_core::Result<()> {
        let CpuStorage::F32(e) = dst else {
            return Err(candle_core::Error::Msg("ema: weights must be f32".into()));
        };
        let Some((a, b)) = dst_l.contiguous_offsets() else {
            return Err(candle_core::Error::Msg("ema: non-contiguous tensor".into()));
        };
        let e = &mut e[a..b];
        if e.len() != self.p.len() {
            return Err(candle_core::Error::Msg("ema: length mismatch".into()));
        }
        let d = self.decay;
        for (e, &p) in e.iter_mut().zip(self.p) {
            *e = (d * *e as f64 + (1.0 - d) * p as f64) as f32;
        }
        Ok(())
    }
}

/// One EMA update of `average` towards `weights` (same names and shapes) with decay `decay`.
pub(crate) fn update(average: &ParamSet, weights: &ParamSet, decay: f64) -> Result<()> {
    if average.names() != weights.names() {
        return Err(crate::error::invalid_input(
            "ema",
            "the average and the weights have different parameters",
        ));
    }
    for (e, p) in average.vars().iter().zip(weights.vars()) {
        let guard = p.as_tensor().storage_and_layout().0;
        let p_data = f32_slice(&guard, p)?;
        e.as_tensor().inplace_op1(&EmaKernel { p: p_data, decay })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference: diffusion_policy's `EMAModel.get_decay` (power 0.75, inv_gamma 1, min 0,
    // max 0.9999, update_after_step 0), evaluated with
    // python3 -c "
    // for n in [0,1,2,3,10,100,10000,10**6]:
    //     s=max(0,n-0-1); v=1-(1+s/1.0)**-0.75
    //     print(n, repr(0.0 if s<=0 else max(0.0,min(v,0.9999))))"
    #[test]
    fn decay_matches_diffusion_policys_get_decay() {
        let c = EmaConfig::default();
        let cases = [
            (0, 0.0),
            (1, 0.0),
            (2, 0.4053964424986395),
            (3, 0.5613086623491692),
            (10, 0.8221720589961077),
            (100, 0.9683772233983162),
            (10_000, 0.999),
            (1_000_000, 0.9999),
        ];
        for (n, d) in cases {
            assert!(
                (c.decay(n) - d).abs() < 1e-12,
                "n = {n}: {} vs {d}",
                c.decay(n)
            );
        }
        let late = EmaConfig {
            update_after_step: 5,
            ..EmaConfig::default()
        };
        assert_eq!(late.decay(6), 0.0);
        assert!((late.decay(7) - c.decay(2)).abs() < 1e-15);
    }

    #[test]
    fn bad_ema_configs_name_their_field() {
        let cases = [
            (
                EmaConfig {
                    power: 0.0,
                    ..Default::default()
                },
                "train.ema.power",
            ),
            (
                EmaConfig {
                    inv_gamma: f64::NAN,
                    ..Default::default()
                },
                "train.ema.inv_gamma",
            ),
            (
                EmaConfig {
                    max_decay: 1.0,
                    ..Default::default()
                },
                "train.ema.max_decay",
            ),
            (
                EmaConfig {
                    min_decay: 0.99999,
                    ..Default::default()
                },
                "train.ema.min_decay",
            ),
        ];
        for (c, field) in cases {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        EmaConfig::default().validate().unwrap();
        assert!(serde_json::from_str::<EmaConfig>(r#"{"powr": 1}"#).is_err());
    }
}
