//! The U-Net's configuration ([`UnetConfig`]: widths, kernel, groups, step embedding, FiLM mode)
//! and the plan derived from it: the parameter specs, named as the peer's PyTorch `state_dict`
//! (`diffusion_step_encoder.1.weight`, `down_modules.0.0.blocks.0.block.0.weight`, …, under a
//! prefix), and for every block its geometry and the index of its first parameter.
//!
//! The peer's construction (`conditional_unet1d.py`, `ConditionalUnet1D.__init__`), kept with
//! its quirks so that the parameter counts agree by name:
//! * level `l` of the down path has two residual blocks `(in → out)`, `(out → out)` over
//!   `zip([input_dim] + down_dims, down_dims)`, then a stride-2 conv (`Downsample1d`) except on
//!   the last level; its second block's output is the skip `h[l]`;
//! * two middle blocks at the last width;
//! * the up path walks `reversed(in_out[1:])`: the input is concatenated with the popped skip
//!   (`2·out` channels), then blocks `(2·out → in)`, `(in → in)` and an `Upsample1d` on **every**
//!   up level (its `is_last` is never true), so `h[0]` is computed and never read;
//! * the final `Conv1dBlock(D₀, D₀, k)` uses GroupNorm(8) whatever `n_groups` is, then a 1×1
//!   conv to the input width;
//! * every residual block maps `Mish(cond)` through its own `Linear(cond_dim, 2·out)` (scale and
//!   bias) or `Linear(cond_dim, out)` (bias only), and adds a 1×1 conv of its input when the
//!   widths differ.

use serde::{Deserialize, Serialize};

use super::ops::{Conv1d, ConvTranspose1d, Film, GroupNorm};
use crate::diffusion::denoiser::check_embedding_dim;
use crate::error::{Result, invalid_config};
use crate::mlp::ParamSpec;

/// The peer's final `Conv1dBlock` leaves `n_groups` at its default, 8.
pub(crate) const FINAL_GROUPS: usize = 8;

/// Upper bounds that keep a config from asking for an unbounded allocation.
const MAX_WIDTH: usize = 8192;
const MAX_LEVELS: usize = 6;
const MAX_KERNEL: usize = 63;

/// The network of the conditional 1-D U-Net (Chi et al. 2023, `ConditionalUnet1D`). Defaults:
/// `down_dims [32, 64]`, kernel 5, 8 groups, a 32-wide step embedding, FiLM with scale — the
/// peer's design at the widths a 2-core CPU trains in the study's budget (crate README,
/// "The U-Net denoiser"); the peer's robomimic widths are `[256, 512, 1024]` with a 256-wide
/// embedding.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct UnetConfig {
    /// Channel width of each level (the peer's `down_dims`); the sequence is halved between
    /// levels, so the horizon must be a multiple of `2^(levels − 1)`.
    pub down_dims: Vec<usize>,
    /// Kernel of every `Conv1dBlock` (odd: padding `k / 2` keeps the length).
    pub kernel_size: usize,
    /// GroupNorm groups of the residual blocks (each width a multiple of it).
    pub n_groups: usize,
    /// Width of the diffusion step's sinusoidal embedding and of the step encoder's output
    /// (`diffusion_step_embed_dim`; its hidden layer is 4× as wide).
    pub step_embed_dim: usize,
    /// FiLM predicts a per-channel scale and bias (true, the peer's lowdim setting) or a bias
    /// only.
    pub cond_predict_scale: bool,
}

impl Default for UnetConfig {
    fn default() -> Self {
        Self {
            down_dims: vec![32, 64],
            kernel_size: 5,
            n_groups: 8,
            step_embed_dim: 32,
            cond_predict_scale: true,
        }
    }
}

impl UnetConfig {
    /// Checks every field against a window of `horizon` steps; errors name `{prefix}.net.…`
    /// (or `{prefix}.horizon`).
    pub fn validate(&self, prefix: &str, horizon: usize) -> Result<()> {
        let field = |f: &str| format!("{prefix}.net.{f}");
        let d = &self.down_dims;
        if d.is_empty() || d.len() > MAX_LEVELS {
            return Err(invalid_config(
                field("down_dims"),
                format!("needs 1 to {MAX_LEVELS} levels, got {}", d.len()),
            ));
        }
        if self.n_groups == 0 {
            return Err(invalid_config(field("n_groups"), "must be at least 1"));
        }
        for (i, &w) in d.iter().enumerate() {
            if w == 0 || w > MAX_WIDTH {
                return Err(invalid_config(
                    field(&format!("down_dims[{i}]")),
                    format!("must be in 1..={MAX_WIDTH}, got {w}"),
                ));
            }
            if !w.is_multiple_of(self.n_groups) {
                return Err(invalid_config(
                    field(&format!("down_dims[{i}]")),
                    format!("{w} is not a multiple of n_groups {}", self.n_groups),
                ));
            }
        }
        if !d[0].is_multiple_of(FINAL_GROUPS) {
            return Err(invalid_config(
                field("down_dims[0]"),
                format!(
                    "{} is not a multiple of {FINAL_GROUPS} (the final block's GroupNorm has \
                     {FINAL_GROUPS} groups, as the peer's)",
                    d[0]
                ),
            ));
        }
        if self.kernel_size.is_multiple_of(2) || self.kernel_size > MAX_KERNEL {
            return Err(invalid_config(
                field("kernel_size"),
                format!(
                    "must be odd and ≤ {MAX_KERNEL} (padding k / 2 keeps the length), got {}",
                    self.kernel_size
                ),
            ));
        }
        check_embedding_dim(&field("step_embed_dim"), self.step_embed_dim)?;
        if self.step_embed_dim > MAX_WIDTH {
            return Err(invalid_config(
                field("step_embed_dim"),
                format!("must be ≤ {MAX_WIDTH}, got {}", self.step_embed_dim),
            ));
        }
        let halvings = 1usize << (d.len() - 1);
        if horizon == 0 || !horizon.is_multiple_of(halvings) {
            return Err(invalid_config(
                format!("{prefix}.horizon"),
                format!(
                    "must be a positive multiple of {halvings} for {} levels (each level but \
                     the last halves the sequence), got {horizon}",
                    d.len()
                ),
            ));
        }
        Ok(())
    }
}

/// A `Conv1dBlock` (conv, GroupNorm, Mish) and the index of its conv weight (then its bias,
/// γ, β).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ConvBlockPlan {
    pub(crate) conv: Conv1d,
    pub(crate) norm: GroupNorm,
    pub(crate) p: usize,
}

/// A `ConditionalResidualBlock1D`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ResBlockPlan {
    pub(crate) c_in: usize,
    pub(crate) c_out: usize,
    pub(crate) block0: ConvBlockPlan,
    pub(crate) block1: ConvBlockPlan,
    pub(crate) film: Film,
    /// Index of the FiLM `Linear(cond_dim, film width)` weight (then its bias).
    pub(crate) cond_p: usize,
    /// The 1×1 residual conv and its weight index, when `c_in ≠ c_out`.
    pub(crate) residual: Option<(Conv1d, usize)>,
}

/// One level of the down path (or of the up path).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LevelPlan {
    pub(crate) res: [ResBlockPlan; 2],
    /// Sequence length of the level's blocks.
    pub(crate) len: usize,
}

/// The whole network: the step encoder, the down path, the middle, and (for the denoiser) the
/// up path and the final convs; (for a classifier) a linear head on the time-mean of the middle
/// output.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct UnetPlan {
    /// Channels of the sequence in and out (`input_dim`, the action width).
    pub(crate) input_dim: usize,
    /// Sequence length (the horizon).
    pub(crate) horizon: usize,
    /// Step embedding width E.
    pub(crate) embed: usize,
    /// Width of the global conditioning appended to the step feature.
    pub(crate) global_cond_dim: usize,
    /// Index of `diffusion_step_encoder.1.weight` (then `.1.bias`, `.3.weight`, `.3.bias`).
    pub(crate) step_p: usize,
    pub(crate) down: Vec<LevelPlan>,
    /// The stride-2 convs after every down level but the last, with their weight index.
    pub(crate) downsample: Vec<(Conv1d, usize)>,
    pub(crate) mid: [ResBlockPlan; 2],
    pub(crate) up: Vec<LevelPlan>,
    pub(crate) upsample: Vec<(ConvTranspose1d, usize)>,
    /// The final `Conv1dBlock(D₀, D₀, k)` and `Conv1d(D₀, input_dim, 1)` (denoiser only).
    pub(crate) final_block: Option<(ConvBlockPlan, Conv1d, usize)>,
    /// The classifier's `Linear(D_last, classes)` weight index and class count.
    pub(crate) head: Option<(usize, usize)>,
    /// Number of parameter tensors.
    pub(crate) n_params: usize,
}

impl UnetPlan {
    /// `E + global_cond_dim`, the width of the conditioning every block's FiLM reads.
    pub(crate) fn cond_dim(&self) -> usize {
        self.embed + self.global_cond_dim
    }

    /// Every residual block in forward order (down, middle, up).
    pub(crate) fn res_blocks(&self) -> impl Iterator<Item = &ResBlockPlan> {
        self.down
            .iter()
            .flat_map(|l| l.res.iter())
            .chain(self.mid.iter())
            .chain(self.up.iter().flat_map(|l| l.res.iter()))
    }
}

/// What the network is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum UnetHead {
    /// The full U-Net, output `input_dim` channels over the horizon (ε).
    Denoiser,
    /// The down path and middle, mean over time, then `Linear(D_last, classes)` (the noise-aware
    /// classifier, named `head.weight`/`head.bias`).
    Classifier { classes: usize },
}

/// Specs (names under `prefix`) and the plan of a network; `cfg` must have been validated for
/// `horizon`.
pub(crate) fn unet_plan(
    prefix: &str,
    cfg: &UnetConfig,
    input_dim: usize,
    horizon: usize,
    global_cond_dim: usize,
    head: UnetHead,
) -> Result<(Vec<ParamSpec>, UnetPlan)> {
    let mut specs: Vec<ParamSpec> = Vec::new();
    let e = cfg.step_embed_dim;
    let cond_dim = e + global_cond_dim;
    let name = |s: &str| format!("{prefix}.{s}");
    let linear = |specs: &mut Vec<ParamSpec>, at: &str, i: usize, o: usize| -> usize {
        let p = specs.len();
        specs.push(ParamSpec::uniform(
            name(&format!("{at}.weight")),
            vec![o, i],
            i,
        ));
        specs.push(ParamSpec::uniform(name(&format!("{at}.bias")), vec![o], i));
        p
    };
    let step_p = linear(&mut specs, "diffusion_step_encoder.1", e, 4 * e);
    linear(&mut specs, "diffusion_step_encoder.3", 4 * e, e);

    let conv = |specs: &mut Vec<ParamSpec>, at: &str, cv: &Conv1d| -> usize {
        let p = specs.len();
        let fan_in = cv.c_in * cv.kernel;
        specs.push(ParamSpec::uniform(
            name(&format!("{at}.weight")),
            vec![cv.c_out, cv.c_in, cv.kernel],
            fan_in,
        ));
        specs.push(ParamSpec::uniform(
            name(&format!("{at}.bias")),
            vec![cv.c_out],
            fan_in,
        ));
        p
    };
    let conv_block = |specs: &mut Vec<ParamSpec>,
                      at: &str,
                      c_in: usize,
                      c_out: usize,
                      groups: usize|
     -> Result<ConvBlockPlan> {
        let cv = Conv1d::same(c_in, c_out, cfg.kernel_size)?;
        let p = conv(specs, &format!("{at}.block.0"), &cv);
        specs.push(ParamSpec::constant(
            name(&format!("{at}.block.1.weight")),
            vec![c_out],
            1.0,
        ));
        specs.push(ParamSpec::constant(
            name(&format!("{at}.block.1.bias")),
            vec![c_out],
            0.0,
        ));
        Ok(ConvBlockPlan {
            conv: cv,
            norm: GroupNorm::new(c_out, groups)?,
            p,
        })
    };
    let res_block =
        |specs: &mut Vec<ParamSpec>, at: &str, c_in: usize, c_out: usize| -> Result<ResBlockPlan> {
            let block0 = conv_block(specs, &format!("{at}.blocks.0"), c_in, c_out, cfg.n_groups)?;
            let block1 = conv_block(specs, &format!("{at}.blocks.1"), c_out, c_out, cfg.n_groups)?;
            let film = Film::new(c_out, cfg.cond_predict_scale)?;
            let cond_p = {
                let p = specs.len();
                let at = format!("{at}.cond_encoder.1");
                specs.push(ParamSpec::uniform(
                    name(&format!("{at}.weight")),
                    vec![film.cond_width(), cond_dim],
                    cond_dim,
                ));
                specs.push(ParamSpec::uniform(
                    name(&format!("{at}.bias")),
                    vec![film.cond_width()],
                    cond_dim,
                ));
                p
            };
            let residual = if c_in == c_out {
                None
            } else {
                let cv = Conv1d::new(c_in, c_out, 1, 1, 0)?;
                Some((cv, conv(specs, &format!("{at}.residual_conv"), &cv)))
            };
            Ok(ResBlockPlan {
                c_in,
                c_out,
                block0,
                block1,
                film,
                cond_p,
                residual,
            })
        };

    let dims = &cfg.down_dims;
    let n = dims.len();
    let mut down = Vec::with_capacity(n);
    let mut downsample = Vec::new();
    let mut len = horizon;
    for l in 0..n {
        let c_in = if l == 0 { input_dim } else { dims[l - 1] };
        let at = format!("down_modules.{l}");
        let r0 = res_block(&mut specs, &format!("{at}.0"), c_in, dims[l])?;
        let r1 = res_block(&mut specs, &format!("{at}.1"), dims[l], dims[l])?;
        down.push(LevelPlan { res: [r0, r1], len });
        if l + 1 < n {
            let cv = Conv1d::new(dims[l], dims[l], 3, 2, 1)?;
            downsample.push((cv, conv(&mut specs, &format!("{at}.2.conv"), &cv)));
            len = cv.len_out(len)?;
        }
    }
    let mid = [
        res_block(&mut specs, "mid_modules.0", dims[n - 1], dims[n - 1])?,
        res_block(&mut specs, "mid_modules.1", dims[n - 1], dims[n - 1])?,
    ];
    let (mut up, mut upsample, mut final_block, mut head_p) = (Vec::new(), Vec::new(), None, None);
    match head {
        UnetHead::Denoiser => {
            // reversed(in_out[1:]): (dims[l-1], dims[l]) for l = n-1 … 1.
            for (i, l) in (1..n).rev().enumerate() {
                let (d_in, d_out) = (dims[l - 1], dims[l]);
                let at = format!("up_modules.{i}");
                let r0 = res_block(&mut specs, &format!("{at}.0"), 2 * d_out, d_in)?;
                let r1 = res_block(&mut specs, &format!("{at}.1"), d_in, d_in)?;
                up.push(LevelPlan { res: [r0, r1], len });
                let ct = ConvTranspose1d::upsample(d_in)?;
                let p = specs.len();
                // PyTorch's fan-in of a transposed conv: weight.size(1)·k = C_out·k.
                let fan_in = ct.c_out * ct.kernel;
                specs.push(ParamSpec::uniform(
                    name(&format!("{at}.2.conv.weight")),
                    vec![ct.c_in, ct.c_out, ct.kernel],
                    fan_in,
                ));
                specs.push(ParamSpec::uniform(
                    name(&format!("{at}.2.conv.bias")),
                    vec![ct.c_out],
                    fan_in,
                ));
                upsample.push((ct, p));
                len = ct.len_out(len)?;
            }
            let fb = conv_block(&mut specs, "final_conv.0", dims[0], dims[0], FINAL_GROUPS)?;
            let out = Conv1d::new(dims[0], input_dim, 1, 1, 0)?;
            let out_p = conv(&mut specs, "final_conv.1", &out);
            final_block = Some((fb, out, out_p));
        }
        UnetHead::Classifier { classes } => {
            head_p = Some((linear(&mut specs, "head", dims[n - 1], classes), classes));
        }
    }
    let n_params = specs.len();
    Ok((
        specs,
        UnetPlan {
            input_dim,
            horizon,
            embed: e,
            global_cond_dim,
            step_p,
            down,
            downsample,
            mid,
            up,
            upsample,
            final_block,
            head: head_p,
            n_params,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(specs: &[ParamSpec]) -> usize {
        specs.iter().map(ParamSpec::numel).sum()
    }

    /// The peer's parameter counts, `sum(p.numel() for p in net.parameters())` of its own
    /// `ConditionalUnet1D` (real-stanford/diffusion_policy @ 5ba07ac, PyTorch 2.16), printed by
    /// `docs/scripts/unet_peer_bench.py`: a 4-wide action, a 61-wide global conditioning
    /// (2 × 29 observation + a 3-wide goal token), kernel 5, 8 groups, FiLM with scale. The
    /// classifier is that script's encoder-half module (58-wide conditioning, a 2-goal head).
    #[test]
    fn parameter_counts_match_the_peer() {
        for (dims, e, unet, clf) in [
            (vec![32, 64], 32, 307_268, 243_618),
            (vec![32, 64, 128], 32, 1_136_004, 869_090),
            (vec![64, 128, 256], 64, 4_307_716, 3_298_754),
        ] {
            let cfg = UnetConfig {
                down_dims: dims.clone(),
                step_embed_dim: e,
                ..Default::default()
            };
            cfg.validate("unet", 16).unwrap();
            let (specs, plan) = unet_plan("unet", &cfg, 4, 16, 61, UnetHead::Denoiser).unwrap();
            assert_eq!(plan.n_params, specs.len());
            assert_eq!(count(&specs), unet, "{dims:?}");
            let head = UnetHead::Classifier { classes: 2 };
            let (specs, _) = unet_plan("clf", &cfg, 4, 16, 58, head).unwrap();
            assert_eq!(count(&specs), clf, "{dims:?} classifier");
        }
        // The robomimic widths (specs only, nothing allocated).
        let peer = UnetConfig {
            down_dims: vec![256, 512, 1024],
            step_embed_dim: 256,
            ..Default::default()
        };
        let (specs, _) = unet_plan("unet", &peer, 4, 16, 61, UnetHead::Denoiser).unwrap();
        let n = count(&specs);
        assert!((66_000_000..66_200_000).contains(&n), "{n}");
    }

    #[test]
    fn the_plan_follows_the_peer_structure() {
        let cfg = UnetConfig::default();
        let (specs, p) = unet_plan("unet", &cfg, 4, 16, 61, UnetHead::Denoiser).unwrap();
        assert_eq!(p.cond_dim(), 32 + 61);
        // down: 4→32 (res conv), 32→32 at 16; downsample to 8; 32→64 (res conv), 64→64 at 8
        assert_eq!(
            p.down
                .iter()
                .map(|l| (l.res[0].c_in, l.res[0].c_out, l.res[1].c_out, l.len))
                .collect::<Vec<_>>(),
            vec![(4, 32, 32, 16), (32, 64, 64, 8)]
        );
        assert!(p.down[0].res[0].residual.is_some() && p.down[0].res[1].residual.is_none());
        assert_eq!(p.downsample.len(), 1);
        // up: cat(64 + 64) → 32 at 8, then upsample to 16
        assert_eq!(
            p.up.iter()
                .map(|l| (l.res[0].c_in, l.res[0].c_out, l.len))
                .collect::<Vec<_>>(),
            vec![(128, 32, 8)]
        );
        assert_eq!(p.upsample.len(), 1);
        let (fb, out, _) = p.final_block.unwrap();
        assert_eq!((fb.norm.groups, out.c_out), (FINAL_GROUPS, 4));
        // FiLM width 2·out with the scale, out without
        assert_eq!(p.mid[0].film.cond_width(), 128);
        let names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
        for want in [
            "unet.diffusion_step_encoder.1.weight",
            "unet.down_modules.0.0.blocks.0.block.0.weight",
            "unet.down_modules.0.0.blocks.1.block.1.bias",
            "unet.down_modules.0.0.cond_encoder.1.weight",
            "unet.down_modules.0.0.residual_conv.weight",
            "unet.down_modules.0.2.conv.weight",
            "unet.mid_modules.1.blocks.1.block.0.bias",
            "unet.up_modules.0.0.residual_conv.bias",
            "unet.up_modules.0.2.conv.weight",
            "unet.final_conv.0.block.1.weight",
            "unet.final_conv.1.weight",
        ] {
            assert!(names.contains(&want), "{want} missing from {names:?}");
        }
        assert!(!names.iter().any(|n| n.contains("down_modules.1.2")));
        let bias_only = UnetConfig {
            cond_predict_scale: false,
            ..cfg
        };
        let (_, p) = unet_plan("unet", &bias_only, 4, 16, 61, UnetHead::Denoiser).unwrap();
        assert_eq!(p.mid[0].film.cond_width(), 64);
        let (specs, p) = unet_plan(
            "clf",
            &UnetConfig::default(),
            4,
            16,
            58,
            UnetHead::Classifier { classes: 3 },
        )
        .unwrap();
        assert!(p.up.is_empty() && p.final_block.is_none());
        assert_eq!(specs.last().unwrap().shape, vec![3]);
        assert_eq!(specs[specs.len() - 2].name, "clf.head.weight");
        assert_eq!(specs[specs.len() - 2].shape, vec![3, 64]);
    }

    #[test]
    fn bad_configs_name_their_field() {
        let cases: Vec<(UnetConfig, usize, &str)> = vec![
            (
                UnetConfig {
                    down_dims: vec![],
                    ..Default::default()
                },
                16,
                "u.net.down_dims",
            ),
            (
                UnetConfig {
                    down_dims: vec![32, 0],
                    ..Default::default()
                },
                16,
                "u.net.down_dims[1]",
            ),
            (
                UnetConfig {
                    down_dims: vec![32, 60],
                    ..Default::default()
                },
                16,
                "u.net.down_dims[1]",
            ),
            (
                UnetConfig {
                    down_dims: vec![12, 24],
                    n_groups: 4,
                    ..Default::default()
                },
                16,
                "u.net.down_dims[0]",
            ),
            (
                UnetConfig {
                    kernel_size: 4,
                    ..Default::default()
                },
                16,
                "u.net.kernel_size",
            ),
            (
                UnetConfig {
                    n_groups: 0,
                    ..Default::default()
                },
                16,
                "u.net.n_groups",
            ),
            (
                UnetConfig {
                    step_embed_dim: 6 + 1,
                    ..Default::default()
                },
                16,
                "u.net.step_embed_dim",
            ),
            (
                UnetConfig {
                    down_dims: vec![1 << 20],
                    ..Default::default()
                },
                16,
                "u.net.down_dims[0]",
            ),
            (UnetConfig::default(), 15, "u.horizon"),
            (
                UnetConfig {
                    down_dims: vec![32, 64, 128],
                    ..Default::default()
                },
                6,
                "u.horizon",
            ),
        ];
        for (c, h, field) in cases {
            match c.validate("u", h) {
                Err(crate::Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        UnetConfig {
            down_dims: vec![32, 64, 128],
            ..Default::default()
        }
        .validate("u", 4)
        .unwrap();
    }
}
